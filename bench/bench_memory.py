#!/usr/bin/env python3
"""Memory: peak RSS of each node over a lockstep run (default 1 simulated hour), and its growth.

The full graph (``sub_autopilot.sil.runner.run``, separate processes, recording on, 20 kt
``step`` scenario extended to ``--hours``) runs in lockstep mode while a thread samples
``VmRSS`` and ``VmHWM`` from ``/proc/<pid>/status`` of every node every ``--sample`` wall
seconds.  Each sample's wall time is mapped to simulated time through the plant's publish
times of the measurements (from the bag).  Printed per node:

* peak RSS (the largest ``VmHWM`` seen, i.e. the kernel's high-water mark);
* RSS at the end of the first simulated minute, at the end, and the growth after the first
  minute (largest RSS after minute 1 minus RSS at minute 1), in MB and per simulated hour
  (least-squares slope of RSS against simulated time after minute 1).

From 2 simulated hours on, the recorder's RSS is also printed at every simulated hour, with
the number of files its bag was split into (the writer's chunk index is per file).
``--heap-trim-s S`` sets the recorder's ``heap_trim_interval_s`` (0: no heap trim, the
comparison of bench/README.md; default: its parameter file's value).

``--bag-out PATH`` keeps the bag (bench_analysis.py can then measure on it: one 1-hour run
serves both).

``--stall-recorder S`` stops the recorder (SIGSTOP) for S wall seconds, ``--stall-after``
wall seconds into the stepping, while the chain runs on: the experiment behind the growth's
cause (bench/README.md, memory).  The samples the recorder has not taken meanwhile wait in
its DDS reader; printed: its RSS just before the stall, once it has caught up, and at the
end, and whether the bag still holds every period's measurement (lossless).

Run:  source scripts/env.sh && python bench/bench_memory.py [--hours 1] [--sample 1.0]
[--bag-out bags/bench_1h] [--stall-recorder 5 [--stall-after 20]] [--heap-trim-s 0] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402
from bench_sil import run_graph  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours")
    ap.add_argument("--sample", type=float, default=1.0, help="sampling period, wall s")
    ap.add_argument("--bag-out", default=None, help="keep the bag at this path")
    ap.add_argument("--stall-recorder", type=float, default=0.0, help="stop the recorder this many wall s")
    ap.add_argument("--stall-after", type=float, default=20.0, help="wall s after the recorder appears")
    ap.add_argument("--heap-trim-s", type=float, default=None, help="the recorder's heap_trim_interval_s")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.stall_recorder < 0 or a.stall_after < 0:
        ap.error("--stall-recorder and --stall-after must be >= 0")
    overrides = None
    if a.heap_trim_s is not None:
        from sub_autopilot.errors import ConfigError
        from sub_autopilot.nodes.config import RecorderConfig

        try:
            overrides = {"recorder": RecorderConfig.overrides(heap_trim_interval_s=a.heap_trim_s)}
        except (ConfigError, ValueError) as exc:
            ap.error(f"--heap-trim-s: {exc}")
    period = 0.1
    duration = round(a.hours * 3600.0 / period) * period
    tmp = tempfile.mkdtemp(prefix="bench_mem_")
    load0 = _graph.loadavg()
    stall = {}  # wall times of the stall, once it happened
    if a.stall_recorder > 0:
        threading.Thread(target=_stall_recorder, args=(a.stall_after, a.stall_recorder, stall), daemon=True).start()
    from sub_autopilot import bagio

    res, sampler, wall, children_cpu = run_graph(
        "step", 20.0, duration, period, "nonlinear", tmp, sample_period_s=a.sample, overrides=overrides
    )
    load1 = _graph.loadavg()
    first = {}
    for _tp, _log, pub, st, _ in _graph.bag_messages(res.bag, {"/sub/measurement"}):
        first.setdefault(st, pub)
    stamps = np.array(sorted(first), dtype=float)
    pubs = np.array([first[int(s)] for s in stamps], dtype=float) * 1e-9
    sim = stamps * 1e-9
    out = {
        "sim_s": float(sim[-1]),
        "wall_s": wall,
        "stepping_wall_s": float(pubs[-1] - pubs[0]),
        "sample_period_s": a.sample,
        "loadavg_before": load0,
        "loadavg_after": load1,
        "returncodes": res.returncodes,
        "heap_trim_s": a.heap_trim_s,
        "bag_files": len(bagio.bag_files(res.bag)[1]),
        "nodes": {},
    }
    for node, ss in sorted(sampler.samples.items()):
        pid0 = ss[-1][1]
        ss = [s for s in ss if s[1] == pid0]
        t = np.array([s[0] for s in ss])
        rss = np.array([s[2] for s in ss], dtype=float) / 1024.0
        hwm = np.array([s[3] for s in ss], dtype=float) / 1024.0
        inside = (t >= pubs[0]) & (t <= pubs[-1])
        if inside.sum() < 3:
            continue
        ts = np.interp(t[inside], pubs, sim)
        r = rss[inside]
        after = ts >= 60.0
        r_1min = float(np.interp(60.0, ts, r))
        d = {
            "peak_rss_mb": float(hwm.max()),
            "rss_at_1min_mb": r_1min,
            "rss_end_mb": float(r[-1]),
            "samples": int(inside.sum()),
            "rss_at_quarters_mb": [float(np.interp(f * ts[-1], ts, r)) for f in (0.25, 0.5, 0.75, 1.0)],
            "rss_at_hours_mb": [float(np.interp(h * 3600.0, ts, r)) for h in range(1, int(ts[-1] // 3600) + 1)],
        }
        if after.sum() >= 3:
            d["growth_after_1min_mb"] = float(r[after].max() - r_1min)
            d["slope_mb_per_sim_hour"] = float(np.polyfit(ts[after], r[after], 1)[0] * 3600.0)
        out["nodes"][node] = d
    if a.stall_recorder > 0 and not stall:
        print(
            "bench_memory: the recorder ended before the stall (use a longer run or a smaller --stall-after)",
            file=sys.stderr,
        )
    if stall:
        out["stall"] = _stall_report(
            stall, sampler.samples.get("recorder", []), pubs, sim, len(stamps), duration, period
        )
    if a.bag_out:
        dst = Path(a.bag_out)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(res.bag), dst)
        out["bag"] = str(dst)
    shutil.rmtree(tmp, ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"memory over a lockstep run: {out['sim_s'] / 3600:.3g} simulated h in {out['stepping_wall_s']:.0f} s "
        f"of stepping ({out['sim_s'] / out['stepping_wall_s']:.1f}x), RSS sampled every {a.sample:g} s"
    )
    print(f"  load average {load0} (before)  {load1} (after), {os.cpu_count()} cores")
    for node, d in out["nodes"].items():
        g = (
            f"growth after 1 min {d['growth_after_1min_mb']:+.2f} MB, slope {d['slope_mb_per_sim_hour']:+.2f} MB "
            f"per simulated h"
            if "growth_after_1min_mb" in d
            else "(run too short for the growth)"
        )
        print(
            f"  {node:10s} peak RSS {d['peak_rss_mb']:6.1f} MB; RSS at 1 min {d['rss_at_1min_mb']:6.1f}, "
            f"end {d['rss_end_mb']:6.1f} MB; {g}"
        )
        print(
            f"  {'':10s} RSS at 1/4, 1/2, 3/4, 4/4 of the run: "
            + ", ".join(f"{x:.1f}" for x in d["rss_at_quarters_mb"])
            + " MB"
        )
        if node == "recorder" and len(d["rss_at_hours_mb"]) >= 2:
            print(
                f"  {'':10s} RSS at each simulated hour: "
                + ", ".join(f"{x:.1f}" for x in d["rss_at_hours_mb"])
                + f" MB (bag in {out['bag_files']} file(s))"
            )
    if "stall" in out:
        st = out["stall"]
        print(
            f"  recorder stopped {st['stopped_wall_s']:.1f} wall s at simulated t = {st['sim_at_stop_s']:.0f} s "
            f"(the chain ran {st['sim_during_stop_s']:.0f} simulated s meanwhile): RSS before "
            f"{st['rss_before_mb']:.1f} MB, caught up {st['rss_after_mb']:.1f} MB ({st['jump_mb']:+.1f}), end "
            f"{st['rss_end_mb']:.1f} MB ({st['after_to_end_mb']:+.2f} over the rest of the run); measurements in the "
            f"bag {st['measurements']} of {st['periods']}"
        )
    if a.bag_out:
        print(f"  bag kept: {out['bag']}")
    return 0


def _stall_recorder(after_s, stop_s, out):
    """Once a recorder process exists: wait ``after_s``, SIGSTOP it for ``stop_s`` s, SIGCONT (wall times in ``out``)."""
    root = os.getpid()
    while True:
        pids = [p for p in _graph.descendants(root) if _graph.node_name_of(_graph.proc_cmdline(p)) == "recorder"]
        if pids:
            break
        time.sleep(0.1)
    time.sleep(after_s)
    try:
        t_stop = time.time()
        os.kill(pids[0], signal.SIGSTOP)
        try:
            time.sleep(stop_s)
        finally:
            os.kill(pids[0], signal.SIGCONT)
        out["t_stop"], out["t_cont"] = t_stop, time.time()
    except ProcessLookupError:  # the recorder ended first (a run shorter than the wait)
        pass


def _stall_report(stall, samples, pubs, sim, n_meas, duration, period):
    """RSS of the recorder around the stall (``samples`` from the ProcSampler) and the bag's completeness."""
    t = np.array([s[0] for s in samples])
    rss = np.array([s[2] for s in samples], dtype=float) / 1024.0
    t0, t1 = stall["t_stop"], stall["t_cont"]
    before = rss[t <= t0]
    r_before = float(before[-1]) if before.size else float("nan")
    # "Caught up": the largest RSS from the stall to 10 wall s after it (the backlog is taken by then).
    after = rss[(t >= t0) & (t <= t1 + 10.0)]
    r_after = float(after.max()) if after.size else float("nan")
    return {
        "stopped_wall_s": t1 - t0,
        "sim_at_stop_s": float(np.interp(t0, pubs, sim)),
        "sim_during_stop_s": float(np.interp(t1, pubs, sim) - np.interp(t0, pubs, sim)),
        "rss_before_mb": r_before,
        "rss_after_mb": r_after,
        "jump_mb": r_after - r_before,
        "rss_end_mb": float(rss[-1]),
        "after_to_end_mb": float(rss[-1]) - r_after,
        "measurements": int(n_meas),
        "periods": int(round(duration / period)) + 1,
    }


if __name__ == "__main__":
    sys.exit(main())
