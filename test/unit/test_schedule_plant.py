"""The shipped default schedule: designed from the project's nonlinear plant, checked on it."""

import os

import numpy as np
import pytest

from sub_sim.linearize import linearize
from sub_sim.plant import NonlinearPlant
from sub_autopilot.design import closed_loop as cl
from sub_autopilot.design.ltr import augment, design_ltr
from sub_autopilot.design.pipeline import discrete_loop_radius, grid_table, integrator_for_speed, q_for_speed
from sub_autopilot.design.records import config_dir, default_schedule_path, load_record, load_schedule_paths
from sub_autopilot.mbc import DiscreteMBC
from sub_autopilot.schedule import GainSchedule, load_schedule


@pytest.fixture(scope="module")
def plant():
    return NonlinearPlant()


@pytest.fixture(scope="module")
def sched():
    return GainSchedule.default()


@pytest.fixture(scope="module")
def noint():
    """The wave-1 plant designs without integral action (kept for before/after)."""
    return load_schedule("plant-noint")


def test_default_schedule_is_the_plant_matched_one_and_closes_the_7_8_kt_gap(sched):
    paths = load_schedule_paths(default_schedule_path())
    assert all(os.path.basename(p).startswith("plant_") for p in paths), paths
    sp = sched.speeds_kt
    assert sp[0] == 5.0 and sp[-1] == 30.0
    assert any(7.0 < s < 8.0 for s in sp) or (7.0 in sp and 8.0 in sp), sp
    assert max(np.diff(sp)) <= 5.0, sp


@pytest.mark.parametrize("name", ["plant_07p5kt.yaml", "plant_15kt.yaml", "plant_20kt.yaml"])
def test_shipped_plant_records_match_the_current_plant(plant, name, gain_difference):
    # Stale-record guard: if the vehicle changes, rerun
    # `sub-design schedule --from plant --schedule-file config/designs/default_schedule.yaml`.
    rec = load_record(os.path.join(config_dir(), name))
    fresh = design_ltr(
        linearize(plant, rec.speed_kt), q=q_for_speed(rec.speed_kt), integrator_rad_s=integrator_for_speed(rec.speed_kt)
    )
    err = gain_difference(rec.G, fresh.G)  # per channel (see gain_difference)
    assert err < 1e-5, f"{name}: G differs from a fresh design by {err:.2e} (relative); records are stale"
    assert rec.params["q"] == q_for_speed(rec.speed_kt)
    assert rec.params["integrator_rad_s"] == integrator_for_speed(rec.speed_kt)
    assert rec.feedforward and len(rec.feedforward["turn_rate_rad_s"]) > 5


def test_every_design_meets_the_margin_floors_and_the_thesis_target(sched):
    # Issue 10: additive PM >= 30 deg and multiplicative PM >= 45 deg at every schedule point;
    # no worse than the thesis's design (5, 10, 20 kt; above 20 kt its 20 kt design) by more
    # than 1 dB of gain margin and 5 deg of phase margin.
    from sub_autopilot.design.pipeline import THESIS

    thesis = THESIS["margins"]
    for d in sched.designs:
        m = d.margins
        assert m["additive_pm_deg"] >= 30.0 and m["multiplicative_pm_deg"] >= 45.0, (d.speed_kt, m)
        ref = (
            thesis[min((5.0, 10.0, 20.0), key=lambda s: abs(s - d.speed_kt))]
            if d.speed_kt in (5.0, 10.0) or d.speed_kt >= 20.0
            else None
        )
        if ref is not None:
            lo, hi = ref["additive_gm_db"]
            assert m["additive_gm_db"][1] >= hi - 1.0 and m["additive_gm_db"][0] <= lo + 1.0, (d.speed_kt, m)
            assert m["additive_pm_deg"] >= ref["additive_pm_deg"] - 5.0, (d.speed_kt, m)


def test_scheduled_compensator_is_stable_on_the_plant_every_half_knot(sched, plant):
    rows = grid_table(sched, lo=5.0, hi=30.0, step=0.5, plant_at=lambda s: augment(linearize(plant, s)))
    bad = [(r["speed_kt"], r["max_real_pole"]) for r in rows if not r["stable"]]
    assert not bad, f"unstable on the linearized plant at {bad}"
    low = [(r["speed_kt"], round(r["additive_pm_deg"], 1)) for r in rows if r["additive_pm_deg"] < 30.0]
    assert not low, f"additive PM below the 30 deg floor at {low}"


