"""Benchmark of the plant: 600 s open-loop runs at the default RK4 step, simulated s per wall s.

Run: ``.venv/bin/python bench/bench_plant.py [--repeat N] [--closed-loop]``.  Prints one line per
case (issue 2 target: >= 500x real time for the nonlinear plant on one core).  Nothing is asserted.

``--closed-loop`` also flies the thesis's own 20 kt compensator (``config/designs/thesis_20kt.yaml``,
built by sub_autopilot.design) on the nonlinear plant and prints the closed-loop figures the thesis
reports for its nonlinear model: the 30 deg ramp turn's largest depth excursion at 15, 20 and 30 kt
(sections 5.2 and 4.7.5: 2.93, 3.3, 4.7 ft) and the 30 kt step overshoots (section 5.2: 0.66 deg,
2.82 ft).  These figures chose the second-order structure (sub_sim.identify.REJECTED_PRIORS).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sub_sim.integrate import DEFAULT_DT_S, simulate  # noqa: E402
from sub_sim.plant import LinearPlant, NonlinearPlant  # noqa: E402
from sub_sim.thesis_models import thesis_model  # noqa: E402


def bench(plant, speed_kt, delta_deg, duration_s=600.0, dt=DEFAULT_DT_S, repeat=3):
    """Best of ``repeat`` runs: (x real time by wall clock, wall s, x real time per CPU second, us/stage).

    The CPU-time figure is what one core delivers when the machine is shared (wall time then
    includes time the process spent waiting for a core).
    """
    tr = plant.trim(speed_kt)
    d = tr.delta + np.radians(delta_deg)
    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        simulate(plant, tr.x, d, duration_s, dt)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    n_eval = 4 * round(duration_s / dt)
    return duration_s / wall, wall, duration_s / max(cpu, 1e-9), 1e6 * cpu / n_eval


THESIS_TURN_EXCURSION_FT = {15.0: 2.93, 20.0: 3.3, 30.0: 4.7}


def closed_loop(plant=None):
    """Thesis closed-loop checks with the thesis 20 kt gains; returns a dict of figures."""
    from sub_autopilot.design.closed_loop import nonlinear_step
    from sub_autopilot.schedule import GainSchedule
    from sub_autopilot.sil.batch import run
    from sub_autopilot.sil.scenarios import load_scenario

    root = Path(__file__).resolve().parent.parent
    sch = GainSchedule.from_records([str(root / "config" / "designs" / "thesis_20kt.yaml")])
    plant = plant or NonlinearPlant()
    out = {}
    turn = load_scenario("turn")
    for s, thesis in THESIS_TURN_EXCURSION_FT.items():
        r = run(turn, speed_kt=s, schedule=sch, plant=plant)
        dz = r.depth / 0.3048 - r.depth[0] / 0.3048
        out[f"turn_{s:g}kt_excursion_ft"] = (float(np.abs(dz).max()), thesis)
    st = nonlinear_step(plant, sch, 30.0, t_end=300.0)
    out["step_30kt_psi_overshoot_deg"] = (float(np.degrees(st.psi_rad.max() - st.psi_step_rad)), 0.66)
    out["step_30kt_z_overshoot_ft"] = (float(st.z_ft.max() - st.z_step_ft), 2.82)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dt", type=float, default=DEFAULT_DT_S)
    ap.add_argument(
        "--closed-loop", action="store_true", help="also print the thesis closed-loop figures (needs sub_autopilot)"
    )
    a = ap.parse_args(argv)
    cases = [
        ("nonlinear, 2 deg rudder, 20 kt", NonlinearPlant(), 20.0, [0, 0, 2.0]),
        ("nonlinear + vortex, 2 deg rudder, 20 kt", NonlinearPlant(vortex=True), 20.0, [0, 0, 2.0]),
        ("linear (Table C.2), 2 deg rudder, 20 kt", LinearPlant(thesis_model(20.0)), 20.0, [0, 0, 2.0]),
    ]
    print(f"600 s open-loop runs, RK4 dt = {a.dt} s, best of {a.repeat}")
    for name, pl, s, d in cases:
        xrt, wall, xcpu, us = bench(pl, s, d, dt=a.dt, repeat=a.repeat)
        print(
            f"{name:42s} {xrt:7.0f} x real time (wall {wall:.3f} s); {xcpu:7.0f} x per CPU second "
            f"({us:.1f} us CPU per RK4 stage)"
        )
    if a.closed_loop:
        print("\nthesis 20 kt compensator on the nonlinear plant (plant value, thesis nonlinear value)")
        for k, (v, t) in closed_loop().items():
            print(f"  {k:32s} {v:8.2f}   thesis {t:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
