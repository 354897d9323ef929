"""Plant interface: linear plant from the thesis models, input checking, environment."""

import math

import numpy as np
import pytest

from sub_sim.environment import Environment
from sub_sim.integrate import simulate
from sub_sim.plant import LinearPlant, NonlinearPlant
from sub_sim.thesis_models import thesis_model


@pytest.fixture(scope="module")
def nonlinear():
    return NonlinearPlant()


def _linear_run(delta_deg, speed=20.0, t_end=100.0):
    pl = LinearPlant(thesis_model(speed))
    tr = pl.trim(speed)
    run = simulate(pl, tr.x, tr.delta + np.radians(delta_deg), t_end, 0.1)
    return run, tr


def test_linear_plant_2deg_rudder_turns_minus_103_deg_in_100s():
    """Thesis section 2.3.6, linear model: psi(100 s) = -103 deg, z = -0.16 ft."""
    run, tr = _linear_run([0.0, 0.0, 2.0])
    psi = math.degrees(run.x[-1, 8] - tr.x[8])
    z = run.x[-1, 9] - tr.x[9]
    assert abs(psi - (-103.0)) < 1.0, f"psi(100)={psi:.2f} deg, thesis -103"
    assert abs(z - (-0.16)) < 0.05, f"z(100)={z:.3f} ft, thesis -0.16"


def test_linear_plant_2deg_sternplane_dives_about_663_ft_in_100s():
    """Corrected Table C.2 gives ~663 ft (the thesis prints 633 ft for its linear run)."""
    run, tr = _linear_run([2.0, 0.0, 0.0])
    z = run.x[-1, 9] - tr.x[9]
    assert abs(z - 663.0) < 5.0, f"z(100)={z:.1f} ft, expected ~663"


def test_linear_plant_accepts_all_three_thesis_models_and_tracks_position():
    for s in (5.0, 10.0, 20.0):
        run, tr = _linear_run([0.0, 0.0, 0.0], speed=s, t_end=10.0)
        north = run.x[-1, 10] - tr.x[10]
        assert abs(north - 10.0 * tr.x[0]) < 1e-6 * tr.x[0], f"{s} kt: north {north} ft after 10 s"


def test_linear_plant_trim_only_at_its_own_speed():
    pl = LinearPlant(thesis_model(20.0))
    with pytest.raises(ValueError, match="20.0 kt"):
        pl.trim(15.0)
    with pytest.raises(ValueError, match="outside the modelled range"):
        pl.trim(40.0)


@pytest.mark.parametrize("speed", [4.9, 30.5, float("nan"), -5.0])
def test_trim_outside_5_to_30_kt_raises_naming_value_and_range(nonlinear, speed):
    with pytest.raises(ValueError, match=r"\[5.0, 30.0\]"):
        nonlinear.trim(speed)


@pytest.mark.parametrize("make", [lambda: NonlinearPlant(), lambda: LinearPlant(thesis_model(20.0))])
def test_nan_input_and_nonfinite_state_raise(make):
    pl = make()
    tr = pl.trim(20.0)
    with pytest.raises(ValueError, match="deflection"):
        pl.derivatives(0.0, tr.x, [0.0, float("nan"), 0.0])
    x = tr.x.copy()
    x[4] = float("inf")
    with pytest.raises(ValueError, match="non-finite state"):
        pl.derivatives(0.0, x, tr.delta)


def test_run_from_nonfinite_input_stops_instead_of_returning_nan(nonlinear):
    tr = nonlinear.trim(20.0)
    with pytest.raises(ValueError):
        simulate(nonlinear, tr.x, lambda t, x: [0.0, 0.0, float("nan") if t > 1.0 else 0.0], 5.0, 0.1)


