"""Order validation and the reference generator (issue 4 orders, issue 6 bad input and wrapping;
issue 10 order shaping; issue 11 order bounds)."""

import math
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sub_autopilot.orders import (
    DepthOrder,
    Envelope,
    HeadingOrder,
    ReferenceGenerator,
    Shaping,
    default_shaping_path,
    load_shaping_table,
    validate_order,
)
from sub_sim.units import wrap_angle

DEG = math.pi / 180.0


@pytest.mark.parametrize(
    "order, words",
    [
        (HeadingOrder(math.nan), ["heading", "nan"]),
        (HeadingOrder(math.inf), ["heading", "inf"]),
        (DepthOrder(-math.inf), ["depth", "inf"]),
        (DepthOrder(1200.0), ["outside the operating envelope", "1200.0", "[0.0, 1000.0]"]),
        (DepthOrder(-5.0), ["outside the operating envelope", "-5.0"]),
        (HeadingOrder(0.5, ramp=True, rate_rad_s=0.0), ["rate must be > 0", "0.0"]),
        (DepthOrder(50.0, ramp=True, rate_ft_s=-0.5), ["rate must be > 0", "-0.5"]),
        (DepthOrder(50.0, ramp=True, rate_ft_s=math.nan), ["rate", "nan"]),
        (HeadingOrder(0.5, frame_id="base_link"), ["frame_id", "base_link", "map_ned"]),
        (HeadingOrder(0.5, t=math.nan), ["t", "nan"]),
    ],
)
def test_bad_orders_are_rejected_with_a_reason_naming_the_value(order, words):
    reason = validate_order(order, Envelope())
    assert reason is not None, f"{order} accepted"
    for w in words:
        assert w in reason, f"{w!r} not in reason {reason!r}"


def test_valid_orders_pass():
    for o in (
        HeadingOrder(-6.0),
        HeadingOrder(0.1, ramp=True, rate_rad_s=0.005, frame_id=""),
        DepthOrder(0.0),
        DepthOrder(1000.0, ramp=True, rate_ft_s=0.5),
    ):
        assert validate_order(o) is None, o


def test_rejected_order_leaves_the_previous_one_in_force():
    g = ReferenceGenerator(0.0, 100.0)
    assert g.submit(DepthOrder(150.0, ramp=True, rate_ft_s=0.5)).accepted
    g.advance(10.0)
    res = g.submit(DepthOrder(math.nan))
    assert not res.accepted and "nan" in res.reason
    assert g.advance(20.0)[1] == pytest.approx(110.0), "the 0.5 ft/s ramp must carry on"
    assert g.active["depth"].depth_ft == 150.0


def test_thesis_ramps_are_one_order_each():
    # 30 deg over 100 s and 50 ft over 100 s (section 4.7.2).
    g = ReferenceGenerator(0.0, 100.0)
    g.submit(HeadingOrder(30 * DEG, ramp=True, rate_rad_s=0.3 * DEG))
    g.submit(DepthOrder(150.0, ramp=True, rate_ft_s=0.5))
    for t, h, z in ((0, 0, 100), (50, 15, 125), (100, 30, 150), (250, 30, 150)):
        hh, zz = g.advance(t)
        assert hh == pytest.approx(h * DEG, abs=1e-12) and zz == pytest.approx(z, abs=1e-12), (t, hh / DEG, zz)


def test_heading_350_to_10_turns_20_deg_to_starboard_as_step_and_as_ramp():
    g = ReferenceGenerator(350 * DEG, 100.0)
    g.submit(HeadingOrder(10 * DEG))
    h, _ = g.advance(0.1)
    assert h - 350 * DEG == pytest.approx(20 * DEG, abs=1e-12), f"step went {(h - 350 * DEG) / DEG} deg"
    g = ReferenceGenerator(350 * DEG, 100.0)
    g.submit(HeadingOrder(10 * DEG, ramp=True, rate_rad_s=0.5 * DEG))
    hs = [g.advance(t)[0] for t in range(0, 60)]
    assert all(b >= a for a, b in zip(hs, hs[1:])), "a starboard ramp increases heading monotonically"
    assert hs[-1] - 350 * DEG == pytest.approx(20 * DEG, abs=1e-12)
    assert wrap_angle(hs[-1]) == pytest.approx(10 * DEG, abs=1e-12)


def test_heading_reference_stays_continuous_through_north_for_many_turns():
    g = ReferenceGenerator(0.0, 100.0)
    prev = 0.0
    for k in range(12):  # 12 orders of +120 deg: four full turns to starboard
        g.submit(HeadingOrder(wrap_angle((k + 1) * 120 * DEG), ramp=True, rate_rad_s=2 * DEG), t_now=k * 60.0)
        for t in range(k * 60, (k + 1) * 60):
            h, _ = g.advance(float(t))
            assert abs(h - prev) <= 2 * DEG + 1e-12, f"reference jumped {math.degrees(h - prev)} deg at {t} s"
            prev = h
    assert g.advance(720.0)[0] == pytest.approx(4 * 2 * math.pi, abs=1e-9)


