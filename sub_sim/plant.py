"""Plants behind one interface: the nonlinear 6-DOF vehicle and a linear model.

Both expose ``n_states``, ``derivatives(t, x, delta)``, ``trim(speed_kt)`` and
``measure(x, rng=None)``, so linear and nonlinear runs go through the same integrator,
controller and nodes (the thesis compares the two throughout).

State (thesis units, first 12 entries common to both plants)::

    0 u  1 v  2 w  (ft/s)   3 p  4 q  5 r  (rad/s)   6 phi  7 theta  8 psi  (rad)
    9 z (ft, down)   10 x (ft, north)   11 y (ft, east)

The nonlinear plant adds ``12 u_c`` (ft/s; the constant shaft speed, expressed as the speed it
gives in straight flight, set by :meth:`NonlinearPlant.trim`) and, with ``vortex=True``,
``13 v_fw`` (ft/s; the lagged crossflow at the sail).  Inputs
``delta = (sternplane, fairwater, rudder)`` rad: + sternplane dives, + rudder turns to port.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import dynamics
from .environment import Environment
from .kinematics import position_rates
from .linear_model import LinearModel
from .trim import Trim, check_speed, trim_nonlinear
from .units import fps_to_kt, kt_to_fps
from .vehicle import DEFAULT_VEHICLE_PATH, Vehicle, load_vehicle

__all__ = [
    "NonlinearPlant",
    "NonlinearFleet",
    "LinearPlant",
    "Trim",
    "N_COMMON_STATES",
    "STATE_NAMES",
    "DEFAULT_VORTEX_VEHICLE_PATH",
]

N_COMMON_STATES = 12
STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "z", "x", "y")
DEFAULT_VORTEX_VEHICLE_PATH = DEFAULT_VEHICLE_PATH.with_name("thesis_vehicle_vortex.yaml")


class _PlantBase:
    environment: Environment

    def measure(self, x, rng=None):
        """Measured (heading rad in (-pi, pi], depth ft), with the environment's seeded noise.

        ``rng`` (a :class:`numpy.random.Generator`) overrides the environment's generator.
        """
        return self.environment.measure(x[8], x[9], rng=rng)


class NonlinearPlant(_PlantBase):
    """The nonlinear vehicle of Appendix A with the project's identified coefficients.

    Parameters
    ----------
    vehicle : Vehicle, str, Path or None
        Coefficients (default ``config/vehicle/thesis_vehicle.yaml``; with ``vortex=True`` and no
        vehicle, ``config/vehicle/thesis_vehicle_vortex.yaml``, calibrated with the vortex on).
    environment : Environment or None
        Current and sensor noise (default: none).
    vortex : bool
        Include the fairwater vortex memory (one extra state).
    """

    def __init__(self, vehicle=None, environment=None, vortex=False):
        if vehicle is None:
            vehicle = load_vehicle(DEFAULT_VORTEX_VEHICLE_PATH if vortex else None)
        elif isinstance(vehicle, (str, Path)):
            vehicle = load_vehicle(vehicle)
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle must be a Vehicle, a path or None, got {type(vehicle).__name__}")
        if vortex and vehicle.c["Cv"] == 0.0:
            raise ValueError(
                f"vehicle {vehicle.name!r} has vortex coefficient Cv=0, so vortex=True would change "
                f"nothing; use {DEFAULT_VORTEX_VEHICLE_PATH.name} (calibrated with the vortex on)"
            )
        self.vehicle = vehicle
        self.environment = environment if environment is not None else Environment()
        self.vortex = bool(vortex)
        self._f = dynamics.make_derivatives(vehicle, vortex=self.vortex, environment=self.environment)
        self.n_states = self._f.n_states
        self._trims = {}

    def __repr__(self):
        return f"NonlinearPlant(vehicle={self.vehicle.name!r}, vortex={self.vortex})"

    def derivatives(self, t, x, delta):
        """State derivative at time ``t`` s, state ``x``, deflections ``delta`` rad.

        Raises ValueError for a non-finite state or input (naming it and the allowed range).
        """
        return self._f(t, x, delta)

    def initial_state(self, u_fps):
        """Straight-flight state at ``u_fps`` ft/s with the shaft speed set for it (not trimmed)."""
        x = np.zeros(self.n_states)
        x[0] = u_fps
        x[dynamics.IDX_SHAFT] = u_fps
        return x

    def trim(self, speed_kt):
        """Straight, level trim at ``speed_kt`` (5..30 kt); see :func:`sub_sim.trim.trim_nonlinear`."""
        s = check_speed(speed_kt)
        if s not in self._trims:
            self._trims[s] = trim_nonlinear(self, s)
        tr = self._trims[s]
        return Trim(x=tr.x.copy(), delta=tr.delta.copy(), speed_kt=tr.speed_kt, residual=tr.residual)

    @staticmethod
    def set_speed_command(x, speed_kt):
        """A copy of ``x`` with the shaft speed set for ``speed_kt`` (5..30 kt)."""
        s = check_speed(speed_kt)
        y = np.array(x, dtype=float)
        y[dynamics.IDX_SHAFT] = kt_to_fps(s)
        return y


class LinearPlant(_PlantBase):
    """A linear model (e.g. the thesis's corrected 5/10/20 kt models) behind the plant interface.

    ``d/dt [u..z] = A (x - x0) + B (delta - u0)`` on the first ten states; the horizontal
    position ``x`` (north), ``y`` (east) is integrated from the body velocities with the exact
    rotation (for track plots), plus the current.

    Parameters
    ----------
    model : LinearModel
    environment : Environment or None
    """

    n_states = N_COMMON_STATES

    def __init__(self, model, environment=None):
        if not isinstance(model, LinearModel):
            raise TypeError(f"model must be a LinearModel, got {type(model).__name__}")
        self.model = model
        self.environment = environment if environment is not None else Environment()
        self._A = np.array(model.A, dtype=float)
        self._B = np.array(model.B, dtype=float)
        self._x0 = np.array(model.x0, dtype=float)
        self._u0 = np.array(model.u0, dtype=float)

    def __repr__(self):
        return f"LinearPlant(model at {self.model.speed_kt} kt, source={self.model.source!r})"

    def derivatives(self, t, x, delta):
        """State derivative (see class docstring); ValueError for non-finite x or delta."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_COMMON_STATES,):
            raise ValueError(f"state must have {N_COMMON_STATES} entries, got shape {x.shape}")
        d = np.asarray(delta, dtype=float)
        if d.shape != (3,):
            raise ValueError(f"delta must be 3 numbers (sternplane, fairwater, rudder) rad, got {delta!r}")
        if not np.all(np.isfinite(x)):
            bad = np.flatnonzero(~np.isfinite(x)).tolist()
            raise ValueError(f"non-finite state at t={t} s, indices {bad} (every state must be finite)")
        if not np.all(np.isfinite(d)):
            raise ValueError(
                f"non-finite surface deflection at t={t} s: delta={delta!r} rad (allowed: finite, |delta| <= pi/2)"
            )
        out = np.empty(N_COMMON_STATES)
        out[:10] = self._A @ (x[:10] - self._x0) + self._B @ (d - self._u0)
        n, e, _ = position_rates(x[0], x[1], x[2], x[6], x[7], x[8])
        if self.environment.has_current:
            cn, ce = self.environment.current(t)
            n += cn
            e += ce
        out[10] = n
        out[11] = e
        return out

    def trim(self, speed_kt):
        """The model's own trim point; ``speed_kt`` must be the model's speed (5..30 kt).

        The thesis labels its models 5/10/20 kt; the label or the trim speed u0 in knots is
        accepted.
        """
        s = check_speed(speed_kt)
        label = float(self.model.speed_kt)
        actual = fps_to_kt(self._x0[0])
        if not (math.isclose(s, label, abs_tol=1e-6) or math.isclose(s, actual, abs_tol=1e-6)):
            raise ValueError(
                f"this linear plant is linearized at {label} kt (u0={self._x0[0]:.4g} ft/s); "
                f"it has no trim at speed_kt={speed_kt!r}"
            )
        x = np.zeros(N_COMMON_STATES)
        x[:10] = self._x0
        return Trim(x=x, delta=self._u0.copy(), speed_kt=label, residual=0.0)


class NonlinearFleet:
    """N nonlinear vehicles advanced together: states (N, n), deflections (N, 3).

    Row ``i`` evolves exactly as ``NonlinearPlant(vehicles[i], Environment(current of row i))``
    would (the same equations, :func:`sub_sim.dynamics.make_fleet_derivatives`), so a
    Monte Carlo campaign of perturbed vehicles runs as one array computation.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        One per row (they share the crossflow stations).
    vortex : bool
        Include the fairwater vortex memory.
    current_fps : (N, 2) array or None
        Current (north, east) per vehicle, ft/s.
    drift_period_s : float or None
        Reversing-current period common to all, s.
    """

    def __init__(self, vehicles, vortex=False, current_fps=None, drift_period_s=None):
        self.vehicles = list(vehicles)
        self.vortex = bool(vortex)
        self._f = dynamics.make_fleet_derivatives(
            self.vehicles, vortex=self.vortex, current_fps=current_fps, drift_period_s=drift_period_s
        )
        self.n_states = self._f.n_states
        self.n_vehicles = len(self.vehicles)

    def derivatives(self, t, x, delta):
        """State derivatives (N, n) at time ``t`` s of states ``x`` (N, n), deflections ``delta`` (N, 3) rad."""
        return self._f(t, x, delta)

    def initial_state(self, u_fps):
        """Straight-flight states (N, n) at ``u_fps`` ft/s with the shaft speed set for it."""
        x = np.zeros((self.n_vehicles, self.n_states))
        x[:, 0] = u_fps
        x[:, dynamics.IDX_SHAFT] = u_fps
        return x

    def trim(self, speed_kt, tol=1e-13, max_iter=30):
        """Straight, level trims of all vehicles at ``speed_kt``: ``(x (N, n), delta (N, 3))``.

        The unknowns and equations of :func:`sub_sim.trim.trim_nonlinear`, solved for all rows at
        once by Newton's method (central-difference Jacobians of the fleet derivatives) from the
        first vehicle's trim; raises ValueError when a row does not converge.
        """
        s = check_speed(speed_kt)
        base = NonlinearPlant(self.vehicles[0], vortex=self.vortex).trim(s)
        nv = self.n_vehicles
        x = np.tile(base.x, (nv, 1))
        y = np.zeros((nv, 10))
        y[:, :8] = base.x[:8]
        y[:, 8] = base.delta[0]
        y[:, 9] = base.delta[2]

        def resid(yy):
            xx = x.copy()
            xx[:, :8] = yy[:, :8]
            d = np.zeros((nv, 3))
            d[:, 0] = yy[:, 8]
            d[:, 2] = yy[:, 9]
            xd = self._f(0.0, xx, d)
            return np.concatenate([xd[:, :8], xd[:, 8:10]], axis=1)

        r = resid(y)
        for _ in range(max_iter):
            if np.max(np.abs(r)) < tol:
                break
            J = np.empty((nv, 10, 10))
            for j in range(10):
                hj = 1e-6 * np.maximum(1.0, np.abs(y[:, j]))
                yp, ym = y.copy(), y.copy()
                yp[:, j] += hj
                ym[:, j] -= hj
                J[:, :, j] = (resid(yp) - resid(ym)) / (2.0 * hj)[:, None]
            y = y - np.linalg.solve(J, r[:, :, None])[:, :, 0]
            r = resid(y)
        res = np.max(np.abs(r), axis=1)
        if not np.all(res < 1e-8):
            bad = np.flatnonzero(~(res < 1e-8))
            raise ValueError(
                f"no trim found at speed_kt={s} for vehicles {bad[:10].tolist()}: residual {res[bad[0]]:.3g}"
            )
        x[:, :8] = y[:, :8]
        delta = np.zeros((nv, 3))
        delta[:, 0] = y[:, 8]
        delta[:, 2] = y[:, 9]
        return x, delta

    @staticmethod
    def set_speed_command(x, speed_kt):
        """A copy of ``x`` (N, n) with every shaft speed set for ``speed_kt`` (5..30 kt)."""
        s = check_speed(speed_kt)
        y = np.array(x, dtype=float)
        y[:, dynamics.IDX_SHAFT] = kt_to_fps(s)
        return y
