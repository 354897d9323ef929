"""Judging large orders (issue 10, items 3 and 6): heading direction, settling from the
reference, mean rates, pitch, depth rate, the deadline, and config/criteria/large_orders.yaml.

Runs are built here from hand-computable signals (like analysis_bagfactory.py does) or come
from the batch runner on short scenarios.  Targets quoted next to the checks: issue 10 item 3
(0.5 deg/s and 1 ft/s from 10 kt up, 0.3 deg/s and 0.5 ft/s at 5 kt; pitch +-15 deg;
overshoot 5 deg / 20 ft; end error 1 deg / 5 ft; within 10 % by change / rate + Table 3.2),
Milliken 1984 Table 3.2 (settle time 400/300/200/100 s at 5/10/20/30 kt) and Table 3.3.
"""

import math

import numpy as np
import pytest

from analysis_bagfactory import write_bag
from sub_autopilot.analysis import criteria as C
from sub_autopilot.analysis.bag import read_bag
from sub_autopilot.analysis.metrics import mean_rate_10_90, order_metrics, order_windows, run_metrics
from sub_autopilot.analysis.report import markdown_report, verdict
from sub_autopilot.analysis.run import OrderEvent, Run
from sub_sim.units import ft_to_m, kt_to_mps, wrap_angle

DT = 0.1
DEG = math.pi / 180.0


def make_run(t, psi_deg, z_ft, orders, speed_kt=20.0, heading_ref_deg=None, depth_ref_ft=None, pitch_deg=None):
    """A Run at constant speed; references (when given) recorded at ``t`` like the batch does."""
    n = t.size
    kw = {}
    if heading_ref_deg is not None or depth_ref_ft is not None:
        kw["commands_t"] = t.copy()
        kw["commands"] = np.zeros((n, 3))
        kw["heading_reference"] = np.radians(psi_deg if heading_ref_deg is None else heading_ref_deg)
        kw["depth_reference"] = ft_to_m(z_ft if depth_ref_ft is None else depth_ref_ft)
    if pitch_deg is not None:
        kw["pitch"] = np.radians(pitch_deg)
    return Run(
        t=t,
        heading=np.radians(psi_deg),
        depth=ft_to_m(z_ft),
        speed=np.full(n, kt_to_mps(speed_kt)),
        surfaces=np.zeros((n, 3)),
        orders=orders,
        meta={"speed_kt": float(speed_kt)},
        **kw,
    )


def times(t_end):
    return np.round(np.arange(0.0, t_end + DT / 2, DT), 9)


def large_orders():
    return C.load_criteria(C.criteria_path("large_orders.yaml"))


def by_id(results):
    out = {}
    for r in results:
        out.setdefault(r.id, []).append(r)
    return out


# --------------------------------------------------------------------------- 180 deg turns


def test_180_deg_turn_that_ends_on_its_heading_is_not_a_200_pct_error():
    # Issue 10: "180 deg turn at 20 kt (0.5 deg/s ramp) ... ends on the ordered heading, yet the
    # report says 199.8 % heading error".  The truth starts a hair to port of north (-0.01 deg:
    # the reference generator starts from the measured heading, not the truth); the order's
    # short way from the truth is then to port, but the reference went to starboard.
    t = times(900.0)
    ref = np.clip(0.5 * t, 0.0, 180.0)
    psi = np.clip(0.5 * (t - 20.0), 0.0, 180.0) - 0.01 * np.exp(-t / 50.0)
    run = make_run(
        t,
        psi,
        np.full(t.size, 200.0),
        [OrderEvent(0.0, "heading", math.pi, True, 0.5 * DEG), OrderEvent(0.0, "depth", ft_to_m(200.0))],
        heading_ref_deg=ref,
    )
    h = [o for o in order_metrics(run) if o["kind"] == "heading"][0]
    assert h["target"] == pytest.approx(180.0) and h["target_from"] == "reference"
    assert h["change"] == pytest.approx(180.01, abs=1e-6)
    assert h["error_pct_end"] < 0.01 and abs(h["error_end"]) < 1e-3, h
    assert h["overshoot"] == pytest.approx(0.0, abs=1e-9)
    res = by_id(C.check(run_metrics(run)))  # the thesis file
    assert [r.status for r in res["heading_error_end"]] == ["pass"]
    assert [r.status for r in res["heading_error_end_abs"]] == ["pass"]