def test_ramp_starts_from_the_current_reference_mid_ramp():
    g = ReferenceGenerator(0.0, 100.0)
    g.submit(DepthOrder(200.0, ramp=True, rate_ft_s=1.0))
    g.advance(30.0)
    g.submit(DepthOrder(0.0, ramp=True, rate_ft_s=2.0))
    assert g.advance(35.0)[1] == pytest.approx(120.0)


def test_future_stamped_order_waits_and_late_order_applies_at_submission():
    g = ReferenceGenerator(0.0, 100.0)
    g.submit(DepthOrder(130.0, t=50.0))
    assert g.advance(49.9)[1] == 100.0 and g.advance(50.0)[1] == 130.0
    g.submit(DepthOrder(150.0, ramp=True, rate_ft_s=1.0, t=0.0))  # stamped in the past
    assert g.advance(60.0)[1] == pytest.approx(140.0)


def test_time_going_backwards_is_an_error():
    g = ReferenceGenerator(0.0, 100.0)
    g.advance(5.0)
    with pytest.raises(ValueError, match="backwards"):
        g.advance(4.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(-50, 50), st.floats(-2 * math.pi, 2 * math.pi), st.booleans(), st.floats(1e-4, 1.0))
def test_property_heading_orders_go_the_short_way(h0, h1, ramp, rate):
    g = ReferenceGenerator(h0, 100.0)
    g.submit(HeadingOrder(h1, ramp=ramp, rate_rad_s=rate))
    change = g.heading_target() - h0
    assert -math.pi - 1e-9 < change <= math.pi + 1e-9, f"{h0} -> {h1}: change {change}"
    end, _ = g.advance(10 * math.pi / rate + 1.0)
    assert abs(wrap_angle(end - h1)) < 1e-9, (h0, h1, end)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0, 20), st.floats(-2 * math.pi, 2 * math.pi), st.one_of(st.none(), st.floats(1e-3, 2.0))),
        min_size=1,
        max_size=8,
    )
)
def test_property_reference_moves_no_faster_than_the_ordered_rates(orders):
    g = ReferenceGenerator(0.0, 0.0)
    t, prev = 0.0, 0.0
    for dt, target, rate in orders:
        g.submit(HeadingOrder(target, ramp=rate is not None, rate_rad_s=rate or 0.0))
        for _ in range(5):
            t += dt / 5
            h, _ = g.advance(t)
            if rate is not None:
                assert abs(h - prev) <= rate * dt / 5 * (1 + 1e-9) + 1e-12, (h, prev, rate)
            prev = h


def test_thesis_mode_is_exact_piecewise_linear():
    """The thesis mode (shaping=None, the default): a step jumps at its time, a ramp is linear."""
    g = ReferenceGenerator(0.0, 100.0)
    assert g.mode == "thesis" and g.shaping is None
    g.submit(DepthOrder(130.0, t=10.0))
    assert g.advance(9.9)[1] == 100.0 and g.advance(10.0)[1] == 130.0, "a thesis step jumps"
    g.submit(HeadingOrder(0.2, ramp=True, rate_rad_s=0.004))
    assert g.advance(20.0)[0] == 0.0 + 0.004 * 10.0
    assert g.rates() == (0.004, 0.0) and g.accels() == (0.0, 0.0)
    assert g.target_reached_time("heading") == pytest.approx(60.0) and g.target_reached_time("depth") == 10.0
    assert g.time_to_go() == (pytest.approx(40.0), 0.0) and g.reached() == (False, True)


