#!/usr/bin/env python3
"""Batch benchmark: nonlinear plant + discrete scheduled MBC + actuator in one process, no ROS.

Prints simulated seconds per wall second for a 600 s run of the ``step``
scenario at 20 kt (the lockstep semantics of ``sub_autopilot.sil.lockstep``,
controller period 0.1 s, one RK4 substep per period), and the per-step costs
in microseconds of: one plant derivative evaluation, one plant period
(``integrate_period``: RK4 with the interpolated deflection), one autopilot
step (reference, error limits, schedule interpolation, MBC update, safety
checks), one bare ``DiscreteMBC.update`` and one ``ActuatorModel.step``.

The figures are wall-clock measurements on a shared machine: each is the best
of ``--repeat`` runs (the least disturbed one), and the median is printed too;
the real-time factor on process CPU time and the load average are printed as
well, because on an oversubscribed machine wall time measures the neighbours.

Run:  .venv/bin/python bench/bench_batch.py [--repeat 5] [--duration 600] [--plant nonlinear] [--json]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sub_autopilot.actuator import ActuatorModel  # noqa: E402
from sub_autopilot.autopilot import Autopilot, Measurement  # noqa: E402
from sub_autopilot.orders import DepthOrder, HeadingOrder  # noqa: E402
from sub_autopilot.schedule import GainSchedule  # noqa: E402
from sub_autopilot.sil import batch  # noqa: E402
from sub_autopilot.sil.lockstep import integrate_period  # noqa: E402
from sub_autopilot.sil.scenarios import load_scenario  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def per_call_us(fn, n):
    """Best of 5 timings of ``n`` calls: (wall, process CPU) microseconds per call."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
        best_cpu = min(best_cpu, (time.process_time() - c0) / n)
    return best * 1e6, best_cpu * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--plant", default="nonlinear", choices=batch.PLANTS)
    ap.add_argument("--period", type=float, default=0.1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    schedule = GainSchedule.from_records(REPO / "config" / "designs" / "default_schedule.yaml")
    sc = dataclasses.replace(load_scenario("step"), duration_s=args.duration)
    batch.run(
        dataclasses.replace(sc, duration_s=10.0), plant=args.plant, schedule=schedule, period_s=args.period
    )  # warm-up: trims, compensator prototype, caches
    xrt, walls, cpus = [], [], []
    for _ in range(args.repeat):
        c0 = time.process_time()
        r = batch.run(sc, plant=args.plant, schedule=schedule, period_s=args.period, record_status=False)
        cpus.append(time.process_time() - c0)  # includes the run's set-up (trim), not only the loop
        walls.append(r.meta["wall_s"])
        xrt.append(r.meta["x_real_time"])

    # Per-step costs on representative inputs (states from the run at t = 5 s).
    plant = batch.make_plant(args.plant, sc.speed_kt)
    k = int(5.0 / args.period)
    tr = plant.trim(sc.speed_kt)
    x = np.array(tr.x, dtype=float)
    x[8], x[9] = np.unwrap(r.heading)[k], r.depth[k] / 0.3048
    x[:3] = tr.x[:3]
    d0, d1 = r.surfaces[k], r.surfaces[k + 1]
    cost = {}
    cost["plant_derivative_us"] = per_call_us(lambda: plant.derivatives(0.0, x, d0), 2000)
    cost["plant_period_rk4_us"] = per_call_us(lambda: integrate_period(plant, 0.0, x, d0, d1, args.period, 1), 1000)
    proto = batch.compensator_prototype(schedule, args.period)
    pilot = Autopilot(schedule, period_s=args.period, mbc=copy.deepcopy(proto))
    pilot.submit(HeadingOrder(np.radians(10.0)))
    pilot.submit(DepthOrder(130.0))
    state = {"k": 0}

    def pilot_step():
        state["k"] += 1
        t = state["k"] * args.period
        pilot.step(t, Measurement(t, 0.01, 101.0, 19.9 + 1e-7 * state["k"]), d0)

    cost["autopilot_step_us"] = per_call_us(pilot_step, 2000)
    mbc = copy.deepcopy(proto)
    cost["mbc_update_us"] = per_call_us(lambda: mbc.update(0.01, 3.0, (d0[0], d0[2]), 19.5), 2000)
    act = ActuatorModel()
    cmd = np.array([0.9, 0.0, -0.2])
    cost["actuator_step_us"] = per_call_us(lambda: act.step(cmd, args.period), 5000)
    out = {
        "plant": args.plant,
        "scenario": sc.name,
        "duration_s": args.duration,
        "period_s": args.period,
        "runs": args.repeat,
        "x_real_time_best": max(xrt),
        "x_real_time_median": statistics.median(xrt),
        "wall_s_best": min(walls),
        "step_us_best": min(walls) / round(args.duration / args.period) * 1e6,
        "x_real_time_cpu_best": args.duration / min(cpus),
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        **cost,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"batch {out['plant']} {out['scenario']} {args.duration:g} s at Ts = {args.period:g} s, {args.repeat} runs")
    print(f"  x real time         best {out['x_real_time_best']:8.0f}   median {out['x_real_time_median']:8.0f}")
    print(f"  wall per run, best  {out['wall_s_best']:8.3f} s   ({out['step_us_best']:.0f} us per period)")
    print(
        f"  x real time on CPU time (set-up included), best {out['x_real_time_cpu_best']:.0f}; "
        f"load average {out['load_average_1min']:.1f} on {out['cpus']} CPUs"
    )
    print(f"  {'per call':<22s} {'wall':>8s} {'CPU':>8s}  (us)")
    for key in ("plant_derivative_us", "plant_period_rk4_us", "autopilot_step_us", "mbc_update_us", "actuator_step_us"):
        print(f"  {key[:-3]:<22s} {out[key][0]:8.1f} {out[key][1]:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