@pytest.mark.parametrize("order_deg", [180.0, -180.0])
def test_180_deg_turn_to_port_is_judged_the_way_the_reference_went(order_deg):
    # From exactly north, an order of +-180 deg: wrap_angle's tie-break is +180 (starboard); a
    # shaped reference (or another tie-break) may go to port.  The record decides.
    t = times(800.0)
    ref = -np.clip(0.6 * t, 0.0, 180.0)
    psi = -np.clip(0.6 * (t - 15.0), 0.0, 180.0)
    run = make_run(
        t, psi, np.full(t.size, 200.0), [OrderEvent(0.0, "heading", math.radians(order_deg))], heading_ref_deg=ref
    )
    (h,) = order_metrics(run)
    assert h["target"] == pytest.approx(-180.0) and h["change"] == pytest.approx(-180.0)
    assert h["error_pct_end"] == pytest.approx(0.0, abs=1e-9)
    assert h["settle_s"] == pytest.approx(15.0 + 162.0 / 0.6, abs=0.02)  # 90 % at 162 deg


def test_wrapped_180_deg_step_in_a_bag_goes_the_way_the_truth_went(tmp_path):
    # The controller status carries the wrapped reference: a 180 deg step to port is recorded as
    # a jump to +pi, which no unwrapping can tell from a step to starboard.  In the middle of a
    # run (order at 50 s) the truth then decides; at the first sample (order at 0 s) the
    # reference's branch is the one nearest the truth over the record.
    t = times(350.0)
    for t0 in (50.0, 0.0):
        psi = np.radians(-180.0 * (1.0 - np.exp(-np.clip(t - t0, 0.0, None) / 30.0)))
        refs = np.column_stack([np.where(t >= t0, math.pi, 0.0), np.full(t.size, ft_to_m(100.0))])
        p = write_bag(
            tmp_path / f"port180_{t0:g}.mcap",
            t,
            psi,
            np.full(t.size, ft_to_m(100.0)),
            np.full(t.size, kt_to_mps(20.0)),
            np.zeros((t.size, 3)),
            [dict(t=t0, kind="heading", value=math.pi)],
            references=refs,
            meta={"scenario": "x", "speed_kt": 20.0},
        )
        run = read_bag(p)
        (h,) = order_metrics(run)
        assert h["target_from"] == ("truth" if t0 else "reference"), t0
        assert h["target"] == pytest.approx(-180.0), t0
        assert h["settle_s"] == pytest.approx(30 * math.log(10), abs=0.02)
        assert abs(h["error_end"]) < 0.01


@pytest.mark.parametrize("psi_end, want", [(180.0, 180.0), (-180.0, -180.0)])
def test_exact_half_turn_without_reference_goes_the_way_the_truth_went(psi_end, want):
    t = times(300.0)
    psi = psi_end * (1.0 - np.exp(-t / 30.0))
    run = make_run(t, psi, np.full(t.size, 100.0), [OrderEvent(0.0, "heading", math.pi)])
    (h,) = order_metrics(run)
    assert h["target_from"] == "truth" and h["target"] == pytest.approx(want)
    assert h["error_pct_end"] < 0.01


def test_exact_half_turn_that_never_moved_uses_wrap_angles_tie_break():
    # No reference and no motion (a dead controller): the order's short way, wrap_angle's
    # (-pi, pi] tie-break: +180 deg.  A wrap to [-pi, pi) would say -180.
    t = times(100.0)
    run = make_run(t, np.zeros(t.size), np.full(t.size, 100.0), [OrderEvent(0.0, "heading", -math.pi)])
    (h,) = order_metrics(run)
    assert h["target_from"] == "order" and h["change"] == pytest.approx(180.0)
    assert h["error_pct_end"] == pytest.approx(100.0)


@pytest.mark.parametrize(
    "psi0, order, change",
    [
        (170.0, -170.0, 20.0),  # crossing south to starboard: ends at 190, not -170 or 234
        (-170.0, 170.0, -20.0),  # and to port
        (350.0, 10.0, 20.0),  # through north
        (10.0, 350.0, -20.0),
        (179.0, -179.0, 2.0),  # across exactly +-180
        (0.0, 178.0, 178.0),  # outside the 1 deg tie tolerance: the short way
        (0.0, -178.0, -178.0),
    ],
)
def test_heading_change_across_180_without_and_with_recorded_reference(psi0, order, change):
    t = times(300.0)
    psi = psi0 + change * (1.0 - np.exp(-t / 20.0))
    orders = [OrderEvent(0.0, "heading", math.radians(order))]
    for ref in (None, psi0 + change * np.clip(t / 10.0, 0.0, 1.0)):
        run = make_run(t, psi, np.full(t.size, 100.0), orders, heading_ref_deg=ref)
        (h,) = order_metrics(run)
        assert h["target"] == pytest.approx(psi0 + change), (ref is None, h["target"])
        assert h["change"] == pytest.approx(change)
        assert h["target_from"] == ("order" if ref is None else "reference")
        assert h["settle_s"] == pytest.approx(20 * math.log(10), abs=0.02)