def test_thesis_tie_break_at_180_deg_stays_starboard_even_while_turning_to_port():
    g = ReferenceGenerator(0.0, 100.0)
    g.submit(HeadingOrder(-1.0, ramp=True, rate_rad_s=0.01))
    h, _ = g.advance(10.0)
    assert g.rates()[0] < 0.0
    g.submit(HeadingOrder(wrap_angle(h + math.pi)))
    assert g.heading_target() - h == pytest.approx(math.pi, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# Issue 11 item 5: order bounds


@pytest.mark.parametrize(
    "order, words",
    [
        (HeadingOrder(7.0), ["heading order 7.0 rad", "[-2 pi, 2 pi]", "rad"]),
        (HeadingOrder(-6.3), ["-6.3", "[-2 pi, 2 pi]"]),
        (HeadingOrder(1e9), ["1000000000.0", "outside"]),
        (HeadingOrder(0.5, rate_rad_s=math.nan), ["heading order rate", "nan", "rad/s"]),
        (HeadingOrder(0.5, rate_rad_s=math.inf), ["heading order rate", "inf"]),
        (HeadingOrder(0.5, rate_rad_s=-0.01), ["step order rate must be >= 0", "-0.01", "rad/s"]),
        (DepthOrder(50.0, rate_ft_s=math.nan), ["depth order rate", "nan", "ft/s"]),
        (DepthOrder(50.0, rate_ft_s=-math.inf), ["depth order rate", "inf"]),
        (DepthOrder(50.0, rate_ft_s=-1.0), ["step order rate must be >= 0", "-1.0", "ft/s"]),
    ],
)
def test_heading_range_and_step_order_rates_are_checked(order, words):
    reason = validate_order(order)
    assert reason is not None, f"{order} accepted"
    for w in words:
        assert w in reason, f"{w!r} not in reason {reason!r}"


def test_heading_range_ends_and_step_rates_of_zero_or_more_are_valid():
    for o in (
        HeadingOrder(2 * math.pi),
        HeadingOrder(-2 * math.pi),
        HeadingOrder(0.3, rate_rad_s=0.0),
        HeadingOrder(0.3, rate_rad_s=0.01),
        DepthOrder(50.0, rate_ft_s=2.0),
    ):
        assert validate_order(o) is None, o


@pytest.mark.parametrize("shaping", [None, "shaped"])
def test_nan_rate_on_a_step_order_is_rejected_by_the_generator(shaping):
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE if shaping else None)
    for o in (HeadingOrder(0.5, rate_rad_s=math.nan), DepthOrder(150.0, rate_ft_s=math.nan)):
        res = g.submit(o)
        assert not res.accepted and "nan" in res.reason, res
    assert g.advance(100.0) == (0.0, 100.0) and g.active == {"heading": None, "depth": None}


def test_orders_stamped_more_than_max_future_s_ahead_of_submission_are_rejected():
    g = ReferenceGenerator(0.0, 100.0)
    assert g.submit(DepthOrder(120.0, t=3600.0)).accepted, "exactly the bound is accepted"
    res = g.submit(DepthOrder(120.0, t=3600.5))
    assert not res.accepted and "max_future_s" in res.reason and "3600.5" in res.reason, res
    res = g.submit(HeadingOrder(0.1, t=1e6))
    assert not res.accepted and "max_future_s 3600.0 s" in res.reason, res
    # relative to the submission time, not to t = 0
    assert g.submit(DepthOrder(120.0, t=4500.0), t_now=1000.0).accepted
    assert validate_order(HeadingOrder(0.1, t=1e6)) is None, "without a submission time there is no bound"
    assert "max_future_s" in validate_order(HeadingOrder(0.1, t=20.0), Envelope(max_future_s=10.0), t_now=5.0)
    assert validate_order(HeadingOrder(0.1, t=15.0), Envelope(max_future_s=10.0), t_now=5.0) is None


@pytest.mark.parametrize("shaping", [None, "shaped"])
def test_pending_queue_is_bounded_and_nothing_is_dropped_silently(shaping):
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE if shaping else None)
    for k in range(16):
        assert g.submit(DepthOrder(100.0 + k, t=10.0 + k)).accepted, k
    assert g.pending == 16
    res = g.submit(DepthOrder(200.0, t=100.0))
    assert not res.accepted and "max_pending 16" in res.reason and "16 orders already wait" in res.reason, res
    assert g.pending == 16
    assert g.submit(HeadingOrder(0.2)).accepted, "an order that takes effect at once does not wait"
    g.advance(12.5)  # three orders are due
    assert g.pending == 13
    assert g.submit(DepthOrder(200.0, t=100.0)).accepted
    g.advance(200.0)
    assert g.pending == 0 and g.depth_target() == 200.0
    small = ReferenceGenerator(0.0, 100.0, envelope=Envelope(max_pending=1))
    assert small.submit(DepthOrder(110.0, t=1.0)).accepted
    assert not small.submit(DepthOrder(120.0, t=2.0)).accepted


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"max_future_s": math.nan}, ["max_future_s", "nan"]),
        ({"max_future_s": 0.0}, ["max_future_s", "> 0"]),
        ({"max_pending": 0}, ["max_pending", ">= 1"]),
        ({"max_pending": 2.5}, ["max_pending", "2.5"]),
    ],
)
def test_bad_envelope_bounds_are_refused(kw, words):
    with pytest.raises(ValueError) as exc:
        Envelope(**kw)
    for w in words:
        assert w in str(exc.value)


# ---------------------------------------------------------------------------------------------
# Issue 10 item 1: shaped references

SHAPE = Shaping(turn_rate_rad_s=0.7 * DEG, turn_accel_rad_s2=0.03 * DEG, depth_rate_ft_s=1.3, depth_accel_ft_s2=0.03)


def _sample(g, t0, t1, h):
    """References at t0, t0 + h, ... t1 (advancing g)."""
    n = int(round((t1 - t0) / h))
    return [g.advance(t0 + k * h) for k in range(n + 1)]


