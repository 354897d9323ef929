"""The array-valued core (FleetAutopilot, ActuatorModel and DiscreteMBC at N rows, run_fleet)
against the scalar batch (their N = 1 case), row by row, 1e-9."""

import dataclasses
import math

import numpy as np
import pytest

from sub_autopilot.actuator import lag_rate_step
from sub_autopilot.sil import batch
from sub_autopilot.sil.fleet import NoiseStream, run_fleet
from sub_autopilot.sil.scenarios import load_scenario
from sub_sim.environment import Environment
from sub_sim.plant import NonlinearPlant
from sub_sim.units import kt_to_fps, rad
from sub_sim.vehicle import load_vehicle

SIGNALS = ("heading", "depth", "speed", "surfaces", "commands", "heading_reference", "depth_reference", "pitch")


def _vehicles(n, spread=0.2, seed=3):
    from sub_autopilot.sil.campaign import PERTURBED

    v = load_vehicle()
    rng = np.random.default_rng(seed)
    return [v] + [
        v.with_coefficients(**{k: v.c[k] * (1 + spread * rng.uniform(-1, 1)) for k in PERTURBED}) for _ in range(n - 1)
    ]


def _compare(sc, vehicles, currents=None, seeds=None, tol=1e-9):
    fr = run_fleet(sc, vehicles, current_fps=currents, seeds=seeds)
    for i, veh in enumerate(vehicles):
        cn, ce = (kt_to_fps(sc.current_north_kt), kt_to_fps(sc.current_east_kt)) if currents is None else currents[i]
        env = Environment(
            current_north_fps=cn,
            current_east_fps=ce,
            noise_psi_rad=sc.noise_heading_rad,
            noise_z_ft=sc.noise_depth_ft,
            seed=sc.seed if seeds is None else seeds[i],
        )
        ref = batch.run(sc, plant=NonlinearPlant(veh, environment=env), schedule="plant")
        got = fr.run(i)
        for k in SIGNALS:
            a, b = getattr(ref, k), getattr(got, k)
            assert np.array_equal(np.isnan(a), np.isnan(b)), (sc.name, i, k)
            err = np.nanmax(np.abs(a - b))
            assert err <= tol, (sc.name, i, k, err)
        assert ref.meta["mode"] == got.meta["mode"], (sc.name, i)
    return fr, ref


@pytest.mark.parametrize(
    "name,duration",
    [
        ("step", 120.0),
        ("large_order", 150.0),
        ("nan_measurement", 80.0),
        ("jammed_sternplane", 60.0),
        ("nan_actual", 40.0),
    ],
)
def test_fleet_rows_equal_scalar_batch(name, duration):
    sc = dataclasses.replace(load_scenario(name), duration_s=duration)
    fr, _ = _compare(sc, _vehicles(3))
    # the perturbations matter: the rows differ from each other
    assert np.max(np.abs(fr.depth_ft[-1] - fr.depth_ft[-1, 0])) > 1e-3


def test_fleet_with_noise_and_currents_equals_scalar_batch():
    sc = dataclasses.replace(
        load_scenario("turn_depth"), duration_s=40.0, noise_heading_rad=rad(0.2), noise_depth_ft=0.3
    )
    cur = np.array([[1.0, 0.0], [0.0, -2.0], [0.5, 0.5]])
    _compare(sc, _vehicles(3), currents=cur, seeds=[11, 12, 13])


def test_noise_stream_draws_as_the_environment():
    ns = NoiseStream([5, 6], 0.1, 0.2, block=7)
    envs = [Environment(noise_psi_rad=0.1, noise_z_ft=0.2, seed=s) for s in (5, 6)]
    for _ in range(20):
        d = ns.next()
        for j, e in enumerate(envs):
            psi, z = e.measure(0.0, 0.0)
            assert d[j, 0] == pytest.approx(psi, abs=1e-15) and d[j, 1] == pytest.approx(z, abs=1e-15)


# The monitor (gates, stuck, frozen feedback, innovation step) and the envelope recovery, per
# vehicle: each scenario must show its detector acting in the scalar run, so that the equality
# covers it; kill faults restart that node of every vehicle.
@pytest.mark.parametrize(
    "name,duration,mode",
    [
        ("depth_jump", 60.0, "safe_hold"),
        ("depth_drift", 130.0, "sensor_fault"),  # the drift test (innovation level in steady flight)
        ("stuck_measurement", 80.0, "safe_hold"),
        ("envelope_recovery", 60.0, "recovery"),
        ("frozen_feedback", 30.0, None),
        ("controller_restart", 50.0, "dead"),
        ("actuator_restart", 40.0, None),
    ],
)
def test_fleet_rows_equal_scalar_batch_with_monitor_and_faults(name, duration, mode):
    sc = dataclasses.replace(load_scenario(name), duration_s=duration)
    fr, ref = _compare(sc, _vehicles(2))
    if mode is not None:
        assert mode in ref.meta["mode"], (name, sorted(set(ref.meta["mode"])))
    if name == "frozen_feedback":
        assert any("frozen_feedback" in " ".join(f) for _, f in ref.meta["fault_log"])


