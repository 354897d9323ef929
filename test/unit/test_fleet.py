"""The array-valued core (sub_autopilot.fleet, sil.fleet) against the scalar batch, row by row."""

import dataclasses

import numpy as np
import pytest

from sub_autopilot.actuator import lag_rate_step, lag_rate_step_array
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
    return fr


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
    fr = _compare(sc, _vehicles(3))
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


def test_lag_rate_step_array_equals_scalar():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.7, 0.7, 2000)
    u = rng.uniform(-3, 3, 2000) * rng.choice([0.0, 0.01, 1.0], 2000)
    for h in (0.1, 1.0, 7.0):
        out, lim = lag_rate_step_array(d, u, 0.1, rad(12.0), h)
        ref = [lag_rate_step(a, b, 0.1, rad(12.0), h) for a, b in zip(d, u)]
        assert np.max(np.abs(out - [r[0] for r in ref])) <= 1e-15
        assert list(lim) == [r[1] for r in ref]


def test_fleet_refuses_kill_faults():
    from sub_autopilot.errors import ScenarioError

    with pytest.raises(ScenarioError, match="fleet runner cannot inject"):
        run_fleet(load_scenario("controller_restart"), _vehicles(1))


def test_fleet_trim_equals_scalar_trim():
    from sub_sim.plant import NonlinearFleet

    vs = _vehicles(3)
    vs = [v.with_coefficients(a1=v.c["a1"] * 1.1) for v in vs]  # propulsion off its identified value
    x, d = NonlinearFleet(vs).trim(12.0)
    for i, v in enumerate(vs):
        tr = NonlinearPlant(v).trim(12.0)
        assert np.max(np.abs(tr.x - x[i])) < 1e-9 and np.max(np.abs(tr.delta - d[i])) < 1e-9
