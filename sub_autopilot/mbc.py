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

Integral action and feedforward (designs of :mod:`sub_autopilot.design.ltr` with
``integrator_rad_s``; beyond the thesis).  The estimator then has 14 states and
is driven by ``e_d = e + xi``, where the controller integrates its own error,
``xi_{k+1} = xi_k + Ts wi e_k`` (forward Euler, ``wi`` scheduled like the gains):
the flown compensator is ``K_LQG(s) (1 + wi/s)``.  Anti-windup: a channel's
integrator is held while the caller says so (its surface at its travel limit,
its reference moving) and is clamped to ``integrator_limit``.  A feedforward
lag input ``u_ff`` (sternplane, rudder) is added to the command; the estimator
works on the deviation from the feedforward's own trajectory (two degrees of
freedom), so its lag states are the actual deflections minus the exact lag
response to ``u_ff``.  Without integral action and feedforward this is the
thesis's compensator, to the bit.

Units: errors psi in rad, z in ft; deflections and commands in rad, deviations
from trim; speed in knots; period in seconds.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from threadpoolctl import threadpool_limits

from .schedule import GainSchedule

__all__ = ["DiscreteMBC", "MBCBank", "discretize", "cache_dir", "schedule_key", "CACHE_ENV"]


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
    from scipy.signal import cont2discrete  # noqa: PLC0415

    phi, gam, _, _, _ = cont2discrete(
        (A, np.hstack([B, H]), np.zeros((1, n)), np.zeros((1, 4))), period_s, method="zoh"
    )
    gam_u, gam_h = gam[:, :2], gam[:, 2:]
    K = np.zeros((2 + n, n + 2))
    K[:2, :n] = -G
    K[2:, :n] = phi - gam_u @ G - gam_h @ C
    K[2:, n:] = -gam_h
    return K


#: Environment variable naming the compensator cache directory (tests point it at a temp dir).
CACHE_ENV = "SUB_AUTOPILOT_CACHE_DIR"
_CACHE_FORMAT = 1


def cache_dir():
    """The compensator cache directory: ``$SUB_AUTOPILOT_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/sub_autopilot``, else ``~/.cache/sub_autopilot`` (works after a pip install)."""
    import os  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    d = os.environ.get(CACHE_ENV)
    if d:
        return Path(d)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "sub_autopilot"


def schedule_key(schedule, period_s, grid_kt) -> str:
    """SHA-256 of everything the discretized grid depends on: each design's (A, G, H), B, C,
    the speeds, the period, the grid and the versions of the code that computes it."""
    import hashlib  # noqa: PLC0415

    import scipy  # noqa: PLC0415

    h = hashlib.sha256()
    h.update(f"format {_CACHE_FORMAT} numpy {np.__version__} scipy {scipy.__version__}".encode())
    h.update(np.asarray([period_s, *grid_kt], dtype=float).tobytes())
    h.update(np.ascontiguousarray(schedule.B, dtype=float).tobytes())
    h.update(np.ascontiguousarray(schedule.C, dtype=float).tobytes())
    for s in schedule.speeds_kt:
        h.update(np.float64(s).tobytes())
        for m in schedule.at(s):
            h.update(np.ascontiguousarray(m, dtype=float).tobytes())
    return h.hexdigest()


def _cache_file(schedule, period_s, grid_kt):
    key = schedule_key(schedule, period_s, grid_kt)
    return cache_dir() / f"compensator-{key[:40]}.npz", key


def _checksum(K) -> str:
    import hashlib  # noqa: PLC0415

    return hashlib.sha256(np.ascontiguousarray(K, dtype=float).tobytes()).hexdigest()


def _cached_grid(schedule, period_s, grid_kt, cache):
    """The cached grid matrices (list of arrays), or None (no cache, no entry, or a bad entry)."""
    if not cache:
        return None
    try:
        path, key = _cache_file(schedule, period_s, grid_kt)
        if not path.exists():
            return None
        with np.load(path, allow_pickle=False) as z:
            K = np.array(z["K"], dtype=float)
            ok = (
                str(z["key"]) == key
                and str(z["checksum"]) == _checksum(K)
                and K.shape == (len(grid_kt), 2 + schedule.n_states, schedule.n_states + 2)
                and bool(np.all(np.isfinite(K)))
            )
    except Exception:  # noqa: BLE001  (a corrupt entry of any kind is rebuilt, never trusted)
        return None
    return list(K) if ok else None