def test_wrapped_reference_in_a_bag_crossing_south_ends_at_190_deg(tmp_path):
    # 170 -> 190 deg as a 0.2 deg/s ramp; the status topic carries the wrapped reference
    # (170 ... 180, -180 ... -170), the state the unwrapped heading.
    t = times(300.0)
    ref = np.radians(170.0 + np.clip(0.2 * t, 0.0, 20.0))
    psi = np.radians(170.0 + np.clip(0.2 * (t - 10.0), 0.0, 20.0))
    refs = np.column_stack([wrap_angle(ref), np.full(t.size, ft_to_m(100.0))])
    p = write_bag(
        tmp_path / "south.mcap",
        t,
        psi,
        np.full(t.size, ft_to_m(100.0)),
        np.full(t.size, kt_to_mps(20.0)),
        np.zeros((t.size, 3)),
        [dict(t=0.0, kind="heading", value=math.radians(-170.0), ramp=True, rate=math.radians(0.2))],
        references=refs,
        meta={"scenario": "x", "speed_kt": 20.0},
    )
    (h,) = order_metrics(read_bag(p))
    assert h["target_from"] == "reference"
    assert h["target"] == pytest.approx(190.0) and h["change"] == pytest.approx(20.0)
    # Within max(0.05 deg, 0.1 % of 20 deg) of 190 from 99.75 s: the sample at 99.8 s.
    assert h["reference_time_s"] == pytest.approx(99.8, abs=1e-6)
    assert h["settle_s"] == pytest.approx(10.0 + 18.0 / 0.2, abs=0.02)  # 90 % = 18 deg
    assert abs(h["error_end"]) < 1e-9


def test_zigzag_targets_follow_the_reference_about_the_base_heading():
    # +20 / -20 deg about 0 every 90 s (issue 10's zig-zag, 2 cycles), reference shaped at
    # 1 deg/s, truth 5 s behind it.
    t = times(360.0)
    ref = np.zeros(t.size)
    orders = []
    for i in range(4):
        t0, tgt = 90.0 * i, (20.0 if i % 2 == 0 else -20.0)
        orders.append(OrderEvent(t0, "heading", math.radians(tgt % 360.0)))
        prev = 0.0 if i == 0 else -tgt
        m = t >= t0
        ref[m] = prev + np.clip(t[m] - t0, 0.0, abs(tgt - prev)) * math.copysign(1.0, tgt - prev)
    psi = np.interp(t - 5.0, t, ref)
    run = make_run(t, psi, np.full(t.size, 100.0), orders, heading_ref_deg=ref)
    hs = order_metrics(run)
    assert [round(h["target"], 6) for h in hs] == [20.0, -20.0, 20.0, -20.0]
    assert all(h["target_from"] == "reference" for h in hs)
    assert [round(h["reference_time_s"], 6) for h in hs] == [20.0, 40.0, 40.0, 40.0]


def test_order_given_mid_turn_is_judged_from_where_the_reference_turned():
    # A -170 deg turn; at 100 s, with the reference at -50 deg, a new order for 100 deg.  From
    # the reference in force that is +150 deg (starboard, what a generator does); from the
    # previous target (-170) it would be -90 deg (port, to -260).  The run ends with the
    # reference 1 deg short of 100 deg.
    t = times(398.0)
    ref = np.where(t < 100.0, -0.5 * t, -50.0 + 0.5 * (t - 100.0))
    psi = np.interp(t - 10.0, t, ref)
    orders = [OrderEvent(0.0, "heading", math.radians(-170.0)), OrderEvent(100.0, "heading", math.radians(100.0))]
    hs = order_metrics(make_run(t, psi, np.full(t.size, 100.0), orders, heading_ref_deg=ref))
    assert hs[1]["target_from"] == "reference" and hs[1]["target"] == pytest.approx(100.0)
    assert hs[1]["change"] == pytest.approx(100.0 + 45.0)
    assert hs[1]["reference_time_s"] is None  # cut 1 deg short
    # The previous order's target also follows its reference: -170 (not reached: cut at -50).
    assert hs[0]["target"] == pytest.approx(-170.0)


# --------------------------------------------------------------------------- settling