def _check_bounds(xs, h, vmax, amax, what):
    """First and second finite differences of samples xs (spacing h) within vmax and amax.

    The second difference of a function with a continuous first derivative is a weighted mean
    of its second derivative, so it is bounded by amax wherever the rate is continuous; a rate
    jump of dv shows up as dv / h, far beyond it.
    """
    for k in range(1, len(xs)):
        v = (xs[k] - xs[k - 1]) / h
        assert abs(v) <= vmax * (1 + 1e-9) + 1e-9, f"{what}: rate {v} > {vmax} at sample {k}"
    for k in range(1, len(xs) - 1):
        a = (xs[k + 1] - 2 * xs[k] + xs[k - 1]) / (h * h)
        assert abs(a) <= amax * (1 + 1e-6) + 1e-7, f"{what}: accel {a} > {amax} at sample {k}"


@pytest.mark.parametrize("change_deg, change_ft", [(10, 30), (90, 300), (180, 500), (-120, -80)])
def test_shaped_steps_of_any_size_have_bounded_rate_and_acceleration(change_deg, change_ft):
    g = ReferenceGenerator(0.0, 500.0, shaping=SHAPE)
    assert g.mode == "shaped"
    g.submit(HeadingOrder(change_deg * DEG))
    g.submit(DepthOrder(500.0 + change_ft))
    ref = _sample(g, 0.0, 600.0, 0.05)
    assert ref[0] == (0.0, 500.0), "no step reaches the compensator"
    _check_bounds([h for h, _ in ref], 0.05, SHAPE.turn_rate_rad_s, SHAPE.turn_accel_rad_s2, "heading")
    _check_bounds([d for _, d in ref], 0.05, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2, "depth")
    assert ref[-1] == (change_deg * DEG, 500.0 + change_ft), "ends exactly on the targets"
    hs = [h for h, _ in ref]
    assert all((b - a) * change_deg >= 0 for a, b in zip(hs, hs[1:])), "monotonic: no overshoot"


@pytest.mark.parametrize("d, vmax, amax", [(500.0, 1.3, 0.03), (30.0, 1.3, 0.03), (math.pi, 0.0122, 5e-4)])
def test_shaped_rest_to_rest_time_is_the_time_optimal_one(d, vmax, amax):
    sh = Shaping(vmax, amax, vmax, amax)
    g = ReferenceGenerator(0.0, 0.0, shaping=sh)
    g.submit(DepthOrder(d))
    expected = d / vmax + vmax / amax if d > vmax * vmax / amax else 2 * math.sqrt(d / amax)
    assert g.target_reached_time("depth") == pytest.approx(expected, rel=1e-12)
    assert g.time_to_go(1.0) == (0.0, pytest.approx(expected - 1.0, rel=1e-12))
    assert g.reached(expected * 0.99) == (True, False) and g.reached(expected) == (True, True)
    # peak rate: the limit (trapezoid) or sqrt(d a) (triangle), reached half way in time
    peak = min(vmax, math.sqrt(d * amax))
    g.advance(expected / 2)
    assert g.rates()[1] == pytest.approx(peak, rel=1e-9)
    assert g.depth() == pytest.approx(d / 2, rel=1e-9)


def test_shaped_ramp_cruises_at_the_ordered_rate_or_the_limit_whichever_is_lower():
    for rate, cruise in ((0.2 * DEG, 0.2 * DEG), (5 * DEG, SHAPE.turn_rate_rad_s)):
        g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
        g.submit(HeadingOrder(90 * DEG, ramp=True, rate_rad_s=rate))
        peak = 0.0
        for k in range(8000):
            g.advance(k * 0.1)
            peak = max(peak, g.rates()[0])
            assert abs(g.accels()[0]) <= SHAPE.turn_accel_rad_s2
        assert peak == pytest.approx(cruise, rel=1e-12) and g.heading() == 90 * DEG


def test_a_new_order_mid_motion_replans_from_the_present_value_and_rate():
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(DepthOrder(400.0))
    lead_in = [d for _, d in _sample(g, 0.0, 29.95, 0.05)]
    g.advance(30.0)  # accelerating
    before = (g.depth(), g.rates()[1], g.accels()[1])
    assert before[1] > 0.5
    g.submit(DepthOrder(50.0))  # reverse
    after = (g.depth(), g.rates()[1], g.accels()[1])
    assert after[:2] == before[:2], "value and rate continue exactly across the replan"
    assert after[2] == -SHAPE.depth_accel_ft_s2, "it brakes at once"
    ref = [d for _, d in _sample(g, 30.0, 600.0, 0.05)]
    _check_bounds(lead_in + ref, 0.05, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2, "replanned depth")
    assert max(ref) < 400.0 and ref[-1] == 50.0