def test_fleet_mixed_rows_take_their_own_paths():
    # One vehicle's depth reading is impossible (a gate), the other's is fine: the first holds its
    # safe state while the second tracks, each as its own one-vehicle autopilot does.
    from sub_autopilot.autopilot import MODES, Autopilot, FleetAutopilot, FleetMeasurement, Measurement
    from sub_autopilot.orders import DepthOrder
    from sub_autopilot.schedule import load_schedule

    sch = load_schedule("plant")
    fleet = FleetAutopilot(2, sch)
    one = [Autopilot(sch), Autopilot(sch)]
    for ap in (fleet, *one):
        ap.submit(DepthOrder(120.0), 0.0)
    d = np.zeros((2, 3))
    seen = set()
    for k in range(40):
        t = 0.1 * k
        z = np.array([100.0 + (900.0 if 20 <= k < 25 else 0.0), 100.0])
        cmd, st = fleet.step(t, FleetMeasurement(t, np.zeros(2), z, np.full(2, 20.0)), d)
        for i, ap in enumerate(one):
            c, s = ap.step(t, Measurement(t, 0.0, float(z[i]), 20.0), d[i])
            assert np.max(np.abs(c - cmd[i])) <= 1e-12, (k, i)
            assert s.mode == MODES[st.mode[i]], (k, i)
        seen.add((MODES[st.mode[0]], MODES[st.mode[1]]))
        d = d + 0.1 * (cmd - d)
    assert ("safe_hold", "tracking") in seen, seen
    assert one[0].status.estimator_resets == 2 and one[1].status.estimator_resets == 1


def test_lag_rate_step_arrays_equal_floats_and_the_three_cases():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.7, 0.7, 2000)
    u = rng.uniform(-3, 3, 2000) * rng.choice([0.0, 0.01, 1.0], 2000)
    a, R = 0.1, rad(12.0)
    for h in (0.1, 1.0, 7.0):
        out, lim = lag_rate_step(d, u, a, R, h)
        for j in range(0, 2000, 7):
            f, fl = lag_rate_step(float(d[j]), float(u[j]), a, R, h)
            assert out[j] == f and lim[j] == fl
            # the oracle: the three cases written out
            e = u[j] - d[j]
            if e == 0.0:
                want = d[j]
            elif a * abs(e) <= R:
                want = u[j] - e * math.exp(-a * h)
            else:
                s, ek = math.copysign(1.0, e), R / a
                tk = (abs(e) - ek) / R
                want = d[j] + s * R * h if h <= tk else u[j] - s * ek * math.exp(-a * (h - tk))
            assert abs(out[j] - want) <= 1e-12, (j, h)


def test_actuator_rows_equal_one_actuator_each():
    from sub_autopilot.actuator import ActuatorModel

    rng = np.random.default_rng(1)
    init = rng.uniform(-0.3, 0.3, (4, 3))
    for servo in (False, True):
        bank = ActuatorModel(initial_rad=init, servo=servo)
        ones = [ActuatorModel(initial_rad=init[i], servo=servo) for i in range(4)]
        for _ in range(30):
            u = rng.uniform(-1.5, 1.5, (4, 3))
            u[rng.uniform(size=(4, 3)) < 0.05] = np.nan
            out = bank.step(u, 0.1)
            for i, a in enumerate(ones):
                assert np.array_equal(a.step(u[i], 0.1), out[i])
        assert bank.status.rejected_count == sum(a.status.rejected_count for a in ones) > 0


def test_mbc_rows_equal_one_compensator_each():
    from sub_autopilot.schedule import load_schedule

    proto = batch.compensator_prototype(load_schedule("plant"), 0.1)
    rows, ones = proto.rows(3), [proto.rows(1) for _ in range(3)]
    rng = np.random.default_rng(2)
    for _ in range(50):
        ep, ez = rng.uniform(-0.1, 0.1, 3), rng.uniform(-5, 5, 3)
        d, s, ff = rng.uniform(-0.2, 0.2, (3, 2)), rng.uniform(4, 31, 3), rng.uniform(-0.1, 0.1, (3, 2))
        hh, hz = rng.uniform(size=3) < 0.3, rng.uniform(size=3) < 0.3
        u = rows.update(ep, ez, d, s, feedforward=ff, hold=(hh, hz), limit=(0.2, 10.0))
        for i, m in enumerate(ones):
            m.integrator_limit = (0.2, 10.0)
            ui = m.update(float(ep[i]), float(ez[i]), d[i], float(s[i]), feedforward=ff[i], hold=(hh[i], hz[i]))
            assert np.max(np.abs(ui - u[i])) <= 1e-12
            assert np.max(np.abs(m.state - rows.state[i])) <= 1e-12
    assert np.any(rows.XI != 0.0)


def test_fleet_trim_equals_scalar_trim():
    from sub_sim.plant import NonlinearFleet

    vs = _vehicles(3)
    vs = [v.with_coefficients(a1=v.c["a1"] * 1.1) for v in vs]  # propulsion off its identified value
    x, d = NonlinearFleet(vs).trim(12.0)
    for i, v in enumerate(vs):
        tr = NonlinearPlant(v).trim(12.0)
        assert np.max(np.abs(tr.x - x[i])) < 1e-9 and np.max(np.abs(tr.delta - d[i])) < 1e-9
