"""Metrics and criteria on hand-computable signals (no ROS, no bag).

Thesis values quoted next to the checks: Milliken 1984, Table 3.2 (settle times
30 kt 100 s, 20 kt 200 s, 10 kt 300 s, 5 kt 400 s; 7 kt 360 s and 15 kt 250 s
in sections 5.5.1 / 5.2.2), Table 3.3 (depth excursion <10 kt 10 ft, 10-20 kt
15 ft, >20 kt 20 ft), section 3.3 (3 deg, 3 %, 20 ft / 5 deg).
"""

import math

import numpy as np
import pytest

from sub_autopilot.analysis import criteria as C
from sub_autopilot.analysis.metrics import (
    RUN_METRIC_KEYS,
    SurfaceLimits,
    order_metrics,
    overshoot,
    run_metrics,
    settling_time,
    surface_metrics,
)
from sub_autopilot.analysis.run import OrderEvent, Run
from sub_sim.units import ft_to_m, kt_to_mps

DT = 0.1


def make_run(t, psi_deg, z_ft, orders, speed_kt=20.0, surfaces_deg=None, meta=True):
    n = t.size
    s = np.zeros((n, 3)) if surfaces_deg is None else np.radians(surfaces_deg)
    sp = np.full(n, kt_to_mps(speed_kt)) if np.ndim(speed_kt) == 0 else kt_to_mps(speed_kt)
    m = {"speed_kt": float(speed_kt)} if (meta and np.ndim(speed_kt) == 0) else {}
    return Run(t=t, heading=np.radians(psi_deg), depth=ft_to_m(z_ft), speed=sp, surfaces=s, orders=orders, meta=m)


def steps(t, tau_h, tau_z, dpsi=10.0, dz=30.0, z0=100.0):
    psi = dpsi * (1 - np.exp(-t / tau_h))
    z = z0 + dz * (1 - np.exp(-t / tau_z))
    orders = [OrderEvent(0.0, "heading", math.radians(dpsi)), OrderEvent(0.0, "depth", ft_to_m(z0 + dz))]
    return psi, z, orders


def test_first_order_step_settles_at_tau_ln10():
    t = np.arange(0, 300 + DT / 2, DT)
    psi, z, orders = steps(t, 30.0, 40.0)
    m = run_metrics(make_run(t, psi, z, orders))
    for key, tau in (("heading_settle_s", 30.0), ("depth_settle_s", 40.0)):
        want = tau * math.log(10)
        assert m[key] == pytest.approx(want, abs=0.02), f"{key}: {m[key]} s, tau ln 10 = {want} s"
    # Errors at the spec time (Table 3.2: 200 s at 20 kt) and at the end (300 s): 100 exp(-t/tau) %.
    assert m["spec_time_s"] == 200.0
    assert m["heading_error_pct_spec"] == pytest.approx(100 * math.exp(-200 / 30), rel=1e-6)
    assert m["depth_error_pct_end"] == pytest.approx(100 * math.exp(-300 / 40), rel=1e-6)
    assert m["heading_overshoot_deg"] == 0.0 and m["depth_overshoot_ft"] == 0.0
    # IAE of a first-order step: dpsi * tau * (1 - exp(-T/tau)) deg s (trapezoid error ~dt^2).
    assert m["heading_iae_deg_s"] == pytest.approx(10 * 30 * (1 - math.exp(-10)), rel=1e-4)
    # Simultaneous orders: no "depth excursion during a course change" is defined.
    assert m["max_depth_excursion_ft"] is None and m["max_heading_deviation_deg"] is None
    assert set(RUN_METRIC_KEYS) <= set(m)


def test_settling_time_is_none_when_still_outside_band_at_end():
    t = np.arange(0, 100 + DT / 2, DT)
    y = 1 - np.exp(-t / 60.0)  # needs 138 s to settle
    assert settling_time(t, y, 1.0, 1.0) is None


def test_settling_time_counts_the_last_exit_from_the_band():
    # In the band at 10 s, leaves it at 20-30 s, back in for good at 30 s.
    t = np.arange(0, 60 + DT / 2, DT)
    y = np.where(t < 10, t / 10, 1.0)
    y = np.where((t >= 20) & (t < 30), 0.8, y)
    st = settling_time(t, y, 1.0, 1.0)
    assert st == pytest.approx(30.0, abs=DT), st