def test_braking_when_the_present_rate_would_carry_past_the_target():
    """Cruising at 1.3 ft/s, a target 5 ft ahead cannot be met: brake, come back, no second overshoot."""
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(DepthOrder(400.0))
    g.advance(100.0)
    z0, v0 = g.depth(), g.rates()[1]
    assert v0 == pytest.approx(SHAPE.depth_rate_ft_s)
    g.submit(DepthOrder(z0 + 5.0))
    ref = [d for _, d in _sample(g, 100.0, 400.0, 0.05)]
    _check_bounds(ref, 0.05, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2, "braking depth")
    stop = z0 + v0 * v0 / (2 * SHAPE.depth_accel_ft_s2)
    assert stop - 1e-4 <= max(ref) <= stop + 1e-9, "the pass is the braking distance, no more"
    k = ref.index(max(ref))
    assert all(b <= a for a, b in zip(ref[k:], ref[k + 1 :])), "then straight back, monotonic"
    assert min(ref[k:]) == z0 + 5.0 and ref[-1] == z0 + 5.0


@pytest.mark.parametrize("behind_ft", [1.0, 40.0, 300.0])
def test_a_target_behind_the_motion_brakes_reverses_and_arrives_without_overshoot(behind_ft):
    g = ReferenceGenerator(0.0, 400.0, shaping=SHAPE)
    g.submit(DepthOrder(900.0))
    lead_in = [d for _, d in _sample(g, 0.0, 99.95, 0.05)]
    g.advance(100.0)
    z0, v0 = g.depth(), g.rates()[1]
    assert g.submit(DepthOrder(z0 - behind_ft)).accepted
    ref = [d for _, d in _sample(g, 100.0, 900.0, 0.05)]
    _check_bounds(lead_in + ref, 0.05, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2, "reversing depth")
    stop = z0 + v0 * v0 / (2 * SHAPE.depth_accel_ft_s2)
    assert stop - 1e-4 <= max(ref) <= stop + 1e-9, "it brakes at once, at the limit"
    k = ref.index(max(ref))
    assert all(b <= a for a, b in zip(ref[k:], ref[k + 1 :])) and min(ref) == ref[-1] == z0 - behind_ft


def test_shaped_references_are_exact_functions_of_time():
    """Evaluated every 0.1 s or at random times, the same orders give identical values."""
    import random

    rnd = random.Random(7)
    orders = [
        HeadingOrder(100 * DEG, t=0.0),
        DepthOrder(300.0, t=0.0),
        HeadingOrder(-40 * DEG, t=57.3),
        DepthOrder(120.0, ramp=True, rate_ft_s=0.4, t=91.1),
        HeadingOrder(170 * DEG, t=150.0),
    ]
    events = {40.0: Shaping(1.0 * DEG, 0.05 * DEG, 1.5, 0.05), 120.0: SHAPE}
    gens = [ReferenceGenerator(0.0, 100.0, shaping=SHAPE) for _ in range(2)]
    for g in gens:
        for o in orders:
            assert g.submit(o, t_now=0.0).accepted
    checkpoints = [k * 10.0 for k in range(61)]
    fine = sorted(set(checkpoints) | set(events) | {k * 0.1 for k in range(6001)})
    coarse = sorted(set(checkpoints) | set(events) | {rnd.uniform(0, 600) for _ in range(50)})
    got = []
    for g, grid in zip(gens, (fine, coarse)):
        vals = {}
        for t in grid:
            if t in events:
                g.set_shaping(t, events[t])
            r = g.advance(t)
            if t in checkpoints:
                vals[t] = (r, g.rates(), g.time_to_go())
        got.append(vals)
    assert got[0] == got[1]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(1, 400),
            st.sampled_from(["hstep", "hramp", "dstep", "dramp", "limits", "halt"]),
            st.floats(-2 * math.pi, 2 * math.pi),
            st.floats(0.0, 1000.0),
            st.floats(0.05, 3.0),
            st.integers(0, 2),
        ),
        min_size=1,
        max_size=8,
    )
)
def test_property_shaped_reference_keeps_its_bounds_through_any_orders(events):
    """Random steps, ramps, limit changes and halts: rate and acceleration stay bounded (finite
    differences at 0.05 s), and the references end at rest on their targets."""
    shapes = [
        Shaping(2 * DEG, 0.2 * DEG, 2.0, 0.2),
        Shaping(0.5 * DEG, 0.05 * DEG, 0.5, 0.05),
        Shaping(3 * DEG, 0.5 * DEG, 3.0, 0.5),
    ]
    g = ReferenceGenerator(0.0, 500.0, shaping=shapes[0])
    h = 0.05
    t, hs, ds = 0.0, [], []
    for steps, what, heading, depth, rate, which in events:
        if what == "hstep":
            assert g.submit(HeadingOrder(heading)).accepted
        elif what == "hramp":
            assert g.submit(HeadingOrder(heading, ramp=True, rate_rad_s=rate * DEG)).accepted
        elif what == "dstep":
            assert g.submit(DepthOrder(depth)).accepted
        elif what == "dramp":
            assert g.submit(DepthOrder(depth, ramp=True, rate_ft_s=rate)).accepted
        elif what == "limits":
            g.set_shaping(t, shapes[which])
        else:
            g.halt(t, (None, "heading", "depth")[which])
        for _ in range(steps):
            hh, dd = g.advance(t)
            hs.append(hh), ds.append(dd)
            vr, dr = g.rates()
            ar, ad = g.accels()
            assert abs(vr) <= 3 * DEG * (1 + 1e-12) and abs(dr) <= 3.0 * (1 + 1e-12)
            assert abs(ar) <= 0.5 * DEG and abs(ad) <= 0.5
            t = round(t + h, 10)
    _check_bounds(hs, h, 3 * DEG, 0.5 * DEG, "heading")
    _check_bounds(ds, h, 3.0, 0.5, "depth")
    t_end = max(g.target_reached_time("heading"), g.target_reached_time("depth"), t)
    assert g.advance(t_end) == (g.heading_target(), g.depth_target())
    assert g.rates() == (0.0, 0.0) and g.reached() == (True, True)


