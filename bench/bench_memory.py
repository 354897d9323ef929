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

``--bag-out PATH`` keeps the bag (bench_analysis.py can then measure on it: one 1-hour run
serves both).  Run:  source scripts/env.sh && python bench/bench_memory.py [--hours 1]
[--sample 1.0] [--bag-out bags/bench_1h] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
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
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    period = 0.1
    duration = round(a.hours * 3600.0 / period) * period
    tmp = tempfile.mkdtemp(prefix="bench_mem_")
    load0 = _graph.loadavg()
    res, sampler, wall, children_cpu = run_graph(
        "step", 20.0, duration, period, "nonlinear", tmp, sample_period_s=a.sample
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
        }
        if after.sum() >= 3:
            d["growth_after_1min_mb"] = float(r[after].max() - r_1min)
            d["slope_mb_per_sim_hour"] = float(np.polyfit(ts[after], r[after], 1)[0] * 3600.0)
        out["nodes"][node] = d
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
    if a.bag_out:
        print(f"  bag kept: {out['bag']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
