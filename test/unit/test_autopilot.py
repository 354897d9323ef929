"""Autopilot: error limits, schedule clamping, safe state, resume, restart, bad input (issues 4 and 6)."""

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sub_autopilot.autopilot import MODES, Autopilot, Measurement
from sub_autopilot.mbc import DiscreteMBC
from sub_autopilot.monitor import default_monitor_config
from sub_autopilot.orders import DepthOrder, HeadingOrder
from sub_autopilot.schedule import GainSchedule

DEG = math.pi / 180.0
TS = 0.1


REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def schedule():
    # The default schedule (config/designs/default_schedule.yaml: the plant designs with
    # integral action), found from this file.
    return GainSchedule.from_records(REPO / "config" / "designs" / "default_schedule.yaml")


_PROTO = {}


def fresh_mbc(schedule):
    """A new DiscreteMBC (copied from one built per module: building one takes seconds)."""
    if "mbc" not in _PROTO:
        _PROTO["mbc"] = DiscreteMBC(schedule, TS)
    return copy.deepcopy(_PROTO["mbc"])


#: These tests feed bit-identical synthetic samples and deflections while the references and
#: commands move, which the monitor rightly calls a stuck sensor and frozen feedback (tested in
#: test_monitor.py); those two tests are off here, the gates stay on.
NO_STUCK = dataclasses.replace(default_monitor_config(), stuck_samples=10**9, frozen_samples=10**9)


def make(schedule, **kw):
    kw.setdefault("mbc", fresh_mbc(schedule))
    kw.setdefault("monitor", NO_STUCK)
    return Autopilot(schedule, **kw)


class SpyMBC(DiscreteMBC):
    """The real compensator, recording what it is fed."""

    def update(self, ep, ez, delta, speed, **kw):
        self.calls.append((ep, ez, tuple(np.asarray(delta, float)), speed))
        return super().update(ep, ez, delta, speed, **kw)


def spy(schedule):
    m = fresh_mbc(schedule)
    m.__class__ = SpyMBC
    m.calls = []
    return m


def drive(ap, n, psi=0.0, z=100.0, speed=20.0, t0=0.0, delta=(0.0, 0.0, 0.0), stamp=None):
    out = []
    for k in range(n):
        t = t0 + k * TS
        m = Measurement(t if stamp is None else stamp, psi, z, speed)
        out.append(ap.step(t, m, np.array(delta)))
    return out


def test_waiting_until_the_first_measurement_commands_trim(schedule):
    ap = make(schedule)
    cmd, st = ap.step(0.0, None, None)
    assert st.mode == "waiting" and np.all(cmd == ap.trim_at(20.0)), (st.mode, cmd)
    assert "no measurement received" in st.faults


@pytest.mark.parametrize(
    "speed, limits", [(20.0, (10 * DEG, 10.0)), (15.0, (10 * DEG, 10.0)), (14.9, (5 * DEG, 4.0)), (5.0, (5 * DEG, 4.0))]
)
def test_thesis_error_limits_by_speed_clip_what_the_compensator_sees(schedule, speed, limits):
    # Sections 4.7.3 and 5.5: 10 deg / 10 ft at and above 15 kt, 5 deg / 4 ft below (the thesis
    # order mode; steps reach the compensator whole).
    mbc = spy(schedule)
    ap = make(schedule, mbc=mbc, order_mode="thesis")
    ap.submit(HeadingOrder(40 * DEG))
    ap.submit(DepthOrder(160.0))
    _, st = drive(ap, 2, speed=speed)[-1]
    ep, ez, _, _ = mbc.calls[-1]
    assert (ep, ez) == pytest.approx(limits, abs=1e-12), f"fed {ep / DEG} deg, {ez} ft at {speed} kt"
    assert st.heading_error_limited and st.depth_error_limited
    assert st.heading_error_rad == pytest.approx(40 * DEG) and st.depth_error_ft == pytest.approx(60.0)


def test_heading_error_is_wrapped_350_to_10_is_plus_20(schedule):
    mbc = spy(schedule)
    ap = make(schedule, mbc=mbc, error_limits=(math.pi, 100.0), order_mode="thesis")
    ap.submit(HeadingOrder(10 * DEG))
    _, st = drive(ap, 1, psi=350 * DEG - 2 * math.pi)[-1]
    assert st.heading_error_rad == pytest.approx(20 * DEG, abs=1e-12), st.heading_error_rad / DEG
    assert mbc.calls[-1][0] == pytest.approx(20 * DEG, abs=1e-12)


