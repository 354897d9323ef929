"""Trim of the nonlinear plant: straight, level flight from 5 to 30 kt."""

import math

import numpy as np
import pytest

from sub_sim.plant import NonlinearPlant
from sub_sim.units import kt_to_fps


@pytest.fixture(scope="module")
def plant():
    return NonlinearPlant()


@pytest.mark.parametrize("speed", range(5, 31))
def test_trim_exists_at_every_integer_speed_5_to_30_kt(plant, speed):
    tr = plant.trim(speed)
    xd = plant.derivatives(0.0, tr.x, tr.delta)
    assert np.max(np.abs(xd[:8])) < 1e-9, f"{speed} kt: accelerations {xd[:8]}"
    assert abs(xd[8]) < 1e-12 and abs(xd[9]) < 1e-9, f"{speed} kt: psi_dot {xd[8]}, z_dot {xd[9]}"
    assert abs(tr.x[0] - kt_to_fps(speed)) < 1e-6, f"{speed} kt: u0 {tr.x[0]} ft/s"
    assert np.all(np.abs(np.degrees(tr.delta)) < 40.0)


def test_trim_is_level_with_surfaces_neutral_like_table_c1(plant):
    """Table C.1 (20 kt): theta ~ 1e-15, surfaces 0, phi 0.006 deg (propeller torque)."""
    tr = plant.trim(20.0)
    assert abs(math.degrees(tr.x[7])) < 1e-6 and abs(math.degrees(tr.x[6])) < 0.01, tr.x[6:8]
    assert np.all(np.abs(tr.delta) < 1e-9), tr.delta


def test_trim_holds_for_100_s_without_drift(plant):
    from sub_sim.integrate import simulate

    tr = plant.trim(12.5)
    run = simulate(plant, tr.x, tr.delta, 100.0, 0.1)
    assert abs(run.x[-1, 9] - tr.x[9]) < 1e-6 and abs(run.x[-1, 8] - tr.x[8]) < 1e-9


def test_shaft_speed_command_changes_speed_towards_new_trim(plant):
    from sub_sim.integrate import simulate

    tr = plant.trim(10.0)
    x0 = plant.set_speed_command(tr.x, 15.0)
    run = simulate(plant, x0, tr.delta, 300.0, 0.1)
    assert abs(run.x[-1, 0] - kt_to_fps(15.0)) < 0.05 * kt_to_fps(15.0), f"u(300)={run.x[-1, 0]:.2f} ft/s"
