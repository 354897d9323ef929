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

__all__ = [
    "SURFACES",
    "DEFAULT_LAG_RAD_S",
    "DEFAULT_RATE_LIMIT_RAD_S",
    "DEFAULT_TRAVEL_RAD",
    "SERVO_TABLE_4_1",
    "lag_rate_step",
    "ActuatorStatus",
    "ActuatorModel",
    "surface_index",
    "lag_rate_step_array",
    "ActuatorBank",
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
    """Exact solution over ``h`` s of ``d' = clip(a (u - d), -rate, rate)``, ``u`` constant.

    Returns ``(d_end, rate_limited)``.  ``a`` may be ``inf`` (pure rate-limited
    tracking) and ``rate`` may be ``inf`` (pure lag).
    """
    e = u - d
    if e == 0.0:
        return d, False
    ae = abs(e)
    if a * ae <= rate:
        return d - e * math.expm1(-a * h), False  # = u - e exp(-a h), exact at h = 0
    s = 1.0 if e > 0.0 else -1.0
    e_knee = rate / a  # |u - d| at which the lag rate falls to the limit
    t_knee = (ae - e_knee) / rate
    if h <= t_knee:
        return d + s * rate * h, True
    return (u - s * e_knee) - s * e_knee * math.expm1(-a * (h - t_knee)), True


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
    """Lag, rate limit, travel limit and optional servo for the three surfaces.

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
    initial_rad : (3,) floats
        Initial deflections, rad (inside the travel limits).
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
        self.servo = bool(servo)
        h = float(servo_substep_s)
        if not (0.0 < h <= 0.1):
            raise ValueError(f"servo_substep_s must be in (0, 0.1] s, got {servo_substep_s!r}")
        self.servo_substep_s = h
        self._servo_cache = {}
        self._jam = [None, None, None]
        self.reset(initial_rad)

    # ------------------------------------------------------------------ state
    def reset(self, actual_rad=(0.0, 0.0, 0.0)):
        """Set every stage to rest at ``actual_rad`` (3,) rad and clear the fault counters.

        Jams stay in force (a reset of the software does not free a stuck surface).
        """
        a = [float(v) for v in np.asarray(actual_rad, dtype=float).reshape(-1)]
        if len(a) != 3:
            raise ValueError(f"actual_rad must have 3 values {SURFACES}, got {actual_rad!r}")
        for i, v in enumerate(a):
            if not (math.isfinite(v) and abs(v) <= self.travel_rad[i]):
                raise ValueError(
                    f"deflections {actual_rad!r} rad: {SURFACES[i]} must be finite and within "
                    f"+-{self.travel_rad[i]:.6g} rad, got {v!r}"
                )
        self._lag = list(a)
        self._pos = list(a)
        self._vel = [0.0, 0.0, 0.0]
        for i, j in enumerate(self._jam):
            if j is not None:
                self._lag[i] = self._pos[i] = j
        self.status = ActuatorStatus(jammed=[j is not None for j in self._jam])
        self._refresh_faults()

    @property
    def actual(self) -> np.ndarray:
        """Present physical deflections (3,), rad."""
        return np.array(self._pos if self.servo else self._lag)

    @property
    def lag_output(self) -> np.ndarray:
        """Output of the lag stage (3,), rad (equals :attr:`actual` without the servo)."""
        return np.array(self._lag)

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
        self._lag[i] = self._pos[i] = a
        self._vel[i] = 0.0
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
        for i, name in enumerate(SURFACES):
            if self._jam[i] is not None:
                f.append(f"{name} jammed at {math.degrees(self._jam[i]):.2f} deg")
            if st.rejected[i]:
                f.append(f"{name} command non-finite, rejected; holding {math.degrees(self._out(i)):.2f} deg")
        st.faults = f

    def _out(self, i):
        return self._pos[i] if self.servo else self._lag[i]

    # ------------------------------------------------------------------ servo
    def _servo_discrete(self, i, h):
        key = (i, h)
        m = self._servo_cache.get(key)
        if m is None:
            from scipy.linalg import expm  # noqa: PLC0415  (only with servo=True)

            wn, zeta = SERVO_TABLE_4_1[SURFACES[i]]
            Ac = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
            E = expm(Ac * h)  # ZOH: demand held over the substep
            m = (E[0, 0], E[0, 1], E[0, 2], E[1, 0], E[1, 1], E[1, 2])
            self._servo_cache[key] = m
        return m

    # ------------------------------------------------------------------ step
    def step(self, command, dt) -> np.ndarray:
        """Advance ``dt`` s with ``command`` (3,) rad held; return the deflections (3,) rad at the end.

        Non-finite components are rejected (that surface holds); see the module docstring.
        """
        h = float(dt)
        if not (math.isfinite(h) and h >= 0.0):
            raise ValueError(f"actuator step dt must be finite and >= 0 s, got {dt!r}")
        try:
            c0, c1, c2 = command
        except (TypeError, ValueError):
            raise ValueError(f"command must have 3 values {SURFACES}, got {command!r}") from None
        cmd = [float(c0), float(c1), float(c2)]
        st = self.status
        rejected = [not math.isfinite(c) for c in cmd]
        if any(rejected):
            st.rejected_count += sum(rejected)
        rate_lim = [False, False, False]
        travel_lim = [False, False, False]
        lag, pos, vel = self._lag, self._pos, self._vel
        for i in range(3):
            if self._jam[i] is not None or rejected[i]:
                vel[i] = 0.0
                continue
            T = self.travel_rad[i]
            u = cmd[i]
            if self.servo:
                continue
            d, rl = lag_rate_step(lag[i], u, self.lag_rad_s[i], self.rate_limit_rad_s[i], h)
            if d > T:
                d, travel_lim[i] = T, True
            elif d < -T:
                d, travel_lim[i] = -T, True
            elif abs(u) > T and abs(d) == T:
                travel_lim[i] = True
            lag[i] = d
            rate_lim[i] = rl
        if self.servo and h > 0.0:
            self._step_servo(cmd, rejected, h, rate_lim, travel_lim)
        st.rejected = rejected
        st.rate_limited = rate_lim
        st.travel_limited = travel_lim
        st.jammed = [j is not None for j in self._jam]
        if any(rejected) or any(st.jammed) or st.faults:
            self._refresh_faults()
        return np.array(pos if self.servo else lag)

    def _step_servo(self, cmd, rejected, h, rate_lim, travel_lim):
        n = max(1, math.ceil(h / self.servo_substep_s - 1e-9))
        hs = h / n
        lag, pos, vel = self._lag, self._pos, self._vel
        for i in range(3):
            if self._jam[i] is not None or rejected[i]:
                continue
            T, R, a = self.travel_rad[i], self.rate_limit_rad_s[i], self.lag_rad_s[i]
            e00, e01, e02, e10, e11, e12 = self._servo_discrete(i, hs)
            d, x, v = lag[i], pos[i], vel[i]
            for _ in range(n):
                d_new, rl = lag_rate_step(d, cmd[i], a, R, hs)
                d_new = min(max(d_new, -T), T)
                rate_lim[i] |= rl
                dem = 0.5 * (d + d_new)  # demand over the substep (lag output, averaged)
                d = d_new
                x_old = x
                x, v = e00 * x + e01 * v + e02 * dem, e10 * x + e11 * v + e12 * dem
                if abs(x - x_old) > R * hs:  # the rate limit holds on the position too
                    x, rate_lim[i] = x_old + math.copysign(R * hs, x - x_old), True
                if v > R:
                    v, rate_lim[i] = R, True
                elif v < -R:
                    v, rate_lim[i] = -R, True
                if x >= T:
                    x, travel_lim[i] = T, True
                    v = min(v, 0.0)
                elif x <= -T:
                    x, travel_lim[i] = -T, True
                    v = max(v, 0.0)
            lag[i], pos[i], vel[i] = d, x, v


def lag_rate_step_array(d, u, a, rate, h):
    """:func:`lag_rate_step` elementwise on arrays (finite ``a`` and ``rate``): ``(d_end, rate_limited)``.

    The same three cases (unsaturated lag, rate phase, rate phase then lag) with the same
    formulas, selected per element.
    """
    d = np.asarray(d, dtype=float)
    e = u - d
    ae = np.abs(e)
    s = np.where(e > 0.0, 1.0, -1.0)
    lag = d - e * np.expm1(-a * h)
    e_knee = rate / a
    t_knee = (ae - e_knee) / rate
    ramp = d + s * rate * h
    after = (u - s * e_knee) - s * e_knee * np.expm1(-a * np.maximum(h - t_knee, 0.0))
    limited = a * ae > rate
    out = np.where(limited, np.where(h <= t_knee, ramp, after), lag)
    out = np.where(e == 0.0, d, out)
    return out, limited & (e != 0.0)


class ActuatorBank:
    """The actuator of N vehicles at once (lag, rate and travel limits; no servo): (N, 3) arrays.

    Row ``i`` moves as an :class:`ActuatorModel` with the same limits would (the same exact
    lag/rate solution, :func:`lag_rate_step_array`); a non-finite command component holds that
    surface; :meth:`jam` / :meth:`release` act on a surface of every vehicle (a scenario's
    jam fault), with the interface :meth:`sub_autopilot.sil.faults.FaultInjector.apply_jams` uses.
    """

    def __init__(
        self,
        initial_rad,
        lag_rad_s=DEFAULT_LAG_RAD_S,
        rate_limit_rad_s=DEFAULT_RATE_LIMIT_RAD_S,
        travel_rad=DEFAULT_TRAVEL_RAD,
    ):
        self.lag_rad_s = np.array(_per_surface("lag_rad_s", lag_rad_s, 0.0, 100.0))
        self.rate_limit_rad_s = np.array(_per_surface("rate_limit_rad_s", rate_limit_rad_s, 0.0, 10.0))
        self.travel_rad = np.array(_per_surface("travel_rad", travel_rad, 0.0, math.pi / 2))
        a = np.array(initial_rad, dtype=float)
        if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)) or np.any(np.abs(a) > self.travel_rad):
            raise ValueError(f"initial_rad must be (N, 3) finite deflections within the travel, got shape {a.shape}")
        self._lag = a
        self._jam = [None, None, None]
        self.rejected_count = 0

    @property
    def actual(self) -> np.ndarray:
        """Present deflections (N, 3), rad."""
        return self._lag.copy()

    lag_output = actual

    @property
    def jams(self) -> tuple:
        """Jam angle per surface, rad, or None (3,)."""
        return tuple(self._jam)

    def jam(self, surface, angle_rad):
        """Jam ``surface`` of every vehicle at ``angle_rad`` from now on."""
        i = surface_index(surface)
        a = float(angle_rad)
        if not (math.isfinite(a) and abs(a) <= self.travel_rad[i]):
            raise ValueError(
                f"jam angle of {SURFACES[i]} must be within +-{self.travel_rad[i]:.6g} rad, got {angle_rad!r}"
            )
        self._jam[i] = a
        self._lag[:, i] = a

    def release(self, surface):
        """Free a jammed surface."""
        self._jam[surface_index(surface)] = None

    def step(self, command, dt) -> np.ndarray:
        """Advance ``dt`` s with ``command`` (N, 3) rad held; the deflections (N, 3) at the end."""
        h = float(dt)
        if not (math.isfinite(h) and h >= 0.0):
            raise ValueError(f"actuator step dt must be finite and >= 0 s, got {dt!r}")
        u = np.asarray(command, dtype=float)
        if u.shape != self._lag.shape:
            raise ValueError(f"command must be {self._lag.shape}, got {u.shape}")
        ok = np.isfinite(u)
        self.rejected_count += int(u.size - np.count_nonzero(ok))
        uu = np.where(ok, u, self._lag)
        d, _ = lag_rate_step_array(self._lag, uu, self.lag_rad_s, self.rate_limit_rad_s, h)
        d = np.clip(d, -self.travel_rad, self.travel_rad)
        d = np.where(ok, d, self._lag)
        for i, j in enumerate(self._jam):
            if j is not None:
                d[:, i] = j
        self._lag = d
        return d.copy()
