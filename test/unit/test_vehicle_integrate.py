"""RK4 integrator: order, interface, and accuracy of the default step on the nonlinear plant."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sub_sim.integrate import DEFAULT_DT_S, rk4_step, simulate
from sub_sim.plant import NonlinearPlant


class _Decay:
    n_states = 1

    def derivatives(self, t, x, u):
        return -x + u[0]


def test_rk4_step_is_fourth_order_on_exponential_decay():
    errs = []
    for dt in (0.2, 0.1):
        x = np.array([1.0])
        for k in range(int(round(2.0 / dt))):
            x = rk4_step(lambda t, x, u: -x, k * dt, x, None, dt)
        errs.append(abs(x[0] - math.exp(-2.0)))
    order = math.log2(errs[0] / errs[1])
    assert 3.8 < order < 4.2, f"observed order {order:.3f} (errors {errs})"


def test_rk4_step_rejects_nonpositive_or_nan_step():
    for dt in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="dt"):
            rk4_step(lambda t, x, u: -x, 0.0, np.ones(1), None, dt)


def test_simulate_holds_input_and_returns_every_sample():
    tr = simulate(_Decay(), [0.0], lambda t, x: np.array([1.0, 0.0, 0.0]), 5.0, 0.1)
    assert tr.t.shape == (51,) and tr.x.shape == (51, 1) and tr.delta.shape == (51, 3)
    assert abs(tr.x[-1, 0] - (1 - math.exp(-5.0))) < 1e-6, f"x(5)={tr.x[-1, 0]}"


def test_simulate_rejects_duration_not_multiple_of_step():
    with pytest.raises(ValueError, match="whole number of steps"):
        simulate(_Decay(), [0.0], np.zeros(3), 1.05, 0.1)


def test_default_step_matches_solve_ivp_within_0p01_deg_and_0p01_ft_over_300s():
    """Issue 2: RK4 at the default step vs solve_ivp at tight tolerance, 300 s manoeuvre."""
    pl = NonlinearPlant()
    tr = pl.trim(20.0)
    d = tr.delta + np.radians([2.0, 0.0, 10.0])  # 10 deg rudder and 2 deg sternplane, held
    ref = solve_ivp(
        lambda t, x: pl.derivatives(t, x, d),
        (0.0, 300.0),
        tr.x,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
    )
    run = simulate(pl, tr.x, d, 300.0, DEFAULT_DT_S)
    xr = ref.sol(run.t).T
    dpsi = np.degrees(np.max(np.abs(run.x[:, 8] - xr[:, 8])))
    dz = np.max(np.abs(run.x[:, 9] - xr[:, 9]))
    assert dpsi < 0.01 and dz < 0.01, f"RK4 dt={DEFAULT_DT_S}: max |dpsi|={dpsi:.3g} deg, |dz|={dz:.3g} ft"
    assert abs(np.degrees(run.x[-1, 8] - tr.x[8])) > 90.0, "the manoeuvre should be a real turn"