def test_both_plants_share_the_first_12_states_and_interface(nonlinear):
    lin = LinearPlant(thesis_model(20.0))
    assert lin.n_states == 12 and nonlinear.n_states == 13
    assert NonlinearPlant(vortex=True).n_states == 14
    for pl in (lin, nonlinear):
        tr = pl.trim(20.0)
        assert tr.x.shape == (pl.n_states,) and tr.delta.shape == (3,)
        xd = pl.derivatives(0.0, tr.x, tr.delta)
        assert np.max(np.abs(xd[:8])) < 1e-8, f"{pl!r} trim accelerations {xd[:8]}"


def test_positive_rudder_turns_to_port_and_positive_sternplane_dives(nonlinear):
    tr = nonlinear.trim(20.0)
    r = simulate(nonlinear, tr.x, tr.delta + np.radians([0, 0, 2.0]), 20.0, 0.1)
    s = simulate(nonlinear, tr.x, tr.delta + np.radians([2.0, 0, 0]), 20.0, 0.1)
    assert r.x[-1, 8] < tr.x[8] - 0.05, f"psi(20 s) change {math.degrees(r.x[-1, 8] - tr.x[8]):.2f} deg"
    assert s.x[-1, 9] > tr.x[9] + 5.0, f"z(20 s) change {s.x[-1, 9] - tr.x[9]:.2f} ft"


def test_measurement_noise_is_seeded_and_has_configured_spread(nonlinear):
    env1 = Environment(noise_psi_rad=0.01, noise_z_ft=0.5, seed=7)
    env2 = Environment(noise_psi_rad=0.01, noise_z_ft=0.5, seed=7)
    p1, p2 = NonlinearPlant(environment=env1), NonlinearPlant(environment=env2)
    x = p1.trim(20.0).x
    a = np.array([p1.measure(x) for _ in range(2000)])
    b = np.array([p2.measure(x) for _ in range(2000)])
    assert np.array_equal(a, b)
    assert abs(a[:, 0].std() - 0.01) < 0.001 and abs(a[:, 1].std() - 0.5) < 0.05, f"std {a.std(0)}"
    assert nonlinear.measure(x) == (0.0, 0.0), "no noise by default"


def test_measured_heading_is_wrapped_to_plus_minus_pi(nonlinear):
    x = nonlinear.trim(20.0).x
    x[8] = math.radians(370.0)
    psi, _ = nonlinear.measure(x)
    assert abs(math.degrees(psi) - 10.0) < 1e-9, f"measured {math.degrees(psi)} deg"


def test_current_moves_position_but_not_heading_or_depth():
    env = Environment(current_north_fps=2.0, current_east_fps=-1.0)
    a, b = NonlinearPlant(), NonlinearPlant(environment=env)
    tr = a.trim(10.0)
    d = tr.delta + np.radians([1.0, 0.0, 3.0])
    ra = simulate(a, tr.x, d, 60.0, 0.1)
    rb = simulate(b, tr.x, d, 60.0, 0.1)
    assert np.allclose(ra.x[:, :10], rb.x[:, :10], atol=1e-12)
    dn, de = rb.x[-1, 10] - ra.x[-1, 10], rb.x[-1, 11] - ra.x[-1, 11]
    assert abs(dn - 120.0) < 1e-6 and abs(de + 60.0) < 1e-6, f"drift {dn}, {de} ft"


def test_reversing_current_integrates_to_zero_over_a_period():
    env = Environment(current_north_fps=3.0, current_drift_period_s=60.0)
    a, b = NonlinearPlant(), NonlinearPlant(environment=env)
    tr = a.trim(10.0)
    ra = simulate(a, tr.x, tr.delta, 60.0, 0.1)
    rb = simulate(b, tr.x, tr.delta, 60.0, 0.1)
    assert abs(rb.x[-1, 10] - ra.x[-1, 10]) < 1e-6
    assert abs(rb.x[150, 10] - ra.x[150, 10] - 3.0 * 60 / (2 * math.pi)) < 1e-3


def test_environment_rejects_negative_noise_and_nan_current():
    with pytest.raises(ValueError, match="noise_z_ft"):
        Environment(noise_z_ft=-1.0)
    with pytest.raises(ValueError, match="current_north_fps"):
        Environment(current_north_fps=float("nan"))