def test_second_order_overshoot_matches_exp_formula():
    zeta, wn = 0.3, 0.1
    t = np.arange(0, 400, DT)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    want = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    got = overshoot(30 * y, 30.0, 30.0) / 30.0
    assert got == pytest.approx(want, rel=1e-3), f"overshoot {got}, formula {want}"


def test_ramp_turn_settle_after_ramp_and_depth_excursion():
    # 30 deg ramp over 100 s (0.3 deg/s), response = the ramp delayed 20 s; a 3 ft depth bump.
    t = np.arange(0, 300 + DT / 2, DT)
    ref = np.clip(0.3 * t, 0, 30)
    psi = np.clip(0.3 * (t - 20), 0, 30)
    z = 200 + 3.0 * np.sin(np.pi * np.clip(t, 0, 150) / 150)
    run = make_run(t, psi, z, [OrderEvent(0.0, "heading", math.radians(30), True, math.radians(0.3))], speed_kt=15.0)
    (o,) = order_metrics(run)
    # within 10% (3 deg) when 0.3 (t - 20) = 27 -> t = 110 s, i.e. 10 s after the ramp ends.
    assert o["settle_s"] == pytest.approx(110.0, abs=0.02)
    assert o["settle_after_ramp_s"] == pytest.approx(10.0, abs=0.02)
    assert o["ramp_end_s"] == pytest.approx(100.0)
    assert o["depth_excursion_ft"] == pytest.approx(3.0, abs=1e-3)
    # IAE against the rebuilt ramp reference: 0.3 deg/s * 20 s lag for 100 s + the 20 s catch-up
    # triangle... computed exactly: integral of |ref - psi|.
    want = float(np.trapezoid(np.abs(ref - psi), t))
    assert o["iae"] == pytest.approx(want, rel=1e-9)
    m = run_metrics(run)
    assert m["max_depth_excursion_ft"] == pytest.approx(3.0, abs=1e-3)
    # Table 3.3: 15 ft allowed at 15 kt; a 3 ft excursion passes.
    res = [r for r in C.check(m) if r.id == "depth_excursion_in_turn"]
    assert [r.status for r in res] == ["pass"] and "15" in res[0].limit, res


def test_heading_deviation_during_depth_change_fails_above_3_deg():
    t = np.arange(0, 300 + DT / 2, DT)
    z = 100 + np.clip(0.5 * t, 0, 50)
    psi = 4.0 * np.sin(np.pi * np.clip(t, 0, 100) / 100)  # 4 deg deviation
    run = make_run(t, psi, z, [OrderEvent(0.0, "depth", ft_to_m(150), True, ft_to_m(0.5))])
    m = run_metrics(run)
    assert m["max_heading_deviation_deg"] == pytest.approx(4.0, abs=1e-3)
    (r,) = [r for r in C.check(m) if r.id == "heading_deviation_in_depth_change"]
    assert r.status == "fail", f"4 deg deviation against the 3 deg limit (section 3.3): {r}"


def test_heading_order_goes_the_short_way_through_north():
    # From 350 deg, an order of 10 deg is a +20 deg change (not -340).
    t = np.arange(0, 200 + DT / 2, DT)
    psi = 350 + 20 * (1 - np.exp(-t / 20))
    run = make_run(t, psi, np.full(t.size, 100.0), [OrderEvent(0.0, "heading", math.radians(10))])
    (o,) = order_metrics(run)
    assert o["change"] == pytest.approx(20.0, abs=1e-9)
    assert o["settle_s"] == pytest.approx(20 * math.log(10), abs=0.02)


def test_surface_rate_and_limit_times():
    # Sternplane ramps at 12 deg/s from 0 to 40 deg (3.33 s), holds 40 deg for 10 s, returns.
    t = np.arange(0, 30 + DT / 2, DT)
    st = np.clip(12 * t, 0, 40)
    st = np.where(t > 40 / 12 + 10, np.clip(40 - 12 * (t - 40 / 12 - 10), 0, 40), st)
    s = np.zeros((t.size, 3))
    s[:, 0] = st
    s[:, 2] = -5 * np.sin(t / 5)
    run = make_run(
        t, np.zeros(t.size), np.full(t.size, 100.0), [OrderEvent(0.0, "depth", ft_to_m(100))], surfaces_deg=s
    )
    m = surface_metrics(run, SurfaceLimits())
    assert m["max_sternplane_deg"] == pytest.approx(40.0)
    assert m["max_sternplane_rate_deg_s"] == pytest.approx(12.0, abs=1e-6)
    # At the 12 deg/s limit while moving: 2 x 40/12 s = 6.67 s (to the sample).
    assert m["sternplane_at_rate_limit_s"] == pytest.approx(2 * 40 / 12, abs=2 * DT)
    assert m["sternplane_at_travel_limit_s"] == pytest.approx(10.0, abs=2 * DT)
    assert m["max_rudder_deg"] == pytest.approx(5.0, abs=1e-3)
    assert m["rudder_at_rate_limit_s"] == 0.0