def test_settling_of_a_shaped_step_counts_from_the_reference_reaching_the_target():
    # A 90 deg step shaped into a 0.5 deg/s reference (at the target at 180 s); truth 30 s behind.
    t = times(600.0)
    ref = np.clip(0.5 * t, 0.0, 90.0)
    psi = np.clip(0.5 * (t - 30.0), 0.0, 90.0)
    orders = [OrderEvent(0.0, "heading", math.radians(90.0))]
    (h,) = order_metrics(make_run(t, psi, np.full(t.size, 100.0), orders, heading_ref_deg=ref))
    assert h["shape"] == "step" and h["reference_from"] == "recorded"
    # Within max(0.05, 0.1 % of 90) = 0.09 deg of 90 from 0.5 t >= 89.91: t = 179.82 s.
    assert h["reference_time_s"] == pytest.approx(179.9, abs=DT)
    assert h["settle_s"] == pytest.approx(192.0, abs=0.02)  # 0.5 (t - 30) = 81 deg
    assert h["settle_after_reference_s"] == pytest.approx(192.0 - h["reference_time_s"])
    # Without a recorded reference the step's reference is at the target at once.
    (h0,) = order_metrics(make_run(t, psi, np.full(t.size, 100.0), orders))
    assert h0["reference_from"] == "order" and h0["reference_time_s"] == 0.0
    assert h0["settle_after_reference_s"] == pytest.approx(h0["settle_s"])


def test_ramp_without_recorded_reference_reaches_the_target_at_the_ramp_end():
    t = times(300.0)
    z = 100.0 + np.clip(0.5 * (t - 10.0), 0.0, 50.0)
    run = make_run(t, np.zeros(t.size), z, [OrderEvent(0.0, "depth", ft_to_m(150.0), True, ft_to_m(0.5))])
    (d,) = order_metrics(run)
    assert d["reference_time_s"] == pytest.approx(100.0)
    assert d["settle_s"] == pytest.approx(100.0, abs=0.02)  # 0.5 (t - 10) = 45 ft
    assert d["settle_after_reference_s"] == pytest.approx(0.0, abs=0.02)
    assert d["settle_after_ramp_s"] == pytest.approx(0.0, abs=0.02)


def test_reference_cut_short_by_the_next_order_never_reaches_the_target():
    t = times(300.0)
    ref = np.where(t < 100.0, np.clip(0.5 * t, 0.0, 90.0), 50.0)
    orders = [OrderEvent(0.0, "heading", math.radians(90.0)), OrderEvent(100.0, "heading", math.radians(50.0))]
    hs = order_metrics(make_run(t, ref, np.full(t.size, 100.0), orders, heading_ref_deg=ref))
    assert hs[0]["target"] == pytest.approx(90.0) and hs[0]["reference_time_s"] is None
    assert hs[0]["settle_after_reference_s"] is None
    # The second order finds the truth on its target already: no percentages, no division by 0.
    assert hs[1]["reference_time_s"] == 0.0 and hs[1]["change"] == pytest.approx(0.0)
    assert hs[1]["shape"] == "step" and hs[1]["overshoot_pct"] is None


@pytest.mark.parametrize(
    "kind, change, speed, want",
    [
        ("heading", 90.0, 20.0, 90.0 / 0.5 + 200.0),  # 0.5 deg/s from 10 kt up, Table 3.2 200 s
        ("heading", 90.0, 7.5, 90.0 / 0.4 + 350.0),  # 0.3 -> 0.5 deg/s linear 5 -> 10 kt
        ("heading", 180.0, 5.0, 180.0 / 0.3 + 400.0),
        ("depth", 300.0, 10.0, 300.0 / 1.0 + 300.0),  # 1 ft/s, 300 s
        ("depth", 300.0, 30.0, 300.0 / 1.0 + 100.0),
        ("depth", 200.0, 5.0, 200.0 / 0.5 + 400.0),
    ],
)
def test_settle_deadline_is_change_over_minimum_rate_plus_table_3_2(kind, change, speed, want):
    t = times(2000.0)
    y = change * (1.0 - np.exp(-t / 40.0))
    if kind == "heading":
        run = make_run(t, y, np.full(t.size, 100.0), [OrderEvent(0.0, "heading", math.radians(change))], speed_kt=speed)
    else:
        run = make_run(
            t, np.zeros(t.size), 100.0 + y, [OrderEvent(0.0, "depth", ft_to_m(100.0 + change))], speed_kt=speed
        )
    (o,) = order_metrics(run)
    assert o["settle_deadline_s"] == pytest.approx(want)
    assert o["settle_margin_s"] == pytest.approx(want - 40.0 * math.log(10), abs=0.02)


