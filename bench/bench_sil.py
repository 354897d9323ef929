#!/usr/bin/env python3
"""SIL lockstep benchmark: the 20 kt ``step`` scenario, 600 s, through the full node graph.

Separate processes (plant_node, controller_node, actuator_node, recorder_node) in lockstep
mode at the default controller period (0.1 s), recording on.  Prints:

* wall time of the whole run (process start to the last node reaped) and of the stepping
  alone; the stepping span is taken from the bag: the recorder's receive time (``log_time``)
  of the measurement stamped ``t_N`` minus that of ``t_0`` (so start-up, discovery and
  shut-down are excluded, and the figure does not depend on which launcher ran the graph);
* the real-time factor ``simulated s / stepping wall s`` (target >= 50 at Ts = 0.1 s);
* the period cost ``stepping wall s / N`` and its ratio to the DDS floor, the floor being
  3 one-hop latencies between two processes (plant -> controller -> actuator -> plant),
  measured by ``bench/bench_dds.py`` (run here unless ``--floor-ms`` is given; target: <= 2x);
* CPU seconds of every node (``wait4`` rusage; per period in us) and the load average.

Launchers: ``runner`` (the graph engineer's ``sub_autopilot.sil.runner.run_scenario``),
``bench`` (``bench/_graph.py``: the installed executables with the shipped parameter files),
``auto`` (runner if importable, else bench).  Node CPU times need the ``bench`` launcher (the
runner reaps its own children; then the summed CPU of all reaped children is printed).

Run:  source scripts/env.sh && python bench/bench_sil.py [--duration 600] [--launcher auto]
      [--floor-ms X] [--keep-bag] [--json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402


def dds_floor_ms(count=2000):
    """Run bench_dds.py (a fresh pair of processes) and return its figures."""
    out = subprocess.run([sys.executable, str(Path(__file__).with_name("bench_dds.py")), "--count", str(count),
                          "--json"], capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        raise RuntimeError(f"bench_dds.py failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout)


def run_bench_launcher(sc, speed_kt, duration_s, period_s, bag, timeout_s):
    """Graph via bench/_graph.py; returns (wall_total_s, usage {node: rusage})."""
    t0 = time.perf_counter()
    orders = _graph.OrderPublisher(sc)
    g = _graph.Graph("lockstep", speed_kt=speed_kt, duration_s=duration_s, period_s=period_s, bag_path=bag,
                     scenario=sc.name)
    try:
        g.start()
        if g.wait_log("plant", "run complete", timeout_s) is None:
            raise RuntimeError(f"plant did not complete within {timeout_s} s:\n{g.log('plant')[-2000:]}")
    finally:
        usage = g.stop()
        orders.close()
    return time.perf_counter() - t0, usage, g.returncodes


def run_runner(sc, speed_kt, bag_dir):
    from sub_autopilot.sil import runner
    t0 = time.perf_counter()
    res = runner.run_scenario(sc, speed_kt=speed_kt, bag_dir=bag_dir, lockstep=True)
    wall = time.perf_counter() - t0
    bag = getattr(res, "bag", None) or (res.get("bag") if isinstance(res, dict) else res)
    return wall, Path(bag), res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="step")
    ap.add_argument("--speed-kt", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=600.0, help="simulated s")
    ap.add_argument("--period", type=float, default=0.1, help="controller period Ts, s")
    ap.add_argument("--launcher", choices=("auto", "runner", "bench"), default="auto")
    ap.add_argument("--floor-ms", type=float, default=None,
                    help="lockstep DDS floor per period (default: run bench_dds.py now)")
    ap.add_argument("--bag-dir", default=None, help="where the bag goes (default a temporary dir)")
    ap.add_argument("--keep-bag", action="store_true")
    ap.add_argument("--timeout", type=float, default=3600.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    _graph.acquire_domain()
    from sub_autopilot.sil.scenarios import load_scenario
    sc = dataclasses.replace(load_scenario(a.scenario), duration_s=a.duration)
    launcher = a.launcher
    if launcher == "auto":
        try:
            from sub_autopilot.sil import runner  # noqa: F401
            launcher = "runner" if hasattr(runner, "run_scenario") else "bench"
        except ImportError:
            launcher = "bench"
    bag_dir = Path(a.bag_dir or tempfile.mkdtemp(prefix="bench_sil_"))
    bag_dir.mkdir(parents=True, exist_ok=True)
    load0 = _graph.loadavg()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    usage, rcs, res = {}, {}, None
    if launcher == "bench":
        bag = bag_dir / f"bench_sil_{a.scenario}_{a.speed_kt:g}kt_{os.getpid()}.mcap"
        wall, usage, rcs = run_bench_launcher(sc, a.speed_kt, a.duration, a.period, bag, a.timeout)
    else:
        wall, bag, res = run_runner(sc, a.speed_kt, bag_dir)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    load1 = _graph.loadavg()
    timing = _graph.bag_timing(bag, a.period)
    floor = {"lockstep_period_floor_ms": a.floor_ms} if a.floor_ms else dds_floor_ms()
    floor_ms = floor["lockstep_period_floor_ms"]
    n = timing["n_periods"]
    out = {
        "launcher": launcher, "scenario": a.scenario, "speed_kt": a.speed_kt, "period_s": a.period,
        "sim_s": timing["sim_s"], "n_periods": n, "wall_total_s": wall, "stepping_wall_s": timing["span_s"],
        "real_time_factor": timing["sim_s"] / timing["span_s"],
        "real_time_factor_total": timing["sim_s"] / wall,
        "period_cost_ms": timing["period_cost_ms"], "period_p50_ms": timing["period_p50_ms"],
        "period_p99_ms": timing["period_p99_ms"], "period_max_ms": timing["period_max_ms"],
        "dds_floor_ms": floor_ms, "dds_one_hop_median_us": floor.get("one_hop_median_us"),
        "cost_over_floor": timing["period_cost_ms"] / floor_ms,
        "rtf_at_floor": 1e3 * a.period / floor_ms,
        "bag_bytes": bag.stat().st_size, "bag_messages": sum(timing["counts"].values()),
        "node_cpu_s": {}, "children_cpu_s": (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime),
        "node_maxrss_kb": {}, "returncodes": rcs, "loadavg_before": load0, "loadavg_after": load1,
        "cpu_count": os.cpu_count(),
    }
    for node, ru in usage.items():
        if ru is not None:
            out["node_cpu_s"][node] = ru.ru_utime + ru.ru_stime
            out["node_maxrss_kb"][node] = ru.ru_maxrss
    if not a.keep_bag and a.bag_dir is None:
        bag.unlink(missing_ok=True)
    else:
        out["bag"] = str(bag)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"SIL lockstep, {a.scenario} at {a.speed_kt:g} kt, {out['sim_s']:g} s simulated, Ts = {a.period:g} s, "
          f"recording on, launcher {launcher}")
    print(f"  load average {load0} (before)  {load1} (after), {out['cpu_count']} cores")
    print(f"  wall total {wall:.1f} s (start-up and shut-down included) -> {out['real_time_factor_total']:.1f}x")
    print(f"  stepping   {out['stepping_wall_s']:.1f} s for {n} periods -> real-time factor "
          f"{out['real_time_factor']:.1f}x (target >= 50)")
    print(f"  period cost {out['period_cost_ms']:.3f} ms (p50 {out['period_p50_ms']:.3f}, "
          f"p99 {out['period_p99_ms']:.3f}, max {out['period_max_ms']:.1f} ms)")
    print(f"  DDS floor {floor_ms:.3f} ms (3 one-hop medians) -> cost/floor {out['cost_over_floor']:.2f} "
          f"(target <= 2); at the floor {out['rtf_at_floor']:.0f}x")
    if out["node_cpu_s"]:
        cpu = "  ".join(f"{k} {v:.1f} s ({1e6 * v / n:.0f} us/period)" for k, v in out["node_cpu_s"].items())
        print(f"  node CPU: {cpu}")
        print(f"  node peak RSS: " + "  ".join(f"{k} {v / 1024:.0f} MB" for k, v in out["node_maxrss_kb"].items()))
    else:
        print(f"  CPU of all reaped child processes: {out['children_cpu_s']:.1f} s")
    print(f"  bag {out['bag_bytes'] / 1e6:.1f} MB, {out['bag_messages']} messages")
    return 0


if __name__ == "__main__":
    sys.exit(main())
