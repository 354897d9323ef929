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
import copy
import math

import numpy as np
from threadpoolctl import threadpool_limits

from .masks import any_
from .schedule import GainSchedule

__all__ = ["DiscreteMBC", "discretize", "cache_dir", "schedule_key", "CACHE_ENV"]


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
    """Gain-scheduled discrete model-based compensator with anti-windup lag states, for one
    vehicle or N vehicles of one design (rows) advanced together.

    The state is array-valued, one row per vehicle: the estimate ``Z`` (N, n), the integrators
    ``XI`` (N, 2), the feedforward lag ``FF`` (N, 2) and the innovation ``INN`` (N, 2).  There is
    one update, :meth:`update`, on (N,) / (N, 2) arrays; called with scalars it is the N = 1 case
    (floats in, a (2,) command out).  Rows in the same grid cell share one matrix product.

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
    n_vehicles : int
        Rows (default 1).  :meth:`rows` makes a compensator of N rows sharing this one's grid.

    Attributes
    ----------
    scheduled_speed_kt : float or (N,) array
        Speed used at the last update (after clamping), kt (a float after a scalar update).
    speed_clamped : bool or (N,) array
        True when the last update's speed was outside :attr:`GainSchedule.speed_range_kt`.
    innovation : (2,) ndarray
        ``(y - r) - C z`` at the last update of row 0: psi rad, z ft (all rows: ``INN``).
    """

    def __init__(
        self, schedule: GainSchedule, period_s: float = 0.1, grid_step_kt: float = 0.05, cache=True, n_vehicles=1
    ):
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
        self._K = np.array(mats, dtype=float)  # (grid, 2 + n, n + 2)
        self._dK = np.diff(self._K, axis=0) if len(mats) > 1 else np.zeros((0,) + self._K.shape[1:])
        self._grid = np.asarray(self.grid_kt, dtype=float)
        self._grid_list = self._grid.tolist()
        self.integral = bool(schedule.integral)
        self._wi = np.array([schedule.integrator_rad_s(s) for s in self.grid_kt], dtype=float)
        self._ff_decay = math.exp(-schedule.lag_rad_s * ts)
        self._range = tuple(float(v) for v in schedule.speed_range_kt)
        self.integrator_limit = (math.inf, math.inf)
        self._C = np.asarray(C, float)
        self._CT = np.ascontiguousarray(self._C.T)
        self.nv = _rows(n_vehicles)
        self.reset()

    def rows(self, n_vehicles) -> "DiscreteMBC":
        """A compensator of ``n_vehicles`` rows at rest, sharing this one's discretized grid."""
        m = copy.copy(self)
        m.nv = _rows(n_vehicles)
        m.reset()
        return m

    # ------------------------------------------------------------------ state
    def reset(self, delta_actual=(0.0, 0.0), rows=None):
        """Zero the estimate (deviations from trim) and set its lag states to ``delta_actual`` (rad).

        ``delta_actual``: 2 deflections [sternplane, rudder] (or 3 with fairwater) for every row
        reset, or (N, 2) / (N, 3) per row; ``rows``: index array of the rows reset (default all).

        After a restart the compensator thus believes the vehicle is on its reference with
        the surfaces where they actually are; its first command drives the deflections back
        through the lag (at 20 kt ``u = -G[:, 10:] delta``, about -21 times the sternplane
        deflection), so the surfaces move at most at the actuator's rate limit.
        """
        d = self._deltas(delta_actual)
        n = self.n
        if rows is None:
            self.Z = np.zeros((self.nv, n))
            self.Z[:, n - 2 :] = d
            self.XI = np.zeros((self.nv, 2))  # error integrators (psi rad, z ft), integral action only
            self.FF = np.zeros((self.nv, 2))  # the feedforward's lag output (sternplane, rudder), rad
            self.INN = np.zeros((self.nv, 2))
            return
        if d.ndim == 2:
            d = d[rows]
        self.Z[rows] = 0.0
        self.Z[rows, n - 2 :] = d
        self.XI[rows] = 0.0
        self.FF[rows] = 0.0
        self.INN[rows] = 0.0

    def _deltas(self, delta_actual):
        d = np.asarray(delta_actual, dtype=float)
        if d.ndim == 2 and d.shape[1] in (2, 3):
            if d.shape[1] == 3:
                d = d[:, [0, 2]]
            if np.all(np.isfinite(d)):
                return d
        elif d.ndim <= 1:
            d = d.ravel()
            if d.size == 3:  # (sternplane, fairwater, rudder)
                d = d[[0, 2]]
            if d.size == 2 and np.all(np.isfinite(d)):
                return d
        raise ValueError(
            f"delta_actual must be 2 finite deflections [sternplane, rudder] rad "
            f"(or 3 with fairwater), or (N, 2) of them, got {delta_actual!r}"
        )

    # The one-vehicle view (row 0): what a caller of the scalar update reads and sets.
    def _one(self):
        if self.nv != 1:
            raise ValueError(f"this compensator has {self.nv} rows; use Z, XI, FF, INN")

    @property
    def z(self) -> np.ndarray:
        """The estimate (n,) of row 0 (a view: writes go to the compensator)."""
        self._one()
        return self.Z[0]

    @z.setter
    def z(self, value):
        self._one()
        self.Z[0] = value

    @property
    def xi(self) -> list:
        """The error integrators [psi rad, z ft] of row 0 (a copy)."""
        self._one()
        return [float(self.XI[0, 0]), float(self.XI[0, 1])]

    @xi.setter
    def xi(self, value):
        self._one()
        self.XI[0] = value

    @property
    def ff_lag(self) -> list:
        """The feedforward's lag output [sternplane, rudder] rad of row 0 (a copy)."""
        self._one()
        return [float(self.FF[0, 0]), float(self.FF[0, 1])]

    @ff_lag.setter
    def ff_lag(self, value):
        self._one()
        self.FF[0] = value

    @property
    def innovation(self) -> np.ndarray:
        """``(y - r) - C z`` at the last update of row 0: psi rad, z ft."""
        return self.INN[0].copy()

    def matrices_at(self, speed_kt: float) -> np.ndarray:
        """Update matrix (see :func:`discretize`) at ``speed_kt`` after clamping, interpolated on the grid."""
        s, _ = self.schedule.clamp(speed_kt)
        grid = self.grid_kt
        if len(grid) == 1:
            return self._K[0]
        i = min(max(bisect.bisect_right(grid, s) - 1, 0), len(grid) - 2)
        w = (s - grid[i]) / (grid[i + 1] - grid[i])
        return self._K[i] + w * self._dK[i]

    # ------------------------------------------------------------------ update
    def update(
        self,
        error_psi_rad,
        error_z_ft,
        delta_actual,
        speed_kt,
        feedforward=None,
        hold=(False, False),
        *,
        ff_on=None,
        limit=None,
        rows=None,
    ) -> np.ndarray:
        """One controller period of every row (or of ``rows``).

        Parameters
        ----------
        error_psi_rad : float or (M,) array
            Heading error ``reference - measured``, rad, wrapped and already limited by the caller.
        error_z_ft : float or (M,) array
            Depth error ``reference - measured``, ft (positive: go deeper), already limited.
        delta_actual : (2,) or (M, 2) array_like
            Actual surface deflections [sternplane, rudder], rad, deviation from trim
            (3 values [sternplane, fairwater, rudder] are accepted too).
        speed_kt : float or (M,) array
            Vehicle speed for the schedule, kt; clamped to the schedule's range (flagged).
        feedforward : (2,), (M, 2) or None
            Feedforward lag input [sternplane, rudder], rad, added to the command (None: zero).
        hold : (bool, bool) or ((M,), (M,))
            Hold the heading and depth integrators this period (anti-windup; integral action only).
        ff_on : (M,) bool or None
            Rows given the feedforward this period (None: all).
        limit : (2,), (M, 2) or None
            Integrator limits (psi rad, z ft); None: :attr:`integrator_limit`.
        rows : (M,) index array or None
            The rows updated (default all, M = N).

        Returns
        -------
        (2,) or (M, 2) ndarray
            Lag input command [sternplane, rudder], rad, deviation from trim (feedforward included);
            (2,) when the errors are scalars (one compensator).
        """
        if np.ndim(error_psi_rad) == 0:  # the N = 1 case: floats in, (2,) out
            self._one()
            ep, ez, s = float(error_psi_rad), float(error_z_ft), float(speed_kt)
            if not (math.isfinite(ep) and math.isfinite(ez)):
                raise ValueError(f"errors must be finite, got psi {error_psi_rad!r} rad, z {error_z_ft!r} ft")
            if not math.isfinite(s):
                raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
            d = self._deltas(delta_actual).reshape(1, 2)
            f = None
            if feedforward is not None:
                f = np.asarray(feedforward, dtype=float).reshape(1, 2)
                if not np.all(np.isfinite(f)):
                    raise ValueError(f"feedforward must be finite, got {feedforward!r}")
            u = self._update(np.array([ep]), np.array([ez]), d, np.array([s]), f, None, hold[0], hold[1], limit, None)
            self.scheduled_speed_kt = float(self.scheduled_speed_kt[0])
            self.speed_clamped = bool(self.speed_clamped[0])
            return u[0]
        ep = np.asarray(error_psi_rad, dtype=float)
        ez = np.asarray(error_z_ft, dtype=float)
        s = np.asarray(speed_kt, dtype=float)
        d = np.asarray(delta_actual, dtype=float)
        f = None if feedforward is None else np.asarray(feedforward, dtype=float)
        # One reduction for the finiteness check (numpy reductions cost microseconds each).
        chk = np.concatenate((ep.reshape(-1), ez.reshape(-1), s.reshape(-1), d.reshape(-1)))
        if not math.isfinite(np.add.reduce(chk) if f is None else np.add.reduce(chk) + f.sum()):
            raise ValueError("errors, deflections, speeds and feedforward must be finite")
        return self._update(ep, ez, d, s, f, ff_on, hold[0], hold[1], limit, rows)

    def _update(self, ep, ez, d, s, f, ff_on, hold_h, hold_z, limit, rows):
        n = self.n
        m = ep.shape[0]
        lo, hi = self._range
        self.speed_clamped = (s < lo) | (s > hi)
        s = np.minimum(np.maximum(s, lo), hi)
        self.scheduled_speed_kt = s
        one = m == 1  # one row: the grid cell found with bisect on a float (the same cell)
        if rows is None:
            Z, XI, FL = self.Z, self.XI, self.FF
        else:
            Z, XI, FL = self.Z[rows], self.XI[rows], self.FF[rows]
        Z[:, n - 2 :] = d - FL
        V = np.empty((m, n + 2))
        V[:, :n] = Z
        V[:, n:] = XI
        V[:, n] += ep
        V[:, n + 1] += ez
        grid = self._grid
        G = grid.size
        if G == 1:
            i = np.zeros(m, dtype=np.intp)
            w = np.zeros(m)
            out = V @ self._K[0].T
        elif one:
            s0 = float(s[0])
            g = self._grid_list
            i0 = min(max(bisect.bisect_right(g, s0) - 1, 0), G - 2)
            w0 = (s0 - g[i0]) / (g[i0 + 1] - g[i0])
            v = V[0]
            o = self._K[i0] @ v
            if w0 != 0.0:
                o += w0 * (self._dK[i0] @ v)
            out = o[None, :]
        else:
            i = np.searchsorted(grid, s, side="right") - 1
            i = np.minimum(np.maximum(i, 0), G - 2)
            w = (s - grid[i]) / (grid[i + 1] - grid[i])
            out = np.empty((m, n + 2))
            for cell in np.unique(i):
                r = np.flatnonzero(i == cell)
                Vr = V[r]
                out[r] = Vr @ self._K[cell].T + w[r, None] * (Vr @ self._dK[cell].T)
        inn = -V[:, n:] - Z @ self._CT
        Znew = out[:, 2:]
        if self.integral:
            wi = self._wi
            if one and G > 1:
                j0 = min(i0 + 1, G - 1)
                wk = self.period_s * (wi[i0] if w0 == 0.0 else (1.0 - w0) * wi[i0] + w0 * wi[j0])
            else:
                j = np.minimum(i + 1, G - 1)
                wk = self.period_s * np.where(w == 0.0, wi[i], (1.0 - w) * wi[i] + w * wi[j])
            if limit is None:
                limit = self.integrator_limit
            lim = np.asarray(limit, dtype=float)
            if lim.ndim == 1:
                lp, lz = lim[0], lim[1]
            else:
                lp, lz = lim[:, 0], lim[:, 1]
            xh = np.minimum(np.maximum(XI[:, 0] + wk * ep, -lp), lp)
            xz = np.minimum(np.maximum(XI[:, 1] + wk * ez, -lz), lz)
            XI = XI.copy() if rows is None else XI
            XI[:, 0] = np.where(hold_h, XI[:, 0], xh)
            XI[:, 1] = np.where(hold_z, XI[:, 1], xz)
        u = out[:, :2].copy()
        if f is not None or any_(FL):
            # The feedforward's lag output, exactly (no feedforward input: it decays).
            a = self._ff_decay
            if f is None:
                fa = 0.0
            else:
                fa = np.broadcast_to(f, (m, 2))
                if ff_on is not None:
                    fa = np.where(np.asarray(ff_on, dtype=bool)[:, None], fa, 0.0)
                u += fa
            FL = a * FL + (1.0 - a) * fa
        if rows is None:
            self.Z, self.XI, self.FF, self.INN = Znew, XI, FL, inn
        else:
            self.Z[rows], self.XI[rows], self.FF[rows], self.INN[rows] = Znew, XI, FL, inn
        return u

    @property
    def state(self) -> np.ndarray:
        """Copy of the compensator's state at the start of the next update: the estimate ``z``
        (n,) (lag states predicted), then the integrators ``xi`` (2) and the feedforward lag (2);
        (n + 4,) for one vehicle, (N, n + 4) for N rows."""
        s = np.concatenate([self.Z, self.XI, self.FF], axis=1)
        return s[0] if self.nv == 1 else s

    def restore(self, state) -> None:
        """Continue from a saved :attr:`state` -- a warm restart of the same compensator.

        ``z`` is the compensator's internal state, not an estimate of the vehicle's state
        relative to the orders: with clipped errors the reference it tracks moves with the
        vehicle.  A restart that zeroes it in mid-manoeuvre starts a slow, large excursion
        (20 kt linear loop, reset 3 s into the thesis step: 210 ft extra depth excursion);
        saving the state every period and restoring it reproduces the uninterrupted run.
        """
        z = np.asarray(state, dtype=float)
        want = (self.n + 4,) if self.nv == 1 else (self.nv, self.n + 4)
        if z.shape != want or not np.all(np.isfinite(z)):
            raise ValueError(
                f"state must be {self.n + 4} finite values (estimate, integrators, feedforward lag) per row, "
                f"got shape {z.shape}"
            )
        z = z.reshape(self.nv, self.n + 4)
        n = self.n
        self.Z = z[:, :n].copy()
        self.XI = z[:, n : n + 2].copy()
        self.FF = z[:, n + 2 :].copy()


def _rows(n_vehicles) -> int:
    n = int(n_vehicles)
    if n < 1:
        raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles!r}")
    return n
