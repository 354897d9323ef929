"""Order validation and the reference generator (issue 4 orders, issue 6 bad input and wrapping)."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sub_autopilot.orders import DepthOrder, Envelope, HeadingOrder, ReferenceGenerator, validate_order
from sub_sim.units import wrap_angle

DEG = math.pi / 180.0


@pytest.mark.parametrize("order, words", [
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
])
def test_bad_orders_are_rejected_with_a_reason_naming_the_value(order, words):
    reason = validate_order(order, Envelope())
    assert reason is not None, f"{order} accepted"
    for w in words:
        assert w in reason, f"{w!r} not in reason {reason!r}"


def test_valid_orders_pass():
    for o in (HeadingOrder(-7.0), HeadingOrder(0.1, ramp=True, rate_rad_s=0.005, frame_id=""),
              DepthOrder(0.0), DepthOrder(1000.0, ramp=True, rate_ft_s=0.5)):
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
    for k in range(12):                     # 12 orders of +120 deg: four full turns to starboard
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
    g.submit(DepthOrder(150.0, ramp=True, rate_ft_s=1.0, t=0.0))   # stamped in the past
    assert g.advance(60.0)[1] == pytest.approx(140.0)


def test_time_going_backwards_is_an_error():
    g = ReferenceGenerator(0.0, 100.0)
    g.advance(5.0)
    with pytest.raises(ValueError, match="backwards"):
        g.advance(4.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.booleans(), st.floats(1e-4, 1.0))
def test_property_heading_orders_go_the_short_way(h0, h1, ramp, rate):
    g = ReferenceGenerator(h0, 100.0)
    g.submit(HeadingOrder(h1, ramp=ramp, rate_rad_s=rate))
    change = g.heading_target() - h0
    assert -math.pi - 1e-9 < change <= math.pi + 1e-9, f"{h0} -> {h1}: change {change}"
    end, _ = g.advance(10 * math.pi / rate + 1.0)
    assert abs(wrap_angle(end - h1)) < 1e-9, (h0, h1, end)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 20), st.floats(-10, 10), st.one_of(st.none(), st.floats(1e-3, 2.0))),
                min_size=1, max_size=8))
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