@pytest.mark.parametrize("name", ["plant", "thesis", "plant-noint"])
def test_discrete_loop_is_stable_at_every_grid_speed(name, plant):
    # Every closed-loop eigenvalue of the discrete loop strictly inside the unit circle, at every
    # node of the compensator's speed grid (its own design model) and every 2.5 kt on the plant.
    s = load_schedule(name)
    m = DiscreteMBC(s, period_s=0.1)
    radii = [discrete_loop_radius(s, g, mbc=m) for g in m.grid_kt]
    assert max(radii) < 1.0 - 1e-6, f"{name}: largest |eig| {max(radii):.8f}"
    for v in np.arange(5.0, 30.1, 2.5):
        r = discrete_loop_radius(s, v, plant=augment(linearize(plant, v)), mbc=m)
        assert r < 1.0 - 1e-6, f"{name} on the plant at {v} kt: |eig| {r:.8f}"


# Table 3.2 settling-time specification, interpolated: 5 kt 400 s, 10 kt 300 s, 20 kt 200 s, 30 kt 100 s.
def _spec(speed):
    return float(np.interp(speed, [5, 10, 20, 30], [400, 300, 200, 100]))


@pytest.mark.parametrize("speed", [7.5, 15.0, 20.0])
def test_nonlinear_step_meets_the_thesis_specifications(noint, plant, speed):
    # Section 3.3: 10 deg / 30 ft steps settle within Table 3.2, overshoot < 5 deg / 20 ft,
    # steady error < 3 %; with the 12 deg/s rate limit and +-40 deg travel (not in the thesis's runs).
    t_end = 500.0 if speed < 10 else 300.0
    r = cl.nonlinear_step(plant, noint, speed, t_end=t_end)
    m = cl.step_metrics(r)
    spec = _spec(speed)
    assert m["heading_settle_s"] < spec and m["depth_settle_s"] < spec, f"{speed} kt {m} (spec {spec} s)"
    assert m["heading_error_pct_end"] < 3.0 and m["depth_error_pct_end"] < 3.0, m
    assert np.max(r.z_ft) - 30.0 < 20.0 and np.degrees(np.max(r.psi_rad)) - 10.0 < 5.0
    assert m["max_sternplane_deg"] < 39.0, f"{speed} kt sternplane reaches travel: {m['max_sternplane_deg']:.1f}"


def test_level_turn_and_straight_dive_at_20kt(noint, plant):
    # Section 4.7.5 / Table 3.3: a 30 deg turn over 100 s keeps depth within 15 ft at 20 kt
    # (thesis nonlinear: 3.3 ft); a 50 ft dive over 100 s keeps heading within 3 deg.
    turn = cl.nonlinear_step(
        plant, noint, 20.0, psi_step_rad=cl.ramp(np.radians(30.0), 100.0), z_step_ft=0.0, t_end=300.0
    )
    excursion = np.max(np.abs(turn.z_ft))
    assert excursion < 15.0, f"depth excursion in the turn {excursion:.2f} ft"
    assert abs(np.degrees(turn.psi_rad[-1]) - 30.0) < 0.03 * 30.0, (
        f"heading at 300 s {np.degrees(turn.psi_rad[-1]):.2f}"
    )
    dive = cl.nonlinear_step(plant, noint, 20.0, psi_step_rad=0.0, z_step_ft=cl.ramp(50.0, 100.0), t_end=300.0)
    assert np.degrees(np.max(np.abs(dive.psi_rad))) < 3.0
    assert abs(dive.z_ft[-1] - 50.0) < 0.03 * 50.0, f"depth at 300 s {dive.z_ft[-1]:.2f} ft"


def test_ramp_reference():
    f = cl.ramp(30.0, 100.0)
    assert (f(-1.0), f(0.0), f(50.0), f(100.0), f(400.0)) == (0.0, 0.0, 15.0, 30.0, 30.0)
    with pytest.raises(ValueError, match="0.0"):
        cl.ramp(1.0, 0.0)
