"""The action goal's progress (sub_autopilot/goal.py): time to go, settling, overshoot, excursion, the stop."""

from __future__ import annotations

import math

import pytest

from sub_autopilot.goal import GoalProgress, RampStop


def test_a_depth_ramp_counts_down_then_settles_after_its_window_and_reports_the_overshoot():
    g = GoalProgress(0.0, 0.0, 30.0, depth_m=40.0, depth_rate_m_s=0.5, settle_window_s=5.0)
    assert g.time_to_go(0.0, 30.0) == pytest.approx(20.0)
    t, settled = 0.0, False
    while t < 100.0 and not settled:
        ref = min(40.0, 30.0 + 0.5 * t)
        z = ref + (0.4 if 20.0 <= t < 22.0 else 0.0)  # 0.4 m beyond the target for 2 s
        settled = g.update(t, 0.0, ref, 0.0, z)
        t += 0.1
    out = g.outcome()
    assert out.settled and out.settle_time_s == pytest.approx(22.0, abs=0.11)  # band 0.3048 m (1 ft)
    assert out.depth_overshoot_m == pytest.approx(0.4) and out.heading_overshoot_rad == 0.0


def test_a_heading_only_goal_reports_the_depth_excursion_and_the_shortest_way():
    g = GoalProgress(0.0, math.radians(350.0), 30.0, heading_rad=math.radians(10.0), settle_window_s=1.0)
    for k in range(30):
        t = 0.1 * k
        g.update(t, math.radians(10.0), 30.0, math.radians(10.0) + (0.02 if k == 3 else 0.0), 30.0 + 0.01 * k)
    out = g.outcome()
    assert out.settled and out.heading_overshoot_rad == pytest.approx(0.02)  # beyond +20 deg, to starboard
    assert out.depth_excursion_m == pytest.approx(0.14)  # up to the settling (k = 14), then frozen


def test_a_ramp_is_brought_to_rest_with_bounded_deceleration_and_no_rate_step():
    s = RampStop(10.0, 30.0, -0.3, 0.05)
    assert s.rate_at(10.0) == pytest.approx(0.3)  # the same speed at first
    assert s.rest == pytest.approx(30.0 - 0.3**2 / 0.1)
    rates = [s.rate_at(10.0 + 0.1 * k) for k in range(80)]
    assert max(a - b for a, b in zip(rates, rates[1:])) <= 0.05 * 0.1 + 1e-12
    assert s.at(16.0) is None and s.at(15.9)[0] == pytest.approx(s.rest)
    with pytest.raises(ValueError):
        RampStop(0.0, 0.0, 1.0, 0.0)