def test_stale_measurement_goes_to_neutral_after_the_timeout_and_resumes_bumplessly(schedule):
    ap = make(schedule)
    ap.submit(DepthOrder(130.0))
    delta = np.array([3 * DEG, 0.0, -1 * DEG])
    res = drive(ap, 50, delta=delta)
    assert res[-1][1].mode == "tracking"
    # Same sample (stamp 4.9 s) delivered again: stale once older than 2 s.
    res = drive(ap, 30, t0=5.0, stamp=4.9, delta=delta)
    modes = [s.mode for _, s in res]
    ages = [s.measurement_age_s for _, s in res]
    first_safe = modes.index("safe_hold")
    assert ages[first_safe] > 2.0 and ages[first_safe - 1] <= 2.0 + 1e-9, ages[first_safe - 1 : first_safe + 1]
    cmd, st = res[-1]
    assert np.allclose(cmd, ap.trim_at(20.0)), f"safe command {cmd / DEG} deg, trim {ap.trim_at(20.0) / DEG}"
    assert any("stale" in f for f in st.faults), st.faults
    resets = st.estimator_resets
    cmd, st = ap.step(8.0, Measurement(8.0, 0.0, 101.0, 20.0), delta)
    assert st.mode == "tracking" and st.estimator_resets == resets + 1
    assert cmd == pytest.approx(delta, abs=1e-9), (
        f"first command after resume {cmd / DEG} deg must equal the present deflection {delta / DEG}"
    )


