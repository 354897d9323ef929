"""Discrete-time, gain-scheduled model-based compensator (Milliken 1984, eqs. 4.4-4.5).

Continuous compensator of the thesis::

    z' = (A - B G - H C) z - H e,   u = -G z,   e = r - y

with the 12-state augmented model (Table 2.1 states, then the sternplane and
rudder lag outputs).  ``u`` is the lag INPUT; the actuator applies the
0.1 rad/s lag (plus rate and travel limits), so the lag output is the surface
deflection.  Written as an estimator, ``z' = A z + B u - H (C z + e)``: ``z``
estimates the state deviation from the reference and ``-e - C z`` is the
innovation.

Discretization (period ``Ts``, default 0.1 s): zero-order hold.  The command
``u_k`` is held by the actuator over ``[t_k, t_k + Ts)``, so ZOH is the exact
discretization of the model part ``A z + B u``; the error is sampled and held
over the same period.  Per update::

    z_k[lags] = delta_actual_k          # anti-windup: the estimator sees the real surfaces
    u_k       = -G z_k
    z_{k+1}   = Phi z_k + Gamma u_k - Gamma_H (C z_k + e_k)

with ``[Phi, Gamma, Gamma_H] = zoh(A, [B, H], Ts)`` (:func:`scipy.signal.cont2discrete`).
In the linear, unsaturated case the lag states of the estimate equal the
actual deflections (``H`` has no lag rows in the thesis's designs), so this is
the thesis's compensator; under rate/travel saturation the estimate follows
the real surfaces instead of winding up.

Scheduling in discrete time: the continuous ``(A, G, H)`` are interpolated in
speed (:class:`sub_autopilot.schedule.GainSchedule`), discretized exactly at
the nodes of a fine speed grid (default 0.05 kt, design speeds always nodes),
and the discrete matrices are interpolated linearly between nodes.  That keeps
the compensator continuous in speed, deterministic (the grid is computed once
at construction), and cheap per update (two small matrix-vector products).
Speeds outside the schedule are clamped to the nearest design and flagged
(:attr:`DiscreteMBC.speed_clamped`), never extrapolated.

Units: errors psi in rad, z in ft; deflections and commands in rad, deviations
from trim; speed in knots; period in seconds.
"""
from __future__ import annotations

import bisect
import math

import numpy as np
from threadpoolctl import threadpool_limits

from .schedule import GainSchedule, error_limits

__all__ = ["DiscreteMBC", "discretize", "error_limits", "clip_errors"]


def clip_errors(error_psi_rad: float, error_z_ft: float, speed_kt: float):
    """Clip tracking errors to the thesis's error limits at ``speed_kt`` (see :func:`error_limits`).

    Returns ``(psi_rad, z_ft, clipped)`` with ``clipped`` True when either was limited.
    """
    lp, lz = error_limits(speed_kt)
    ep = min(max(float(error_psi_rad), -lp), lp)
    ez = min(max(float(error_z_ft), -lz), lz)
    return ep, ez, (ep != error_psi_rad) or (ez != error_z_ft)


