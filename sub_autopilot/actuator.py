"""Control-surface actuator: the design's input lag, rate and travel limits, optional servo.

The chain, per surface (sternplane, fairwater, rudder), from the commanded value
``u`` (rad; the compensator's output, i.e. the *input* of the lag) to the
physical deflection ``delta`` (rad)::

    u --> lag a/(s+a), rate |d'| <= R, travel |d| <= T --> d --> [servo, optional] --> delta

Stage 1 (always)
    The 0.1 rad/s first-order lag that the LQG/LTR design augments the plant
    with (Milliken 1984, section 4.4, Figure 4.3).  Its output is the surface
    deflection the design's lag state stands for (the deflections the thesis
    reports are the lag outputs).  Its rate is limited to ``R`` (default
    12 deg/s; section 3.3 quotes 12-15 deg/s) and its value to the travel ``T``
    (+-40 deg sternplane and rudder, +-20 deg fairwater).  With the command
    held over a step, this stage is solved *exactly* (piecewise: constant-rate
    phase, then exponential approach; the travel stop is reached monotonically),
    so its result does not depend on how a period is cut into steps, to
    rounding (tested).
Stage 2 (``servo=True``)
    The second-order servo of Table 4.1 in series (sternplane
    ``omega = 3.14`` rad/s, rudder ``2.51`` rad/s, ``zeta = 0.9``; the table has
    no fairwater entry, the sternplane values are used).  Integrated by its
    exact zero-order-hold discretization on internal substeps of at most
    ``servo_substep_s`` (default 5 ms), with the servo's own rate clipped to
    ``R`` and its position to ``T`` at every substep.  The result then depends on
    ``dt`` only through the substep length (the time at which a limit is met is
    resolved to one substep); ``dt`` that are multiples of the substep give
    identical results.

Bad input.  A non-finite command component is never passed on: that surface
holds its present deflection (both stages frozen) for the step, the rejection
is counted and reported in :attr:`ActuatorModel.status`; the other surfaces
proceed.  A jammed surface (fault injection, :meth:`ActuatorModel.jam`) stays at
its jam angle whatever is commanded.  The travel limits hold for every output,
whatever arrives (property-tested).  A malformed call (wrong length, dt
negative or non-finite) raises ``ValueError`` naming the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .masks import all_, any_

__all__ = [
    "SURFACES",
    "DEFAULT_LAG_RAD_S",
    "DEFAULT_RATE_LIMIT_RAD_S",
    "DEFAULT_TRAVEL_RAD",
    "SERVO_TABLE_4_1",
    "lag_rate_step",
    "lag_rate_arrays",
    "ActuatorStatus",
    "ActuatorModel",
    "surface_index",
]

#: Surface order of every deflection vector.
SURFACES = ("sternplane", "fairwater", "rudder")
#: The design's augmentation lag, rad/s (section 4.4).
DEFAULT_LAG_RAD_S = 0.1
#: Surface rate limit, rad/s (12 deg/s; section 3.3 quotes 12-15 deg/s).
DEFAULT_RATE_LIMIT_RAD_S = math.radians(12.0)
#: Travel limits (sternplane, fairwater, rudder), rad.
DEFAULT_TRAVEL_RAD = (math.radians(40.0), math.radians(20.0), math.radians(40.0))
#: Second-order servo dynamics of Table 4.1: (natural frequency rad/s, damping ratio).
#: The table has no fairwater entry; the sternplane's values are used for it.
SERVO_TABLE_4_1 = {"sternplane": (3.14, 0.9), "fairwater": (3.14, 0.9), "rudder": (2.51, 0.9)}


def surface_index(surface) -> int:
    """Index (0, 1, 2) of a surface given by name or index."""
    if isinstance(surface, str):
        if surface not in SURFACES:
            raise ValueError(f"unknown surface {surface!r}; expected one of {SURFACES}")
        return SURFACES.index(surface)
    i = int(surface)
    if i not in (0, 1, 2):
        raise ValueError(f"surface index must be 0, 1 or 2 ({SURFACES}), got {surface!r}")
    return i


def _per_surface(name, value, lo, hi, allow_inf=False):
    vals = (
        np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
        if np.ndim(value) == 0
        else np.asarray(value, dtype=float)
    )
    if vals.shape != (3,):
        raise ValueError(f"{name} must be a scalar or 3 values ({SURFACES}), got {value!r}")
    for v in vals:
        ok = (lo < v <= hi) if not math.isinf(v) else (allow_inf and v > 0)
        if not ok:
            rng = f"({lo}, {hi}]" + (" or inf" if allow_inf else "")
            raise ValueError(f"{name} must be in {rng}, got {value!r}")
    return [float(v) for v in vals]


def lag_rate_step(d, u, a, rate, h):
    """Exact solution over ``h`` s of ``d' = clip(a (u - d), -rate, rate)``, ``u`` constant,
    elementwise (floats or arrays that broadcast).

    Returns ``(d_end, rate_limited)`` (floats for float inputs).  Three cases per element:
    the unsaturated lag; the rate phase; the rate phase, then the lag from the knee on.  ``a``
    may be ``inf`` (pure rate-limited tracking) and ``rate`` may be ``inf`` (pure lag).
    """
    scalar = np.ndim(d) == 0 and np.ndim(u) == 0
    if np.ndim(a) == 0 and np.ndim(rate) == 0:
        finite = math.isfinite(a) and math.isfinite(rate)
    else:
        scalar = False
        finite = bool(np.all(np.isfinite(a)) and np.all(np.isfinite(rate)))
    if finite:
        out, limited = lag_rate_arrays(np.asarray(d, dtype=float), u, a, rate, h)
    else:
        with np.errstate(invalid="ignore", over="ignore"):  # inf lag or rate: unselected branches
            out, limited = lag_rate_arrays(np.asarray(d, dtype=float), u, a, rate, h)
    if scalar:
        return float(out), bool(limited)
    return out, limited


def lag_rate_arrays(d, u, a, rate, h):
    """:func:`lag_rate_step` on arrays (finite ``a`` and ``rate`` raise no floating-point warning)."""
    e = u - d
    ae = np.abs(e)
    limited = (a * ae > rate) & (e != 0.0)
    if not any_(limited):
        return np.where(e == 0.0, d, d - e * np.expm1(-a * h)), limited  # the lag: u - e exp(-a h)
    s = np.where(e > 0.0, 1.0, -1.0)
    e_knee = rate / a  # |u - d| at which the lag rate falls to the limit
    t_knee = (ae - e_knee) / rate
    lag = d - e * np.expm1(-a * h)  # = u - e exp(-a h), exact at h = 0
    ramp = d + s * rate * h
    after = (u - s * e_knee) - s * e_knee * np.expm1(-a * np.maximum(h - t_knee, 0.0))
    return np.where(limited, np.where(h <= t_knee, ramp, after), np.where(e == 0.0, d, lag)), limited


@dataclass
class ActuatorStatus:
    """What the actuator did on its last :meth:`ActuatorModel.step`.

    Attributes
    ----------
    rejected : list of bool (3,)
        The command to that surface was non-finite and was not passed on.
    rate_limited : list of bool (3,)
        The surface moved at its rate limit during the step.
    travel_limited : list of bool (3,)
        The surface is at (or was stopped by) its travel limit.
    jammed : list of bool (3,)
        The surface is jammed (fault injection).
    rejected_count : int
        Non-finite command components rejected since construction or :meth:`ActuatorModel.reset`.
    faults : list of str
        Human-readable active faults (empty when healthy).
    """

    rejected: list = field(default_factory=lambda: [False] * 3)
    rate_limited: list = field(default_factory=lambda: [False] * 3)
    travel_limited: list = field(default_factory=lambda: [False] * 3)
    jammed: list = field(default_factory=lambda: [False] * 3)
    rejected_count: int = 0
    faults: list = field(default_factory=list)


class ActuatorModel:
    """Lag, rate limit, travel limit and optional servo for the three surfaces of one vehicle,
    or of N vehicles advanced together (``initial_rad`` (N, 3): commands and deflections (N, 3)).

    The state is array-valued, one row per vehicle; one :meth:`step` for every N (the
    one-vehicle form takes and returns (3,) arrays).  A jam acts on that surface of every row.

    Parameters
    ----------
    lag_rad_s : float or (3,) floats
        Corner frequency of the first-order lag, rad/s, in (0, 100] or ``inf``
        (no lag: the surface tracks the command at the rate limit).
        Default 0.1 (the design's augmentation).
    rate_limit_rad_s : float or (3,) floats
        Largest surface rate, rad/s, in (0, 10] or ``inf``.  Default 12 deg/s.
    travel_rad : float or (3,) floats
        Travel limit +-T per surface, rad, in (0, pi/2].  Default +-40, +-20, +-40 deg.
    servo : bool
        Add the Table 4.1 second-order servos in series after the lag.
    servo_substep_s : float
        Longest internal substep of the servo integration, s, in (0, 0.1].
    initial_rad : (3,) or (N, 3) floats
        Initial deflections, rad (inside the travel limits); (N, 3): N actuators.
    """

    def __init__(
        self,
        lag_rad_s=DEFAULT_LAG_RAD_S,
        rate_limit_rad_s=DEFAULT_RATE_LIMIT_RAD_S,
        travel_rad=DEFAULT_TRAVEL_RAD,
        servo=False,
        servo_substep_s=0.005,
        initial_rad=(0.0, 0.0, 0.0),
    ):
        self.lag_rad_s = _per_surface("lag_rad_s", lag_rad_s, 0.0, 100.0, allow_inf=True)
        self.rate_limit_rad_s = _per_surface("rate_limit_rad_s", rate_limit_rad_s, 0.0, 10.0, allow_inf=True)
        self.travel_rad = _per_surface("travel_rad", travel_rad, 0.0, math.pi / 2)
        self._a = np.array(self.lag_rad_s)
        self._R = np.array(self.rate_limit_rad_s)
        self._T = np.array(self.travel_rad)
        self._finite = bool(np.all(np.isfinite(self._a)) and np.all(np.isfinite(self._R)))
        self.servo = bool(servo)
        h = float(servo_substep_s)
        if not (0.0 < h <= 0.1):
            raise ValueError(f"servo_substep_s must be in (0, 0.1] s, got {servo_substep_s!r}")
        self.servo_substep_s = h
        self._servo_cache = {}
        self._jam = [None, None, None]
        self.single = np.ndim(initial_rad) < 2
        self.reset(initial_rad)

    # ------------------------------------------------------------------ state
    def reset(self, actual_rad=(0.0, 0.0, 0.0)):
        """Set every stage to rest at ``actual_rad`` ((3,) or (N, 3)) rad and clear the fault counters.

        Jams stay in force (a reset of the software does not free a stuck surface).
        """
        try:
            a = np.array(actual_rad, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"actual_rad must have 3 values {SURFACES}, got {actual_rad!r}") from None
        if a.ndim < 2:
            a = a.reshape(1, -1)
        if a.ndim != 2 or a.shape[1] != 3 or (self.single and a.shape[0] != 1):
            raise ValueError(f"actual_rad must have 3 values {SURFACES} (or (N, 3)), got {actual_rad!r}")
        T = self._T
        bad = ~(np.isfinite(a) & (np.abs(a) <= T))
        if any_(bad):
            r, i = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"deflections {actual_rad!r} rad: {SURFACES[i]} must be finite and within "
                f"+-{self.travel_rad[i]:.6g} rad, got {a[r, i]!r}"
            )
        self.n_vehicles = a.shape[0]
        self._lag = a
        self._pos = a.copy()
        self._vel = np.zeros_like(a)
        for i, j in enumerate(self._jam):
            if j is not None:
                self._lag[:, i] = self._pos[:, i] = j
        self.status = ActuatorStatus(jammed=[j is not None for j in self._jam])
        self._refresh_faults()

    def _out_rows(self, x):
        return x[0].copy() if self.single else x.copy()

    @property
    def actual(self) -> np.ndarray:
        """Present physical deflections (3,) (or (N, 3)), rad."""
        return self._out_rows(self._pos if self.servo else self._lag)

    @property
    def lag_output(self) -> np.ndarray:
        """Output of the lag stage (3,) (or (N, 3)), rad (equals :attr:`actual` without the servo)."""
        return self._out_rows(self._lag)

    # ------------------------------------------------------------------ faults
    @property
    def jams(self) -> tuple:
        """Jam angle per surface, rad, or None where the surface is free (3,)."""
        return tuple(self._jam)

    def jam(self, surface, angle_rad):
        """Jam ``surface`` (name or index) at ``angle_rad`` (within its travel) from now on."""
        i = surface_index(surface)
        a = float(angle_rad)
        if not (math.isfinite(a) and abs(a) <= self.travel_rad[i]):
            raise ValueError(
                f"jam angle of {SURFACES[i]} must be finite and within +-{self.travel_rad[i]:.6g} "
                f"rad, got {angle_rad!r}"
            )
        self._jam[i] = a
        self._lag[:, i] = self._pos[:, i] = a
        self._vel[:, i] = 0.0
        self.status.jammed[i] = True
        self._refresh_faults()

    def release(self, surface):
        """Free a jammed surface; it moves on from its jam angle."""
        i = surface_index(surface)
        self._jam[i] = None
        self.status.jammed[i] = False
        self._refresh_faults()

    def _refresh_faults(self):
        st = self.status
        f = []
        out = self._pos if self.servo else self._lag
        rej = np.asarray(st.rejected, dtype=bool).reshape(-1, 3)
        for i, name in enumerate(SURFACES):
            if self._jam[i] is not None:
                f.append(f"{name} jammed at {math.degrees(self._jam[i]):.2f} deg")
            if any_(rej[:, i]):
                r = int(np.flatnonzero(rej[:, i])[0])
                more = "" if self.single else f" (vehicle {r}, {int(rej[:, i].sum())} of {self.n_vehicles})"
                f.append(f"{name} command non-finite, rejected; holding {math.degrees(out[r, i]):.2f} deg{more}")
        st.faults = f

    # ------------------------------------------------------------------ servo
    def _servo_discrete(self, h):
        m = self._servo_cache.get(h)
        if m is None:
            from scipy.linalg import expm  # noqa: PLC0415  (only with servo=True)

            rows = []
            for name in SURFACES:
                wn, zeta = SERVO_TABLE_4_1[name]
                Ac = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
                E = expm(Ac * h)  # ZOH: demand held over the substep
                rows.append((E[0, 0], E[0, 1], E[0, 2], E[1, 0], E[1, 1], E[1, 2]))
            m = tuple(np.array(c) for c in zip(*rows))  # six (3,) arrays, one entry per surface
            self._servo_cache[h] = m
        return m

    # ------------------------------------------------------------------ step
    def step(self, command, dt) -> np.ndarray:
        """Advance ``dt`` s with ``command`` ((3,) or (N, 3)) rad held; return the deflections at the end.

        Non-finite components are rejected (that surface holds); see the module docstring.
        """
        h = float(dt)
        if not (math.isfinite(h) and h >= 0.0):
            raise ValueError(f"actuator step dt must be finite and >= 0 s, got {dt!r}")
        try:
            u = np.array(command, dtype=float)
            u = u.reshape(self._lag.shape)
        except (TypeError, ValueError):
            raise ValueError(f"command must have 3 values {SURFACES} per vehicle, got {command!r}") from None
        st = self.status
        ok = np.isfinite(u)
        rejected = ~ok
        n_rej = int(rejected.sum())
        if n_rej:
            st.rejected_count += n_rej
        free = ok
        if self._jam != [None, None, None]:
            free = ok.copy()
            for i, j in enumerate(self._jam):
                if j is not None:
                    free[:, i] = False
        all_free = all_(free)
        lag = self._lag
        if not all_free:
            self._vel[~free] = 0.0
        T = self._T
        travel_lim = np.zeros(u.shape, dtype=bool)
        # A command beyond +-1e9 rad acts as +-1e9 rad: the same rate-limited ramp over any
        # period shorter than 1e9 / R s, and no overflow in the lag formulas.
        uu = np.minimum(np.maximum(u, -1e9), 1e9)
        if self.servo:
            rate_lim = np.zeros(u.shape, dtype=bool)
            if h > 0.0:
                self._step_servo(np.where(free, uu, lag), free, h, rate_lim, travel_lim)
        else:
            if not all_free:
                uu = np.where(free, uu, lag)
            if self._finite:
                d, rate_lim = lag_rate_arrays(lag, uu, self._a, self._R, h)
            else:
                d, rate_lim = lag_rate_step(lag, uu, self._a, self._R, h)
            ad = np.abs(d)
            travel_lim = (ad > T) | ((np.abs(uu) > T) & (ad == T))
            d = np.minimum(np.maximum(d, -T), T)
            if not all_free:
                travel_lim &= free
                rate_lim = rate_lim & free
                d = np.where(free, d, lag)
            self._lag = lag = d
        if self.single:
            st.rejected = rejected[0].tolist()
            st.rate_limited = rate_lim[0].tolist()
            st.travel_limited = travel_lim[0].tolist()
        else:
            st.rejected, st.rate_limited, st.travel_limited = rejected, rate_lim, travel_lim
        st.jammed = [j is not None for j in self._jam]
        if n_rej or any(st.jammed) or st.faults:
            self._refresh_faults()
        return self._out_rows(self._pos if self.servo else self._lag)

    def _step_servo(self, cmd, free, h, rate_lim, travel_lim):
        n = max(1, math.ceil(h / self.servo_substep_s - 1e-9))
        hs = h / n
        T, R, a = self._T, self._R, self._a
        e00, e01, e02, e10, e11, e12 = self._servo_discrete(hs)
        d, x, v = self._lag.copy(), self._pos.copy(), self._vel.copy()
        for _ in range(n):
            d_new, rl = lag_rate_step(d, cmd, a, R, hs)
            d_new = np.minimum(np.maximum(d_new, -T), T)
            rate_lim |= rl
            dem = 0.5 * (d + d_new)  # demand over the substep (lag output, averaged)
            d = d_new
            x_old = x
            x, v = e00 * x + e01 * v + e02 * dem, e10 * x + e11 * v + e12 * dem
            fast = np.abs(x - x_old) > R * hs  # the rate limit holds on the position too
            x = np.where(fast, x_old + np.copysign(R * hs, x - x_old), x)
            rate_lim |= fast | (v > R) | (v < -R)
            v = np.minimum(np.maximum(v, -R), R)
            hi, lo = x >= T, x <= -T
            travel_lim |= hi | lo
            x = np.where(hi, T, np.where(lo, -T, x))
            v = np.where(hi, np.minimum(v, 0.0), np.where(lo, np.maximum(v, 0.0), v))
        self._lag = np.where(free, d, self._lag)
        self._pos = np.where(free, x, self._pos)
        self._vel = np.where(free, v, self._vel)
        rate_lim &= free
        travel_lim &= free
