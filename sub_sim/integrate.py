"""Fixed-step fourth-order Runge-Kutta integration (the integrator the thesis's SUBMODEL used).

Time in seconds; the state and input are in whatever units the plant uses (thesis units for
:mod:`sub_sim.plant`). The surface deflections are held constant over each step
(zero-order hold), as a digital controller with period ``dt`` would hold them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DEFAULT_DT_S", "rk4_step", "simulate", "Trajectory"]

#: Default RK4 step, s.  Chosen so that a 300 s manoeuvre differs from solve_ivp at
#: rtol=1e-10 by less than 0.01 deg and 0.01 ft (test_vehicle_integrate.py).
DEFAULT_DT_S = 0.1


def rk4_step(f, t, x, u, dt):
    """One classical RK4 step of ``xdot = f(t, x, u)`` with ``u`` held over the step.

    Parameters
    ----------
    f : callable
        ``f(t, x, u) -> xdot`` (array, same shape as ``x``).
    t : float
        Time at the start of the step, s.
    x : (n,) array
        State at ``t``.
    u : array
        Input held constant over the step.
    dt : float
        Step, s (> 0).

    Returns
    -------
    (n,) ndarray
        State at ``t + dt``.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"RK4 step dt must be a finite positive number of seconds, got {dt!r}")
    x = np.asarray(x, dtype=float)
    h2 = 0.5 * dt
    k1 = f(t, x, u)
    k2 = f(t + h2, x + h2 * k1, u)
    k3 = f(t + h2, x + h2 * k2, u)
    k4 = f(t + dt, x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


@dataclass
class Trajectory:
    """A simulated run.

    Attributes
    ----------
    t : (N,) ndarray
        Sample times, s.
    x : (N, n) ndarray
        States at ``t`` (plant units and order).
    delta : (N, 3) ndarray
        Surface deflections applied from each sample to the next, rad.
    """

    t: np.ndarray
    x: np.ndarray
    delta: np.ndarray


def simulate(plant, x0, delta_fn, t_end, dt=DEFAULT_DT_S, t0=0.0):
    """Integrate a plant with fixed-step RK4 from ``t0`` to ``t_end``.

    Parameters
    ----------
    plant : object
        Anything with ``derivatives(t, x, delta)`` (:class:`sub_sim.plant.NonlinearPlant`,
        :class:`sub_sim.plant.LinearPlant`).
    x0 : (n,) array
        Initial state (plant units).
    delta_fn : callable or array
        ``delta_fn(t, x) -> (3,)`` surface deflections in rad (sternplane, fairwater, rudder),
        sampled at the start of each step; or a constant (3,) array.
    t_end : float
        Final time, s.
    dt : float
        RK4 step, s.
    t0 : float
        Initial time, s.

    Returns
    -------
    Trajectory
    """
    if not (math.isfinite(t_end) and t_end >= t0):
        raise ValueError(f"t_end must be finite and >= t0={t0} s, got {t_end!r}")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a finite positive number of seconds, got {dt!r}")
    n_steps = int(round((t_end - t0) / dt))
    if not math.isclose(n_steps * dt, t_end - t0, rel_tol=1e-9, abs_tol=1e-9):
        raise ValueError(f"duration {t_end - t0} s is not a whole number of steps dt={dt} s")
    x = np.array(x0, dtype=float)
    const = None if callable(delta_fn) else np.asarray(delta_fn, dtype=float)
    ts = t0 + dt * np.arange(n_steps + 1)
    xs = np.empty((n_steps + 1, x.size))
    ds = np.empty((n_steps + 1, 3))
    f = plant.derivatives
    for k in range(n_steps + 1):
        t = ts[k]
        d = const if const is not None else np.asarray(delta_fn(t, x), dtype=float)
        xs[k] = x
        ds[k] = d
        if k < n_steps:
            x = rk4_step(f, t, x, d, dt)
    return Trajectory(t=ts, x=xs, delta=ds)