@pytest.mark.parametrize("field", ["heading_rad", "depth_ft"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_heading_or_depth_is_safe_hold_at_once(schedule, field, bad):
    ap = make(schedule)
    drive(ap, 5)
    vals = {"heading_rad": 0.0, "depth_ft": 100.0}
    vals[field] = bad
    cmd, st = ap.step(0.5, Measurement(0.5, vals["heading_rad"], vals["depth_ft"], 20.0), np.zeros(3))
    assert st.mode == "safe_hold" and np.all(np.isfinite(cmd))
    assert any("non-finite" in f for f in st.faults), st.faults


def test_nonfinite_speed_holds_the_schedule_at_the_last_valid_speed(schedule):
    mbc = spy(schedule)
    ap = make(schedule, mbc=mbc)
    drive(ap, 3, speed=12.0)
    cmd, st = ap.step(0.3, Measurement(0.3, 0.0, 100.0, math.nan), np.zeros(3))
    assert st.mode == "tracking" and mbc.calls[-1][3] == 12.0 and st.scheduled_speed_kt == 12.0
    assert any("speed non-finite" in f for f in st.faults), st.faults
    ap2 = make(schedule)
    _, st2 = ap2.step(0.0, Measurement(0.0, 0.0, 100.0, math.nan), np.zeros(3))
    assert st2.mode == "waiting", "no valid speed ever: not tracking"


@pytest.mark.parametrize("which", ["default", "thesis"])
def test_speed_outside_the_schedule_is_clamped_never_extrapolated(schedule, which):
    # Clamped to the design range, never extrapolated; a warning only outside 5-30 kt.  With the
    # thesis's 5/10/20 kt designs the 20 kt design covers 20-30 kt without a warning (section 5.5).
    sch = (
        schedule
        if which == "default"
        else GainSchedule.from_records(REPO / "config" / "designs" / "thesis_schedule.yaml")
    )
    lo, hi = sch.speed_range_kt
    cases = [(lo - 2.0, lo, True), (lo, lo, False), (hi, hi, False), (35.0, hi, True)]
    if hi < 30.0:
        cases.append((25.0, hi, False))
    proto = DiscreteMBC(sch, TS)
    for speed, scheduled, flagged in cases:
        a = Autopilot(sch, mbc=copy.deepcopy(proto))
        b = Autopilot(sch, mbc=copy.deepcopy(proto))
        for ap, s in ((a, speed), (b, scheduled)):
            ap.submit(HeadingOrder(5 * DEG))
            drive(ap, 20, speed=s)
        cmd_a, st = drive(a, 1, speed=speed, t0=2.0)[-1]
        cmd_b, _ = drive(b, 1, speed=scheduled, t0=2.0)[-1]
        assert st.scheduled_speed_kt == scheduled and st.speed_clamped == flagged, (
            speed,
            st.scheduled_speed_kt,
            st.faults,
        )
        assert np.array_equal(cmd_a, cmd_b), f"{speed} kt gave {cmd_a}, {scheduled} kt gave {cmd_b}"


def test_rejected_order_is_reported_and_the_previous_one_stays(schedule):
    ap = make(schedule, order_mode="thesis")
    ap.submit(DepthOrder(130.0))
    drive(ap, 2)
    res = ap.submit(DepthOrder(math.nan))
    assert not res.accepted
    _, st = drive(ap, 1, t0=0.2)[-1]
    assert st.rejected_orders == 1 and "nan" in st.last_order_rejection
    assert st.depth_reference_ft == 130.0


def test_shaped_orders_reach_the_compensator_as_small_errors(schedule):
    # The default order mode: a 90 deg / 300 ft step becomes a rate- and acceleration-limited
    # reference that starts at the measurement, so the first errors are tiny.
    mbc = spy(schedule)
    ap = make(schedule, mbc=mbc)
    ap.submit(HeadingOrder(90 * DEG))
    ap.submit(DepthOrder(400.0))
    res = drive(ap, 30)
    st = res[-1][1]
    assert abs(st.heading_error_rad) < 0.5 * DEG and abs(st.depth_error_ft) < 1.0
    assert not st.heading_error_limited and not st.depth_error_limited
    assert st.heading_rate_reference_rad_s > 0.0 and st.depth_rate_reference_ft_s > 0.0
    # Integrators rest while their own reference moves (anti-windup under shaping).
    assert st.integrators == (0.0, 0.0)
    # The turn feedforward turns to starboard (negative rudder lag input for a positive turn).
    assert st.feedforward_rad[1] < 0.0


def test_shaped_heading_error_is_wrapped_across_north(schedule):
    # 350 -> 10 deg in the shaped mode: the reference turns +20 deg through north.
    ap = make(schedule)
    ap.submit(HeadingOrder(10 * DEG))
    res = drive(ap, 600, psi=350 * DEG - 2 * math.pi)
    refs = np.array([s.heading_reference_unwrapped_rad for _, s in res])
    assert np.all(np.diff(refs) >= -1e-12) and refs[-1] > 0.0
    assert abs(res[-1][1].heading_error_rad - (refs[-1] - (350 * DEG - 2 * math.pi))) < 1e-9


def test_nonfinite_actual_deflections_use_the_actuator_model_and_are_reported(schedule):
    ap = make(schedule)
    ap.submit(DepthOrder(130.0))
    drive(ap, 3)
    cmd, st = ap.step(0.3, Measurement(0.3, 0.0, 100.0, 20.0), np.array([math.nan, 0.0, 0.0]))
    assert st.mode == "tracking" and np.all(np.isfinite(cmd))
    assert any("actual deflections missing" in f for f in st.faults), st.faults


def test_a_surface_that_does_not_follow_its_command_is_reported_as_jammed(schedule):
    ap = make(schedule, order_mode="thesis")
    ap.submit(DepthOrder(160.0))
    res = drive(ap, 40, delta=(10 * DEG, 0.0, 0.0))  # the sternplane never moves from 10 deg
    faults = [s.faults for _, s in res]
    first = next(i for i, f in enumerate(faults) if any("sternplane not following" in x for x in f))
    assert 19 <= first <= 22, f"reported after {first} periods (2 s persistence expected)"


def test_deterministic_same_inputs_same_outputs(schedule):
    runs = []
    for _ in range(2):
        ap = make(schedule)
        ap.submit(HeadingOrder(30 * DEG, ramp=True, rate_rad_s=0.3 * DEG))
        ap.submit(DepthOrder(150.0))
        out = []
        for k in range(200):
            t = k * TS
            out.append(
                ap.step(t, Measurement(t, 0.001 * k, 100.0 + 0.05 * k, 20.0 - 0.01 * k), np.array([0.01, 0.0, -0.01]))[
                    0
                ]
            )
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


def test_time_must_not_go_backwards_or_be_nonfinite(schedule):
    ap = make(schedule)
    ap.step(1.0, None, None)
    with pytest.raises(ValueError, match="backwards"):
        ap.step(0.5, None, None)
    with pytest.raises(ValueError, match="finite"):
        ap.step(math.nan, None, None)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(period_s=0.0), "period_s"),
        (dict(measurement_timeout_s=-1), "timeout"),
        (dict(safe_state="panic"), "safe_state"),
        (dict(estimator_input="x"), "estimator_input"),
        (dict(error_limits=(0.0, 1.0)), "error_limits"),
        (dict(trim=[0.0, 0.0]), "trim"),
        (dict(operating_range_kt=(30, 5)), "range"),
    ],
)
def test_bad_parameters_name_the_value(schedule, kwargs, word):
    with pytest.raises(ValueError, match=word):
        make(schedule, **kwargs)


