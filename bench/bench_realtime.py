#!/usr/bin/env python3
"""Real-time mode: controller period jitter over ``--minutes`` (default 10) at the default period.

The full graph (separate processes, ``sub_autopilot.sil.runner.run(realtime=True)``: every node
on wall-clock timers, recording on) runs the 20 kt ``step`` scenario for ``--minutes`` of wall
time.  From the bag, for every ``/sub/surfaces/command`` (one per controller period) three
times are taken:

* ``stamp``: the header stamp, the controller's ROS clock (= system clock in real-time mode)
  read in its timer callback: the period as the controller sees it;
* ``publish``: the DDS source timestamp (wall clock at ``publish()``), recorded as
  ``publish_time``;
* ``arrival``: the recorder's receive time (``log_time``; the recorder runs on the system
  clock in real-time mode): what a subscriber sees, one DDS hop later.

For each, the intervals between successive commands and the jitter ``interval - Ts`` are
summarized: p50, p99 and max of ``|interval - Ts|``, the mean interval, and the number of
intervals longer than 1.5 Ts (a missed period).  ``/sub/controller/status`` stamps are
checked to match.  The load average is printed before and after (the machine is shared).

Run:  source scripts/env.sh && python bench/bench_realtime.py [--minutes 10] [--period 0.1] [--json]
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


def summarize(t_s, period_s):
    """Intervals of the increasing times ``t_s`` (s): dict of jitter figures in ms."""
    t = np.asarray(t_s, dtype=float)
    dt = np.diff(t)
    j = np.abs(dt - period_s) * 1e3
    return {
        "intervals": int(dt.size),
        "mean_interval_ms": float(dt.mean() * 1e3),
        "jitter_p50_ms": float(np.percentile(j, 50)),
        "jitter_p99_ms": float(np.percentile(j, 99)),
        "jitter_max_ms": float(j.max()),
        "interval_min_ms": float(dt.min() * 1e3),
        "interval_max_ms": float(dt.max() * 1e3),
        "missed_periods": int(np.sum(dt > 1.5 * period_s)),
    }


def _matched(status_ns, command_ns):
    """How many status stamps equal the stamp of a command (the controller stamps both alike)."""
    cs = set(command_ns)
    return sum(1 for s in status_ns if s in cs)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="wall minutes of real-time running")
    ap.add_argument("--period", type=float, default=0.1, help="controller period Ts, s")
    ap.add_argument("--speed-kt", type=float, default=20.0)
    ap.add_argument("--keep-bag", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    duration = round(a.minutes * 60.0 / a.period) * a.period
    tmp = tempfile.mkdtemp(prefix="bench_rt_")
    load0 = _graph.loadavg()
    res, sampler, wall, children_cpu = run_graph(
        "step", a.speed_kt, duration, a.period, "nonlinear", tmp, sample_period_s=2.0, realtime=True
    )
    load1 = _graph.loadavg()
    cmd = [(st, pub, log) for tp, log, pub, st, _ in _graph.bag_messages(res.bag, {"/sub/surfaces/command"})]
    status = [st for tp, _l, _p, st, _ in _graph.bag_messages(res.bag, {"/sub/controller/status"})]
    if len(cmd) < 10:
        raise SystemExit(f"bench_realtime: only {len(cmd)} commands recorded in {res.bag}")
    cmd.sort()
    stamp = np.array([c[0] for c in cmd]) * 1e-9
    pub = np.array([c[1] for c in cmd]) * 1e-9
    arr = np.array([c[2] for c in cmd]) * 1e-9
    # Drop the first 5 s (start-up: discovery, first messages) from the statistics.
    keep = stamp >= stamp[0] + 5.0
    out = {
        "period_s": a.period,
        "minutes_requested": a.minutes,
        "run_wall_s": wall,
        "commands": len(cmd),
        "status_messages": len(status),
        "status_matched": _matched(status, [c[0] for c in cmd]),
        "span_s": float(stamp[-1] - stamp[0]),
        "stamp": summarize(stamp[keep], a.period),
        "publish": summarize(pub[keep], a.period),
        "arrival": summarize(np.sort(arr[keep]), a.period),
        "arrival_minus_stamp_ms_p50": float(np.percentile((arr - stamp)[keep], 50) * 1e3),
        "arrival_minus_stamp_ms_p99": float(np.percentile((arr - stamp)[keep], 99) * 1e3),
        "children_cpu_s": children_cpu,
        "loadavg_before": load0,
        "loadavg_after": load1,
        "returncodes": res.returncodes,
    }
    cpu = {}
    for node, ss in sampler.samples.items():
        if len(ss) >= 2 and ss[0][1] == ss[-1][1] and ss[-1][0] > ss[0][0]:
            cpu[node] = (ss[-1][4] - ss[0][4]) / (ss[-1][0] - ss[0][0])
    out["node_cpu_fraction"] = cpu
    if a.keep_bag:
        out["bag"] = str(res.bag)
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"real-time mode, controller period {a.period:g} s, {out['span_s'] / 60:.2f} min of commands "
        f"({out['commands']} commands; first 5 s excluded from the statistics)"
    )
    print(f"  load average {load0} (before)  {load1} (after), {os.cpu_count()} cores")
    for key, what in (
        ("stamp", "controller timer (header stamp)"),
        ("publish", "publish (DDS source time)"),
        ("arrival", "arrival at the recorder"),
    ):
        s = out[key]
        print(
            f"  {what:34s} jitter p50 {s['jitter_p50_ms']:6.2f}  p99 {s['jitter_p99_ms']:6.2f}  "
            f"max {s['jitter_max_ms']:7.2f} ms; mean interval {s['mean_interval_ms']:.3f} ms; "
            f"{s['missed_periods']} intervals > 1.5 Ts"
        )
    print(
        f"  stamp -> arrival latency p50 {out['arrival_minus_stamp_ms_p50']:.2f} ms, "
        f"p99 {out['arrival_minus_stamp_ms_p99']:.2f} ms; {out['status_matched']} of "
        f"{out['status_messages']} status stamps equal a command stamp"
    )
    if cpu:
        print("  CPU share of a core: " + "  ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(cpu.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
