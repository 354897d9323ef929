"""Property-based tests (hypothesis) of the pure cores: wrap, clamp, schedule ends, error limits (issue 6)."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sub_autopilot.autopilot import Autopilot, Measurement
from sub_autopilot.mbc import DiscreteMBC
from sub_autopilot.orders import DepthOrder, HeadingOrder
from sub_autopilot.schedule import GainSchedule
from sub_sim.units import wrap_angle

REPO = Path(__file__).resolve().parents[2]
_CACHE = {}


def schedule():
    if "s" not in _CACHE:
        _CACHE["s"] = GainSchedule.from_records(REPO / "config" / "designs" / "default_schedule.yaml")
    return _CACHE["s"]


def mbc():
    if "m" not in _CACHE:
        _CACHE["m"] = DiscreteMBC(schedule(), 0.1)
    return _CACHE["m"]


angles = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)


def test_wrap_angle_maps_both_ends_of_the_circle_to_plus_pi():
    # The exact edge: (-pi, pi], so -pi (and every odd multiple of pi) is +pi, for a scalar and
    # for an array alike; just inside the edge stays where it is.
    for a in (math.pi, -math.pi, 3 * math.pi, -3 * math.pi):
        assert wrap_angle(a) == math.pi, a
        assert np.all(wrap_angle(np.array([a, a])) == math.pi), a
    inside = math.nextafter(-math.pi, 0.0)
    assert wrap_angle(inside) == inside and wrap_angle(np.array([inside]))[0] == inside
    # 180 deg turned either way from 0 is the same half turn, +pi.
    assert wrap_angle(math.radians(180.0) - 0.0) == wrap_angle(0.0 - math.radians(180.0)) == math.pi


@settings(max_examples=500, deadline=None)
@given(angles)
def test_property_wrap_is_in_minus_pi_pi_and_congruent(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi, w
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-9 * max(1.0, abs(a)), (a, w)
    assert wrap_angle(w) == w
    arr = wrap_angle(np.array([a, a]))
    assert np.allclose(arr, w, atol=1e-9 * max(1.0, abs(a))) or abs(abs(w) - math.pi) < 1e-9


@settings(max_examples=300, deadline=None)
@given(angles, angles)
def test_property_heading_difference_is_the_short_way(a, b):
    d = wrap_angle(b - a)
    assert abs(d) <= math.pi
    assert abs(wrap_angle(a + d - b)) < 1e-9 * max(1.0, abs(a), abs(b))


@settings(max_examples=200, deadline=None)
@given(st.floats(-100.0, 100.0))
def test_property_schedule_is_clamped_beyond_its_ends_never_extrapolated(s):
    sch = schedule()
    lo, hi = sch.speed_range_kt
    A, G, H = sch.at(s)
    if s <= lo:
        ref = sch.at(lo)
    elif s >= hi:
        ref = sch.at(hi)
    else:
        return
    for m, r in zip((A, G, H), ref):
        assert np.array_equal(m, r), f"at {s} kt the schedule is not the end design"
    used, clamped = sch.clamp(s)
    assert clamped == (s < lo or s > hi) and used == min(max(s, lo), hi)


@settings(max_examples=200, deadline=None)
@given(st.floats(4.0, 31.0), st.floats(1e-6, 1e-3))
def test_property_schedule_is_continuous_in_speed(s, ds):
    # Piecewise linear: no entry may change faster than the steepest design-to-design slope.
    sch = schedule()
    sp = sch.speeds_kt
    mats = [sch.at(v) for v in sp]
    a, b = sch.at(s), sch.at(s + ds)
    for j in range(3):
        lip = max(float(np.abs(mats[i + 1][j] - mats[i][j]).max()) / (sp[i + 1] - sp[i]) for i in range(len(sp) - 1))
        change = float(np.abs(b[j] - a[j]).max())
        assert change <= lip * ds * (1 + 1e-6) + 1e-12 * float(np.abs(a[j]).max()), (
            f"matrix {'AGH'[j]} changed {change} between {s} and {s + ds} kt (slope bound {lip})"
        )


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 11), st.floats(0.0, 1.0))
def test_property_schedule_is_linear_between_design_points(i, w):
    sch = schedule()
    sp = sch.speeds_kt
    assume(i + 1 < len(sp))
    s = sp[i] + w * (sp[i + 1] - sp[i])
    A, G, H = sch.at(s)
    A0, G0, H0 = sch.at(sp[i])
    A1, G1, H1 = sch.at(sp[i + 1])
    ww = (s - sp[i]) / (sp[i + 1] - sp[i])
    for m, m0, m1 in ((A, A0, A1), (G, G0, G1), (H, H0, H1)):
        assert np.allclose(m, (1 - ww) * m0 + ww * m1, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(m0).max()))


@settings(max_examples=100, deadline=None)
@given(st.floats(-100.0, 100.0))
def test_property_discrete_compensator_is_clamped_too(s):
    m = mbc()
    lo, hi = m.schedule.speed_range_kt
    K = m.matrices_at(s)
    assert np.array_equal(K, m.matrices_at(min(max(s, lo), hi)))


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-2 * math.pi, 2 * math.pi),
    st.floats(-20.0, 20.0),
    st.floats(0.0, 900.0),
    st.floats(0.0, 900.0),
    st.floats(0.0, 40.0),
)
def test_property_errors_fed_to_the_compensator_never_exceed_the_limits(h_ord, h_meas, z_ord, z_meas, speed):
    # The thesis order mode: steps reach the compensator, clipped to the thesis's limits.
    calls = []

    class Spy(DiscreteMBC):
        def update(self, ep, ez, d, s, **kw):
            calls.append((ep, ez))
            return super().update(ep, ez, d, s, **kw)

    m = copy.deepcopy(mbc())
    m.__class__ = Spy
    ap = Autopilot(schedule(), mbc=m, order_mode="thesis")
    ap.submit(HeadingOrder(h_ord))
    ap.submit(DepthOrder(z_ord))
    cmd, st_ = ap.step(0.0, Measurement(0.0, h_meas, z_meas, speed), np.zeros(3))
    lp, lz = (math.radians(10), 10.0) if min(max(speed, 5.0), 30.0) >= 15.0 else (math.radians(5), 4.0)
    ep, ez = calls[-1]
    assert abs(ep) <= lp + 1e-15 and abs(ez) <= lz + 1e-12, (ep, ez, lp, lz)
    assert abs(st_.heading_error_rad) <= math.pi + 1e-12, "tracking error is wrapped"
    assert np.all(np.isfinite(cmd))
    if abs(wrap_angle(h_ord - h_meas)) > lp + 1e-12:
        assert st_.heading_error_limited


@pytest.mark.parametrize("speed", [4.0, 31.0])
def test_speed_outside_the_operating_range_is_flagged(speed):
    ap = Autopilot(schedule(), mbc=copy.deepcopy(mbc()))
    _, s = ap.step(0.0, Measurement(0.0, 0.0, 100.0, speed), np.zeros(3))
    assert s.speed_clamped and any("outside the operating range" in f for f in s.faults), s.faults
