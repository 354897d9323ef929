"""Trim: the equilibrium of straight, level flight at a given speed.

For the nonlinear plant the trim solves ``f(x, delta) = 0`` for the body velocities, rates,
roll and pitch angles and the sternplane deflection (fairwater fixed at zero, rudder chosen
to keep the heading steady), with the shaft speed set for ``speed_kt``.  Units: ft/s, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .units import kt_to_fps

__all__ = ["SPEED_RANGE_KT", "Trim", "check_speed", "trim_nonlinear"]

#: Modelled speed range, kt (the thesis: "a minimum speed of about five knots", "in excess of
#: thirty knots").
SPEED_RANGE_KT = (5.0, 30.0)


def check_speed(speed_kt):
    """Return ``speed_kt`` as float, or raise ValueError naming it and the modelled range."""
    try:
        s = float(speed_kt)
    except (TypeError, ValueError):
        raise ValueError(
            f"speed_kt must be a number in [{SPEED_RANGE_KT[0]}, {SPEED_RANGE_KT[1]}] kt, got {speed_kt!r}"
        ) from None
    lo, hi = SPEED_RANGE_KT
    if not (math.isfinite(s) and lo - 1e-9 <= s <= hi + 1e-9):
        raise ValueError(f"speed_kt={speed_kt!r} is outside the modelled range [{lo}, {hi}] kt")
    return s


@dataclass
class Trim:
    """A trim point.

    Attributes
    ----------
    x : (n_states,) ndarray
        Trim state in the plant's order and units (u v w p q r phi theta psi z x y [...]).
    delta : (3,) ndarray
        Trim surface deflections, rad (sternplane, fairwater, rudder).
    speed_kt : float
        Speed the trim was asked for, kt.
    residual : float
        Largest |acceleration| left at the trim, ft/s^2 or rad/s^2.
    """

    x: np.ndarray
    delta: np.ndarray
    speed_kt: float
    residual: float = 0.0


def trim_nonlinear(plant, speed_kt, tol=1e-10):
    """Trim a :class:`sub_sim.plant.NonlinearPlant` for straight, level flight.

    Unknowns: u, v, w, p, q, r, phi, theta, sternplane, rudder (fairwater held at zero);
    equations: the six accelerations, theta_dot, phi_dot, psi_dot and depth rate all zero.
    The shaft-speed state (index 12) is set to ``speed_kt`` in ft/s.
    """
    s = check_speed(speed_kt)
    uc = kt_to_fps(s)
    x = plant.initial_state(uc)

    def resid(y):
        xx = x.copy()
        xx[:8] = y[:8]
        d = (y[8], 0.0, y[9])
        xd = plant.derivatives(0.0, xx, d)
        return np.concatenate([xd[:8], xd[8:10]])

    y0 = np.zeros(10)
    y0[0] = uc
    from scipy import optimize  # noqa: PLC0415  (imported when a trim is solved, not with the module)

    sol = optimize.root(resid, y0, method="hybr", tol=tol)
    res = float(np.max(np.abs(resid(sol.x))))
    if not sol.success and res > 1e-8:
        raise ValueError(f"no trim found at speed_kt={s}: residual {res:.3g} ({sol.message})")
    xx = x.copy()
    xx[:8] = sol.x[:8]
    return Trim(x=xx, delta=np.array([sol.x[8], 0.0, sol.x[9]]), speed_kt=s, residual=res)
