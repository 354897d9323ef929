"""ActuatorModel: lag, rate and travel limits, servo option, bad commands, jams (issue 4, issue 6)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sub_autopilot.actuator import DEFAULT_TRAVEL_RAD, ActuatorModel, lag_rate_step

DEG = math.pi / 180.0
TRAVEL = np.array(DEFAULT_TRAVEL_RAD)
RATE = 12.0 * DEG


def test_small_command_follows_the_01_rad_s_lag_exactly():
    a = ActuatorModel()
    cmd = np.array([2.0, 1.0, -3.0]) * DEG  # lag rate 0.1 * 3 deg = 0.3 deg/s << 12 deg/s
    out = a.step(cmd, 10.0)
    expected = cmd * (1.0 - math.exp(-1.0))
    assert np.allclose(out, expected, rtol=0, atol=1e-15), f"seen {out}, lag solution {expected}"
    assert not any(a.status.rate_limited)


def test_large_command_moves_at_the_rate_limit_then_by_the_lag():
    a = ActuatorModel(travel_rad=(1.5, 1.5, 1.5))
    cmd = [80 * DEG, 0.0, 0.0]  # lag rate 8 deg/s: below the limit
    d1 = a.step(cmd, 0.1)[0]
    assert d1 == pytest.approx(80 * DEG * (1 - math.exp(-0.01)), abs=1e-15)
    b = ActuatorModel(travel_rad=(1.5, 1.5, 1.5))
    cmd = [85 * DEG, 0.0, 0.0]  # 0.1 * 85 = 8.5 deg/s
    c = ActuatorModel(travel_rad=(1.5, 1.5, 1.5))
    big = [85.0, 0.0, 0.0]  # rad: lag rate 8.5 rad/s >> 12 deg/s
    out = c.step(big, 0.5)[0]
    assert out == pytest.approx(RATE * 0.5, rel=1e-12), f"{out / DEG} deg after 0.5 s at the rate limit"
    assert c.status.rate_limited[0]
    assert b.step(cmd, 0.1)[0] < RATE * 0.1


def test_knee_from_rate_limited_to_lag_is_continuous():
    # d' = clip(a (u - d), R): from d=0 with u = 2 R / a, the knee is at d = R / a after (R / a) / R s.
    a, R = 0.1, RATE
    u = 2 * R / a
    t_knee = (R / a) / R
    before, _ = lag_rate_step(0.0, u, a, R, t_knee - 1e-6)
    after, _ = lag_rate_step(0.0, u, a, R, t_knee + 1e-6)
    assert before == pytest.approx(R * (t_knee - 1e-6), rel=1e-12)
    assert after - before == pytest.approx(R * 2e-6, rel=1e-4), f"jump at the knee: {after - before}"


def test_travel_limits_default_40_20_40_deg():
    a = ActuatorModel(lag_rad_s=math.inf)
    out = a.step([3.0, 3.0, -3.0], 100.0)
    assert np.allclose(out, [40 * DEG, 20 * DEG, -40 * DEG], atol=1e-15), out / DEG
    assert all(a.status.travel_limited)


def test_result_does_not_depend_on_how_a_period_is_cut():
    cmds = [np.array([1.2, -0.4, 0.9]), np.array([-2.0, 0.3, 0.05]), np.array([0.01, 0.0, -0.7])]
    one, many = ActuatorModel(), ActuatorModel()
    for c in cmds:
        o = one.step(c, 1.0)
        for _ in range(37):
            m = many.step(c, 1.0 / 37)
        assert np.allclose(o, m, rtol=0, atol=1e-12), f"1 step {o}, 37 steps {m}"


def test_nonfinite_command_is_never_passed_on_and_is_reported():
    a = ActuatorModel()
    before = a.step([0.3, 0.1, -0.2], 2.0).copy()
    out = a.step([math.nan, 0.1, math.inf], 2.0)
    assert out[0] == before[0] and out[2] == before[2], f"held {before}, got {out}"
    assert out[1] != before[1], "the finite fairwater command must still be followed"
    assert a.status.rejected == [True, False, True]
    assert a.status.rejected_count == 2
    assert any("sternplane command non-finite" in f for f in a.status.faults), a.status.faults
    a.step([0.3, 0.1, -0.2], 0.1)
    assert a.status.rejected == [False, False, False] and a.status.faults == []


def test_jammed_surface_stays_at_its_angle_and_release_frees_it():
    a = ActuatorModel()
    a.jam("sternplane", 10 * DEG)
    for _ in range(50):
        out = a.step([-0.6, 0.0, 0.2], 0.1)
    assert out[0] == 10 * DEG and out[2] != 0.0
    assert a.status.jammed[0] and "sternplane jammed at 10.00 deg" in a.status.faults
    a.release("sternplane")
    out = a.step([-0.6, 0.0, 0.2], 0.1)
    assert out[0] < 10 * DEG


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(lag_rad_s=0.0),
        dict(rate_limit_rad_s=-1.0),
        dict(travel_rad=(1, 2, 3)),
        dict(servo_substep_s=0.0),
        dict(initial_rad=(1.0, 0, 0)),
    ],
)
def test_bad_parameters_are_rejected_with_the_value(kwargs):
    with pytest.raises(ValueError) as exc:
        ActuatorModel(**kwargs)
    assert any(repr(v) in str(exc.value) or str(v) in str(exc.value) for v in kwargs.values()), str(exc.value)


def test_bad_calls_raise():
    a = ActuatorModel()
    with pytest.raises(ValueError, match="dt"):
        a.step([0, 0, 0], -0.1)
    with pytest.raises(ValueError, match="dt"):
        a.step([0, 0, 0], math.nan)
    with pytest.raises(ValueError, match="3 values"):
        a.step([0, 0], 0.1)
    with pytest.raises(ValueError, match="jam angle"):
        a.jam("rudder", 50 * DEG)
    with pytest.raises(ValueError, match="unknown surface"):
        a.jam("bowplane", 0.0)


def test_servo_adds_the_table_4_1_second_order_delay():
    lag_only, servo = ActuatorModel(lag_rad_s=math.inf), ActuatorModel(lag_rad_s=math.inf, servo=True)
    cmd = [5 * DEG, 0.0, 5 * DEG]
    a = lag_only.step(cmd, 0.3)
    b = servo.step(cmd, 0.3)
    assert np.all(np.abs(b[[0, 2]]) < np.abs(a[[0, 2]])), (a / DEG, b / DEG)
    for _ in range(100):
        b = servo.step(cmd, 0.1)
    assert np.allclose(b, cmd, atol=1e-6), b / DEG  # settles on the command (zeta = 0.9, no big overshoot)
    # The rudder servo (2.51 rad/s) is slower than the sternplane (3.14 rad/s).
    s2 = ActuatorModel(lag_rad_s=math.inf, servo=True)
    out = s2.step(cmd, 0.5)
    assert out[2] < out[0]


def test_servo_result_is_the_same_for_dt_multiples_of_the_substep():
    a, b = ActuatorModel(servo=True), ActuatorModel(servo=True)
    for c in ([1.0, 0.2, -1.0], [-0.5, 0.0, 0.4]):
        o = a.step(c, 0.1)
        for _ in range(4):
            m = b.step(c, 0.025)
        assert np.allclose(o, m, atol=1e-12), (o, m)


commands = st.lists(
    st.tuples(
        st.floats(allow_nan=True, allow_infinity=True, width=64),
        st.floats(min_value=-1e6, max_value=1e6),
        st.floats(allow_nan=True, allow_infinity=True),
    ),
    min_size=1,
    max_size=40,
)
dts = st.floats(min_value=0.0, max_value=1.0)  # up to 10 periods (servo substeps cost per second)


@settings(max_examples=100, deadline=None)  # 40 steps each, servo substeps: 26 s at 300 on 2 cores
@given(commands, st.lists(dts, min_size=40, max_size=40), st.booleans(), st.floats(0.01, 10.0))
def test_property_limits_hold_and_output_is_finite_whatever_arrives(cmds, steps, servo, lag):
    a = ActuatorModel(lag_rad_s=lag, servo=servo)
    prev = a.actual
    for c, dt in zip(cmds, steps):
        out = a.step(c, dt)
        assert np.all(np.isfinite(out)), (c, out)
        assert np.all(np.abs(out) <= TRAVEL + 1e-15), f"travel exceeded: {out / DEG} deg for {c}"
        assert np.all(np.abs(out - prev) <= RATE * dt * (1 + 1e-9) + 1e-15), (
            f"rate exceeded: moved {(out - prev) / DEG} deg in {dt} s for {c}"
        )
        for i in range(3):
            if not math.isfinite(c[i]):
                assert out[i] == prev[i], f"non-finite command on surface {i} passed on: {prev[i]} -> {out[i]}"
        prev = out


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.7, 0.7), st.floats(-100, 100), st.floats(0.01, 10), st.floats(1e-3, 1.0), st.floats(0, 20))
def test_property_lag_rate_step_moves_monotonically_towards_the_command(d0, u, a, R, h):
    d, _ = lag_rate_step(d0, u, a, R, h)
    lo, hi = min(d0, u), max(d0, u)
    assert lo - 1e-12 <= d <= hi + 1e-12, (d0, u, d)
    assert abs(d - d0) <= R * h * (1 + 1e-12) + 1e-15