def _store_grid(schedule, period_s, grid_kt, mats, cache):
    """Write the grid atomically (temp file + rename); any failure leaves no entry."""
    if not cache:
        return
    import os  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    try:
        path, key = _cache_file(schedule, period_s, grid_kt)
        path.parent.mkdir(parents=True, exist_ok=True)
        K = np.array(mats, dtype=float)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, K=K, key=np.array(key), checksum=np.array(_checksum(K)))
        os.replace(tmp, path)
    except OSError:
        return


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
    cache : bool
        Keep the discretized grid in the user's cache directory (:func:`cache_dir`), keyed by a
        hash of the schedule's contents, the period and the grid, and reuse it (default True).
        An entry that does not read back whole (wrong key, shape, non-finite or checksum) is
        rebuilt and replaced, never used; an unwritable directory just means no cache.

    Attributes
    ----------
    scheduled_speed_kt : float
        Speed used at the last update (after clamping), kt.
    speed_clamped : bool
        True when the last update's speed was outside :attr:`GainSchedule.speed_range_kt`.
    innovation : (2,) ndarray
        ``(y - r) - C z`` at the last update: psi rad, z ft.
    """

    def __init__(self, schedule: GainSchedule, period_s: float = 0.1, grid_step_kt: float = 0.05, cache=True):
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
        mats = _cached_grid(schedule, ts, self.grid_kt, cache)
        if mats is None:
            mats = []
            # 12x12 matrix exponentials: one BLAS thread is fastest, and several threads on a
            # loaded 2-core machine spin for tens of ms per call (measured 80 ms vs 1-10 s for the grid).
            with threadpool_limits(limits=1, user_api="blas"):
                for s in self.grid_kt:
                    A, G, H = schedule.at(s)
                    mats.append(discretize(A, schedule.B, C, G, H, ts))
            _store_grid(schedule, ts, self.grid_kt, mats, cache)
        self._K = mats
        self._dK = [mats[i + 1] - mats[i] for i in range(len(mats) - 1)]
        self._v = np.zeros(self.n + 2)
        self.integral = bool(schedule.integral)
        self._wi = [schedule.integrator_rad_s(s) for s in self.grid_kt]
        self._ff_decay = math.exp(-schedule.lag_rad_s * ts)
        self.integrator_limit = (math.inf, math.inf)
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
        self.xi = [0.0, 0.0]  # error integrators (psi rad, z ft), integral action only
        self.ff_lag = [0.0, 0.0]  # the feedforward's lag output (sternplane, rudder), rad

    def _deltas(self, delta_actual):
        d = np.asarray(delta_actual, dtype=float).ravel()
        if d.size == 3:  # (sternplane, fairwater, rudder)
            d = d[[0, 2]]
        if d.size != 2 or not np.all(np.isfinite(d)):
            raise ValueError(
                f"delta_actual must be 2 finite deflections [sternplane, rudder] rad "
                f"(or 3 with fairwater), got {delta_actual!r}"
            )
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

    def update(
        self,
        error_psi_rad: float,
        error_z_ft: float,
        delta_actual,
        speed_kt: float,
        feedforward=None,
        hold=(False, False),
    ) -> np.ndarray:
        """One controller period.

        Parameters
        ----------
        error_psi_rad : float
            Heading error ``reference - measured``, rad, wrapped and already limited by the caller.
        error_z_ft : float
            Depth error ``reference - measured``, ft (positive: go deeper), already limited.
        delta_actual : (2,) array_like
            Actual surface deflections [sternplane, rudder], rad, deviation from trim
            (a 3-vector [sternplane, fairwater, rudder] is accepted too).
        speed_kt : float
            Vehicle speed for the schedule, kt; clamped to the schedule's range (flagged).
        feedforward : (2,) or None
            Feedforward lag input [sternplane, rudder], rad, added to the command (None: zero).
        hold : (bool, bool)
            Hold the heading and depth integrators this period (anti-windup; integral action only).

        Returns
        -------
        (2,) ndarray
            Lag input command [sternplane, rudder], rad, deviation from trim (feedforward included).
        """
        ep = float(error_psi_rad)
        ez = float(error_z_ft)
        if not (math.isfinite(ep) and math.isfinite(ez)):
            raise ValueError(f"errors must be finite, got psi {error_psi_rad!r} rad, z {error_z_ft!r} ft")
        d = self._deltas(delta_actual)
        s = float(speed_kt)
        if not math.isfinite(s):
            raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
        if feedforward is None:
            fs = fr = 0.0
        else:
            fs, fr = float(feedforward[0]), float(feedforward[1])
            if not (math.isfinite(fs) and math.isfinite(fr)):
                raise ValueError(f"feedforward must be finite, got {feedforward!r}")
        lo, hi = self.schedule.speed_range_kt
        self.speed_clamped = s < lo or s > hi
        s = lo if s < lo else (hi if s > hi else s)
        self.scheduled_speed_kt = s
        grid = self.grid_kt
        n = self.n
        v = self._v
        z = self.z
        fl = self.ff_lag
        z[n - 2] = d[0] - fl[0]
        z[n - 1] = d[1] - fl[1]
        v[:n] = z
        xi = self.xi
        v[n] = ep + xi[0]
        v[n + 1] = ez + xi[1]
        if len(grid) == 1:
            i, w = 0, 0.0
            out = self._K[0] @ v
        else:
            i = bisect.bisect_right(grid, s) - 1
            i = 0 if i < 0 else (len(grid) - 2 if i > len(grid) - 2 else i)
            w = (s - grid[i]) / (grid[i + 1] - grid[i])
            out = self._K[i] @ v
            if w != 0.0:
                out += w * (self._dK[i] @ v)
        yhat = self._C @ z
        self.innovation = np.array([-v[n] - yhat[0], -v[n + 1] - yhat[1]])
        self.z = out[2:]
        if self.integral:
            wi = self._wi[i] if w == 0.0 else (1.0 - w) * self._wi[i] + w * self._wi[i + 1]
            k = self.period_s * wi
            lim = self.integrator_limit
            if not hold[0]:
                x = xi[0] + k * ep
                xi[0] = lim[0] if x > lim[0] else (-lim[0] if x < -lim[0] else x)
            if not hold[1]:
                x = xi[1] + k * ez
                xi[1] = lim[1] if x > lim[1] else (-lim[1] if x < -lim[1] else x)
        if feedforward is not None or fl[0] != 0.0 or fl[1] != 0.0:
            # The feedforward's lag output, exactly (None: no feedforward input, it decays).
            a = self._ff_decay
            fl[0] = a * fl[0] + (1.0 - a) * fs
            fl[1] = a * fl[1] + (1.0 - a) * fr
        u = out[:2].copy()
        u[0] += fs
        u[1] += fr
        return u

    @property
    def state(self) -> np.ndarray:
        """Copy of the compensator's state at the start of the next update: the estimate ``z``
        (n,) (lag states predicted), then the integrators ``xi`` (2) and the feedforward lag (2)."""
        return np.concatenate([self.z, self.xi, self.ff_lag])

    def restore(self, state) -> None:
        """Continue from a saved :attr:`state` (n,) -- a warm restart of the same compensator.

        ``z`` is the compensator's internal state, not an estimate of the vehicle's state
        relative to the orders: with clipped errors the reference it tracks moves with the
        vehicle.  A restart that zeroes it in mid-manoeuvre starts a slow, large excursion
        (20 kt linear loop, reset 3 s into the thesis step: 210 ft extra depth excursion);
        saving the state every period and restoring it reproduces the uninterrupted run.
        """
        z = np.asarray(state, dtype=float).ravel()
        if z.shape != (self.n + 4,) or not np.all(np.isfinite(z)):
            raise ValueError(
                f"state must be {self.n + 4} finite values (estimate, integrators, feedforward lag), "
                f"got shape {z.shape}"
            )
        self.z = z[: self.n].copy()
        self.xi = [float(z[self.n]), float(z[self.n + 1])]
        self.ff_lag = [float(z[self.n + 2]), float(z[self.n + 3])]


class MBCBank:
    """N compensators of one :class:`DiscreteMBC` design advanced together (per-vehicle states).

    Shares the prototype's discretized grid (the same matrices, not a second discretization)
    and applies :meth:`DiscreteMBC.update` to every row: the gain-schedule interpolation at each
    vehicle's own speed, the anti-windup lag states, the integrators (hold and clamp per row) and
    the feedforward lag.  Rows in the same grid cell share one matrix product.

    Parameters
    ----------
    prototype : DiscreteMBC
    n_vehicles : int
    """

    def __init__(self, prototype: DiscreteMBC, n_vehicles: int):
        self.proto = prototype
        self.nv = int(n_vehicles)
        self.n = prototype.n
        self.period_s = prototype.period_s
        self.integral = prototype.integral
        self._grid = np.asarray(prototype.grid_kt, dtype=float)
        self._K = np.array(prototype._K)
        self._dK = np.array(prototype._dK) if prototype._dK else np.zeros((0,) + self._K.shape[1:])
        self._wi = np.asarray(prototype._wi, dtype=float)
        self._C = prototype._C
        self._ff_decay = prototype._ff_decay
        self.reset(np.zeros((self.nv, 2)))

    def reset(self, delta_actual, rows=None):
        """:meth:`DiscreteMBC.reset` of the ``rows`` (default all) with lag states ``delta_actual`` (N, 2)."""
        d = np.asarray(delta_actual, dtype=float)
        if rows is None:
            self.z = np.zeros((self.nv, self.n))
            self.xi = np.zeros((self.nv, 2))
            self.ff_lag = np.zeros((self.nv, 2))
            self.innovation = np.zeros((self.nv, 2))
            self.z[:, self.n - 2 :] = d
            return
        self.z[rows] = 0.0
        self.z[rows, self.n - 2 :] = d[rows]
        self.xi[rows] = 0.0
        self.ff_lag[rows] = 0.0
        self.innovation[rows] = 0.0

    def update(
        self, ep, ez, delta_actual, speed_kt, feedforward=None, ff_on=None, hold_h=False, hold_z=False, limit=None
    ):
        """One period of every row; the arguments are :meth:`DiscreteMBC.update`'s as (N,) / (N, 2) arrays.

        ``ff_on`` (N,) marks the rows given a feedforward this period (the others: ``None``);
        ``limit`` (N, 2) the integrator limits.  Returns the commands (N, 2), rad.
        """
        n = self.n
        lo, hi = self.proto.schedule.speed_range_kt
        s = np.clip(np.asarray(speed_kt, dtype=float), lo, hi)
        d = np.asarray(delta_actual, dtype=float)
        z = self.z
        fl = self.ff_lag
        z[:, n - 2] = d[:, 0] - fl[:, 0]
        z[:, n - 1] = d[:, 1] - fl[:, 1]
        V = np.empty((self.nv, n + 2))
        V[:, :n] = z
        V[:, n] = ep + self.xi[:, 0]
        V[:, n + 1] = ez + self.xi[:, 1]
        grid = self._grid
        if grid.size == 1:
            i = np.zeros(self.nv, dtype=int)
            w = np.zeros(self.nv)
            out = V @ self._K[0].T
        else:
            i = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2)
            w = (s - grid[i]) / (grid[i + 1] - grid[i])
            out = np.empty((self.nv, n + 2))
            for cell in np.unique(i):
                rows = np.flatnonzero(i == cell)
                Vr = V[rows]
                out[rows] = Vr @ self._K[cell].T + w[rows, None] * (Vr @ self._dK[cell].T)
        yhat = z @ self._C.T
        self.innovation = np.stack([-V[:, n] - yhat[:, 0], -V[:, n + 1] - yhat[:, 1]], axis=1)
        self.z = out[:, 2:].copy()
        if self.integral:
            wi = np.where(
                w == 0.0, self._wi[i], (1.0 - w) * self._wi[i] + w * self._wi[np.minimum(i + 1, grid.size - 1)]
            )
            k = self.period_s * wi
            lim = np.broadcast_to(np.inf if limit is None else np.asarray(limit, dtype=float), (self.nv, 2))
            xh = np.clip(self.xi[:, 0] + k * ep, -lim[:, 0], lim[:, 0])
            xz = np.clip(self.xi[:, 1] + k * ez, -lim[:, 1], lim[:, 1])
            self.xi[:, 0] = np.where(hold_h, self.xi[:, 0], xh)
            self.xi[:, 1] = np.where(hold_z, self.xi[:, 1], xz)
        u = out[:, :2].copy()
        if feedforward is not None:
            on = np.ones(self.nv, dtype=bool) if ff_on is None else np.asarray(ff_on, dtype=bool)
            f = np.where(on[:, None], np.asarray(feedforward, dtype=float), 0.0)
            upd = on | (fl[:, 0] != 0.0) | (fl[:, 1] != 0.0)
            a = self._ff_decay
            self.ff_lag = np.where(upd[:, None], a * fl + (1.0 - a) * f, fl)
            u = u + f
        elif np.any(fl):
            upd = (fl[:, 0] != 0.0) | (fl[:, 1] != 0.0)
            a = self._ff_decay
            self.ff_lag = np.where(upd[:, None], a * fl + (1.0 - a) * 0.0, fl)
            u = u + 0.0
        return u
