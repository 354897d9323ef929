"""Plausibility gates, innovation detectors and the envelope recovery (issue 11 items 3-4).

The core (sub_autopilot/monitor.py) works elementwise on arrays; the autopilot hooks it in
once per step; the fault scenarios of config/scenarios/ run through the batch backend.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sub_autopilot.analysis.criteria import load_criteria
from sub_autopilot.autopilot import MODES, Autopilot, Measurement
from sub_autopilot.mbc import DiscreteMBC
from sub_autopilot.monitor import (
    BIT,
    FAULTS,
    MonitorConfig,
    MonitorState,
    default_monitor_config,
    fault_names,
    load_monitor_config,
    monitor_step,
)
from sub_autopilot.orders import DepthOrder
from sub_autopilot.schedule import GainSchedule
from sub_autopilot.sil import batch
from sub_autopilot.sil.scenarios import load_scenario

REPO = Path(__file__).resolve().parents[2]
DEG = math.pi / 180.0
FT = 0.3048
TS = 0.1


@pytest.fixture(scope="module")
def cfg():
    return default_monitor_config()


# ---------------------------------------------------------------------------- the core
def _feed(state, k, z, psi=0.0, spd=20.0, t=None, fresh=True):
    return monitor_step(state, k * TS if t is None else t, psi, z, spd, fresh=fresh)


def test_gates_name_what_is_impossible(cfg):
    s = MonitorState(cfg)
    assert int(_feed(s, 0, 100.0).code) == 0
    assert fault_names(_feed(s, 1, 1100.0).code) == ("depth_jump",)  # +1000 ft in 0.1 s
    assert fault_names(_feed(s, 2, -20.0).code) == ("depth_range",)  # above the surface
    assert fault_names(_feed(s, 3, 1600.0).code) == ("depth_range",)  # beyond crush depth
    assert int(_feed(s, 4, 100.5).code) == 0  # 0.5 ft in 0.4 s: fine
    assert fault_names(_feed(s, 5, 100.5, spd=-20.0).code) == ("speed",)
    r = _feed(s, 6, 100.5, spd=-20.0)
    assert bool(r.use_measurement) and not bool(r.use_speed)
    assert fault_names(_feed(s, 7, 100.5, t=0.35).code) == ("stamp_backwards",)
    # A heading across north is no jump; 20 deg in one period is.
    s = MonitorState(cfg)
    _feed(s, 0, 100.0, psi=359.5 * DEG)
    assert int(_feed(s, 1, 100.0, psi=0.5 * DEG).code) == 0
    assert fault_names(_feed(s, 2, 100.0, psi=20.5 * DEG).code) == ("heading_jump",)


def test_a_true_reading_is_never_locked_out(cfg):
    # The jump bound grows with the time since the last plausible sample (1.1 x speed): a real
    # 200 ft change is accepted once the vehicle could have made it, at 20 kt after ~5.6 s.
    s = MonitorState(cfg)
    _feed(s, 0, 100.0)
    ok = [bool(_feed(s, k, 300.0).use_measurement) for k in range(1, 100)]
    first = ok.index(True) + 1
    bound_s = (200.0 - cfg.depth_jump_margin_ft) / (cfg.depth_rate_speed_factor * 20.0 * 1852 / 3600 / FT)
    assert first * TS == pytest.approx(bound_s, abs=TS) and all(ok[first - 1 :])


def test_vectorized_equals_one_vehicle_at_a_time(cfg):
    # N vehicles in arrays give exactly what N scalar states give (no per-vehicle branching).
    rng = np.random.default_rng(3)
    n, steps = 6, 180
    z = 100 + np.cumsum(rng.normal(0, 0.3, (steps, n)), axis=0)
    z[40:60, 1] += 1000.0  # a jump on vehicle 1
    z[150:, 2] += 3.0  # a step on vehicle 2 (after the 12 s the step test needs)
    z[30:50, 3] = z[30, 3]  # stuck on vehicle 3
    spd = np.full((steps, n), 20.0)
    spd[10:20, 4] = -20.0
    sv = MonitorState(cfg, (n,))
    ss = [MonitorState(cfg) for _ in range(n)]
    for k in range(steps):
        ref = np.stack([np.zeros(n), 100.0 + 0.5 * k * TS + np.zeros(n)], axis=-1)
        inn = np.where(np.arange(n) == 2, (k >= 150) * 3.0, 0.0)
        kw = dict(fresh=True, tracking=True, max_depth_ft=1000.0)
        rv = monitor_step(sv, k * TS, 0.0, z[k], spd[k], ref=ref, innovation_ft=inn, **kw)
        for i in range(n):
            ri = monitor_step(ss[i], k * TS, 0.0, z[k, i], spd[k, i], ref=ref[i], innovation_ft=inn[i], **kw)
            assert int(ri.code) == int(rv.code[i]) and bool(ri.use_measurement) == bool(rv.use_measurement[i])
    assert int(rv.code[2]) & BIT["innovation_step"] and not int(rv.code[0])


def test_innovation_step_needs_the_full_window_and_the_settling(cfg):
    s = MonitorState(cfg)
    W, settle = cfg.window, cfg.settle_samples
    codes = []
    for k in range(3 * W + settle + 20):
        nu = 3.0 if k >= 3 * W + settle else 0.0
        codes.append(int(monitor_step(s, k * TS, 0.0, 100.0, 20.0, fresh=True, innovation_ft=nu, tracking=True).code))
    hit = [k for k, c in enumerate(codes) if c & BIT["innovation_step"]]
    assert hit and hit[0] - (3 * W + settle) <= W, hit[:1]  # within one window of the step
    # A linear ramp of the innovation (2.5 ft/s) is no step.
    s = MonitorState(cfg)
    for k in range(3 * W + settle + 100):
        r = monitor_step(s, k * TS, 0.0, 100.0, 20.0, fresh=True, innovation_ft=0.25 * k, tracking=True)
        assert not int(r.code) & BIT["innovation_step"], k
    # A 3 ft step before the estimator has settled is not judged (re-initialization transient).
    s = MonitorState(cfg)
    for k in range(settle):
        r = monitor_step(s, k * TS, 0.0, 100.0, 20.0, fresh=True, innovation_ft=3.0 * (k > 50), tracking=True)
    assert not int(r.code) & BIT["innovation_step"]


def test_config_has_one_pitch_limit_shared_with_the_criteria(cfg):
    crit = load_criteria(REPO / "config" / "criteria" / "large_orders.yaml")
    pitch = next(c for c in crit.criteria if c.metric == "max_pitch_deg")
    assert crit.limit(pitch.max, 20.0) == pytest.approx(math.degrees(cfg.pitch_limit_rad))
    over = next(c for c in crit.criteria if c.id == "depth_overshoot")
    assert crit.limit(over.max, 20.0) == pytest.approx(cfg.depth_overshoot_ft)
    with pytest.raises(ValueError, match="format"):
        load_monitor_config(REPO / "config" / "shaping.yaml")


# ---------------------------------------------------------------------------- in the autopilot
@pytest.fixture(scope="module")
def schedule():
    return GainSchedule.from_records(REPO / "config" / "designs" / "default_schedule.yaml")


_PROTO = {}


def make(schedule, **kw):
    if "mbc" not in _PROTO:
        _PROTO["mbc"] = DiscreteMBC(schedule, TS)
    return Autopilot(schedule, mbc=copy.deepcopy(_PROTO["mbc"]), **kw)


def test_a_gated_sample_is_not_used_and_takes_the_safe_state(schedule):
    ap = make(schedule)
    for k in range(5):
        cmd, st = ap.step(k * TS, Measurement(k * TS, 0.0, 100.0, 20.0), np.zeros(3))
    assert st.mode == "tracking"
    cmd, st = ap.step(0.5, Measurement(0.5, 0.0, 1100.0, 20.0), np.zeros(3))
    assert st.mode == "safe_hold" and st.monitor_faults == ("depth_jump",), st
    assert any("depth_jump" in f for f in st.faults)
    np.testing.assert_allclose(cmd, ap.trim_at(20.0))
    cmd, st = ap.step(0.6, Measurement(0.6, 0.0, 100.0, 20.0), np.zeros(3))
    assert st.mode == "tracking" and not st.monitor_faults
    assert set(MODES) >= {"sensor_fault", "recovery"}


def test_envelope_recovery_rises_at_the_rate_limit_and_hands_back(schedule):
    from sub_autopilot.actuator import ActuatorModel
    from sub_autopilot.orders import Envelope

    ap = make(schedule, envelope=Envelope(min_depth_ft=0.0, max_depth_ft=300.0))
    ap.submit(DepthOrder(300.0))
    act = ActuatorModel()
    d = np.zeros(3)
    modes, trail = [], []
    for k in range(100):
        # 5 ft beyond max_depth + 20 ft, then back within (a little motion: not a stuck sensor)
        z = (325.0 if k < 40 else 299.0) + 0.01 * math.sin(k)
        cmd, st = ap.step(k * TS, Measurement(k * TS, 0.0, z, 20.0), d)
        modes.append(st.mode)
        d = act.step(cmd, TS)
        trail.append(d.copy())
        if k == 39:
            assert st.monitor_faults == ("envelope",) and any("emergency rise" in f for f in st.faults)
            # Level (climb 0) while 5 deg of climb is asked for: sternplane -gain x 5 deg = -10 deg,
            # fairwater at its full rise, reached through the actuator's 12 deg/s rate limit.
            cfg = ap.monitor.cfg
            want = -cfg.recovery_gain * cfg.recovery_climb_rad
            assert d[0] == pytest.approx(want, abs=0.05 * DEG) and d[1] == pytest.approx(
                cfg.rise_fairwater_rad, abs=1e-6
            )
    assert set(modes[:40]) == {"recovery"}, modes[:40]
    assert np.abs(np.diff(np.array(trail), axis=0)).max() <= 12 * DEG * TS + 1e-12
    # 26 ft up in one period is gated first (depth_jump), then the level 299 ft hands back.
    assert modes[-1] == "tracking" and "safe_hold" in modes[40:], modes[40:]


# ---------------------------------------------------------------------------- scenarios (batch)
def _first(r, t0, name):
    for t, fs in r.meta["fault_log"]:
        if t >= t0 - 1e-9 and any(name in f for f in fs):
            return t
    return None


# (scenario, monitor fault reported, modes expected, detection within s, max depth loss ft vs fault-free,
#  the same loss with the monitor off at least)
CASES = [
    ("depth_jump", "depth_jump", {"safe_hold"}, 0.05, 25.0, 60.0),
    ("depth_above_surface", "depth_range", {"safe_hold"}, 0.05, 6.0, 30.0),
    ("negative_speed", "speed", set(), 0.05, 0.5, 30.0),
    ("stamps_backwards", "stamp_backwards", {"safe_hold"}, 0.05, 20.0, None),
    ("depth_bias_3ft", "innovation_step", {"sensor_fault"}, 1.5, 3.5, None),
    ("depth_bias", "innovation_step", {"sensor_fault"}, 1.5, 5.5, None),
    ("stuck_measurement", "stuck", {"safe_hold"}, 1.05, 10.0, None),
    ("frozen_feedback", "frozen_feedback", set(), 1.5, 4.0, 10.0),
]


@pytest.mark.parametrize("name,fault,modes,within,lost,lost_off", CASES, ids=[c[0] for c in CASES])
def test_sensor_fault_scenario_is_detected_in_the_batch_backend(name, fault, modes, within, lost, lost_off):
    sc = load_scenario(name)
    t0 = min(f.t for f in sc.faults)
    sc = dataclasses.replace(sc, duration_s=min(sc.duration_s, t0 + 25.0))
    r = batch.run(sc)
    clean = batch.run(dataclasses.replace(sc, faults=()))
    t = _first(r, t0, fault)
    assert t is not None and t - t0 <= within + 1e-9, (t, r.meta["fault_log"][:3])
    seen = set(r.meta["mode"]) - {"tracking"}
    assert seen == modes, seen
    dz = np.abs(r.depth - clean.depth).max() / FT
    assert dz <= lost, f"{dz:.2f} ft"
    if lost_off is not None:  # the monitor is what made the difference
        off = batch.run(sc, autopilot_options={"monitor": MonitorConfig(enabled=False)})
        assert np.abs(off.depth - clean.depth).max() / FT >= lost_off
        assert _first(off, t0, fault) is None or fault == "speed"


def test_drift_is_detected_within_10_s_and_its_end_is_gated():
    # docs/safety.md: the 0.2 ft/s drift from 100 s, found by the drift test at 108 s.
    r = batch.run(dataclasses.replace(load_scenario("depth_drift"), duration_s=201.0))
    t = _first(r, 100.0, "innovation_drift")
    assert t is not None and 100.0 < t <= 110.0, r.meta["fault_log"][:2]
    assert set(r.meta["mode"][:1000]) == {"tracking"} and r.meta["mode"][int(round(t / TS))] == "sensor_fault"
    assert _first(r, 100.0, "innovation_step") is None  # a drift, not a step
    assert _first(r, 200.0, "depth_jump") == pytest.approx(200.0)
    # The same drift at twice the rate is found sooner (the innovation moves twice as fast).
    sc = load_scenario("depth_drift")
    fast = dataclasses.replace(sc, duration_s=130.0, faults=(dataclasses.replace(sc.faults[0], value=0.4),))
    t2 = _first(batch.run(fast), 100.0, "innovation_drift")
    assert t2 is not None and t2 - 100.0 < t - 100.0


def _drift_run(cfg, nu, z=100.0, zref=100.0, n=None):
    """Drift statistic and codes of the monitor fed a steady reading and the innovation ``nu(k)``."""
    s = MonitorState(cfg)
    n = n or cfg.drift_rest_samples + cfg.drift_span_samples + 400
    stats, codes = [], []
    for k in range(n):
        r = monitor_step(
            s, k * TS, 0.0, z + 1e-4 * k, 20.0, fresh=True, ref=(0.0, zref), innovation_ft=nu(k), tracking=True
        )
        stats.append(float(r.drift_statistic_ft))
        codes.append(int(r.code))
    return np.array(stats), codes


def test_drift_test_judges_steady_flight_only_and_the_change_over_its_span(cfg):
    R, D = cfg.drift_rest_samples, cfg.drift_span_samples
    k0 = R + D + 50  # the innovation moves by 1 ft once steady flight is long established
    stats, codes = _drift_run(cfg, lambda k: 1.0 * min(max(k - k0, 0), 50) / 50)
    hit = [k for k, c in enumerate(codes) if c & BIT["innovation_drift"]]
    assert hit and k0 < hit[0] <= k0 + 100, hit[:1]
    assert not any(c & BIT["innovation_drift"] for c in codes[:k0])
    assert all(codes[k] & BIT["innovation_drift"] for k in range(hit[0], len(codes)))  # latched
    assert np.all(stats[: R + D - 1] == 0.0)  # not judged before rest + span
    # A slow true settling (0.3 ft per span) is no drift.
    _, codes = _drift_run(cfg, lambda k: 0.3 * k / D)
    assert not any(c & BIT["innovation_drift"] for c in codes)
    # The same 1 ft move while the boat is off its depth reference (a manoeuvre's tail) is not judged.
    _, codes = _drift_run(cfg, lambda k: 1.0 * min(max(k - k0, 0), 50) / 50, z=100.0, zref=100.0 + 3.0)
    assert not any(c & BIT["innovation_drift"] for c in codes)


def test_no_monitor_alarm_in_nominal_noise_and_current_cells():
    # A sample of the matrix (bench/bench_detectors.py runs every cell).
    from sub_autopilot.sil import matrix

    for name, spd, var in (("step", 30.0, "noise"), ("turn_depth", 5.0, "current"), ("zigzag", 20.0, "noise")):
        sc = matrix._scenario_for(name, spd, var, min(400.0, load_scenario(name).duration_s))
        r = batch.run(sc, spd)
        assert set(r.meta["mode"]) == {"tracking"}, (name, spd, var)
        assert not any(f for _, fs in r.meta["fault_log"] for f in fs if f.split(":")[0] in FAULTS)


def test_envelope_recovery_scenario_and_what_the_jam_leaves():
    r = batch.run("envelope_recovery")
    off = batch.run("envelope_recovery", autopilot_options={"monitor": MonitorConfig(enabled=False)})
    k = r.meta["mode"].index("recovery")
    assert r.depth[k] / FT > 340.0 and r.t[k] > 35.0  # entered after the 20 ft allowance
    assert np.max(r.depth) / FT < 450.0 < np.max(off.depth) / FT  # off: 1159 ft
    assert r.meta["mode"][-1] != "recovery" and np.min(r.depth) / FT > 150.0
    assert abs(math.degrees(r.heading[-1]) - 10.0) < 1.5  # heading held
    # Jammed for good: recovery engages but cannot stop the dive (the fairwater cannot balance it).
    j = batch.run(dataclasses.replace(load_scenario("jammed_sternplane"), duration_s=60.0))
    assert "recovery" in j.meta["mode"] and np.max(j.depth) / FT > 500.0
    assert _first(j, 0.0, "frozen_feedback") is None


def test_new_fault_kinds_apply_and_cross_the_process_boundary():
    from sub_autopilot.sil.faults import FaultInjector, faults_from_yaml, faults_to_yaml
    from sub_autopilot.sil.scenarios import ScenarioError, scenario_from_dict

    faults = scenario_from_dict(
        {
            "name": "k",
            "duration_s": 10,
            "speed_kt": 20,
            "faults": [
                {"t_s": 1, "kind": "drift", "topic": "measurement", "field": "depth", "value": 0.2, "duration_s": 2},
                {"t_s": 4, "kind": "scale", "topic": "measurement", "field": "speed", "value": -1.0},
                {"t_s": 5, "kind": "stamp", "topic": "measurement", "value": -1.0},
            ],
        }
    ).faults
    assert faults_from_yaml(faults_to_yaml(faults)) == list(faults)
    inj = FaultInjector(faults, TS, initial_actual=np.zeros(3))
    y = lambda t: Measurement(t, 0.1, 100.0, 20.0)  # noqa: E731
    assert inj.controller_view(1.0, y(1.0), np.zeros(3))[0].depth_ft == pytest.approx(100.0)
    assert inj.controller_view(2.0, y(2.0), np.zeros(3))[0].depth_ft == pytest.approx(100.2)
    assert inj.controller_view(3.0, y(3.0), np.zeros(3))[0].depth_ft == 100.0  # over
    assert inj.controller_view(4.0, y(4.0), np.zeros(3))[0].speed_kt == -20.0
    assert inj.controller_view(5.0, y(5.0), np.zeros(3))[0].t == pytest.approx(4.0)
    with pytest.raises(ScenarioError, match="field"):
        scenario_from_dict(
            {
                "name": "k",
                "duration_s": 10,
                "speed_kt": 20,
                "faults": [{"t_s": 1, "kind": "scale", "topic": "measurement", "field": "x", "value": 1}],
            }
        )
