"""The autopilot of N vehicles at once: :class:`FleetAutopilot`, the array form of
:class:`sub_autopilot.autopilot.Autopilot` for Monte Carlo campaigns.

One :meth:`FleetAutopilot.step` per period advances N autopilots that receive the same orders
(one scenario) but fly different vehicles: every per-vehicle quantity -- scheduled speed, trim,
errors, error limits, integrator holds and clamps, feedforward, the compensator state
(:class:`sub_autopilot.mbc.MBCBank`), the surface-following check, the safe state -- is an
array over the vehicles, computed with the formulas of :class:`Autopilot`.  The configuration
(limits, shaping, trims, timeouts, modes) is that of an :class:`Autopilot` built from the same
arguments, so the two cannot be configured apart; a test pins each row to a scalar batch run
(``test/unit/test_fleet.py``, 1e-9).

References: vehicles whose reference generators would hold the same state share one
:class:`~sub_autopilot.orders.ReferenceGenerator` (a *group*); a group splits when its vehicles'
shaping limits (0.5 kt speed keys) part, or at the first valid measurement when their measured
heading/depth differ (sensor noise), so without noise a chunk has a handful of generators.

Scope: measurement faults must hit every vehicle alike (a scenario's topic faults do);
``estimator_input="commanded"`` and a callable ``trim`` are for the scalar class only.
Units as in :mod:`sub_autopilot.autopilot`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from sub_sim.units import wrap_angle

from .autopilot import _AT_TRAVEL_RAD, MODES, Autopilot, Measurement
from .mbc import MBCBank
from .orders import ReferenceGenerator

__all__ = ["FleetMeasurement", "FleetStatus", "FleetAutopilot", "MODE_CODES"]

#: Mode codes of :attr:`FleetStatus.mode` (index into :data:`sub_autopilot.autopilot.MODES`).
MODE_CODES = {m: i for i, m in enumerate(MODES)}


@dataclass(frozen=True)
class FleetMeasurement:
    """One sensor sample of N vehicles: a common stamp ``t`` s and (N,) arrays."""

    t: float
    heading_rad: np.ndarray
    depth_ft: np.ndarray
    speed_kt: np.ndarray


@dataclass
class FleetStatus:
    """Per-vehicle status arrays of the last :meth:`FleetAutopilot.step` (see :class:`Status`)."""

    t: float
    mode: np.ndarray
    heading_reference_unwrapped_rad: np.ndarray
    depth_reference_ft: np.ndarray
    heading_error_limited: np.ndarray
    depth_error_limited: np.ndarray
    sternplane_saturated: np.ndarray
    rudder_saturated: np.ndarray
    speed_clamped: np.ndarray
    not_following: np.ndarray
    integrators: np.ndarray
    faults: tuple = field(default_factory=tuple)


def _wrap(a):
    return wrap_angle(np.asarray(a, dtype=float))


class FleetAutopilot:
    """N autopilots of one configuration (the keyword arguments of :class:`Autopilot`).

    Parameters
    ----------
    n_vehicles : int
    schedule, period_s, **kwargs
        As :class:`Autopilot` (``mbc`` a ready :class:`DiscreteMBC` prototype).
    """

    def __init__(self, n_vehicles, schedule, period_s=0.1, **kwargs):
        if kwargs.get("estimator_input", "actual") != "actual":
            raise ValueError("FleetAutopilot supports estimator_input='actual' only")
        if callable(kwargs.get("trim")):
            raise ValueError("FleetAutopilot needs trim=None or 3 fixed deflections, not a callable")
        self.cfg = Autopilot(schedule, period_s, **kwargs)  # the one validated configuration
        c = self.cfg
        self.nv = int(n_vehicles)
        self.schedule = schedule
        self.period_s = c.period_s
        self.mbc = MBCBank(c.mbc, self.nv)
        sp = np.asarray(schedule.speeds_kt, dtype=float)
        self._sp = sp
        if kwargs.get("trim") is None:
            self._u0 = np.array([schedule.trim_deflections(s) for s in sp])
            self._fixed_trim = None
        else:
            self._fixed_trim = np.asarray(c._trim(0.0), dtype=float)
        self._free = [i for i in range(c.mbc.n - 2) if not np.any(schedule.C[:, i])]
        self._travel = np.asarray(c.travel_rad)
        self.groups = None  # [(ReferenceGenerator, rows, shaping key)]
        self._t = -math.inf
        self._has_speed = False
        self._speed = np.zeros(self.nv)
        self._needs_reset = np.ones(self.nv, dtype=bool)
        self._last_cmd = None
        self._last_track_cmd = None
        self._last_actual = None
        self._follow_bad = np.zeros((self.nv, 3))
        self.status = None

    # ------------------------------------------------------------------ orders
    def submit(self, order, t_now=None):
        """Submit an order to every vehicle (they share the orders); the common result."""
        c = self.cfg
        if self.groups is None:
            return c.submit(order, t_now)
        res = None
        for ref, _, _ in self.groups:
            r = ref.submit(order, t_now)
            res = r if res is None else res
        if not res.accepted:
            c._rejected += 1
            c._last_rejection = res.reason
        return res

    # ------------------------------------------------------------------ helpers
    def _bracket(self, s):
        sp = self._sp
        if sp.size == 1:
            return np.zeros(s.shape, dtype=int), np.zeros(s.shape)
        i = np.clip(np.searchsorted(sp, s, side="right") - 1, 0, sp.size - 2)
        w = (s - sp[i]) / (sp[i + 1] - sp[i])
        low, high = s <= sp[0], s >= sp[-1]
        i = np.where(low, 0, np.where(high, sp.size - 2, i))
        w = np.where(low, 0.0, np.where(high, 1.0, w))
        return i, w

    def _trims(self, sched):
        if self._fixed_trim is not None:
            return np.broadcast_to(self._fixed_trim, (self.nv, 3)).copy()
        if self._sp.size == 1:
            return np.broadcast_to(self._u0[0], (self.nv, 3)).copy()
        i, w = self._bracket(sched)
        return (1.0 - w)[:, None] * self._u0[i] + w[:, None] * self._u0[i + 1]

    def _predict(self, prev, cmd):
        c = self.cfg
        from .actuator import lag_rate_step_array  # noqa: PLC0415

        d, _ = lag_rate_step_array(prev, cmd, c.lag_rad_s, c.rate_limit_rad_s, c.period_s)
        return np.clip(d, -self._travel, self._travel)

    def _key(self, sched):
        return np.round(sched * 2.0) / 2.0

    def _advance_references(self, t, sched):
        """Advance every group to ``t`` (splitting groups whose speed keys part); (N,) arrays
        heading, depth, heading rate, depth rate."""
        c = self.cfg
        h = np.empty(self.nv)
        z = np.empty(self.nv)
        hr = np.zeros(self.nv)
        zr = np.zeros(self.nv)
        keys = self._key(sched)
        groups = []
        for ref, rows, key in self.groups:
            if c.shaping is None:
                groups.append((ref, rows, key))
                continue
            ks = keys[rows]
            uk = np.unique(ks)
            for j, k in enumerate(uk):
                sub = rows[ks == k]
                r = ref if j == len(uk) - 1 else copy.deepcopy(ref)
                if k != key:
                    r.set_shaping(t, c.shaping.at(float(k)))
                groups.append((r, sub, float(k)))
        self.groups = groups
        for ref, rows, _ in groups:
            if c.shaping is None:
                a, b = ref.advance(t)
                h[rows], z[rows] = a, b
            else:
                a, b, ar, br = ref.advance_shaped(t)
                h[rows], z[rows], hr[rows], zr[rows] = a, b, ar, br
        return h, z, hr, zr

    def _feedforward(self, t, sched):
        """Turn feedforward (N, 2) and the rows it applies to."""
        c = self.cfg
        ff = np.zeros((self.nv, 2))
        on = np.zeros(self.nv, dtype=bool)
        if not c._feedforward:
            return ff, on
        sch = self.schedule
        for ref, rows, _ in self.groups:
            if ref.heading_at_rest(t):
                continue
            rs, as_ = ref.heading_motion(t + c.shaping.sternplane_preview_s)
            rud = ref.heading_motion(t + c.shaping.rudder_preview_s)
            per = np.array([sch.feedforward(s, rs, as_, rudder_turn=rud) for s in self._sp])  # at the designs
            i, w = self._bracket(sched[rows])
            if self._sp.size == 1:
                ff[rows] = per[0]
            else:
                ff[rows] = (1.0 - w)[:, None] * per[i] + w[:, None] * per[i + 1]
            on[rows] = True
        return ff, on

    def _reinitialize(self, rows, dev, ff, on, sched):
        """:meth:`Autopilot._reinitialize` of the ``rows`` (index array)."""
        mbc = self.mbc
        lag = dev.copy()
        lag[on] -= ff[on]
        mbc.reset(lag, rows=rows)
        sel = rows[on[rows]]
        mbc.ff_lag[sel] = ff[sel]
        n = mbc.n
        free = self._free
        for r in rows:
            G = self.schedule.at(float(sched[r]))[1]
            z = mbc.z[r]
            rhs = -np.asarray(lag[r], dtype=float) - G[:, n - 2 :] @ z[n - 2 :]
            sol, *_ = np.linalg.lstsq(G[:, free], rhs, rcond=None)
            if np.all(np.isfinite(sol)):
                z[free] = sol

    # ------------------------------------------------------------------ step
    def step(self, t, measurement, delta_actual):
        """One period of every vehicle: commands (N, 3) rad and a :class:`FleetStatus`."""
        c = self.cfg
        nv = self.nv
        t = float(t)
        if not math.isfinite(t) or t < self._t:
            raise ValueError(f"fleet autopilot time must be finite and non-decreasing, got {t!r}")
        self._t = t
        faults = []
        # Actual deflections: measured, or the actuator model of our own commands.
        actual = None
        if delta_actual is not None:
            actual = np.array(delta_actual, dtype=float).reshape(nv, 3)
        ok = np.zeros(nv, dtype=bool) if actual is None else np.all(np.isfinite(actual), axis=1)
        not_following = np.zeros((nv, 3), dtype=bool)
        if not np.all(ok):
            faults.append("actual deflections missing or non-finite; estimator uses the actuator model")
            if self._last_cmd is not None and self._last_actual is not None:
                fill = self._predict(self._last_actual, self._last_cmd)
            elif self._last_actual is not None:
                fill = self._last_actual
            else:
                fill = None
            if fill is None:
                if np.any(ok):
                    raise ValueError("fleet: actual deflections missing for some vehicles only at the start")
                actual = None
            else:
                actual = np.where(ok[:, None], actual if actual is not None else fill, fill)
        if np.any(ok) and c.surface_check_tol_rad is not None and self._last_cmd is not None:
            if self._last_actual is not None:
                pred = self._predict(self._last_actual, self._last_cmd)
                bad = np.abs(actual - pred) > c.surface_check_tol_rad
                self._follow_bad = np.where(
                    ok[:, None] & bad, self._follow_bad + c.period_s, np.where(ok[:, None], 0.0, self._follow_bad)
                )
                not_following = ok[:, None] & (self._follow_bad >= c.surface_check_s - 1e-9)
        # Speed and the measurement's problems (common to the fleet: one stamp, common faults).
        problem = None
        if measurement is None:
            problem = "no measurement received"
        else:
            psi = np.broadcast_to(np.asarray(measurement.heading_rad, dtype=float), (nv,))
            zm = np.broadcast_to(np.asarray(measurement.depth_ft, dtype=float), (nv,))
            spd = np.broadcast_to(np.asarray(measurement.speed_kt, dtype=float), (nv,))
            fin = np.isfinite(psi) & np.isfinite(zm)
            if np.any(fin) and not np.all(fin):
                raise ValueError("fleet: a non-finite measurement on some vehicles only")
            problem = c._measurement_problem(
                t, Measurement(float(measurement.t), float(psi[0]), float(zm[0]), float(spd[0]))
            )
        if problem is None:
            sfin = np.isfinite(spd)
            if np.all(sfin):
                self._speed = spd.copy()
                self._has_speed = True
            elif np.any(sfin):
                raise ValueError("fleet: a non-finite speed on some vehicles only")
            elif not self._has_speed:
                problem = "speed non-finite and no valid speed seen yet"
            else:
                faults.append("speed non-finite; schedule held at the last valid speed")
        speed = self._speed if self._has_speed else np.full(nv, self.schedule.speed_range_kt[0])
        lo, hi = c.operating_range_kt
        clamped = (speed < lo) | (speed > hi)
        slo, shi = self.schedule.speed_range_kt
        sched = np.clip(speed, slo, shi)
        trim = self._trims(sched)
        mode = np.full(nv, MODE_CODES["tracking"], dtype=np.int8)
        href = np.full(nv, np.nan)
        zref = np.full(nv, np.nan)
        lim_h = np.zeros(nv, dtype=bool)
        lim_z = np.zeros(nv, dtype=bool)

        if problem is not None:
            faults.append(problem)
            if self.groups is None:
                mode[:] = MODE_CODES["waiting"]
                cmd = trim
            else:
                mode[:] = MODE_CODES["safe_hold"]
                self._needs_reset[:] = True
                cmd = self._last_track_cmd if (c.safe_state == "hold" and self._last_track_cmd is not None) else trim
                href, zref, _, _ = self._advance_references(t, sched)
            return self._finish(t, cmd, actual, faults, mode, href, zref, lim_h, lim_z, clamped, not_following)

        if self.groups is None:
            pairs = np.stack([psi, zm], axis=1)
            uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
            inv = np.asarray(inv).reshape(-1)
            shaping0 = c._shaping_at(float(sched[0]))
            self.groups = []
            for g in range(uniq.shape[0]):
                rows = np.flatnonzero(inv == g)
                ref = ReferenceGenerator(
                    float(uniq[g, 0]), float(uniq[g, 1]), t=t, envelope=c.envelope, shaping=shaping0
                )
                for o in c._pending_orders:
                    ref.submit(o, t)
                self.groups.append((ref, rows, None))
            c._pending_orders = []
            # The first key comes from each vehicle's own speed (as the scalar's first set_shaping).
            if c.shaping is not None:
                keys = self._key(sched)
                split = []
                for ref, rows, _ in self.groups:
                    ks = keys[rows]
                    uk = np.unique(ks)
                    for j, k in enumerate(uk):
                        r = ref if j == len(uk) - 1 else copy.deepcopy(ref)
                        r.set_shaping(t, c.shaping.at(float(k)))
                        split.append((r, rows[ks == k], float(k)))
                self.groups = split
        if actual is None:
            actual = trim.copy()
        dev = actual - trim
        href, zref, r_ref, zdot_ref = self._advance_references(t, sched)
        e_psi = _wrap(href - psi)
        e_z = zref - zm
        if c.shaping is not None or not callable(getattr(c, "_limits", None)):
            lims = np.array(c._limits(float(sched[0])), dtype=float)
            lp = np.full(nv, lims[0])
            lz = np.full(nv, lims[1])
        if c.shaping is None:
            lp = np.empty(nv)
            lz = np.empty(nv)
            for s in np.unique(sched):
                a, b = c._limits(float(s))
                lp[sched == s], lz[sched == s] = a, b
        ep = np.minimum(np.maximum(e_psi, -lp), lp)
        ez = np.minimum(np.maximum(e_z, -lz), lz)
        lim_h, lim_z = ep != e_psi, ez != e_z
        hold_h = np.zeros(nv, dtype=bool)
        hold_z = np.zeros(nv, dtype=bool)
        ff, on = np.zeros((nv, 2)), np.zeros(nv, dtype=bool)
        if c.shaping is not None:
            band = c.shaping.integrator_band
            hold_h = (r_ref != 0.0) | (np.abs(ep) > band[0])
            hold_z = (zdot_ref != 0.0) | (np.abs(ez) > band[1])
            ff, on = self._feedforward(t, sched)
        lag_dev = dev[:, [0, 2]]
        reset_rows = np.flatnonzero(self._needs_reset)
        if reset_rows.size:
            self._reinitialize(reset_rows, lag_dev, ff, on, sched)
            self._needs_reset[reset_rows] = False
            c._resets += 1
        if self.mbc.integral:
            tr = self._travel
            hold_z = hold_z | (np.abs(actual[:, 0]) >= tr[0] - _AT_TRAVEL_RAD)
            hold_h = hold_h | (np.abs(actual[:, 2]) >= tr[2] - _AT_TRAVEL_RAD)
        du = self.mbc.update(
            ep, ez, lag_dev, speed, feedforward=ff if np.any(on) else None, ff_on=on, hold_h=hold_h, hold_z=hold_z,
            limit=np.stack([lp, lz], axis=1),
        )  # fmt: skip
        bad = ~np.all(np.isfinite(du), axis=1)
        cmd = np.stack([trim[:, 0] + du[:, 0], trim[:, 1], trim[:, 2] + du[:, 1]], axis=1)
        if np.any(bad):
            faults.append("compensator output non-finite; safe state")
            mode[bad] = MODE_CODES["safe_hold"]
            self._needs_reset[bad] = True
            cmd[bad] = trim[bad]
        track = ~bad
        if self._last_track_cmd is None:
            self._last_track_cmd = cmd.copy()
        else:
            self._last_track_cmd[track] = cmd[track]
        return self._finish(t, cmd, actual, faults, mode, href, zref, lim_h, lim_z, clamped, not_following)

    def _finish(self, t, cmd, actual, faults, mode, href, zref, lim_h, lim_z, clamped, not_following):
        tr = self._travel
        cmd = np.array(cmd, dtype=float)
        self._last_cmd = cmd
        if actual is not None:
            self._last_actual = np.array(actual, dtype=float)
        self.status = FleetStatus(
            t=t,
            mode=mode,
            heading_reference_unwrapped_rad=href,
            depth_reference_ft=zref,
            heading_error_limited=lim_h,
            depth_error_limited=lim_z,
            sternplane_saturated=np.abs(cmd[:, 0]) > tr[0],
            rudder_saturated=np.abs(cmd[:, 2]) > tr[2],
            speed_clamped=clamped,
            not_following=not_following,
            integrators=self.mbc.xi.copy(),
            faults=tuple(faults),
        )
        return cmd.copy(), self.status