def test_set_shaping_replans_only_the_axis_whose_limits_changed():
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(150 * DEG))
    g.submit(DepthOrder(400.0))
    lead_in = [h for h, _ in _sample(g, 0.0, 109.95, 0.05)]
    t_h, t_d = g.target_reached_time("heading"), g.target_reached_time("depth")
    same = Shaping(SHAPE.turn_rate_rad_s, SHAPE.turn_accel_rad_s2, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2)
    g.set_shaping(110.0, same)  # equal, not identical: nothing replanned
    assert (g.target_reached_time("heading"), g.target_reached_time("depth")) == (t_h, t_d)
    lead_in += [h for h, _ in _sample(g, 110.0, 119.95, 0.05)]
    slower_turn = Shaping(0.4 * DEG, SHAPE.turn_accel_rad_s2, SHAPE.depth_rate_ft_s, SHAPE.depth_accel_ft_s2)
    g.set_shaping(120.0, slower_turn)
    assert g.target_reached_time("depth") == t_d, "depth limits unchanged: its plan is untouched"
    assert g.target_reached_time("heading") > t_h
    # the rate comes down from 0.7 to 0.4 deg/s at the acceleration limit, continuously
    assert g.rates()[0] == pytest.approx(0.7 * DEG) and g.accels()[0] == -SHAPE.turn_accel_rad_s2
    ref = [h for h, _ in _sample(g, 120.0, 500.0, 0.05)]
    _check_bounds(lead_in + ref, 0.05, 0.7 * DEG, SHAPE.turn_accel_rad_s2, "heading across set_shaping")
    assert max((b - a) / 0.05 for a, b in zip(ref[300:], ref[301:])) <= 0.4 * DEG * (1 + 1e-9)
    assert g.advance(500.0)[0] == 150 * DEG
    at_rest = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    at_rest.set_shaping(5.0, slower_turn)
    assert at_rest.shaping is slower_turn and at_rest.advance(10.0) == (0.0, 100.0)


def test_set_shaping_is_refused_in_the_thesis_mode_and_for_non_shaping():
    with pytest.raises(ValueError, match="thesis order mode"):
        ReferenceGenerator(0.0, 100.0).set_shaping(1.0, SHAPE)
    with pytest.raises(ValueError, match="must be a Shaping"):
        ReferenceGenerator(0.0, 100.0, shaping=SHAPE).set_shaping(1.0, {"turn_rate_rad_s": 1.0})
    with pytest.raises(ValueError, match="shaping must be None"):
        ReferenceGenerator(0.0, 100.0, shaping=0.5)


def test_shaped_heading_goes_the_short_way_across_north_and_across_pi():
    g = ReferenceGenerator(350 * DEG, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(10 * DEG))
    hs = [h for h, _ in _sample(g, 0.0, 200.0, 0.1)]
    assert all(b >= a for a, b in zip(hs, hs[1:])) and hs[-1] == pytest.approx(370 * DEG, abs=1e-12)
    g = ReferenceGenerator(170 * DEG, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(-170 * DEG))
    hs = [h for h, _ in _sample(g, 0.0, 200.0, 0.1)]
    assert all(b >= a for a, b in zip(hs, hs[1:])), "through south (pi) to starboard"
    assert max(hs) == pytest.approx(190 * DEG, abs=1e-12), "unwrapped, continuous"
    assert wrap_angle(hs[-1]) == pytest.approx(-170 * DEG, abs=1e-12)
    _check_bounds(hs, 0.1, SHAPE.turn_rate_rad_s, SHAPE.turn_accel_rad_s2, "heading across pi")
    g = ReferenceGenerator(-170 * DEG, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(170 * DEG))
    assert g.heading_target() == pytest.approx(-190 * DEG, abs=1e-12), "to port across pi"


