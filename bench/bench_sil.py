#!/usr/bin/env python3
"""SIL lockstep benchmark: the 20 kt ``step`` scenario, 600 s, through the full node graph.

Separate processes (plant_node, controller_node, actuator_node, recorder_node) started by
``sub_autopilot.sil.runner.run`` in lockstep mode at the default controller period (0.1 s),
nonlinear plant, recording on.  Prints:

* wall time of the whole run (start-up, discovery, compensator build and shut-down included)
  and of the stepping alone.  The stepping span comes from the bag: the plant's publish times
  (DDS source timestamps, recorded as ``publish_time``) of the measurements stamped ``t_0`` and
  ``t_N``; the runner's own figure (first to last ``/clock`` it saw) is printed beside it;
* the real-time factor ``simulated s / stepping wall s`` (issue 7 target: >= 50 at Ts = 0.1 s);
* the period cost ``stepping wall s / N`` (and the p50/p99/max of the per-period increments),
  and its ratio to the DDS floor = 3 one-hop latencies between two processes (plant ->
  controller -> actuator -> plant), measured now by ``bench/bench_dds.py`` unless
  ``--floor-ms`` is given (target: cost <= 2 x floor);
* CPU time of each node during the stepping (``/proc/<pid>/stat``, sampled every 0.5 s),
  per period in microseconds, CPU of all the run's processes (``RUSAGE_CHILDREN``), the load
  average before and after, and the bag's size;
* issue 14: the whole run over its stepping (target <= 1.5) with a cold and/or a warm compensator
  cache (``--cache``; each run gets a fresh ``SUB_AUTOPILOT_CACHE_DIR``, empty for ``cold``,
  filled beforehand by the controller's own ``build_autopilot`` for ``warm``), the runner's
  start-up and shut-down phases (:attr:`RunResult.phases`), and the period cost over the
  in-process core's (``bench/bench_batch.py``'s ``step_us_best``, run right after the graph
  unless ``--core-us`` is given; target <= 9).

Run:  source scripts/env.sh && python bench/bench_sil.py [--duration 600] [--floor-ms X]
      [--cache warm|cold|both] [--core-us X] [--plant nonlinear] [--keep-bag] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402


def dds_floor(count=2000):
    """Run bench_dds.py (a fresh pair of processes) and return its JSON figures."""
    out = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("bench_dds.py")), "--count", str(count), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    if out.returncode != 0:
        raise RuntimeError(f"bench_dds.py failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout)


def in_process_core(duration_s=600.0, period_s=0.1, plant="nonlinear", repeat=3):
    """Run bench_batch.py (a fresh process) and return its JSON figures (``step_us_best``: the
    in-process core's wall cost of one period, us)."""
    out = subprocess.run(
        [
            sys.executable,
            str(Path(__file__).with_name("bench_batch.py")),
            "--duration",
            str(duration_s),
            "--period",
            str(period_s),
            "--plant",
            plant,
            "--repeat",
            str(repeat),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    if out.returncode != 0:
        raise RuntimeError(f"bench_batch.py failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout)


class compensator_cache:
    """A fresh ``SUB_AUTOPILOT_CACHE_DIR`` for one graph run: empty (``cold``) or holding the
    controller's grid already (``warm``: built here by the node's own ``build_autopilot``)."""

    def __init__(self, kind, schedule, period_s):
        self.kind, self.schedule, self.period_s = kind, schedule, period_s

    def __enter__(self):
        from sub_autopilot.mbc import CACHE_ENV

        self.saved = os.environ.get(CACHE_ENV)
        self.dir = tempfile.mkdtemp(prefix=f"bench_sil_cache_{self.kind}_")
        os.environ[CACHE_ENV] = self.dir
        if self.kind == "warm":
            from sub_autopilot.nodes.config import ControllerConfig
            from sub_autopilot.nodes.controller import build_autopilot

            build_autopilot(ControllerConfig(schedule=self.schedule, period_s=self.period_s))
            if not os.listdir(self.dir):
                raise RuntimeError(f"the compensator cache {self.dir} stayed empty")
        return self

    def __exit__(self, *exc):
        from sub_autopilot.mbc import CACHE_ENV

        if self.saved is None:
            os.environ.pop(CACHE_ENV, None)
        else:
            os.environ[CACHE_ENV] = self.saved
        shutil.rmtree(self.dir, ignore_errors=True)
        return False


def run_graph(
    scenario="step",
    speed_kt=20.0,
    duration_s=600.0,
    period_s=0.1,
    plant="nonlinear",
    bag_dir=None,
    sample_period_s=0.5,
    realtime=False,
    log=None,
    overrides=None,
):
    """One runner run with a ProcSampler around it: (RunResult, sampler, wall s, children CPU s)."""
    from sub_autopilot.sil import runner
    from sub_autopilot.sil.scenarios import load_scenario

    sc = dataclasses.replace(load_scenario(scenario), duration_s=float(duration_s))
    sampler = _graph.ProcSampler(sample_period_s).start()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        res = runner.run(
            sc,
            speed_kt=speed_kt,
            plant=plant,
            realtime=realtime,
            bag_dir=bag_dir,
            period_s=period_s,
            log=log,
            overrides=overrides,
        )
    finally:
        sampler.stop()
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
    return res, sampler, wall, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="step")
    ap.add_argument("--speed-kt", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=600.0, help="simulated s")
    ap.add_argument("--period", type=float, default=0.1, help="controller period Ts, s")
    ap.add_argument("--plant", default="nonlinear", choices=("nonlinear", "linear"))
    ap.add_argument(
        "--floor-ms", type=float, default=None, help="lockstep DDS floor per period, ms (default: run bench_dds.py now)"
    )
    ap.add_argument("--bag-dir", default=None, help="where the bag goes (default: a temporary directory)")
    ap.add_argument("--keep-bag", action="store_true", help="keep the bag and the node logs")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.PARAM=VALUE",
        help="extra node parameter for the runner (YAML value), e.g. plant.odom_decimation=10; "
        "the figures then describe that variant, not the default graph",
    )
    ap.add_argument(
        "--cache",
        choices=("warm", "cold", "both"),
        default="warm",
        help="compensator cache of the run: warm, cold, or both (two graph runs, cold first; the "
        "other figures are the warm run's)",
    )
    ap.add_argument(
        "--core-us",
        type=float,
        default=None,
        help="in-process core's period cost, us (default: run bench_batch.py now)",
    )
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import yaml

    overrides = {}
    for item in a.set:
        key, sep, val = item.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot:
            ap.error(f"--set needs NODE.PARAM=VALUE, got {item!r}")
        overrides.setdefault(node.strip(), {})[param.strip()] = yaml.safe_load(val)

    tmp = None
    bag_dir = a.bag_dir
    if bag_dir is None:
        tmp = bag_dir = tempfile.mkdtemp(prefix="bench_sil_")
    load0 = _graph.loadavg()
    schedule = (overrides or {}).get("controller", {}).get("schedule") or ("thesis" if a.plant == "linear" else "plant")
    whole = {}
    for kind in ("cold", "warm") if a.cache == "both" else (a.cache,):
        with compensator_cache(kind, schedule, a.period):
            res, sampler, wall, children_cpu = run_graph(
                a.scenario, a.speed_kt, a.duration, a.period, a.plant, bag_dir, overrides=overrides or None
            )
        timing = _graph.bag_timing(res.bag, a.period)
        phases = dict(getattr(res, "phases", None) or {})
        whole[kind] = {
            "wall_total_s": wall,
            "stepping_wall_s": timing["span_s"],
            "whole_over_stepping": wall / timing["span_s"],
            "start_up_s": phases.get("first period", float("nan")),
            "shut_down_s": wall - phases.get("last period", float("nan")),
            "period_cost_ms": timing["period_cost_ms"],
            "phases_s": phases,
            "loadavg_after": _graph.loadavg(),
        }
    load1 = _graph.loadavg()
    floor = {"lockstep_period_floor_ms": a.floor_ms} if a.floor_ms else dds_floor()
    load2 = _graph.loadavg()
    core = {"step_us_best": a.core_us} if a.core_us else in_process_core(a.duration, a.period, a.plant)
    core_us = float(core["step_us_best"])
    load3 = _graph.loadavg()
    floor_ms = floor["lockstep_period_floor_ms"]
    n = timing["n_periods"]
    node_cpu = {}
    for node, (cpu_s, span_s) in sampler.cpu_rate(timing["t0_wall"], timing["t1_wall"]).items():
        if span_s > 0:
            node_cpu[node] = {
                "cpu_s": cpu_s,
                "wall_s": span_s,
                "cpu_fraction": cpu_s / span_s,
                "us_per_period": 1e6 * cpu_s / (span_s / timing["period_cost_ms"] * 1e3),
            }
    out = {
        "scenario": a.scenario,
        "speed_kt": a.speed_kt,
        "plant": a.plant,
        "period_s": a.period,
        "overrides": overrides,
        "sim_s": timing["sim_s"],
        "n_periods": n,
        "wall_total_s": wall,
        "stepping_wall_s": timing["span_s"],
        "runner_wall_s": res.wall_s,
        "real_time_factor": timing["sim_s"] / timing["span_s"],
        "real_time_factor_total": timing["sim_s"] / wall,
        "period_cost_ms": timing["period_cost_ms"],
        "period_p50_ms": timing["period_p50_ms"],
        "period_p99_ms": timing["period_p99_ms"],
        "period_max_ms": timing["period_max_ms"],
        "dds_floor_ms": floor_ms,
        "dds_one_hop_median_us": floor.get("one_hop_median_us"),
        "dds_one_hop_p99_us": floor.get("one_hop_p99_us"),
        "cost_over_floor": timing["period_cost_ms"] / floor_ms,
        "rtf_at_floor": 1e3 * a.period / floor_ms,
        "node_cpu": node_cpu,
        "children_cpu_s": children_cpu,
        "bag_bytes": sum(f.stat().st_size for f in [Path(res.bag), *Path(res.bag).rglob("*")] if f.is_file()),
        "bag_messages": sum(timing["counts"].values()),
        "returncodes": res.returncodes,
        "loadavg_before": load0,
        "loadavg_after_run": load1,
        "loadavg_after_dds": load2,
        "cpu_count": os.cpu_count(),
        # issue 14
        "cache_runs": whole,
        "whole_over_stepping": wall / timing["span_s"],
        "core_step_us": core_us,
        "core_x_real_time_best": core.get("x_real_time_best"),
        "period_over_core": 1e3 * timing["period_cost_ms"] / core_us,
        "loadavg_after_core": load3,
    }
    if a.keep_bag or a.bag_dir:
        out["bag"] = str(res.bag)
    if tmp and not a.keep_bag:
        shutil.rmtree(tmp, ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"SIL lockstep, {a.scenario} at {a.speed_kt:g} kt, {a.plant} plant, {out['sim_s']:g} s simulated, "
        f"Ts = {a.period:g} s, separate processes, recording on" + (f", overrides {overrides}" if overrides else "")
    )
    print(f"  load average {load0} (before)  {load1} (after the run), {out['cpu_count']} cores")
    print(
        f"  wall total  {wall:7.1f} s (start-up, compensator build, shut-down included) -> "
        f"{out['real_time_factor_total']:.1f}x"
    )
    print(
        f"  stepping    {out['stepping_wall_s']:7.2f} s for {n} periods (runner: {res.wall_s:.2f} s) -> "
        f"real-time factor {out['real_time_factor']:.1f}x (target >= 50)"
    )
    print(
        f"  period cost {out['period_cost_ms']:.3f} ms (increments p50 {out['period_p50_ms']:.3f}, "
        f"p99 {out['period_p99_ms']:.3f}, max {out['period_max_ms']:.1f} ms)"
    )
    src = (
        "given"
        if a.floor_ms
        else (
            f"bench_dds now: one-hop median {floor['one_hop_median_us']:.0f} us, "
            f"p99 {floor['one_hop_p99_us']:.0f} us, load {load2}"
        )
    )
    print(f"  DDS floor   {floor_ms:.3f} ms per period (3 hops; {src})")
    print(
        f"  cost/floor  {out['cost_over_floor']:.2f} (target <= 2); the floor alone allows {out['rtf_at_floor']:.0f}x"
    )
    for node, c in sorted(node_cpu.items()):
        print(
            f"  CPU {node:10s} {c['cpu_s']:6.2f} s over {c['wall_s']:.1f} s of stepping "
            f"({100 * c['cpu_fraction']:.0f} % of a core, {c['us_per_period']:.0f} us per period)"
        )
    print(f"  CPU of all the run's processes (RUSAGE_CHILDREN): {children_cpu:.1f} s")
    print(f"  bag {out['bag_bytes'] / 1e6:.2f} MB, {out['bag_messages']} messages; exit codes {res.returncodes}")
    for kind, w in whole.items():
        print(
            f"  {kind} compensator cache: whole {w['wall_total_s']:.2f} s / stepping {w['stepping_wall_s']:.2f} s = "
            f"{w['whole_over_stepping']:.2f} (target <= 1.5); start-up {w['start_up_s']:.2f} s, "
            f"shut-down {w['shut_down_s']:.2f} s, period {w['period_cost_ms']:.3f} ms"
        )
        ph = w["phases_s"]
        print("    phases (s from the call): " + ", ".join(f"{k} {v:.2f}" for k, v in ph.items()))
    print(
        f"  in-process core (bench_batch, load {load3}): {core_us:.1f} us per period -> graph period / core = "
        f"{out['period_over_core']:.1f} (target <= 9)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