def test_a_ramp_slower_than_the_minimum_rate_gets_its_own_time():
    t = times(900.0)
    psi = np.clip(0.3 * (t - 10.0), 0.0, 90.0)
    run = make_run(
        t, psi, np.full(t.size, 100.0), [OrderEvent(0.0, "heading", math.radians(90.0), True, math.radians(0.3))]
    )
    (h,) = order_metrics(run)
    assert h["deadline_rate"] == pytest.approx(0.3)
    assert h["settle_deadline_s"] == pytest.approx(90.0 / 0.3 + 200.0)


def test_deadline_criterion_fails_a_change_too_slow_and_one_never_settled():
    crit = large_orders()
    # 300 ft at 10 kt: deadline 600 s.  tau 300 s settles at 691 s: 91 s late.
    t = times(1500.0)
    z = 100.0 + 300.0 * (1.0 - np.exp(-t / 300.0))
    run = make_run(
        t, np.zeros(t.size), z, [OrderEvent(0.0, "depth", ft_to_m(400.0))], speed_kt=10.0, pitch_deg=np.zeros(t.size)
    )
    (r,) = by_id(C.check(run_metrics(run), crit))["depth_settle_deadline"]
    assert r.status == "fail" and r.value == pytest.approx(600.0 - 300.0 * math.log(10), abs=0.05)
    # Cut at 500 s: not within 10 % by the end of the window: a failure, not a skip.
    short = make_run(t[:5001], np.zeros(5001), z[:5001], run.orders, speed_kt=10.0, pitch_deg=np.zeros(5001))
    (r,) = by_id(C.check(run_metrics(short), crit))["depth_settle_deadline"]
    assert r.status == "fail" and r.value is None and "10 %" in r.note


# --------------------------------------------------------------------------- mean rate


def test_mean_rate_10_90_of_a_first_order_response():
    # y = c (1 - exp(-t/tau)): t10 = tau ln(10/9), t90 = tau ln 10, so the mean rate over
    # 10-90 % is 0.8 c / (tau ln 9).
    t = times(900.0)
    for c, tau in ((180.0, 60.0), (-300.0, 150.0)):
        got = mean_rate_10_90(t, c * (1.0 - np.exp(-t / tau)), 0.0, c)
        assert got == pytest.approx(0.8 * abs(c) / (tau * math.log(9)), rel=1e-5), (c, tau)


def test_mean_rate_of_a_constant_rate_turn_and_dive_and_its_criteria():
    crit = large_orders()
    t = times(600.0)
    psi = np.clip(0.45 * (t - 5.0), 0.0, 120.0)  # 0.45 deg/s turn
    z = 100.0 + np.clip(1.2 * (t - 5.0), 0.0, 200.0)  # 1.2 ft/s, later in its own window
    for speed, want_turn in ((20.0, "fail"), (7.5, "pass"), (5.0, "pass")):
        run = make_run(
            t,
            psi,
            np.full(t.size, 100.0),
            [OrderEvent(0.0, "heading", math.radians(120.0))],
            speed_kt=speed,
            pitch_deg=np.zeros(t.size),
        )
        (h,) = order_metrics(run)
        assert h["mean_rate_10_90"] == pytest.approx(0.45, rel=1e-6)
        (r,) = by_id(C.check(run_metrics(run), crit))["turn_mean_rate"]
        assert r.status == want_turn, (speed, r)  # limit 0.5 / 0.4 / 0.3 deg/s
    run = make_run(
        t, np.zeros(t.size), z, [OrderEvent(0.0, "depth", ft_to_m(300.0))], speed_kt=10.0, pitch_deg=np.zeros(t.size)
    )
    m = run_metrics(run)
    assert m["orders"][0]["mean_rate_10_90"] == pytest.approx(1.2, rel=1e-6)
    assert m["depth_mean_rate_ft_s"] == pytest.approx(1.2, rel=1e-6)
    assert m["max_depth_rate_ft_s"] == pytest.approx(1.2, rel=1e-6)
    (r,) = by_id(C.check(m, crit))["depth_change_mean_rate"]
    assert r.status == "pass" and "1" in r.limit


def test_a_change_that_never_reaches_90_pct_fails_the_rate_criterion():
    t = times(300.0)
    psi = np.clip(0.5 * t, 0.0, 80.0)  # stops at 80 of 90 deg
    run = make_run(
        t, psi, np.full(t.size, 100.0), [OrderEvent(0.0, "heading", math.radians(90.0))], pitch_deg=np.zeros(t.size)
    )
    m = run_metrics(run)
    assert m["orders"][0]["mean_rate_10_90"] is None and m["heading_mean_rate_deg_s"] is None
    (r,) = by_id(C.check(m, large_orders()))["turn_mean_rate"]
    assert r.status == "fail" and "90 %" in r.note


