#!/usr/bin/env python3
"""Order-mode benchmark: the batch core in the shaped order mode against the thesis mode.

Issue 10's speed target: the batch core in the ``shaped`` order mode (shaped references, turn
feedforward, conditional integration) is at most 10 % slower than in the ``thesis`` mode
(steps, clipped errors), measured in the same run.  Both modes fly the same gains (the
default ``plant`` schedule with integral action) on the same scenarios, so the ratio isolates
the order handling.  Each figure is the best of ``--repeat`` interleaved runs (the least
disturbed one) of the whole batch loop (plant, autopilot, actuator), and the per-step cost of
``Autopilot.step`` alone is timed on the recorded inputs of the turn.

Run:  .venv/bin/python bench/bench_orders.py [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sub_autopilot.autopilot import Autopilot, Measurement  # noqa: E402
from sub_autopilot.orders import DepthOrder, HeadingOrder  # noqa: E402
from sub_autopilot.schedule import load_schedule  # noqa: E402
from sub_autopilot.sil import batch  # noqa: E402

MODES = ("thesis", "shaped")
SCENARIOS = (("step", 20.0), ("turn_90", 30.0), ("depth_300", 10.0))


def _autopilot_step_us(schedule, mode, run, n=3000):
    """Best of 5: microseconds per ``Autopilot.step`` on the recorded turn's inputs."""
    proto = batch.compensator_prototype(schedule, 0.1)
    best = float("inf")
    for _ in range(5):
        ap = Autopilot(schedule, period_s=0.1, order_mode=mode, mbc=copy.deepcopy(proto))
        ap.submit(HeadingOrder(run.orders[0].value if run.orders[0].kind == "heading" else 0.0))
        ap.submit(DepthOrder(200.0))
        meas = [
            Measurement(
                k * 0.1,
                float(run.heading[k]),
                float(run.depth[k] / 0.3048),
                float(run.speed[k] / 0.3048 / 1.6878098571011957),
            )
            for k in range(n)
        ]
        sfc = [run.surfaces[k] for k in range(n)]
        t0 = time.perf_counter()
        for k in range(n):
            ap.step(k * 0.1, meas[k], sfc[k])
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    schedule = load_schedule("plant")
    for name, speed in SCENARIOS:  # warm-up: trims, prototype, caches
        for mode in MODES:
            batch.run(name, speed_kt=speed, schedule=schedule, order_mode=mode, record_status=False)
    best = {(n, m): float("inf") for n, _ in SCENARIOS for m in MODES}
    for _ in range(args.repeat):
        for name, speed in SCENARIOS:
            for mode in MODES:  # interleaved: the same load for both
                r = batch.run(name, speed_kt=speed, schedule=schedule, order_mode=mode, record_status=False)
                best[(name, mode)] = min(best[(name, mode)], r.meta["wall_s"])
    turn = batch.run("turn_90", speed_kt=30.0, schedule=schedule, record_status=False)
    step_us = {m: _autopilot_step_us(schedule, m, turn) for m in MODES}
    rows = []
    for name, speed in SCENARIOS:
        th, sh = best[(name, "thesis")], best[(name, "shaped")]
        rows.append(
            {
                "scenario": name,
                "speed_kt": speed,
                "thesis_wall_s": th,
                "shaped_wall_s": sh,
                "shaped_over_thesis": sh / th,
            }
        )
    tot_th = sum(r["thesis_wall_s"] for r in rows)
    tot_sh = sum(r["shaped_wall_s"] for r in rows)
    out = {
        "rows": rows,
        "total_ratio": tot_sh / tot_th,
        "autopilot_step_us": step_us,
        "autopilot_step_ratio": step_us["shaped"] / step_us["thesis"],
        "target": "shaped / thesis <= 1.10",
        "load_avg": os.getloadavg()[0],
        "repeat": args.repeat,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(
        "Batch core, shaped order mode against the thesis mode (same gains, best of "
        f"{args.repeat} interleaved runs; load average {out['load_avg']:.2f})"
    )
    print("  scenario    speed  thesis wall s  shaped wall s  shaped / thesis")
    for r in rows:
        print(
            f"  {r['scenario']:<10}  {r['speed_kt']:>5g}  {r['thesis_wall_s']:>13.3f}  {r['shaped_wall_s']:>13.3f}"
            f"  {r['shaped_over_thesis']:>15.3f}"
        )
    print(f"  all three: shaped / thesis = {out['total_ratio']:.3f} (target <= 1.10)")
    print(
        f"  Autopilot.step alone: thesis {step_us['thesis']:.1f} us, shaped {step_us['shaped']:.1f} us, "
        f"ratio {out['autopilot_step_ratio']:.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