def discretize(A, B, C, G, H, period_s: float):
    """ZOH discretization of the compensator at one speed.

    Parameters
    ----------
    A (n, n), B (n, 2), C (2, n), G (2, n), H (n, 2) : array_like
        Augmented model and gains, thesis units.
    period_s : float
        Controller period Ts, s.

    Returns
    -------
    K : (2 + n, n + 2) ndarray
        Update matrix acting on ``[z_k (with lag states set to the actual deflections); e_k]``
        and giving ``[u_k; z_{k+1}]``: ``u_k = -G z_k``,
        ``z_{k+1} = (Phi - Gamma G - Gamma_H C) z_k - Gamma_H e_k``.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    G = np.asarray(G, float)
    H = np.asarray(H, float)
    n = A.shape[0]
    # Imported here: scipy.signal costs ~80 MB and ~0.8 s at import, and the actuator node
    # reaches this module through the fault injector without ever discretizing anything.
    from scipy.signal import cont2discrete   # noqa: PLC0415
    phi, gam, _, _, _ = cont2discrete((A, np.hstack([B, H]), np.zeros((1, n)), np.zeros((1, 4))),
                                      period_s, method="zoh")
    gam_u, gam_h = gam[:, :2], gam[:, 2:]
    K = np.zeros((2 + n, n + 2))
    K[:2, :n] = -G
    K[2:, :n] = phi - gam_u @ G - gam_h @ C
    K[2:, n:] = -gam_h
    return K


class DiscreteMBC:
    """Gain-scheduled discrete model-based compensator with anti-windup lag states.

    Parameters
    ----------
    schedule : GainSchedule
        Continuous designs and their interpolation in speed.
    period_s : float
        Controller period Ts, s (default 0.1).  The caller must call :meth:`update`
        once per period.
    grid_step_kt : float
        Largest spacing of the speed grid on which the discretized matrices are cached, kt.

    Attributes
    ----------
    scheduled_speed_kt : float
        Speed used at the last update (after clamping), kt.
    speed_clamped : bool
        True when the last update's speed was outside :attr:`GainSchedule.speed_range_kt`.
    innovation : (2,) ndarray
        ``(y - r) - C z`` at the last update: psi rad, z ft.
    """

    def __init__(self, schedule: GainSchedule, period_s: float = 0.1, grid_step_kt: float = 0.05):
        ts = float(period_s)
        if not math.isfinite(ts) or ts <= 0.0:
            raise ValueError(f"period_s must be a positive finite period in s, got {period_s!r}")
        step = float(grid_step_kt)
        if not math.isfinite(step) or step <= 0.0:
            raise ValueError(f"grid_step_kt must be positive, got {grid_step_kt!r}")
        self.schedule = schedule
        self.period_s = ts
        self.n = schedule.n_states
        C = schedule.C
        self._lags = slice(self.n - 2, self.n)
        # Speed grid: each interval between design speeds split evenly, design speeds are nodes.
        sp = schedule.speeds_kt
        nodes = [sp[0]]
        for a, b in zip(sp[:-1], sp[1:]):
            k = max(1, int(math.ceil((b - a) / step - 1e-9)))
            nodes.extend(a + (b - a) * np.arange(1, k + 1) / k)
        nodes[-1] = sp[-1]
        self.grid_kt = tuple(float(s) for s in nodes)
        mats = []
        # 12x12 matrix exponentials: one BLAS thread is fastest, and several threads on a
        # loaded 2-core machine spin for tens of ms per call (measured 80 ms vs 1-10 s for the grid).
        with threadpool_limits(limits=1, user_api="blas"):
            for s in self.grid_kt:
                A, G, H = schedule.at(s)
                mats.append(discretize(A, schedule.B, C, G, H, ts))
        self._K = mats
        self._dK = [mats[i + 1] - mats[i] for i in range(len(mats) - 1)]
        self._v = np.zeros(self.n + 2)
        self.scheduled_speed_kt = float(sp[0])
        self.speed_clamped = False
        self.innovation = np.zeros(2)
        self._C = np.asarray(C, float)
        self.reset()

    def reset(self, delta_actual=(0.0, 0.0)):
        """Zero the estimate (deviations from trim) and set its lag states to ``delta_actual`` (rad).

        After a restart the compensator thus believes the vehicle is on its reference with
        the surfaces where they actually are; its first command drives the deflections back
        through the lag (at 20 kt ``u = -G[:, 10:] delta``, about -21 times the sternplane
        deflection), so the surfaces move at most at the actuator's rate limit.
        """
        d = self._deltas(delta_actual)
        self.z = np.zeros(self.n)
        self.z[self._lags] = d
        self.innovation = np.zeros(2)

    def _deltas(self, delta_actual):
        d = np.asarray(delta_actual, dtype=float).ravel()
        if d.size == 3:            # (sternplane, fairwater, rudder)
            d = d[[0, 2]]
        if d.size != 2 or not np.all(np.isfinite(d)):
            raise ValueError(f"delta_actual must be 2 finite deflections [sternplane, rudder] rad "
                             f"(or 3 with fairwater), got {delta_actual!r}")
        return d

    def matrices_at(self, speed_kt: float) -> np.ndarray:
        """Update matrix (see :func:`discretize`) at ``speed_kt`` after clamping, interpolated on the grid."""
        s, _ = self.schedule.clamp(speed_kt)
        grid = self.grid_kt
        if len(grid) == 1:
            return self._K[0]
        i = min(max(bisect.bisect_right(grid, s) - 1, 0), len(grid) - 2)
        w = (s - grid[i]) / (grid[i + 1] - grid[i])
        return self._K[i] + w * self._dK[i]

    def update(self, error_psi_rad: float, error_z_ft: float, delta_actual, speed_kt: float) -> np.ndarray:
        """One controller period.

        Parameters
        ----------
        error_psi_rad : float
            Heading error ``reference - measured``, rad, wrapped and already clipped by the caller.
        error_z_ft : float
            Depth error ``reference - measured``, ft (positive: go deeper), already clipped.
        delta_actual : (2,) array_like
            Actual surface deflections [sternplane, rudder], rad, deviation from trim
            (a 3-vector [sternplane, fairwater, rudder] is accepted too).
        speed_kt : float
            Vehicle speed for the schedule, kt; clamped to the schedule's range (flagged).

        Returns
        -------
        (2,) ndarray
            Lag input command [sternplane, rudder], rad, deviation from trim.
        """
        ep = float(error_psi_rad)
        ez = float(error_z_ft)
        if not (math.isfinite(ep) and math.isfinite(ez)):
            raise ValueError(f"errors must be finite, got psi {error_psi_rad!r} rad, z {error_z_ft!r} ft")
        d = self._deltas(delta_actual)
        s = float(speed_kt)
        if not math.isfinite(s):
            raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
        lo, hi = self.schedule.speed_range_kt
        self.speed_clamped = s < lo or s > hi
        s = lo if s < lo else (hi if s > hi else s)
        self.scheduled_speed_kt = s
        grid = self.grid_kt
        n = self.n
        v = self._v
        z = self.z
        z[n - 2:] = d
        v[:n] = z
        v[n] = ep
        v[n + 1] = ez
        if len(grid) == 1:
            out = self._K[0] @ v
        else:
            i = bisect.bisect_right(grid, s) - 1
            i = 0 if i < 0 else (len(grid) - 2 if i > len(grid) - 2 else i)
            w = (s - grid[i]) / (grid[i + 1] - grid[i])
            out = self._K[i] @ v
            if w != 0.0:
                out += w * (self._dK[i] @ v)
        yhat = self._C @ z
        self.innovation = np.array([-ep - yhat[0], -ez - yhat[1]])
        self.z = out[2:]
        return out[:2].copy()

    @property
    def state(self) -> np.ndarray:
        """Copy of the estimate z (12,) at the start of the next update (lag states predicted)."""
        return self.z.copy()

    def restore(self, state) -> None:
        """Continue from a saved :attr:`state` (n,) -- a warm restart of the same compensator.

        ``z`` is the compensator's internal state, not an estimate of the vehicle's state
        relative to the orders: with clipped errors the reference it tracks moves with the
        vehicle.  A restart that zeroes it in mid-manoeuvre starts a slow, large excursion
        (20 kt linear loop, reset 3 s into the thesis step: 210 ft extra depth excursion);
        saving the state every period and restoring it reproduces the uninterrupted run.
        """
        z = np.asarray(state, dtype=float).ravel()
        if z.shape != (self.n,) or not np.all(np.isfinite(z)):
            raise ValueError(f"state must be {self.n} finite values, got shape {z.shape}")
        self.z = z.copy()
