"""Sensor-fault detectors: false alarms over the scenario matrix, detection times, before/after.

    .venv/bin/python bench/bench_detectors.py [--jobs 2] [--quick]

Part 1 runs every batch matrix cell (sub_autopilot.sil.matrix: SCENARIOS + LARGE_SCENARIOS at
every speed of SPEEDS_KT, the EXTRA_CASES, each in the nominal, current and noise variants, at
the matrix's run lengths) and counts the cells in which the monitor (sub_autopilot/monitor.py)
raised anything: a mode other than ``tracking`` or a monitor fault.  Part 2 plays each sensor
fault scenario of config/scenarios/ with the monitor off (before) and on (after) and prints
the outcome, what was lost against the fault-free run, and the detection time.  Part 1 also
prints the largest drift statistics (the drift test's margin to its threshold).  Prints
Markdown tables (docs/safety.md "Sensors that lie" holds their output).  ``--quick``: part 1 at
speeds 5 and 30 kt only.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from multiprocessing import Pool

import numpy as np

from sub_autopilot import autopilot, monitor
from sub_autopilot.monitor import FAULTS, MonitorConfig
from sub_autopilot.sil import batch, matrix
from sub_autopilot.sil.scenarios import load_scenario

FT = 0.3048
MONITOR_MODES = {"safe_hold", "sensor_fault", "recovery"}
#: (scenario, what the fault is) -- every sensor fault of issue 11 item 3, plus the envelope.
FAULT_CASES = (
    ("depth_jump", "depth +1000 ft for 20 s"),
    ("depth_above_surface", "depth reads -20 ft (above the surface) for 10 s"),
    ("depth_drift", "depth drift +0.2 ft/s for 100 s"),
    ("negative_speed", "speed reads -20 kt for 20 s"),
    ("stamps_backwards", "stamps 1 s back for 10 s"),
    ("depth_bias_3ft", "depth bias step +3 ft"),
    ("depth_bias", "depth bias step -5 ft"),
    ("stuck_measurement", "values stuck, fresh stamps, 10 s in a dive ramp"),
    ("frozen_feedback", "actual-deflection feedback frozen 5 s while manoeuvring"),
    ("envelope_recovery", "sternplane jammed 10 deg for 15 s, envelope 320 ft"),
    ("jammed_sternplane", "sternplane jammed 10 deg for good (300 ft, envelope 1000 ft)"),
)


def _monitor_hits(run):
    """(first time, names) of anything the monitor raised in a batch run, or None."""
    modes = run.meta["mode"]
    for k, m in enumerate(modes):
        if m in MONITOR_MODES:
            return float(run.t[k]), m
    for t, fs in run.meta["fault_log"]:
        hit = [
            f for f in fs if f.split(":")[0].replace("measurement not used", "").strip() in FAULTS or "implausible" in f
        ]
        if hit or any(f.startswith("measurement not used") for f in fs):
            return float(t), "; ".join(fs)
    return None


_DRIFT = []  # |drift statistic| of every monitor step of this process's current cell


def _recording_monitor_step(*args, **kwargs):
    res = monitor.monitor_step(*args, **kwargs)
    _DRIFT.append(float(np.max(np.abs(res.drift_statistic_ft))))
    return res


def _cell(args):
    name, speed, variant = args
    base = load_scenario(name).duration_s
    sc = matrix._scenario_for(name, speed, variant, matrix.cell_duration_s(name, speed, base))
    _DRIFT.clear()
    autopilot.monitor_step = _recording_monitor_step  # the drift test's margin: its statistic
    try:
        r = batch.run(sc, speed)
    finally:
        autopilot.monitor_step = monitor.monitor_step
    drift = (max(_DRIFT), _DRIFT.index(max(_DRIFT)) * batch_period(r)) if _DRIFT else (0.0, 0.0)
    return name, speed, variant, _monitor_hits(r), sc.duration_s, drift


def batch_period(r):
    return float(r.t[1] - r.t[0])


def cells(quick=False):
    speeds = (5.0, 30.0) if quick else matrix.SPEEDS_KT
    out = [(n, s, v) for n in matrix.SCENARIOS + matrix.LARGE_SCENARIOS for s in speeds for v in matrix.VARIANTS]
    out += [(n, s, v) for n, s in matrix.EXTRA_CASES for v in matrix.VARIANTS]
    return out


def false_alarms(jobs=2, quick=False):
    todo = cells(quick)
    t0 = time.perf_counter()
    with Pool(jobs) as p:
        res = list(p.imap_unordered(_cell, todo))
    alarms = [r for r in res if r[3] is not None]
    sim_s = sum(r[4] for r in res)
    print(
        f"## False alarms over the matrix ({len(res)} batch cells, {sim_s / 3600:.1f} h simulated, "
        f"{time.perf_counter() - t0:.0f} s wall)\n"
    )
    print(f"cells with a monitor alarm: **{len(alarms)}**")
    for a in sorted(alarms):
        print(f"- {a[0]} {a[1]:g} kt {a[2]}: {a[3]}")
    thr = monitor.default_monitor_config().drift_threshold_ft
    print(f"\nlargest drift statistics (threshold {thr:g} ft):")
    for r in sorted(res, key=lambda r: -r[5][0])[:5]:
        print(f"- {r[0]} {r[1]:g} kt {r[2]}: {r[5][0]:.3f} ft at {r[5][1]:.1f} s")
    print()
    return alarms


def _first_fault_time(sc):
    ts = [f.t for f in sc.faults if f.kind not in ("order",)]
    return min(ts) if ts else 0.0


def _outcome(r, t_fault):
    hit = None
    for t, fs in r.meta["fault_log"]:
        if t >= t_fault - 1e-9 and fs:
            hit = (
                t,
                fs[0].split(":")[0] if not fs[0].startswith("measurement not used") else fs[0].split(":")[1].strip(),
            )
            break
    modes = sorted(set(r.meta["mode"]) - {"tracking"})
    return hit, modes


def fault_table():
    off = {"monitor": MonitorConfig(enabled=False)}
    print("## Sensor faults, before (monitor off) and after (monitor on)\n")
    print("| case (scenario) | before: outcome, lost | after: outcome, lost | detection time | reaction |")
    print("|---|---|---|---|---|")
    for name, what in FAULT_CASES:
        sc = load_scenario(name)
        clean = batch.run(dataclasses.replace(sc, faults=()))
        tf = _first_fault_time(sc)
        row = [f"{what} (`{name}`)"]
        det = ""
        for label, opts in (("before", off), ("after", {})):
            r = batch.run(sc, autopilot_options=opts)
            dz = np.abs(r.depth - clean.depth) / FT
            dpsi = np.degrees(np.abs(r.heading - clean.heading))
            hit, modes = _outcome(r, tf)
            zmin, zmax = np.min(r.depth) / FT, np.max(r.depth) / FT
            lost = f"{dz.max():.1f} ft / {dpsi.max():.1f} deg off the fault-free run, depth {zmin:.0f}..{zmax:.0f} ft"
            kinds = "" if hit is None else f"; reported {hit[1]}"
            row.append(f"{', '.join(modes) or 'tracking'}{kinds}; {lost}")
            if label == "after":
                det = "not detected" if hit is None else f"{hit[0] - tf:.1f} s"
        row.append(det)
        row.append(REACTION.get(name, ""))
        print("| " + " | ".join(row) + " |")
    print()


REACTION = {
    "depth_jump": "sample not used: safe hold (trim), bumpless resume",
    "depth_above_surface": "sample not used: safe hold (trim), bumpless resume",
    "depth_drift": "latched alarm (sensor_fault, ERROR), tracking continues; the drift's end (20 ft back) is gated",
    "negative_speed": "speed not used: schedule held at the last plausible speed",
    "stamps_backwards": "samples not used while behind: safe hold, resume",
    "depth_bias_3ft": "latched alarm (sensor_fault, ERROR), tracking continues on the reading",
    "depth_bias": "latched alarm (sensor_fault, ERROR), tracking continues on the reading",
    "stuck_measurement": "samples not used while stuck: safe hold, resume",
    "frozen_feedback": "estimator uses the actuator model of its commands",
    "envelope_recovery": "recovery: rise on sternplane and fairwater at the rate limit, heading held",
    "jammed_sternplane": "recovery: fairwater rise (sternplane jammed), heading held",
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="part 1 at 5 and 30 kt only")
    ap.add_argument("--skip-matrix", action="store_true", help="part 2 only")
    a = ap.parse_args(argv)
    fault_table()
    if not a.skip_matrix:
        alarms = false_alarms(a.jobs, a.quick)
        return 1 if alarms else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
