"""The lockstep step: one control period of plant, controller and actuator, in a fixed order.

This is THE definition of a SIL period; the batch runner calls it in one
process, and the lockstep node graph reproduces it message for message
(docs/sil.md).  With ``Ts`` the controller period and ``t_k = k Ts``:

1. **sense** -- the plant publishes the measurement ``y_k`` of its state ``x_k``
   (heading, depth with the environment's seeded noise; speed through the
   water), stamped ``t_k`` (:func:`sense`).
2. **control** -- ``autopilot.step(t_k, y_k, delta_k) -> u_k``, where ``delta_k``
   is the actual deflection at ``t_k`` (the actuator's output at the end of
   the previous period; the initial deflection for ``k = 0``).  With the
   optional servo in series the controller receives the actuator's limited
   lag output instead (:meth:`LockstepStep.feedback`); without it the two are
   the same number.
3. **actuate** -- the actuator advances ``t_k -> t_{k+1}`` with ``u_k`` held:
   ``delta_{k+1} = actuator.step(u_k, Ts)``.
4. **integrate** -- the plant integrates ``[t_k, t_{k+1}]`` with the deflection
   linearly interpolated from ``delta_k`` to ``delta_{k+1}``, by ``n`` classical
   RK4 substeps of ``Ts / n`` (:func:`integrate_period`), giving ``x_{k+1}``.

Per period the messages are therefore: one measurement (plant -> controller),
one command (controller -> actuator), one actual deflection (actuator -> plant
and controller); the controller's ``delta_k`` is the actuator message of the
previous period.  Times are ``k * Ts`` computed from the integer ``k`` (no
accumulated rounding).

Units: thesis units inside (ft, ft/s, rad, s, kt for speed).
"""

from __future__ import annotations

import math

import numpy as np

from sub_sim.units import fps_to_kt

from ..autopilot import Measurement

__all__ = ["sense", "speed_kt_of", "integrate_period", "LockstepStep"]


def speed_kt_of(plant, x) -> float:
    """Forward speed through the water of state ``x``, kt (the schedule's variable).

    For a linear plant, the model's nominal speed label plus the deviation of u from
    its trim (the thesis's "20 kt" model trims at 33.33 ft/s = 19.75 kt, and is
    scheduled at 20 kt).
    """
    model = getattr(plant, "model", None)
    if model is not None:
        return float(model.speed_kt) + fps_to_kt(float(x[0]) - float(model.x0[0]))
    return fps_to_kt(float(x[0]))


def sense(plant, x, t, rng=None) -> Measurement:
    """Step 1: the measurement of state ``x`` at time ``t`` s (plant's seeded noise)."""
    psi, z = plant.measure(x, rng=rng)
    return Measurement(t=t, heading_rad=psi, depth_ft=z, speed_kt=speed_kt_of(plant, x))


def integrate_period(plant, t, x, delta0, delta1, period_s, substeps=1):
    """Step 4: integrate ``[t, t + period_s]`` with the deflection linear from ``delta0`` to ``delta1``.

    Parameters
    ----------
    plant : object with ``derivatives(t, x, delta)``
    t : float
        Start of the period, s.
    x : (n,) array
        State at ``t``.
    delta0, delta1 : (3,) arrays
        Actual deflections at ``t`` and ``t + period_s``, rad.
    period_s : float
        Period, s.
    substeps : int
        Number of RK4 substeps (>= 1).

    Returns
    -------
    (n,) ndarray
        State at ``t + period_s``.
    """
    n = int(substeps)
    if n < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps!r}")
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period_s must be finite and > 0 s, got {period_s!r}")
    d0 = np.asarray(delta0, dtype=float)
    d1 = np.asarray(delta1, dtype=float)
    f = plant.derivatives
    h = period_s / n
    h2 = 0.5 * h
    x = np.asarray(x, dtype=float)
    # Classical RK4 (as sub_sim.integrate.rk4_step) with the input evaluated where each stage
    # samples it: delta(t) linear in time, so the stage inputs are exact.
    da = d0
    for j in range(n):
        tj = t + j * h
        dm = d0 + ((j + 0.5) / n) * (d1 - d0)
        db = d1 if j == n - 1 else d0 + ((j + 1.0) / n) * (d1 - d0)
        k1 = f(tj, x, da)
        k2 = f(tj + h2, x + h2 * k1, dm)
        k3 = f(tj + h2, x + h2 * k2, dm)
        k4 = f(tj + h, x + h * k3, db)
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        da = db
    return x


class LockstepStep:
    """Plant state, actuator and autopilot advanced one period at a time (see module docstring).

    Parameters
    ----------
    plant : NonlinearPlant or LinearPlant
    autopilot : Autopilot or None
        None when the controller is dead (fault injection): the actuator keeps its last command.
    actuator : ActuatorModel
    x0 : (n,) array
        Initial plant state.
    period_s : float
        Controller period Ts, s.
    substeps : int
        RK4 substeps per period.
    """

    def __init__(self, plant, autopilot, actuator, x0, period_s=0.1, substeps=1):
        ts = float(period_s)
        if not (math.isfinite(ts) and ts > 0.0):
            raise ValueError(f"period_s must be finite and > 0 s, got {period_s!r}")
        self.plant = plant
        self.autopilot = autopilot
        self.actuator = actuator
        self.period_s = ts
        self.substeps = int(substeps)
        self.k = 0
        self.x = np.array(x0, dtype=float)
        self.delta = actuator.actual
        self.command = self.delta.copy()
        self.status = None

    @property
    def t(self) -> float:
        """Time of the present sample ``t_k = k Ts``, s."""
        return self.k * self.period_s

    def sense(self) -> Measurement:
        """Step 1 for the present sample."""
        return sense(self.plant, self.x, self.t)

    def feedback(self) -> np.ndarray:
        """The deflections the controller receives at ``t_k``: the actuator's lag output, rad.

        Without the servo this is the physical deflection ``delta_k`` itself.  With the
        Table 4.1 servo in series it is the rate/travel-limited lag output that the servo
        follows: the lag is part of the compensation (thesis eq. 4.20, ``K = G_A K_LQG``),
        and its limited output is what the estimator's lag states stand for.  Feeding the
        estimator the servo position instead degrades the loop badly (the lag states are
        reset each period to a value 0.6 s behind, times G_lag ~ 21): measured, the 20 kt
        step ends at 9.2 deg / 125.7 ft instead of 9.9 deg / 130.1 ft at 300 s.
        """
        return self.actuator.lag_output

    def control(self, measurement, delta_seen=None):
        """Step 2: the autopilot's command (the previous command if the controller is dead)."""
        if self.autopilot is not None:
            d = self.feedback() if delta_seen is None else delta_seen
            self.command, self.status = self.autopilot.step(self.t, measurement, d)
        return self.command

    def actuate(self, command=None):
        """Step 3: advance the actuator one period with ``command`` (default: the controller's)."""
        c = self.command if command is None else command
        return self.actuator.step(c, self.period_s)

    def integrate(self, delta_next):
        """Step 4: integrate the plant over the period and move to the next sample."""
        self.x = integrate_period(self.plant, self.t, self.x, self.delta, delta_next, self.period_s, self.substeps)
        self.delta = np.asarray(delta_next, dtype=float)
        self.k += 1
        return self.x

    def step(self):
        """One whole period without faults: sense, control, actuate, integrate."""
        y = self.sense()
        self.control(y)
        self.integrate(self.actuate())
        return y