def test_table_3_2_settle_time_interpolation_and_clamp():
    # Table 3.2; 7 kt 360 s (section 5.5.1), 15 kt 250 s (section 5.2.2; 5.5.1 says 220 s).
    for kt, want in ((30, 100), (20, 200), (10, 300), (5, 400), (7, 360), (15, 250), (25, 150), (40, 100), (3, 400)):
        assert C.thesis_settle_time_s(kt) == pytest.approx(want), kt


def test_table_3_3_depth_excursion_bands():
    for kt, want in ((5, 10), (9.99, 10), (10, 15), (15, 15), (20, 15), (20.01, 20), (30, 20)):
        assert C.thesis_depth_excursion_ft(kt) == want, kt


def test_speed_ramp_uses_speed_at_the_order_for_the_spec_time():
    t = np.arange(0, 600 + DT / 2, DT)
    speed = 5 + 25 * t / 600  # 5 -> 30 kt
    psi = np.where(t < 300, 0.0, 10 * (1 - np.exp(-(t - 300) / 20)))
    run = make_run(t, psi, np.full(t.size, 100.0), [OrderEvent(300.0, "heading", math.radians(10))], speed_kt=speed)
    (o,) = order_metrics(run)
    assert o["speed_kt"] == pytest.approx(17.5, abs=1e-6)
    assert o["spec_time_s"] == pytest.approx(225.0), "Table 3.2 at 17.5 kt: 300 - 7.5 * 10 s"


def test_criteria_fail_a_step_that_settles_too_slowly():
    # 20 kt, tau 100 s: settles at 230 s > 200 s (Table 3.2) and 13.5 % error at 200 s > 3 %.
    t = np.arange(0, 400 + DT / 2, DT)
    psi, z, orders = steps(t, 100.0, 20.0)
    res = {(r.id, r.kind): r for r in C.check(run_metrics(make_run(t, psi, z, orders)))}
    assert res[("heading_settle", "heading")].status == "fail"
    assert res[("heading_settle", "heading")].value == pytest.approx(100 * math.log(10), abs=0.05)
    # 3 % at the spec time is the stricter reading of 4.7.4: a warning, not a failure.
    assert res[("heading_error_at_spec_time", "heading")].status == "warn"
    assert res[("depth_settle", "depth")].status == "pass"
    from sub_autopilot.analysis.report import verdict

    assert verdict(list(res.values())) == "FAIL"


def test_a_warning_alone_does_not_fail_the_verdict():
    # 20 kt, tau 70 s: settles at 161 s <= 200 s, but 5.8 % error at 200 s (> 3 %: warning);
    # 1.4 % at 500 s (end) <= 3 %.
    from sub_autopilot.analysis.report import verdict

    t = np.arange(0, 500 + DT / 2, DT)
    psi, z, orders = steps(t, 70.0, 20.0)
    res = C.check(run_metrics(make_run(t, psi, z, orders)))
    st = {(r.id, r.kind): r.status for r in res}
    assert st[("heading_error_at_spec_time", "heading")] == "warn"
    assert st[("heading_error_end", "heading")] == "pass" and st[("heading_settle", "heading")] == "pass"
    assert verdict(res) == "PASS"


def test_not_settled_is_a_failure_not_a_skip():
    t = np.arange(0, 150 + DT / 2, DT)
    psi, z, orders = steps(t, 200.0, 20.0)
    m = run_metrics(make_run(t, psi, z, orders))
    assert m["heading_settle_s"] is None and m["heading_settled"] is False
    (r,) = [r for r in C.check(m) if r.id == "heading_settle"]
    assert r.status == "fail" and "not settled" in r.note, r


def test_criteria_file_rejects_unknown_table(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(
        "format: sub_autopilot.criteria/1\ncriteria:\n"
        "  - {id: x, metric: settle_s, order: {kind: heading}, max: {table: nope}}\n"
    )
    with pytest.raises(C.CriteriaError, match="unknown table 'nope'"):
        C.load_criteria(p)