def test_restarted_autopilot_reinitializes_from_measurements_without_a_command_jump(schedule):
    # A new instance mid-manoeuvre: references start at the measurement, the re-delivered
    # order is applied from there, and the first command equals the present deflection.
    ap = make(schedule)
    order = HeadingOrder(30 * DEG, ramp=True, rate_rad_s=0.3 * DEG, t=0.0)
    ap.submit(order, t_now=40.0)
    delta = np.array([-2 * DEG, 0.0, -3 * DEG])
    cmd, st = ap.step(40.0, Measurement(40.0, 11 * DEG, 101.0, 19.5), delta)
    assert st.heading_reference_rad == pytest.approx(11 * DEG) and st.depth_reference_ft == 101.0
    assert cmd == pytest.approx(delta, abs=1e-9), cmd / DEG
    _, st = ap.step(50.0, Measurement(50.0, 12 * DEG, 101.0, 19.5), delta)
    # Shaped: the reference restarts at rest from the measured heading and speeds up to the ramp rate.
    assert 11 * DEG < st.heading_reference_rad < 14 * DEG, st.heading_reference_rad / DEG
    th = make(schedule, order_mode="thesis")
    th.submit(order, t_now=40.0)
    cmd, _ = th.step(40.0, Measurement(40.0, 11 * DEG, 101.0, 19.5), delta)
    assert cmd == pytest.approx(delta, abs=1e-9), cmd / DEG
    _, st = th.step(50.0, Measurement(50.0, 12 * DEG, 101.0, 19.5), delta)
    assert st.heading_reference_rad == pytest.approx(14 * DEG), "the ramp restarts from the measured heading"


def test_every_mode_is_a_documented_one_and_commands_stay_finite_under_garbage(schedule):
    rng = np.random.default_rng(1)
    ap = make(schedule)
    ap.submit(HeadingOrder(1.0))
    for k in range(500):
        t = k * TS
        vals = rng.choice([0.1, math.nan, math.inf, -1e9, 1e9], size=3, p=[0.7, 0.1, 0.1, 0.05, 0.05])
        stamp = t - rng.choice([0.0, 5.0, -3.0], p=[0.8, 0.1, 0.1])
        d = rng.choice([0.0, math.nan, 0.3], size=3)
        cmd, st = ap.step(t, Measurement(stamp, vals[0], vals[1] + 100.0, vals[2]), d)
        assert st.mode in MODES and np.all(np.isfinite(cmd)), (k, st.mode, cmd, st.faults)


@pytest.mark.parametrize("order_mode", ["thesis", "shaped"])
def test_heading_error_is_wrapped_when_the_sensor_changes_branch(schedule, order_mode):
    # The reference starts at 350 deg (first measurement) and goes to 370 deg (10 deg); the
    # sensor then reports the same heading as -10 deg: the error is +20 deg, not 380.
    ap = make(schedule, error_limits=(math.pi, 100.0), order_mode=order_mode)
    ap.submit(HeadingOrder(10 * DEG))
    drive(ap, 1, psi=350 * DEG)
    _, st = drive(ap, 1, psi=-10 * DEG, t0=TS)[-1]
    ref = st.heading_reference_unwrapped_rad
    assert abs(st.heading_error_rad) <= math.pi
    assert st.heading_error_rad == pytest.approx(ref - 350 * DEG, abs=1e-9), st.heading_error_rad / DEG


def test_set_envelope_drops_the_waiting_orders_now_outside_it(schedule):
    from sub_autopilot.orders import Envelope

    # Before the first measurement: the orders waiting for it.
    ap = make(schedule)
    assert ap.submit(DepthOrder(depth_ft=400.0, t=0.0)).accepted
    assert ap.submit(DepthOrder(depth_ft=150.0, t=0.0)).accepted
    dropped = ap.set_envelope(Envelope(max_depth_ft=300.0))
    assert [r.order.depth_ft for r in dropped] == [400.0] and "300" in dropped[0].reason
    assert ap.envelope.max_depth_ft == 300.0 and not ap.submit(DepthOrder(depth_ft=350.0, t=0.0)).accepted
    drive(ap, 3)
    assert ap.reference.active["depth"].depth_ft == 150.0
    # While flying: a future-stamped order waiting for its time.
    assert ap.submit(DepthOrder(depth_ft=280.0, t=50.0), 0.3).accepted
    dropped = ap.set_envelope(Envelope(max_depth_ft=200.0))
    assert [r.order.depth_ft for r in dropped] == [280.0]
    drive(ap, 5, t0=50.0)
    assert ap.reference.active["depth"].depth_ft == 150.0
    with pytest.raises(ValueError, match="Envelope"):
        ap.set_envelope({"max_depth_ft": 1.0})
