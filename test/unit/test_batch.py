"""Batch runner and lockstep semantics: thesis responses, wind-up, faults injected in-process."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sub_autopilot.actuator import ActuatorModel
from sub_autopilot.autopilot import Autopilot
from sub_autopilot.schedule import GainSchedule
from sub_autopilot.sil import batch
from sub_autopilot.sil.lockstep import LockstepStep, integrate_period, sense
from sub_autopilot.sil.scenarios import ScenarioError, load_scenario
from sub_sim.integrate import rk4_step
from sub_sim.plant import LinearPlant
from sub_sim.thesis_models import thesis_model

REPO = Path(__file__).resolve().parents[2]
FT = 0.3048
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def schedule():
    """The default schedule (designs matched to the project's nonlinear plant)."""
    return GainSchedule.from_records(REPO / "config" / "designs" / "default_schedule.yaml")


@pytest.fixture(scope="module")
def thesis_schedule():
    """The thesis's own 5/10/20 kt designs, for runs on the thesis's linear models."""
    return GainSchedule.from_records(REPO / "config" / "designs" / "thesis_schedule.yaml")


def settle(t, y, target, size):
    """Time to reach and stay within 10 % of the change (Table 3.2's definition)."""
    out = np.nonzero(np.abs(y - target) > 0.1 * abs(size))[0]
    return 0.0 if out.size == 0 else (math.inf if out[-1] + 1 >= len(t) else float(t[out[-1] + 1]))


def deg(run):
    return np.degrees(run.heading)


def ft(run):
    return run.depth / FT


def test_integrate_period_is_rk4_with_the_linearly_interpolated_deflection():
    p = LinearPlant(thesis_model(20.0))
    x = p.trim(20.0).x
    d0, d1 = np.array([0.1, 0.0, -0.05]), np.array([0.13, 0.02, -0.01])
    for n in (1, 4):
        a = integrate_period(p, 3.0, x, d0, d1, 0.1, n)
        b = x.copy()
        for j in range(n):
            b = rk4_step(
                lambda tt, xx, _u: p.derivatives(tt, xx, d0 + (tt - 3.0) / 0.1 * (d1 - d0)),
                3.0 + j * 0.1 / n,
                b,
                None,
                0.1 / n,
            )
        assert np.abs(a - b).max() < 1e-14, f"{n} substeps differ by {np.abs(a - b).max()}"


def test_batch_follows_the_documented_step_sequence_exactly(thesis_schedule):
    schedule = thesis_schedule
    # The batch run equals a hand-written loop of: sense, autopilot.step, actuator.step, integrate.
    sc = dataclasses.replace(load_scenario("step"), duration_s=20.0)
    r = batch.run(sc, plant="linear", schedule=thesis_schedule)
    p = LinearPlant(thesis_model(20.0))
    tr = p.trim(20.0)
    x = tr.x.copy()
    x[8], x[9] = sc.initial_heading_rad, sc.initial_depth_ft
    ap = Autopilot(schedule, mbc=batch.compensator_prototype(schedule, 0.1).__class__(schedule, 0.1))
    for o in sc.orders:
        ap.submit(o, 0.0)
    act = ActuatorModel(initial_rad=tr.delta)
    delta = act.actual
    for k in range(200):
        y = sense(p, x, k * 0.1)
        u, _ = ap.step(k * 0.1, y, delta)
        assert np.array_equal(u, r.commands[k]), f"command differs at k={k}"
        d_next = act.step(u, 0.1)
        x = integrate_period(p, k * 0.1, x, delta, d_next, 0.1)
        delta = d_next
        assert np.array_equal(delta, r.surfaces[k + 1]) and x[9] * FT == r.depth[k + 1], f"state differs at {k + 1}"


def test_two_runs_are_identical(thesis_schedule):
    a = batch.run("nan_measurement", plant="linear", schedule=thesis_schedule)
    b = batch.run("nan_measurement", plant="linear", schedule=thesis_schedule)
    for f in ("heading", "depth", "surfaces", "commands"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_20kt_linear_step_reproduces_section_4_7_4(thesis_schedule):
    # Thesis 4.7.4 (linear model, 20 kt): heading within 10 % at 28 s, depth at 54 s; largest
    # sternplane 16.2 deg near 2 s, rudder 4.5 deg near 7 s; errors at 200 s 0.8 % and 1.0 %.
    # Here with the 12 deg/s rate limit active (the thesis did not model it): the sternplane's
    # first second is rate-limited, so the compensator holds its command longer and the peak
    # is higher (18.2 deg; 17.5 deg with the rate limit off, when the surface reaches 16.8 deg/s).
    # Thesis designs on the thesis model.  Tolerances 15 %.
    r = batch.run("step", plant="linear", schedule=thesis_schedule, order_mode="thesis")
    hs, zs = settle(r.t, deg(r), 10.0, 10.0), settle(r.t, ft(r), 130.0, 30.0)
    stern, rud = np.degrees(np.abs(r.surfaces[:, 0])), np.degrees(np.abs(r.surfaces[:, 2]))
    seen = dict(
        heading_settle=hs,
        depth_settle=zs,
        stern=stern.max(),
        t_stern=r.t[stern.argmax()],
        rudder=rud.max(),
        t_rudder=r.t[rud.argmax()],
    )
    assert hs == pytest.approx(28.0, rel=0.15) and zs == pytest.approx(54.0, rel=0.15), seen
    assert stern.max() == pytest.approx(16.2, rel=0.15) and 1.0 <= seen["t_stern"] <= 3.0, seen
    assert rud.max() == pytest.approx(4.5, rel=0.15) and 5.0 <= seen["t_rudder"] <= 9.0, seen
    k200 = int(round(200 / 0.1))
    assert abs(deg(r)[k200] - 10.0) / 10.0 < 0.03 and abs(ft(r)[k200] - 130.0) / 30.0 < 0.03, (
        deg(r)[k200],
        ft(r)[k200],
    )


def test_rate_limit_off_gives_the_unlimited_linear_peak(thesis_schedule):
    # Without the rate limit the peak is the thesis's 16.2 deg within 10 %, but the surface moves
    # faster than the 12-15 deg/s the thesis says were not exceeded (section 4.7.4).
    r = batch.run(
        dataclasses.replace(load_scenario("step"), duration_s=10.0),
        plant="linear",
        schedule=thesis_schedule,
        actuator_options={"rate_limit_rad_s": math.inf},
        order_mode="thesis",
    )
    peak = np.degrees(np.abs(r.surfaces[:, 0])).max()
    rate = np.degrees(np.abs(np.diff(r.surfaces[:, 0])) / 0.1).max()
    assert peak == pytest.approx(16.2, rel=0.10), f"{peak:.2f} deg"
    assert rate > 15.0, f"largest sternplane rate {rate:.2f} deg/s"


@pytest.fixture(scope="module")
def noint():
    """The first release's plant designs (no integral action), flown in the thesis order mode."""
    return GainSchedule.from_records(REPO / "config" / "designs" / "plant_noint" / "schedule.yaml")


def test_20kt_nonlinear_step_meets_the_specification(noint):
    # Issue 4 / thesis Figure 4.13 (nonlinear, 20 kt): 71 s and 78 s to stay within 10 %;
    # Table 3.2: 200 s; both errors under 3 % at 300 s; deflections within 25 % of 4.5 / 16.2 deg.
    # The thesis order mode (steps, clipped errors) with gains of the thesis's kind.
    r = batch.run("step", plant="nonlinear", schedule=noint, order_mode="thesis")
    hs, zs = settle(r.t, deg(r), 10.0, 10.0), settle(r.t, ft(r), 130.0, 30.0)
    e_h, e_z = abs(deg(r)[-1] - 10.0) / 10.0 * 100, abs(ft(r)[-1] - 130.0) / 30.0 * 100
    stern, rud = np.degrees(np.abs(r.surfaces[:, 0])).max(), np.degrees(np.abs(r.surfaces[:, 2])).max()
    seen = dict(hs=hs, zs=zs, e_h=e_h, e_z=e_z, stern=stern, rud=rud)
    assert hs < 200 and zs < 200 and e_h < 3 and e_z < 3, seen
    assert stern == pytest.approx(16.2, rel=0.25) and rud == pytest.approx(4.5, rel=0.25), seen


def test_20kt_nonlinear_step_in_the_shaped_mode_meets_it_with_small_deflections(schedule):
    # The default (plant gains with integral action, shaped orders): the same step settles within
    # Table 3.2 with a few degrees of surface instead of the thesis's 16 deg sternplane kick.
    r = batch.run("step", plant="nonlinear", schedule=schedule)
    hs, zs = settle(r.t, deg(r), 10.0, 10.0), settle(r.t, ft(r), 130.0, 30.0)
    e_h, e_z = abs(deg(r)[-1] - 10.0) / 10.0 * 100, abs(ft(r)[-1] - 130.0) / 30.0 * 100
    stern, rud = np.degrees(np.abs(r.surfaces[:, 0])).max(), np.degrees(np.abs(r.surfaces[:, 2])).max()
    seen = dict(hs=hs, zs=zs, e_h=e_h, e_z=e_z, stern=stern, rud=rud)
    assert hs < 200 and zs < 200 and e_h < 3 and e_z < 3, seen
    assert stern < 5.0 and rud < 5.0, seen


def test_nonlinear_turn_and_dive_keep_the_other_axis(schedule):
    # Issue 4: the 30 deg ramp keeps depth within 15 ft (thesis 3.3 ft); the 50 ft ramp keeps
    # heading within 3 deg (thesis: practically none).
    turn = batch.run("turn", schedule=schedule)
    dive = batch.run("dive", schedule=schedule)
    dz = np.abs(ft(turn) - 100.0).max()
    dpsi = np.abs(deg(dive)).max()
    assert dz < 15.0 and dpsi < 3.0, (dz, dpsi)
    assert abs(deg(turn)[-1] - 30.0) < 0.9 and abs(ft(dive)[-1] - 150.0) < 1.5, (deg(turn)[-1], ft(dive)[-1])


def test_heading_order_across_north_turns_20_deg_to_starboard(thesis_schedule):
    r = batch.run("wrap_turn", plant="linear", schedule=thesis_schedule)
    h = deg(r)  # unwrapped; starts at 350
    assert h.min() > 350.0 - 1.0, f"turned to port: min {h.min():.2f} deg"
    assert h[-1] == pytest.approx(370.0, abs=0.5), f"ended at {h[-1]:.2f} deg (370 = 10 deg)"
    assert np.all(np.diff(r.heading_reference) >= -1e-12), "reference ramps to starboard only"


def test_large_order_no_windup_with_actual_deflections_versus_naive(noint):
    # Issue 6: 90 deg / 300 ft simultaneous steps with the rate and travel limits, in the thesis
    # order mode (clipped errors drive the surfaces to their limits).  The estimator fed the
    # actual deflections completes without overshoot or reversal; the naive variant (estimator
    # lag states driven by the commands) winds up.
    good = batch.run("large_order", plant="nonlinear", schedule=noint, estimator_input="actual", order_mode="thesis")
    naive = batch.run(
        "large_order", plant="nonlinear", schedule=noint, estimator_input="commanded", order_mode="thesis"
    )
    figs = {}
    for name, r in (("actual", good), ("naive", naive)):
        h, z = deg(r), ft(r)
        figs[name] = dict(
            psi_over=h.max() - 90.0,
            z_over=z.max() - 400.0,
            z_rev=100.0 - z.min(),
            psi_settle=settle(r.t, h, 90.0, 90.0),
            z_settle=settle(r.t, z, 400.0, 300.0),
            dev_z=np.abs(z - 400.0)[-1000:].max(),
        )
    g, n = figs["actual"], figs["naive"]
    assert g["psi_over"] < 1.0 and g["z_over"] < 5.0 and g["z_rev"] < 2.0, figs
    assert g["z_settle"] < 600.0 and g["psi_settle"] < 600.0, figs
    worse = (n["z_over"] - g["z_over"]) + (n["z_rev"] - g["z_rev"]) + (n["psi_over"] - g["psi_over"])
    assert worse > 10.0 or n["z_settle"] > 1.3 * g["z_settle"], f"naive not worse: {figs}"


def test_stale_measurement_goes_safe_after_2_s_and_comes_back(thesis_schedule):
    r = batch.run("stale_measurement", plant="linear", schedule=thesis_schedule)
    modes = np.array(r.meta["mode"])
    safe_t = r.t[modes == "safe_hold"]
    assert safe_t.size and safe_t[0] == pytest.approx(52.0, abs=0.11) and safe_t[-1] < 60.0 + 1e-9, safe_t[[0, -1]]
    assert np.all(modes[r.t >= 60.0] == "tracking")
    base = batch.run(
        dataclasses.replace(load_scenario("stale_measurement"), faults=()), plant="linear", schedule=thesis_schedule
    )
    dz = np.abs(ft(r) - ft(base)).max()
    assert dz < 25.0, f"depth deviated {dz:.1f} ft from the fault-free run"
    assert abs(ft(r)[-1] - 150.0) < 1.0


def test_neutral_safe_state_beats_hold_last_during_a_dive(schedule):
    neutral = batch.run("stale_measurement", plant="nonlinear", schedule=schedule)
    hold = batch.run(
        "stale_measurement", plant="nonlinear", schedule=schedule, autopilot_options={"safe_state": "hold"}
    )
    base = batch.run(
        dataclasses.replace(load_scenario("stale_measurement"), faults=()), plant="nonlinear", schedule=schedule
    )
    dn, dh = np.abs(ft(neutral) - ft(base)).max(), np.abs(ft(hold) - ft(base)).max()
    assert dn < dh, f"neutral deviates {dn:.1f} ft, hold-last {dh:.1f} ft"


def test_nan_orders_are_rejected_and_the_references_stay(thesis_schedule):
    r = batch.run("nan_order", plant="linear", schedule=thesis_schedule, order_mode="thesis")
    assert np.allclose(r.heading_reference[r.t >= 1.0], 10 * DEG) and np.allclose(r.depth_reference / FT, 130.0)
    assert len(r.orders) == 2, [o.kind for o in r.orders]
    reasons = [why for _, why in r.meta["order_rejections"]]
    assert [t for t, _ in r.meta["order_rejections"]] == [100.0, 110.0, 120.0, 130.0, 140.0], reasons
    for words, why in zip(("nan", "inf", "outside the operating envelope", "rate must be > 0", "frame_id"), reasons):
        assert words in why, (words, why)


def test_nan_command_never_reaches_the_surfaces(thesis_schedule):
    r = batch.run("nan_command", plant="linear", schedule=thesis_schedule)
    assert np.all(np.isfinite(r.surfaces)) and np.all(np.isfinite(r.heading))
    assert r.meta["actuator_rejected"] == 3 * 30, r.meta["actuator_rejected"]
    k0, k1 = int(20 / 0.1), int(23 / 0.1)
    assert np.all(r.surfaces[k0 + 1 : k1 + 1] == r.surfaces[k0]), "surfaces hold while NaN arrives"


def test_jammed_sternplane_is_reported_and_heading_control_carries_on(schedule):
    r = batch.run("jammed_sternplane", plant="nonlinear", schedule=schedule)
    k = int(20 / 0.1)
    assert np.all(r.surfaces[k + 1 :, 0] == pytest.approx(10 * DEG)), "stuck from the period after the jam"
    log = [f for t, fs in r.meta["fault_log"] for f in fs if "sternplane not following" in f]
    first = min(t for t, fs in r.meta["fault_log"] if any("sternplane not following" in f for f in fs))
    assert log and 20.0 < first <= 23.0, (first, log[:1])
    assert abs(deg(r)[-1] - 10.0) < 1.0, f"heading {deg(r)[-1]:.2f} deg with the sternplane jammed"


def test_controller_restart_picks_up_the_order_without_a_surface_jump(schedule):
    r = batch.run("controller_restart", plant="nonlinear", schedule=schedule)
    base = batch.run(dataclasses.replace(load_scenario("controller_restart"), faults=()), schedule=schedule)
    modes = np.array(r.meta["mode"])
    assert np.all(modes[(r.t >= 40.0) & (r.t < 42.0 - 1e-9)] == "dead") and modes[int(42 / 0.1)] == "tracking"
    k = int(42 / 0.1)
    step = np.degrees(np.abs(np.diff(r.surfaces[k - 5 : k + 100], axis=0))).max()
    dev = np.degrees(np.abs(r.surfaces - base.surfaces)).max()
    assert step <= 1.2 + 1e-9, f"surface moved {step:.3f} deg in one period"
    assert dev < 20.0, f"surfaces deviate {dev:.2f} deg from the run without restart"
    assert abs(deg(r)[-1] - 30.0) < 1.0, deg(r)[-1]


def test_unsupported_faults_and_plants_are_clear_errors(schedule):
    with pytest.raises(ScenarioError, match="recorder"):
        batch.run("recorder_kill", schedule=schedule)
    with pytest.raises(ScenarioError, match="speed_profile needs the nonlinear plant"):
        batch.run("speed_ramp", plant="linear", speed_kt=5.0, schedule=schedule)
    with pytest.raises(ValueError, match="thesis has linear models"):
        batch.run("step", plant="linear", speed_kt=15.0, schedule=schedule)
    with pytest.raises(ValueError, match="speed_kt"):
        batch.run("step", speed_kt=40.0, schedule=schedule)


def test_lockstep_step_and_run_fields(thesis_schedule):
    r = batch.run(dataclasses.replace(load_scenario("step"), duration_s=1.0), plant="linear", schedule=thesis_schedule)
    assert r.t.shape == (11,) and r.surfaces.shape == (11, 3) and r.commands.shape == (11, 3)
    assert r.meta["scenario"] == "step" and r.meta["speed_kt"] == 20.0
    plant = LinearPlant(thesis_model(20.0))
    ls = LockstepStep(plant, None, ActuatorModel(), plant.trim(20).x)
    ls.step()
    assert ls.k == 1 and ls.t == pytest.approx(0.1)


SHIPPED = sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs_in_batch_or_says_why_not(schedule, thesis_schedule, name):
    sc = load_scenario(name)
    # Flown until 60 s after its last event (order, fault end, restart): every event lies
    # inside, and the large orders' manoeuvres are well under way (a short suite).
    ends = [o.t for o in sc.orders] + [t for t, _ in sc.speed_profile]
    ends += [f.t + (f.duration_s or 0.0) + (f.restart_after_s or 0.0) for f in sc.faults]
    sc = dataclasses.replace(sc, duration_s=min(sc.duration_s, max(ends, default=0.0) + 60.0))
    if not all(f.batch_supported for f in sc.faults):
        with pytest.raises(ScenarioError, match="ROS runner"):
            batch.run(sc, schedule=schedule)
        return
    linear = not sc.speed_profile and sc.speed_kt in (5.0, 10.0, 20.0)
    r = batch.run(sc, plant="linear" if linear else "nonlinear", schedule=thesis_schedule if linear else schedule)
    travel = np.radians([40.0, 20.0, 40.0])
    assert np.all(np.isfinite(r.heading)) and np.all(np.isfinite(r.depth)) and np.all(np.isfinite(r.surfaces))
    assert np.all(np.abs(r.surfaces) <= travel + 1e-12), np.degrees(np.abs(r.surfaces).max(axis=0))
    assert np.all(np.abs(np.diff(r.surfaces, axis=0)) <= np.radians(12.0) * 0.1 + 1e-12) or any(
        f.kind == "jam" for f in sc.faults
    ), "rate limit"


def test_depth_bias_step_is_detected_and_tracking_goes_on_off_by_the_bias(thesis_schedule):
    # The step of the reading is found by the innovation step test (sub_autopilot.monitor):
    # latched alarm (mode sensor_fault); tracking continues on the reading, so the boat still
    # settles off by the bias -- what a single sensor cannot correct.
    r = batch.run("depth_bias", plant="linear", schedule=thesis_schedule)
    assert ft(r)[-1] == pytest.approx(105.0, abs=0.3), f"true depth {ft(r)[-1]:.2f} ft with a -5 ft sensor bias"
    modes = np.array(r.meta["mode"])
    assert set(modes[r.t < 100.0 - 1e-9]) == {"tracking"}
    found = r.t[modes == "sensor_fault"]
    assert found.size and 100.0 < found[0] <= 101.5 and set(modes[r.t >= found[0]]) == {"sensor_fault"}


def test_nan_actual_feedback_is_reported_and_costs_nothing(thesis_schedule):
    r = batch.run("nan_actual", plant="linear", schedule=thesis_schedule)
    base = batch.run(
        dataclasses.replace(load_scenario("nan_actual"), faults=()), plant="linear", schedule=thesis_schedule
    )
    logged = [t for t, fs in r.meta["fault_log"] if any("actual deflections missing" in f for f in fs)]
    assert logged and logged[0] == pytest.approx(20.0)
    assert np.abs(r.depth - base.depth).max() / FT < 0.05


def test_servo_option_keeps_the_step_response_when_the_estimator_sees_the_lag_output(schedule):
    # docs/sil.md: with the Table 4.1 servo in series the controller is fed the limited lag output.
    # To 200 s, the Table 3.2 settling time (measured: the ends differ by 0.013 deg / 0.025 ft).
    sc = dataclasses.replace(load_scenario("step"), duration_s=200.0)
    plain = batch.run(sc, schedule=schedule)
    servo = batch.run(sc, schedule=schedule, actuator_options={"servo": True})
    dh, dz = abs(deg(servo)[-1] - deg(plain)[-1]), abs(ft(servo)[-1] - ft(plain)[-1])
    assert dh < 0.05 and dz < 0.2, f"servo run ends {dh:.3f} deg / {dz:.3f} ft from the plain one"
    lag_gap = np.degrees(np.abs(servo.surfaces - plain.surfaces)).max()
    assert 0.1 < lag_gap < 10.0, f"the servo (0.57 s) must delay the surfaces by < 10 deg, seen {lag_gap:.3f} deg"


def test_faults_between_samples_act_at_the_next_sample(thesis_schedule):
    sc = dataclasses.replace(load_scenario("jammed_sternplane"), duration_s=25.0)
    f = dataclasses.replace(sc.faults[0], t=20.05)
    r = batch.run(dataclasses.replace(sc, faults=(f,)), plant="linear", schedule=thesis_schedule)
    k = int(round(20.1 / 0.1))
    assert r.surfaces[k + 1, 0] == pytest.approx(10 * DEG) and r.surfaces[k, 0] != pytest.approx(10 * DEG)