# --------------------------------------------------------------------------- pitch, depth rate


def test_pitch_metrics_per_order_and_run_and_the_15_deg_limit():
    t = times(400.0)
    z = 100.0 + np.clip(t - 10.0, 0.0, 300.0)
    pitch = np.where((t > 100.0) & (t < 200.0), -16.0, -5.0)  # bow down 16 deg for 100 s
    pitch[t >= 250.0] = 2.0
    orders = [OrderEvent(0.0, "depth", ft_to_m(400.0)), OrderEvent(250.0, "depth", ft_to_m(400.0))]  # then a hold
    run = make_run(t, np.zeros(t.size), z, orders, pitch_deg=pitch)
    m = run_metrics(run)
    assert m["max_pitch_deg"] == pytest.approx(16.0)
    assert [o["max_pitch_deg"] for o in m["orders"]] == pytest.approx([16.0, 2.0])
    (r,) = by_id(C.check(m, large_orders()))["pitch_limit"]
    assert r.status == "fail" and r.value == pytest.approx(16.0)
    ok = make_run(t, np.zeros(t.size), z, orders, pitch_deg=np.clip(pitch, -14.0, 14.0))
    (r,) = by_id(C.check(run_metrics(ok), large_orders()))["pitch_limit"]
    assert r.status == "pass"


def test_no_pitch_record_is_undecided_and_counts_as_a_failure():
    t = times(100.0)
    run = make_run(t, np.zeros(t.size), np.full(t.size, 100.0), [OrderEvent(0.0, "depth", ft_to_m(100.0))])
    m = run_metrics(run)
    assert m["max_pitch_deg"] is None and m["orders"][0]["max_pitch_deg"] is None
    res = C.check(m, large_orders())
    (r,) = by_id(res)["pitch_limit"]
    assert r.status == "fail" and "undecided" in r.note and "pitch" in r.note
    assert verdict(res) == "FAIL"


def test_a_speed_table_limit_without_a_speed_is_undecided_not_a_pass():
    t = times(400.0)
    psi = np.clip(0.6 * t, 0.0, 90.0)
    run = Run(
        t=t,
        heading=np.radians(psi),
        depth=np.full(t.size, ft_to_m(100.0)),
        speed=np.zeros(0),
        surfaces=np.zeros((t.size, 3)),
        pitch=np.zeros(t.size),
        orders=[OrderEvent(0.0, "heading", math.radians(90.0))],
    )
    m = run_metrics(run)
    assert m["speed_kt"] is None and m["orders"][0]["settle_deadline_s"] is None
    res = by_id(C.check(m, large_orders()))
    (r,) = res["turn_mean_rate"]  # if_missing: fail
    assert r.status == "fail" and r.note.startswith("undecided") and r.value == pytest.approx(0.6)
    (r,) = res["turn_depth_excursion"]  # if_missing: skip (does not apply)
    assert r.status == "skip"


def test_pitch_is_read_from_the_bag_state_and_absent_without_it(tmp_path):
    t = times(60.0)
    theta = np.radians(-3.0 * np.sin(t / 10.0))
    args = (
        t,
        np.zeros(t.size),
        np.full(t.size, ft_to_m(100.0)),
        np.full(t.size, 10.0),
        np.zeros((t.size, 3)),
        [dict(t=0.0, kind="depth", value=ft_to_m(100.0))],
    )
    run = read_bag(write_bag(tmp_path / "p.mcap", *args, pitch=theta, meta={"speed_kt": 20.0}))
    assert np.allclose(run.pitch, theta, atol=1e-15)
    assert run_metrics(run)["max_pitch_deg"] == pytest.approx(3.0, abs=1e-3)
    meas = read_bag(
        write_bag(
            tmp_path / "m.mcap",
            *args,
            pitch=theta,
            meta={"speed_kt": 20.0},
            topics={"/sub/measurement", "/sub/surfaces/actual", "/sub/orders/depth"},
        )
    )
    assert meas.pitch.size == 0 and run_metrics(meas)["max_pitch_deg"] is None