@pytest.mark.parametrize("h0", [0.0, 0.3, -2.0, 3.0])
def test_shaped_180_deg_tie_break_from_rest_is_starboard(h0):
    g = ReferenceGenerator(h0, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(wrap_angle(h0 + math.pi)))
    assert g.heading_target() - h0 == pytest.approx(math.pi, abs=1e-12)
    g.advance(10.0)
    assert g.rates()[0] > 0.0


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_shaped_180_deg_tie_break_while_turning_keeps_the_turn_direction(direction):
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(direction * 90 * DEG))
    h, _ = g.advance(40.0)
    v = g.rates()[0]
    assert v * direction > 0.0
    g.submit(HeadingOrder(wrap_angle(h + math.pi)))
    assert g.heading_target() - h == pytest.approx(direction * math.pi, abs=1e-12)
    assert g.rates()[0] == v, "no rate jump"
    g.advance(g.target_reached_time("heading"))
    assert g.heading() == pytest.approx(h + direction * math.pi, abs=1e-12)
    # just short of 180 deg the other way, the short way wins
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(direction * 90 * DEG))
    h, _ = g.advance(40.0)
    g.submit(HeadingOrder(wrap_angle(h - direction * (math.pi - 1e-6))))
    assert g.heading_target() - h == pytest.approx(-direction * (math.pi - 1e-6), abs=1e-12)


def test_halt_brakes_at_the_acceleration_limit_and_stops_at_the_braking_point():
    g = ReferenceGenerator(0.0, 100.0, shaping=SHAPE)
    g.submit(HeadingOrder(170 * DEG))
    g.submit(DepthOrder(400.0))
    lead_in = [h for h, _ in _sample(g, 0.0, 59.95, 0.05)]
    g.advance(60.0)
    h0, (vh, vd) = g.heading(), g.rates()
    assert vh == pytest.approx(SHAPE.turn_rate_rad_s)
    g.halt(60.0, "heading")
    assert g.active["heading"] is None and g.active["depth"] is not None
    assert g.rates() == (vh, vd), "no rate step"
    stop_t = 60.0 + vh / SHAPE.turn_accel_rad_s2
    assert g.target_reached_time("heading") == pytest.approx(stop_t)
    assert g.heading_target() == pytest.approx(h0 + vh * vh / (2 * SHAPE.turn_accel_rad_s2), rel=1e-12)
    ref = [h for h, _ in _sample(g, 60.0, 120.0, 0.05)]
    _check_bounds(lead_in + ref, 0.05, SHAPE.turn_rate_rad_s, SHAPE.turn_accel_rad_s2, "halted heading")
    assert all(b >= a for a, b in zip(ref, ref[1:])), "decelerates, never reverses"
    assert ref[-1] == g.heading_target() and g.rates()[0] == 0.0
    assert g.depth_target() == 400.0, "the other axis carries on"
    g.halt(130.0)
    assert g.active == {"heading": None, "depth": None}
    assert g.depth_target() < 400.0 and abs(g.accels()[1]) == SHAPE.depth_accel_ft_s2


def test_halt_in_the_thesis_mode_stops_the_reference_where_it_is():
    g = ReferenceGenerator(0.0, 100.0)
    g.submit(DepthOrder(200.0, ramp=True, rate_ft_s=1.0))
    g.advance(20.0)
    g.halt(20.0, "depth")
    assert g.advance(50.0)[1] == 120.0 and g.depth_target() == 120.0 and g.rates() == (0.0, 0.0)
    with pytest.raises(ValueError, match="kind"):
        g.halt(60.0, "pitch")


# ---------------------------------------------------------------------------------------------
# The shaping table (config/shaping.yaml)


def test_shipped_shaping_table_loads_with_units_converted():
    path = default_shaping_path()
    assert os.path.isfile(path) and os.path.basename(path) == "shaping.yaml"
    tab = load_shaping_table()
    assert tab.speeds_kt == (5.0, 10.0, 30.0)
    s10 = tab.at(10.0)
    assert s10.turn_rate_rad_s == pytest.approx(0.6 * DEG, rel=1e-15)
    assert s10.turn_accel_rad_s2 == pytest.approx(0.06 * DEG, rel=1e-15)
    assert (s10.depth_rate_ft_s, s10.depth_accel_ft_s2) == (1.3, 0.03)
    assert tab.at(5.0).turn_rate_rad_s == pytest.approx(0.4 * DEG, rel=1e-15)
    assert (tab.rudder_preview_s, tab.sternplane_preview_s) == (50.0, 10.0)
    assert tab.error_limits == (pytest.approx(20 * DEG), 50.0)


@pytest.mark.parametrize(
    "text, words",
    [
        ("feedforward_preview_s: {rudder: 20}\n", "exactly"),
        ("feedforward_preview_s: {rudder: -1, sternplane: 1}\n", ">= 0"),
        ("feedforward_preview_s: {rudder: 700, sternplane: 1}\n", "[0, 600]"),
        ("error_limits: {heading_deg: 0, depth_ft: 50}\n", "error limits"),
        ("error_limits: {heading_deg: .nan, depth_ft: 50}\n", "finite"),
    ],
)
def test_bad_shaped_mode_settings_give_a_one_line_error(tmp_path, text, words):
    rows = (
        "rows:\n  - {speed_kt: 5, turn_rate_deg_s: 0.4, turn_accel_deg_s2: 0.01, depth_rate_ft_s: 0.7, "
        "depth_accel_ft_s2: 0.02}\n"
    )
    with pytest.raises(ValueError) as ei:
        _table(tmp_path, rows + text)
    msg = str(ei.value)
    assert words in msg and "\n" not in msg, msg