def test_batch_run_records_the_plants_pitch():
    from sub_autopilot.sil.batch import make_plant, run as batch_run
    from sub_autopilot.sil.scenarios import Scenario, load_scenario

    sc = load_scenario("dive")
    sc = Scenario(**{**sc.__dict__, "duration_s": 60.0})
    r = batch_run(sc, speed_kt=10.0)
    assert r.pitch.shape == r.t.shape
    assert r.pitch[0] == pytest.approx(make_plant("nonlinear", 10.0).trim(10.0).x[7], abs=1e-12)
    # Diving at 0.5 ft/s: the bow goes down (theta < 0, bow up positive).
    assert np.min(r.pitch) < -0.1 * DEG
    m = run_metrics(r)
    assert m["max_pitch_deg"] == pytest.approx(np.max(np.abs(np.degrees(r.pitch))))
    assert 0.0 < m["max_depth_rate_ft_s"] < 2.0


# --------------------------------------------------------------------------- combined and report


def test_combined_turn_and_depth_change_is_judged_on_its_own_figures():
    # 120 deg and 200 ft together (issue 10 "further cases"): no cross-coupling figure applies
    # (skip), but end error, overshoot and the deadline are judged.  Heading overshoots 6 deg.
    crit = large_orders()
    t = times(900.0)
    psi = 120.0 * (1.0 - np.exp(-t / 40.0)) + 6.0 * np.sin(np.pi * np.clip((t - 100) / 200, 0, 1))
    z = 100.0 + 200.0 * (1.0 - np.exp(-t / 50.0))
    run = make_run(
        t,
        psi,
        z,
        [OrderEvent(0.0, "heading", math.radians(120.0)), OrderEvent(0.0, "depth", ft_to_m(300.0))],
        speed_kt=15.0,
        pitch_deg=np.full(t.size, -4.0),
    )
    m = run_metrics(run)
    h, d = m["orders"]
    assert h["depth_excursion_ft"] is None and d["heading_deviation_deg"] is None
    res = by_id(C.check(m, crit))
    st = {k: [r.status for r in v] for k, v in res.items()}
    assert st["turn_depth_excursion"] == ["skip"] and st["depth_change_heading_deviation"] == ["skip"]
    assert st["heading_overshoot"] == ["fail"] and h["overshoot"] > 5.0
    assert st["depth_overshoot"] == ["pass"] and st["heading_error_end_abs"] == ["pass"]
    assert st["depth_error_end_abs"] == ["pass"]
    assert st["heading_settle_deadline"] == ["pass"] and st["depth_settle_deadline"] == ["pass"]
    assert st["pitch_limit"] == ["pass"]
    assert verdict(C.check(m, crit)) == "FAIL"


def test_turn_with_depth_held_judges_the_depth_excursion_against_table_3_3():
    # 90 deg step at 30 kt with "keep 200 ft": the 151 ft sink fails Table 3.3 (20 ft).
    crit = large_orders()
    t = times(700.0)
    psi = 90.0 * (1.0 - np.exp(-t / 40.0))
    z = 200.0 + 151.0 * np.sin(np.pi * np.clip(t / 600.0, 0.0, 1.0))
    run = make_run(
        t,
        psi,
        z,
        [OrderEvent(0.0, "depth", ft_to_m(200.0)), OrderEvent(0.0, "heading", math.radians(90.0))],
        speed_kt=30.0,
        pitch_deg=np.zeros(t.size),
    )
    res = by_id(C.check(run_metrics(run), crit))
    (r,) = res["turn_depth_excursion"]
    assert r.status == "fail" and r.value == pytest.approx(151.0, abs=0.01) and "20" in r.limit
    (r,) = res["held_depth_excursion"]
    assert r.status == "fail"


def test_report_prints_the_new_figures():
    t = times(600.0)
    ref = np.clip(0.5 * t, 0.0, 180.0)
    psi = np.clip(0.5 * (t - 20.0), 0.0, 180.0)
    run = make_run(
        t,
        psi,
        np.full(t.size, 100.0),
        [OrderEvent(0.0, "heading", math.pi)],
        heading_ref_deg=ref,
        pitch_deg=np.full(t.size, 1.5),
    )
    m = run_metrics(run)
    text = markdown_report(run, m, C.check(m, large_orders()), "large_orders.yaml")
    for col in (
        "mean rate 10-90 (/s)",
        "settle after ref. (s)",
        "deadline (s)",
        "margin (s)",
        "max pitch (deg)",
        "max depth rate (ft/s)",
        "direction from",
    ):
        assert col in text, col
    assert "| max_pitch_deg | 1.500 |" in text
    assert "| heading_mean_rate_deg_s | 0.500 |" in text
    assert "| 1 | heading | 180.00 | reference | 0.00 | 0.50 |" in text


# --------------------------------------------------------------------------- the criteria file


def test_large_orders_file_includes_the_thesis_tables_instead_of_copying_them():
    crit = large_orders()
    thesis = C.load_criteria()
    for name in ("settle_time_s", "depth_excursion_ft"):
        assert crit.tables[name] == thesis.tables[name]
    assert "settle_time_s" not in (C.yaml.safe_load(open(crit.path)).get("tables") or {})
    assert crit.tables["min_turn_rate_deg_s"](7.5) == pytest.approx(0.4)
    assert crit.tables["min_depth_rate_ft_s"](30.0) == pytest.approx(1.0)
    assert C.large_order_min_rate("heading", 5.0) == pytest.approx(0.3)
    assert C.large_order_min_rate("depth", 12.0) == pytest.approx(1.0)
    for cr in crit.criteria:
        assert cr.source.startswith(("issue 10", "extension")), cr.id


def test_include_tables_errors(tmp_path):
    hdr = "format: sub_autopilot.criteria/1\n"
    one = "criteria:\n  - {id: x, metric: settle_s, order: {kind: heading}, max: {table: settle_time_s}}\n"
    (tmp_path / "thesis.yaml").write_text(open(C.default_criteria_path()).read())
    ok = tmp_path / "ok.yaml"
    ok.write_text(hdr + "include_tables: thesis.yaml\n" + one)
    assert C.load_criteria(ok).tables["settle_time_s"](20.0) == 200.0
    dup = tmp_path / "dup.yaml"
    dup.write_text(
        hdr + "include_tables: [thesis.yaml]\ntables:\n  settle_time_s: "
        "{interpolation: linear, speed_kt: [5], value: [1]}\n" + one
    )
    with pytest.raises(C.CriteriaError, match="'settle_time_s' is also defined in an included"):
        C.load_criteria(dup)
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(hdr + "include_tables: [b.yaml]\n" + one)
    b.write_text(hdr + "include_tables: [a.yaml]\n")
    with pytest.raises(C.CriteriaError, match="includes itself"):
        C.load_criteria(a)
    gone = tmp_path / "gone.yaml"
    gone.write_text(hdr + "include_tables: [nope.yaml]\n" + one)
    with pytest.raises(C.CriteriaError, match="cannot read criteria file .*nope.yaml"):
        C.load_criteria(gone)
    bad = tmp_path / "bad.yaml"
    bad.write_text(hdr + "include_tables: {x: 1}\n" + one)
    with pytest.raises(C.CriteriaError, match="include_tables must be"):
        C.load_criteria(bad)


def test_order_selector_list_matches_any_of_its_values():
    t = times(300.0)
    z = 100.0 + np.clip(0.5 * t, 0.0, 50.0)
    orders = [OrderEvent(0.0, "heading", 0.0), OrderEvent(0.0, "depth", ft_to_m(150.0), True, ft_to_m(0.5))]
    m = run_metrics(make_run(t, np.zeros(t.size), z, orders, pitch_deg=np.zeros(t.size)))
    res = by_id(C.check(m, large_orders()))
    assert [r.kind for r in res["depth_overshoot"]] == ["depth"]  # the ramp
    assert [r.status for r in res["heading_overshoot"]] == ["skip"]  # a hold: no match
    assert res["heading_overshoot"][0].note == "no matching order"
    assert [r.status for r in res["held_heading_deviation"]] == ["pass"]


@pytest.mark.parametrize("scenario", ["step", "wrap_turn"])
def test_thesis_cases_in_the_batch_are_judged_as_before_by_the_thesis_file(scenario):
    # The thesis's small orders (10 deg / 30 ft steps; 350 -> 10 deg across north as a ramp):
    # the direction from the recorded reference is the order's short way, so every thesis
    # criterion gives what the order-only judgement (the previous analysis) gives -- in the
    # thesis order mode, where the reference reaches the target when the order does (a shaped
    # order's settling counts from when its reference gets there).
    import dataclasses
    from sub_autopilot.sil.batch import run as batch_run

    r = batch_run(scenario, speed_kt=20.0, order_mode="thesis")
    m = run_metrics(r)
    heading = [o for o in m["orders"] if o["kind"] == "heading" and o["shape"] != "hold"]
    assert [o["target_from"] for o in heading] == ["reference"]
    assert [x["reference_from"] for x in order_windows(r)] == ["recorded"] * len(r.orders)
    bare = dataclasses.replace(r, heading_reference=np.zeros(0), depth_reference=np.zeros(0))
    m0 = run_metrics(bare)
    assert [o["target"] for o in m["orders"]] == pytest.approx([o["target"] for o in m0["orders"]])
    got = [(x.id, x.order_index, x.status, x.value) for x in C.check(m)]
    want = [(x.id, x.order_index, x.status, x.value) for x in C.check(m0)]
    assert got == want