def _table(tmp_path, text):
    p = tmp_path / "shaping.yaml"
    p.write_text(text)
    return load_shaping_table(p)


ROWS = """rows:
  - {speed_kt: 10, turn_rate_deg_s: 1.0, turn_accel_deg_s2: 0.1, depth_rate_ft_s: 1.0, depth_accel_ft_s2: 0.1}
  - {speed_kt: 20, turn_rate_deg_s: 2.0, turn_accel_deg_s2: 0.3, depth_rate_ft_s: 3.0, depth_accel_ft_s2: 0.5}
"""


def test_shaping_table_interpolates_linearly_and_clamps(tmp_path):
    tab = _table(tmp_path, ROWS)
    mid = tab.at(15.0)
    assert mid.turn_rate_rad_s == pytest.approx(1.5 * DEG, rel=1e-12)
    assert mid.turn_accel_rad_s2 == pytest.approx(0.2 * DEG, rel=1e-12)
    assert (mid.depth_rate_ft_s, mid.depth_accel_ft_s2) == (pytest.approx(2.0), pytest.approx(0.3))
    assert tab.at(12.5).depth_rate_ft_s == pytest.approx(1.5)
    assert tab.at(2.0) == tab.at(10.0) and tab.at(40.0) == tab.at(20.0)
    assert tab.at(20.0).depth_rate_ft_s == 3.0
    with pytest.raises(ValueError, match="speed must be finite"):
        tab.at(math.nan)


@pytest.mark.parametrize(
    "text, words",
    [
        (ROWS.replace("turn_rate_deg_s: 2.0", "turn_rate_deg_s: -2.0"), ["rows[1].turn_rate_deg_s", "-2.0"]),
        (ROWS.replace("depth_accel_ft_s2: 0.1", "depth_accel_ft_s2: .nan"), ["rows[0].depth_accel_ft_s2", "nan"]),
        (ROWS.replace("depth_rate_ft_s: 3.0", "depth_rate_ft_s: fast"), ["rows[1].depth_rate_ft_s", "'fast'"]),
        (ROWS.replace("turn_accel_deg_s2: 0.3", "turn_accel_deg_s2: 0"), ["rows[1].turn_accel_deg_s2", "> 0"]),
        (ROWS.replace("turn_rate_deg_s: 1.0, ", ""), ["rows[0]", "missing", "turn_rate_deg_s"]),
        (ROWS.replace("turn_rate_deg_s: 1.0", "turn_rate_rad_s: 1.0"), ["unknown", "turn_rate_rad_s"]),
        (ROWS.replace("speed_kt: 20", "speed_kt: 10"), ["strictly increasing", "[10.0, 10.0]"]),
        ("rows: []\n", ["non-empty list"]),
        ("rows:\n  - 5\n", ["rows[0] must be a mapping"]),
        ("- 1\n- 2\n", ["expected a mapping"]),
        (ROWS + "colour: red\n", ["unknown key", "colour"]),
        ("rows: [ {speed_kt: 5\n", ["not valid YAML", "line"]),
        (ROWS.replace("speed_kt: 20", "speed_kt: 1" + "0" * 400), ["rows[1].speed_kt", "> 0"]),
        (ROWS.replace("speed_kt: 20", "speed_kt: true"), ["rows[1].speed_kt", "True"]),
    ],
)
def test_bad_shaping_files_give_a_one_line_value_error(tmp_path, text, words):
    with pytest.raises(ValueError) as exc:
        _table(tmp_path, text)
    msg = str(exc.value)
    assert "\n" not in msg and "shaping.yaml" in msg, msg
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def test_missing_shaping_file_gives_a_one_line_value_error(tmp_path):
    with pytest.raises(ValueError, match="cannot read it") as exc:
        load_shaping_table(tmp_path / "nope.yaml")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("field", ["turn_rate_rad_s", "turn_accel_rad_s2", "depth_rate_ft_s", "depth_accel_ft_s2"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x", None])
def test_shaping_limits_must_be_positive_and_finite(field, bad):
    kw = {"turn_rate_rad_s": 0.01, "turn_accel_rad_s2": 0.001, "depth_rate_ft_s": 1.0, "depth_accel_ft_s2": 0.03}
    kw[field] = bad
    with pytest.raises(ValueError) as exc:
        Shaping(**kw)
    assert field in str(exc.value) and "> 0" in str(exc.value) and repr(bad) in str(exc.value)
