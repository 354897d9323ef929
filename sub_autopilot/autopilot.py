"""The depth-and-heading autopilot: orders, references, the scheduled MBC and its safety logic.

One :meth:`Autopilot.step` per controller period ``Ts``::

    orders --> ReferenceGenerator --> e = r - y (heading wrapped) --> limit to the error limits
           --> DiscreteMBC (estimator fed the ACTUAL deflections; integral action and turn
               feedforward with the plant designs) --> u = trim + [du_s, 0, du_r]

Units: heading rad, depth ft, speed kt, deflections rad, time s.  The command
``u`` is the input of the actuator's 0.1 rad/s lag (:mod:`sub_autopilot.actuator`),
not a deflection: a lag input beyond the travel limit is legal (the thesis's
10 deg / 30 ft step asks for about 90 deg of lag input to get 16 deg of
sternplane in 2 s) and is flagged as saturating (``sternplane_saturated``).

Order modes (``order_mode``)
    ``shaped`` (default): every accepted order, step or ramp, of any size, becomes a
    rate- and acceleration-limited reference (:class:`~sub_autopilot.orders.Shaping`,
    limits per speed from ``config/shaping.yaml``), so the compensator only ever sees
    small errors; the error limits are wide (a safety net, ``error_limits`` of the shaping file);
    with a schedule that has them, the integrators are held while their own reference
    moves and the turn feedforward (:mod:`sub_autopilot.design.feedforward`) is added.
    ``thesis``: the thesis's simulation device -- steps jump, ramps move at their rate,
    and the errors are clipped to the thesis's limits (10 deg / 10 ft at and above
    15 kt, 5 deg / 4 ft below; :func:`sub_autopilot.schedule.error_limits`), so every
    thesis figure can be reproduced.

Integral action (plant designs): the integrators of the error are held while their
surface is at its travel limit, while their own reference moves and while their error is
outside the shaping file's integration band (anti-windup, conditional integration), and
are clamped to the error limits.

Modes (``Status.mode``)
    ``waiting``  no valid measurement yet: the command is the trim deflection.
    ``tracking`` normal operation.
    ``safe_hold`` the measurement is older than ``measurement_timeout_s``
    (default 2 s), stamped in the future, or has a non-finite heading or depth
    (or a non-finite speed before any valid speed was seen): the command is the
    *neutral* (trim) deflection at the last scheduled speed (``safe_state =
    "neutral"``, default; ``"hold"`` keeps the last tracking command) and the
    compensator is not updated.  docs/safety.md argues the choice with numbers.
    Until the timeout, a repeated (not yet stale) measurement is used as it is
    (the sensor's zero-order hold).  A sample that :mod:`sub_autopilot.monitor` gates as
    physically impossible (depth outside [surface, crush depth], a depth or heading jump
    beyond the vehicle's rates, a stamp earlier than the last one) or finds stuck (values
    bit-identical, fresh stamps, while the references move) takes the same path.
    ``sensor_fault`` the depth innovation stepped (a step in the depth reading): latched
    alarm, tracking continues on the reading (a 3 ft bias costs 3 ft; flying at trim without
    depth feedback cost 169 ft in 100 s, docs/safety.md).
    ``recovery`` the depth passed the order envelope's ``max_depth_ft`` plus the allowed
    overshoot, or the estimated pitch passed the pitch limit (``config/criteria/envelope.yaml``):
    the sternplane and fairwater rise (sternplane command at its rate limit, through the
    lag), the rudder stays on the compensator (heading held); back to ``tracking`` (bumpless
    re-initialization) when the depth is within the envelope and the pitch is 5 deg inside.

Resumption.  When a valid, fresh measurement returns, the estimator is
re-initialized from the actual deflections: :meth:`DiscreteMBC.reset` (state
deviations, integrators and feedforward lag zero, lag states = measured surfaces --
the thesis's activation condition, section 4.7.2), then the unmeasured plant states
of the estimate are set to the least-norm solution of ``-G z = delta``, so the
first command equals the present deflection (bumpless).  The errors then enter
through the estimator as at activation; the references continue from where the
orders have taken them.  The physical surfaces cannot jump: the actuator moves
them by at most ``rate_limit * Ts`` per period.  A restarted controller (new
instance) re-initializes the same way on its first valid measurement; its
references start at the measured heading and depth, and the re-delivered
(transient-local) orders are applied from there.

Other faults.  A non-finite speed holds the schedule at the last valid speed
(fault reported); a speed outside ``operating_range_kt`` (default 5-30 kt) is
clamped to the schedule's range with ``speed_clamped`` set (never
extrapolated; inside the operating range but beyond the designs, e.g. 25 kt
with designs up to 20 kt, the end design is used as in the thesis's section
5.5 without a warning).  Missing or non-finite actual deflections make the
estimator use the exact lag/rate/travel model of its own last commands
(fault reported).  A surface that does not follow its command (predicted from
the previous actual deflection by the actuator's exact model, tolerance
``surface_check_tol_rad`` for ``surface_check_s``) is reported as
"not following its command" (a jam).  Rejected orders leave the previous one
in force and are reported (``last_order_rejection``).

Deterministic: no clock, no randomness; the same inputs give the same outputs.

Array-valued.  :class:`FleetAutopilot` is the one implementation: N vehicles that fly the same
orders advance together, every per-vehicle quantity (and every mode, fault path and detector
above) an array over the vehicles, each row taking its own path by masks; :class:`Autopilot` is
its case N = 1 (a scalar :class:`Measurement` in, a :class:`Status` out), used by the controller
node and the scalar batch.  Fault texts name the first vehicle concerned when N > 1.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from sub_sim.units import wrap_angle

from .masks import all_, any_
from .actuator import (
    DEFAULT_LAG_RAD_S,
    DEFAULT_RATE_LIMIT_RAD_S,
    DEFAULT_TRAVEL_RAD,
    SURFACES,
    lag_rate_arrays,
    lag_rate_step,
)
from .mbc import DiscreteMBC
from .monitor import BIT as MONITOR_BIT
from .monitor import FAULTS as MONITOR_FAULTS
from .monitor import MonitorState, default_monitor_config, fault_names, monitor_step
from .orders import Envelope, ReferenceGenerator
from .schedule import error_limits as thesis_error_limits

__all__ = [
    "MODES",
    "MODE_CODES",
    "ORDER_MODES",
    "Measurement",
    "Status",
    "Autopilot",
    "FleetMeasurement",
    "FleetStatus",
    "FleetAutopilot",
]

MODES = ("waiting", "tracking", "safe_hold", "sensor_fault", "recovery")
#: Mode codes of :attr:`FleetStatus.mode` (index into :data:`MODES`).
MODE_CODES = {m: i for i, m in enumerate(MODES)}
_WAIT, _TRACK, _SAFE, _SENSOR, _RECOVERY = range(5)
#: Order handling (see the module docstring); ``shaped`` is the default.
ORDER_MODES = ("shaped", "thesis")
#: A surface this close to its travel limit (rad) holds its channel's integrator (anti-windup).
_AT_TRAVEL_RAD = math.radians(0.5)


@dataclass(frozen=True)
class Measurement:
    """One sensor sample.

    Parameters
    ----------
    t : float
        Sample time, s.
    heading_rad : float
        Measured heading psi, rad (any wrap).
    depth_ft : float
        Measured depth z, ft, positive down.
    speed_kt : float
        Forward speed through the water, kt (the schedule's variable).
    """

    t: float
    heading_rad: float
    depth_ft: float
    speed_kt: float


@dataclass
class Status:
    """What the autopilot did on its last step (mirrors ``sub_interfaces/msg/ControllerStatus``).

    Units: rad, ft, kt, s.  ``heading_reference_rad`` is wrapped to (-pi, pi];
    ``heading_reference_unwrapped_rad`` is the continuous reference.
    """

    t: float = 0.0
    mode: str = "waiting"
    scheduled_speed_kt: float = 0.0
    heading_reference_rad: float = 0.0
    heading_reference_unwrapped_rad: float = 0.0
    depth_reference_ft: float = 0.0
    heading_error_rad: float = 0.0
    depth_error_ft: float = 0.0
    heading_innovation_rad: float = 0.0
    depth_innovation_ft: float = 0.0
    heading_error_limited: bool = False
    depth_error_limited: bool = False
    sternplane_saturated: bool = False
    rudder_saturated: bool = False
    speed_clamped: bool = False
    faults: tuple = ()
    monitor_faults: tuple = ()  # names of sub_autopilot.monitor.FAULTS acting this step
    measurement_age_s: float = math.inf
    rejected_orders: int = 0
    last_order_rejection: str = ""
    estimator_resets: int = 0
    command_rad: tuple = (0.0, 0.0, 0.0)
    heading_rate_reference_rad_s: float = 0.0
    depth_rate_reference_ft_s: float = 0.0
    feedforward_rad: tuple = (0.0, 0.0)
    integrators: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class FleetMeasurement:
    """One sensor sample of N vehicles: a common stamp ``t`` s and (N,) arrays (rad, ft, kt)."""

    t: float
    heading_rad: np.ndarray
    depth_ft: np.ndarray
    speed_kt: np.ndarray


@dataclass
class FleetStatus:
    """Per-vehicle arrays of the last :meth:`FleetAutopilot.step` (the fields of :class:`Status`;
    ``mode`` as codes :data:`MODE_CODES`, ``monitor_code`` the bits of
    :data:`sub_autopilot.monitor.FAULTS`, ``not_following`` (N, 3) the surface check)."""

    t: float
    mode: np.ndarray
    scheduled_speed_kt: np.ndarray
    heading_reference_unwrapped_rad: np.ndarray
    depth_reference_ft: np.ndarray
    heading_error_rad: np.ndarray
    depth_error_ft: np.ndarray
    heading_innovation_rad: np.ndarray
    depth_innovation_ft: np.ndarray
    heading_error_limited: np.ndarray
    depth_error_limited: np.ndarray
    sternplane_saturated: np.ndarray
    rudder_saturated: np.ndarray
    speed_clamped: np.ndarray
    not_following: np.ndarray
    integrators: np.ndarray
    command_rad: np.ndarray
    feedforward_rad: np.ndarray
    heading_rate_reference_rad_s: np.ndarray
    depth_rate_reference_ft_s: np.ndarray
    monitor_code: np.ndarray
    estimator_resets: np.ndarray
    measurement_age_s: float = math.inf
    rejected_orders: int = 0
    last_order_rejection: str = ""
    faults: tuple = field(default_factory=tuple)


_SHAPING = []


def _default_shaping():
    """``config/shaping.yaml``, read once per process."""
    if not _SHAPING:
        from .orders import load_shaping_table  # noqa: PLC0415

        _SHAPING.append(load_shaping_table())
    return _SHAPING[0]


def _filled(shape, value, dtype=float):
    """``np.full(shape, value, dtype)`` (np.full costs 4.4 us, empty + fill 1.2 us)."""
    a = np.empty(shape, dtype=dtype)
    a.fill(value)
    return a


def _vec(value, n):
    """``value`` as an (n,) float array (a scalar is every vehicle's)."""
    a = np.asarray(value, dtype=float)
    if a.shape == (n,):
        return a
    if a.ndim == 0:
        return a.reshape(1) if n == 1 else _filled(n, a)
    return np.broadcast_to(a, (n,))


def _check_range(name, value, lo, hi, unit):
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} must be in [{lo}, {hi}] {unit}, got {value!r}")
    return v


class FleetAutopilot:
    """References, error limits, the scheduled discrete MBC, the monitor and the safe state of
    N vehicles flying the same orders (``n_vehicles``; :class:`Autopilot` is the case N = 1).

    THE autopilot: every per-vehicle quantity (scheduled speed, trim, errors, limits, integrator
    holds and clamps, feedforward, compensator state, monitor, surface check, recovery, safe
    state) is an array over the vehicles.  Vehicles whose reference generators would hold the
    same state share one :class:`~sub_autopilot.orders.ReferenceGenerator` (a *group*, see
    :attr:`groups`); a group splits when its vehicles' shaping limits (0.5 kt speed keys) part,
    and vehicles whose first valid measurements differ start in different groups.

    Parameters
    ----------
    n_vehicles : int
        N (>= 1).
    schedule : GainSchedule
        The compensator designs (:class:`sub_autopilot.schedule.GainSchedule`).
    period_s : float
        Controller period Ts, s, in (0, 1].  :meth:`step` must be called once per period.
    order_mode : {"shaped", "thesis"}
        Order handling (see the module docstring).
    shaping : ShapingTable or None
        Shaping limits against speed for the shaped mode; default ``config/shaping.yaml``
        (:func:`sub_autopilot.orders.load_shaping_table`).  Ignored in the thesis mode.
    error_limits : callable, (psi_rad, z_ft) tuple or None
        ``f(speed_kt) -> (psi_limit_rad, z_limit_ft)``, or fixed limits; default the
        thesis's in the thesis mode, the shaping table's ``error_limits`` in the shaped mode.
    measurement_timeout_s : float
        Age beyond which a measurement is stale, s, in (0, 60].  Default 2.
    envelope : Envelope
        Depth envelope, accepted frames and queue bounds for orders.
    trim : None, (3,) array or callable
        Trim deflections added to the compensator's deviations, rad; ``callable(speed_kt)``;
        default the designs' trims interpolated (:meth:`GainSchedule.trim_deflections`).
    travel_rad, rate_limit_rad_s, lag_rad_s
        The actuator's limits and lag (for flags, anti-windup and the actuator model used as a
        fallback).
    operating_range_kt : (float, float)
        Speeds the autopilot is meant for; outside it the speed is flagged ``speed_clamped``.
    safe_state : {"neutral", "hold"}
        Command in ``safe_hold``: trim deflections, or the last tracking command.
    estimator_input : {"actual", "commanded"}
        ``"actual"`` (default): the estimator's lag states are the measured deflections
        (anti-windup).  ``"commanded"``: the NAIVE variant for comparison only -- the lag
        states follow an unlimited linear lag of the commands, as an implementation that
        ignores the actuator limits would; it winds up under saturation.
    surface_check_tol_rad, surface_check_s : float or None
        Surface-following check: tolerance rad (None disables) and persistence s.
    feedforward : bool
        Use the schedule's turn feedforward in the shaped mode (default True).
    mbc : DiscreteMBC or None
        A ready compensator (otherwise built from ``schedule`` and ``period_s``).
    monitor : MonitorConfig or None
        Plausibility gates, detectors and envelope (:mod:`sub_autopilot.monitor`); default the
        shipped ``config/monitor.yaml`` + ``config/criteria/envelope.yaml``.
    """

    def __init__(
        self,
        n_vehicles,
        schedule,
        period_s=0.1,
        *,
        order_mode="shaped",
        shaping=None,
        error_limits=None,
        measurement_timeout_s=2.0,
        envelope=Envelope(),
        trim=None,
        travel_rad=DEFAULT_TRAVEL_RAD,
        rate_limit_rad_s=DEFAULT_RATE_LIMIT_RAD_S,
        lag_rad_s=DEFAULT_LAG_RAD_S,
        operating_range_kt=(5.0, 30.0),
        safe_state="neutral",
        estimator_input="actual",
        surface_check_tol_rad=math.radians(0.5),
        surface_check_s=2.0,
        feedforward=True,
        mbc=None,
        monitor=None,
    ):
        nv = int(n_vehicles)
        if nv < 1:
            raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles!r}")
        self.nv = nv
        self.period_s = _check_range("period_s", period_s, 1e-4, 1.0, "s")
        self.measurement_timeout_s = _check_range("measurement_timeout_s", measurement_timeout_s, 1e-3, 60.0, "s")
        if order_mode not in ORDER_MODES:
            raise ValueError(f"order_mode must be one of {ORDER_MODES}, got {order_mode!r}")
        self.order_mode = order_mode
        if safe_state not in ("neutral", "hold"):
            raise ValueError(f"safe_state must be 'neutral' or 'hold', got {safe_state!r}")
        if estimator_input not in ("actual", "commanded"):
            raise ValueError(f"estimator_input must be 'actual' or 'commanded', got {estimator_input!r}")
        lo, hi = (float(v) for v in operating_range_kt)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
            raise ValueError(f"operating_range_kt must be finite with 0 <= lo < hi, got {operating_range_kt!r}")
        self.operating_range_kt = (lo, hi)
        self.safe_state = safe_state
        self.estimator_input = estimator_input
        self.schedule = schedule
        self.envelope = envelope
        if mbc is None:
            mbc = DiscreteMBC(schedule, period_s=self.period_s, n_vehicles=nv)
        elif mbc.nv != nv:
            mbc = mbc.rows(nv)
        self.mbc = mbc
        if abs(self.mbc.period_s - self.period_s) > 1e-12:
            raise ValueError(f"mbc.period_s {self.mbc.period_s} differs from period_s {self.period_s}")
        if order_mode == "shaped":
            self.shaping = shaping if shaping is not None else _default_shaping()
        else:
            self.shaping = None
        self._feedforward = bool(feedforward) and order_mode == "shaped" and schedule.has_feedforward
        self._const_limits = None
        if error_limits is None:
            if order_mode == "thesis":
                self._limits = thesis_error_limits
            else:
                self._const_limits = tuple(float(v) for v in self.shaping.error_limits)
        elif callable(error_limits):
            self._limits = error_limits
        else:
            lp, lz = (float(v) for v in error_limits)
            if not (lp > 0 and lz > 0 and math.isfinite(lp) and math.isfinite(lz)):
                raise ValueError(f"error_limits must be positive finite (rad, ft), got {error_limits!r}")
            self._const_limits = (lp, lz)
        sp = np.asarray(schedule.speeds_kt, dtype=float)
        self._sp = sp
        self._trim_fn = None  # a callable trim, evaluated per vehicle
        self._fixed_trim = None
        if trim is None:  # the designs' trims, interpolated in speed like the gains
            self._u0 = np.array([schedule.trim_deflections(s) for s in sp], dtype=float).reshape(sp.size, 3)
        elif callable(trim):
            self._trim_fn = trim
            self._trim_cache = {}
        else:
            try:
                t = np.asarray(trim, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                t = np.zeros(0)
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise ValueError(f"trim must be 3 finite deflections {SURFACES} rad, got {trim!r}")
            self._fixed_trim = t.copy()
        self.travel_rad = tuple(float(v) for v in travel_rad)
        self._travel = np.asarray(self.travel_rad)
        self.rate_limit_rad_s = float(rate_limit_rad_s)
        self.lag_rad_s = float(lag_rad_s)
        self.surface_check_tol_rad = surface_check_tol_rad
        self.surface_check_s = float(surface_check_s)
        self._lag_decay = math.exp(-self.lag_rad_s * self.period_s)
        self._lag_finite = math.isfinite(self.lag_rad_s) and math.isfinite(self.rate_limit_rad_s)
        self._free = [i for i in range(self.mbc.n - 2) if not np.any(schedule.C[:, i])]
        self.groups = []  # [(ReferenceGenerator, rows, shaping key)]: vehicles sharing a reference
        self._pending_orders = []  # orders submitted before the first valid measurement
        self._t = -math.inf
        self._rejected = 0
        self._last_rejection = ""
        z = np.zeros(nv)
        f = np.zeros(nv, dtype=bool)
        self._has_ref = f.copy()
        self._speed = z.copy()  # last valid speed, kt
        self._has_speed = f.copy()
        self._needs_reset = np.ones(nv, dtype=bool)
        self._last_cmd = None  # (N, 3) last command issued
        self._last_track_cmd = np.zeros((nv, 3))
        self._has_track = f.copy()
        self._last_actual = np.zeros((nv, 3))  # last valid actual deflections
        self._has_actual = f.copy()
        self._naive_lag = np.zeros((nv, 2))  # naive variant's lag states, deviations
        self._follow_bad = np.zeros((nv, 3))
        self._resets = np.zeros(nv, dtype=np.int64)
        self.monitor = MonitorState(monitor if monitor is not None else default_monitor_config(), shape=(nv,))
        self._in_recovery = f.copy()
        # What the monitor judges from the previous step (Status fields of the previous step).
        self._prev_ref = np.full((nv, 2), np.nan)
        self._prev_inn = z.copy()
        self._prev_tracking = f.copy()

    # ------------------------------------------------------------------ orders
    @property
    def reference(self):
        """The reference generator (one vehicle, or every vehicle in one group), or None
        before the first valid measurement."""
        if not self.groups:
            return None
        if len(self.groups) > 1:
            raise ValueError(f"{len(self.groups)} reference groups; use FleetAutopilot.groups")
        return self.groups[0][0]

    def submit(self, order, t_now=None):
        """Validate and queue an order (:class:`HeadingOrder` or :class:`DepthOrder`) for every vehicle.

        Returns :class:`sub_autopilot.orders.OrderResult`; a rejected order leaves the
        previous order in force and is reported in the next :class:`Status`.
        """
        from .orders import OrderResult, validate_order  # noqa: PLC0415

        res = None
        if not all_(self._has_ref):  # some vehicles have no reference yet: queue it for them
            now = self._t if t_now is None else float(t_now)
            reason = validate_order(order, self.envelope, now if math.isfinite(now) else None)
            if reason is None and len(self._pending_orders) >= self.envelope.max_pending:
                reason = (
                    f"{order.kind} order rejected: {len(self._pending_orders)} orders already wait for the "
                    f"first measurement (max_pending {self.envelope.max_pending})"
                )
            if reason is None:
                self._pending_orders.append(order)
                res = OrderResult(True, None, order)
            else:
                res = OrderResult(False, reason, order)
        for g, (ref, _, _) in enumerate(self.groups):
            r = ref.submit(order, t_now)
            if g == 0:
                res = r
        if not res.accepted:
            self._rejected += 1
            self._last_rejection = res.reason
        return res

    def set_envelope(self, envelope):
        """Validate orders against ``envelope`` from now on, and check the orders still waiting
        (for the first measurement, or for their future stamp) against it again: those now
        outside are dropped.  Returns the :class:`~sub_autopilot.orders.OrderResult` of each
        dropped order (its reason).  The orders in force are the caller's to re-check
        (``reference.active``), as :meth:`ReferenceGenerator.set_envelope` says."""
        from .orders import Envelope, recheck_orders  # noqa: PLC0415

        if not isinstance(envelope, Envelope):
            raise ValueError(f"set_envelope: envelope must be an Envelope, got {envelope!r}")
        self.envelope = envelope
        if self.reference is None:
            self._pending_orders, dropped = recheck_orders(self._pending_orders, envelope)
        else:
            dropped = self.reference.set_envelope(envelope)
        for res in dropped:
            self._rejected += 1
            self._last_rejection = res.reason
        return dropped

    # ------------------------------------------------------------------ helpers
    def trim_at(self, speed_kt) -> np.ndarray:
        """Trim deflections (3,) rad at ``speed_kt`` (after clamping to the schedule)."""
        s, _ = self.schedule.clamp(speed_kt)
        return self._trims(np.full(1, s))[0].copy()

    def _bracket(self, s):
        """Design bracket (i, w) of the scheduled speeds ``s`` (N,) (clamped already)."""
        sp = self._sp
        if sp.size == 1:
            return np.zeros(s.shape, dtype=np.intp), np.zeros(s.shape)
        i = np.searchsorted(sp, s, side="right") - 1
        i = np.minimum(np.maximum(i, 0), sp.size - 2)
        w = (s - sp[i]) / (sp[i + 1] - sp[i])
        return i, w

    def _trims(self, sched):
        """Trim deflections (N, 3) at the scheduled speeds."""
        if self._fixed_trim is not None:
            return np.broadcast_to(self._fixed_trim, (sched.size, 3))
        if self._trim_fn is not None:
            out = np.empty((sched.size, 3))
            cache = self._trim_cache
            for r, s in enumerate(sched.tolist()):
                v = cache.get(s)
                if v is None:
                    raw = self._trim_fn(s)
                    try:
                        v = np.asarray(raw, dtype=float).reshape(3)
                    except (TypeError, ValueError):
                        v = np.full(3, np.nan)
                    if not np.all(np.isfinite(v)):
                        raise ValueError(f"trim at {s} kt must be 3 finite deflections rad, got {raw!r}")
                    if len(cache) > 64:
                        cache.clear()
                    cache[s] = v
                out[r] = v
            return out
        if self._sp.size == 1:
            return np.broadcast_to(self._u0[0], (sched.size, 3))
        i, w = self._bracket(sched)
        u0 = self._u0
        return u0[i] + w[:, None] * (u0[i + 1] - u0[i])

    def _error_limits(self, sched):
        """Error limits (N,), (N,) (psi rad, z ft) at the scheduled speeds."""
        if self._const_limits is not None:
            return self._const_limits
        lp = np.empty(sched.size)
        lz = np.empty(sched.size)
        for r, s in enumerate(sched.tolist()):
            lp[r], lz[r] = self._limits(s)
        return lp, lz

    def _predict(self, prev, cmd):
        """Exact lag/rate/travel prediction (N, 3) of the deflections one period after ``prev``."""
        if self._lag_finite:  # the array core of lag_rate_step, without its per-call checks
            d, _ = lag_rate_arrays(prev, cmd, self.lag_rad_s, self.rate_limit_rad_s, self.period_s)
        else:
            d, _ = lag_rate_step(prev, cmd, self.lag_rad_s, self.rate_limit_rad_s, self.period_s)
        T = self._travel
        return np.minimum(np.maximum(d, -T), T)

    def _shaping_at(self, sched_speed):
        """The shaping limits at ``sched_speed`` (None in the thesis mode), on a 0.5 kt grid."""
        if self.shaping is None:
            return None
        return self.shaping.at(round(sched_speed * 2.0) / 2.0)

    def _new_references(self, t, rows, psi, z, sched):
        """Reference generators for ``rows`` (their first valid measurement): one per distinct
        measured (heading, depth), with the orders that waited for it."""
        if rows.size == 1:
            parts = [rows]
        else:
            pairs = np.stack([psi[rows], z[rows]], axis=1)
            _, inv = np.unique(pairs, axis=0, return_inverse=True)
            inv = np.asarray(inv).reshape(-1)
            parts = [rows[inv == g] for g in range(int(inv.max()) + 1)]
        for sub in parts:
            r0 = int(sub[0])
            ref = ReferenceGenerator(
                float(psi[r0]), float(z[r0]), t=t, envelope=self.envelope, shaping=self._shaping_at(float(sched[r0]))
            )
            for o in self._pending_orders:
                ref.submit(o, t)
            self.groups.append((ref, sub, None))
        self._has_ref[rows] = True
        if all_(self._has_ref):
            self._pending_orders = []

    def _advance_references(self, t, sched):
        """Advance every group to ``t`` (in the shaped mode re-limit a group whose speed key moved,
        splitting it when its vehicles' keys part): (N,) heading, depth, heading rate, depth rate.

        The limits follow the scheduled speed on a 0.5 kt grid, so that the small speed changes
        of a manoeuvre do not replan the references every period.  The rates are 0 in the thesis
        mode (not used there).
        """
        nv = self.nv
        h, z, hr, zr = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv)
        sh = self.shaping
        if sh is None:
            for ref, rows, _ in self.groups:
                h[rows], z[rows] = ref.advance(t)
            return h, z, hr, zr
        keys = np.round(sched * 2.0) / 2.0
        groups = []
        for ref, rows, key in self.groups:
            ks = keys[rows]
            if rows.size == 1 or np.all(ks == ks[0]):
                k = float(ks[0])
                if k != key:
                    ref.set_shaping(t, sh.at(k))
                groups.append((ref, rows, k))
                continue
            uk = np.unique(ks)
            for j, k in enumerate(uk.tolist()):
                r = ref if j == len(uk) - 1 else copy.deepcopy(ref)
                if k != key:
                    r.set_shaping(t, sh.at(k))
                groups.append((r, rows[ks == k], k))
        self.groups = groups
        for ref, rows, _ in groups:
            h[rows], z[rows], hr[rows], zr[rows] = ref.advance_shaped(t)
        return h, z, hr, zr

    def _feedforward_at(self, t, sched):
        """Turn feedforward (N, 2) (the schedule's, at each vehicle's speed) and the rows it applies to."""
        nv = self.nv
        ff = np.zeros((nv, 2))
        on = np.zeros(nv, dtype=bool)
        if not self._feedforward:
            return ff, on
        sch, sh = self.schedule, self.shaping
        for ref, rows, _ in self.groups:
            if ref.heading_at_rest(t):
                continue
            rs, as_ = ref.heading_motion(t + sh.sternplane_preview_s)
            rud = ref.heading_motion(t + sh.rudder_preview_s)
            if rows.size <= self._sp.size:
                for r in rows.tolist():
                    ff[r] = sch.feedforward(float(sched[r]), rs, as_, rudder_turn=rud)
            else:  # linear in speed between the designs: evaluate there and interpolate
                per = np.array([sch.feedforward(float(s), rs, as_, rudder_turn=rud) for s in self._sp])
                i, w = self._bracket(sched[rows])
                ff[rows] = per[i] + w[:, None] * (per[np.minimum(i + 1, self._sp.size - 1)] - per[i])
            on[rows] = True
        return ff, on

    def _reinitialize(self, rows, lag_dev, ff, on, sched):
        """Re-initialize the estimate of ``rows`` from the actual deflections (deviations from trim, rad).

        :meth:`DiscreteMBC.reset` (state deviations and integrators zero, lag states =
        deflections); the feedforward ``ff`` of this period counts as already applied (its lag
        state is ``ff``, so the estimator sees ``delta - ff``); then the plant-state part of the
        estimate that is not measured (all but psi, z and the integrators) is set to the
        least-norm solution of ``-G z = delta - ff``, so that the first command equals the
        present deflection (the lag is at rest: no surface motion is commanded by the
        re-initialization itself; a restart in mid-turn keeps the turn's rudder).
        """
        mbc = self.mbc
        lag = np.where(on[rows, None], lag_dev[rows] - ff[rows], lag_dev[rows])
        mbc.reset(lag, rows=rows)
        sel = rows[on[rows]]
        mbc.FF[sel] = ff[sel]
        n = mbc.n
        free = self._free
        for j, r in enumerate(rows.tolist()):
            G = self.schedule.at(float(sched[r]))[1]
            z = mbc.Z[r]
            rhs = -lag[j] - G[:, n - 2 :] @ z[n - 2 :]
            sol, *_ = np.linalg.lstsq(G[:, free], rhs, rcond=None)
            if np.all(np.isfinite(sol)):
                z[free] = sol
        self._naive_lag[rows] = lag

    def _recovery_command(self, cmd, actual, climb, rows):
        """Emergency rise of ``rows``: sternplane and fairwater lag inputs that would take each surface
        to its rise angle in one period (the actuator's rate limit makes it move at 12 deg/s); the
        rudder keeps the compensator's command (heading held)."""
        cfg = self.monitor.cfg
        g = 1.0 / -math.expm1(-self.lag_rad_s * self.period_s)
        s0, f0 = actual[rows, 0], actual[rows, 1]
        c = np.where(np.isfinite(climb[rows]), climb[rows], 0.0)
        # Rise at the recovery climb angle: sternplane proportional to the path-angle shortfall,
        # within [rise, -rise] (no climb steeper than asked for, no broach).
        lim = abs(cfg.rise_sternplane_rad)
        target = np.minimum(np.maximum(-cfg.recovery_gain * (cfg.recovery_climb_rad - c), -lim), lim)
        cmd[rows, 0] = s0 + (target - s0) * g
        cmd[rows, 1] = f0 + (cfg.rise_fairwater_rad - f0) * g

    # ------------------------------------------------------------------ texts
    def _text(self, faults, mask, fmt):
        """Append ``fmt(row)`` of the first row of ``mask`` (and how many more) to ``faults``."""
        rows = np.flatnonzero(mask)
        if rows.size:
            r = int(rows[0])
            txt = fmt(r)
            if self.nv > 1:
                txt += f" (vehicle {r}; {rows.size} of {self.nv})"
            faults.append(txt)

    def _monitor_texts(self, code, mt, psi, z, z_ok, psi_ok, t_ok):
        """(detector texts for ``faults``, gate text per row) of the monitor's codes."""
        texts, gate = [], {}
        if not any_(code):
            return texts, gate
        ms, cfg = self.monitor, self.monitor.cfg
        bit = MONITOR_BIT
        for name in MONITOR_FAULTS:
            hit = (code & bit[name]) != 0
            if not any_(hit):
                continue
            if name == "frozen_feedback":
                self._text(
                    texts,
                    hit,
                    lambda r: (
                        "frozen_feedback: actual deflections unchanged while the actuator model moves them; "
                        "estimator uses the actuator model"
                    ),
                )
            elif name == "innovation_step":
                self._text(
                    texts,
                    hit,
                    lambda r: "innovation_step: depth innovation stepped: depth sensor suspect (latched alarm)",
                )
            elif name == "innovation_drift":
                self._text(
                    texts,
                    hit,
                    lambda r: (
                        "innovation_drift: depth innovation moved in steady flight: depth sensor drifting "
                        "(latched alarm)"
                    ),
                )
            elif name == "envelope":
                self._text(
                    texts,
                    hit,
                    lambda r: (
                        f"envelope: depth {float(ms.z_ok[r]):.1f} ft beyond {self.envelope.max_depth_ft:g} + "
                        f"{cfg.depth_overshoot_ft:g} ft or diving steeper than "
                        f"{math.degrees(cfg.pitch_limit_rad):g} deg; emergency rise, heading held"
                    ),
                )
            elif name != "speed":  # "speed" is reported where the speed is handled
                for r in np.flatnonzero(hit).tolist():
                    if name == "depth_range":
                        txt = (
                            f"depth_range: measured depth {z[r]:.1f} ft outside [-{cfg.surface_tolerance_ft:g}, "
                            f"{cfg.crush_depth_ft:g}] ft (surface, crush depth)"
                        )
                    elif name == "depth_jump":
                        txt = (
                            f"depth_jump: measured depth {z[r]:.1f} ft, {z[r] - z_ok[r]:+.1f} ft from the last "
                            "plausible one"
                        )
                    elif name == "heading_jump":
                        txt = (
                            f"heading_jump: measured heading {math.degrees(wrap_angle(psi[r] - psi_ok[r])):+.1f} deg "
                            "from the last plausible one"
                        )
                    elif name == "stamp_backwards":
                        txt = f"stamp_backwards: measurement stamped {mt:.3f} s, before the last one {t_ok[r]:.3f} s"
                    else:  # stuck
                        txt = (
                            f"stuck: heading and depth unchanged for {int(ms.stuck_n[r])} fresh samples while the "
                            "references move"
                        )
                    gate.setdefault(r, []).append(txt)
        return texts, gate

    # ------------------------------------------------------------------ step
    def _read_measurement(self, t, m):
        """(stamp, heading (N,), depth (N,), speed (N,), speed as given, per-row problem texts) of ``m``."""
        nv = self.nv
        if m is None:
            nan = np.full(nv, np.nan)
            return math.nan, nan, nan, nan, None, "no measurement received"
        try:
            mt = float(m.t)
            psi = _vec(m.heading_rad, nv)
            z = _vec(m.depth_ft, nv)
        except (TypeError, ValueError, AttributeError):
            nan = np.full(nv, np.nan)
            return math.nan, nan, nan, nan, None, f"malformed measurement {m!r}"
        raw = None
        try:
            spd = _vec(m.speed_kt, nv)
        except (TypeError, ValueError, AttributeError):
            spd, raw = np.full(nv, np.nan), getattr(m, "speed_kt", None)
        if not math.isfinite(mt):
            return mt, psi, z, spd, raw, f"measurement stamp non-finite ({mt!r} s)"
        age = t - mt
        if age > self.measurement_timeout_s:
            return (
                mt,
                psi,
                z,
                spd,
                raw,
                f"measurement stale: {age:.3f} s old > timeout {self.measurement_timeout_s:g} s",
            )
        if age < -self.period_s:
            return mt, psi, z, spd, raw, f"measurement stamped {-age:.3f} s in the future"
        return mt, psi, z, spd, raw, None

    def _step(self, t, measurement, delta_actual):
        """One controller period of every vehicle: commands (N, 3) and a dict of per-vehicle arrays."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"autopilot time must be finite, got {t!r}")
        if t < self._t:
            raise ValueError(f"autopilot time went backwards: {t!r} s < {self._t!r} s")
        self._t = t
        nv = self.nv
        faults = []
        rejected, last_rejection = self._rejected, self._last_rejection
        ptexts = []  # problem texts, in the order found

        mt, psi, z, spd, spd_raw, common = self._read_measurement(t, measurement)
        if common is not None:
            prob = np.ones(nv, dtype=bool)
            ptexts.append(common)
        else:
            fin_p, fin_z = np.isfinite(psi), np.isfinite(z)
            prob = ~(fin_p & fin_z)
            if any_(prob):
                self._text(
                    ptexts,
                    prob,
                    lambda r: (
                        "measurement "
                        + " and ".join(n for n, ok in (("heading", fin_p[r]), ("depth", fin_z[r])) if not ok)
                        + f" non-finite (heading {float(psi[r])!r} rad, depth {float(z[r])!r} ft)"
                    ),
                )
        fresh = ~prob
        # Actual deflections as received.
        try:
            d = np.asarray(delta_actual, dtype=float).reshape(nv, 3) if delta_actual is not None else None
        except (TypeError, ValueError):
            d = None
        d_ok = np.zeros(nv, dtype=bool) if d is None else np.isfinite(d).all(axis=1)
        if d is None:
            d = np.full((nv, 3), np.nan)
        last_cmd = self._last_cmd
        pred = None
        if last_cmd is not None and any_(self._has_actual):
            pred = self._predict(self._last_actual, last_cmd)
        # ---- the monitor (sub_autopilot.monitor), on this period's inputs
        ms = self.monitor
        z_ok, psi_ok, t_ok = ms.z_ok.copy(), ms.psi_ok.copy(), ms.t_ok.copy()
        if pred is not None:
            motion = np.where(self._has_actual[:, None], np.abs(pred - self._last_actual), 0.0)
        else:
            motion = 0.0
        mon = monitor_step(
            ms,
            mt if math.isfinite(mt) else 0.0,
            np.where(fresh, psi, 0.0),
            np.where(fresh, z, 0.0),
            np.where(fresh, spd, np.nan),
            fresh=fresh,
            ref=np.where(self._has_ref[:, None], self._prev_ref, np.nan),
            innovation_ft=self._prev_inn,
            tracking=self._prev_tracking,
            delta=np.where(d_ok[:, None], d, np.nan),
            expected_motion_rad=motion,
            pitch_rad=None,
            max_depth_ft=self.envelope.max_depth_ft,
        )
        code = mon.code
        texts, gate = self._monitor_texts(code, mt, psi, z, z_ok, psi_ok, t_ok)
        faults.extend(texts)
        # Actual deflections: measured, or the exact actuator model of our own commands.
        # (Frozen feedback, found by the monitor, counts as missing.)
        use_fb = mon.use_feedback
        ok = d_ok & use_fb
        actual = d
        have = ok.copy()
        not_following = np.zeros((nv, 3), dtype=bool)
        if not all_(ok):
            if pred is not None:
                fill = np.where(self._has_actual[:, None], pred, np.nan)
            else:
                fill = np.where(self._has_actual[:, None], self._last_actual, np.nan)
            actual = np.where(ok[:, None], d, fill)
            have = ok | self._has_actual
            if any_(~ok & use_fb):
                faults.append("actual deflections missing or non-finite; estimator uses the actuator model")
        tol = self.surface_check_tol_rad
        if tol is not None and pred is not None:
            chk = ok & self._has_actual
            if any_(chk):
                bad = np.abs(actual - pred) > tol
                self._follow_bad = np.where(
                    chk[:, None], np.where(bad, self._follow_bad + self.period_s, 0.0), self._follow_bad
                )
                not_following = chk[:, None] & (self._follow_bad >= self.surface_check_s - 1e-9)
                for i in range(3) if any_(not_following) else ():
                    self._text(
                        faults,
                        not_following[:, i],
                        lambda r, i=i: (
                            f"{SURFACES[i]} not following its command (at {math.degrees(actual[r, i]):.2f} deg, "
                            f"expected {math.degrees(pred[r, i]):.2f} deg): jammed?"
                        ),
                    )
        # Gated or stuck samples take the bad-measurement path.
        unused = ~prob & ~mon.use_measurement
        if any_(unused):
            self._text(ptexts, unused, lambda r: "measurement not used: " + "; ".join(gate.get(r, [])))
            prob = prob | unused
        # ---- speed for the schedule
        sfin = np.isfinite(spd)
        if spd_raw is not None:
            spd_txt = lambda r: repr(spd_raw)  # noqa: E731
        else:
            spd_txt = lambda r: repr(float(spd[r]))  # noqa: E731
        impl = sfin & ~mon.use_speed & ~prob
        nonfin = ~sfin & ~prob
        if any_(impl):
            new = impl & ~self._has_speed
            self._text(ptexts, new, lambda r: f"speed {spd[r]:g} kt implausible and no valid speed seen yet")
            self._text(
                faults,
                impl & self._has_speed,
                lambda r: f"speed {spd[r]:g} kt implausible; schedule held at {self._speed[r]:.3f} kt",
            )
            prob = prob | new
        good = sfin & mon.use_speed & ~prob
        if all_(good):
            self._speed = np.array(spd, dtype=float)
            self._has_speed[:] = True
        elif any_(good):
            self._speed = np.where(good, spd, self._speed)
            self._has_speed |= good
        if any_(nonfin):
            new = nonfin & ~self._has_speed
            self._text(ptexts, new, lambda r: f"speed non-finite ({spd_txt(r)} kt) and no valid speed seen yet")
            self._text(
                faults,
                nonfin & self._has_speed,
                lambda r: f"speed non-finite ({spd_txt(r)} kt); schedule held at {self._speed[r]:.3f} kt",
            )
            prob = prob | new
        speed = np.where(self._has_speed, self._speed, self.schedule.speed_range_kt[0])
        lo, hi = self.operating_range_kt
        slo, shi = self.schedule.speed_range_kt
        sched = np.minimum(np.maximum(speed, slo), shi)
        clamped = (speed < lo) | (speed > hi)
        if any_(clamped):
            self._text(
                faults,
                clamped,
                lambda r: (
                    f"speed {speed[r]:.3f} kt outside the operating range [{lo:g}, {hi:g}] kt; "
                    f"schedule clamped to {sched[r]:g} kt"
                ),
            )
        trim = self._trims(sched)
        age = t - mt if math.isfinite(mt) else math.inf

        out = {
            "mode": _filled(nv, _TRACK, np.int8),
            "sched": sched,
            "href": np.zeros(nv),
            "zref": np.zeros(nv),
            "e_psi": np.zeros(nv),
            "e_z": np.zeros(nv),
            "inn": np.zeros((nv, 2)),
            "lim_h": np.zeros(nv, dtype=bool),
            "lim_z": np.zeros(nv, dtype=bool),
            "clamped": clamped,
            "not_following": not_following,
            "xi": np.zeros((nv, 2)),
            "ff": np.zeros((nv, 2)),
            "rates": np.zeros((nv, 2)),
            "code": code,
            "age": age,
            "rejected": rejected,
            "last_rejection": last_rejection,
        }
        trk = ~prob
        href = zref = r_ref = zdot_ref = None
        if any_(trk):
            new_ref = trk & ~self._has_ref
            if any_(new_ref):
                self._new_references(t, np.flatnonzero(new_ref), psi, z, sched)
            at_trim = trk & ~have  # first step ever and no deflections: assume at trim
            if any_(at_trim):
                actual = np.where(at_trim[:, None], trim, actual)
                have = have | at_trim
        if self.groups:
            href, zref, r_ref, zdot_ref = self._advance_references(t, sched)
            has = self._has_ref
            out["href"] = np.where(has, href, 0.0)
            out["zref"] = np.where(has, zref, 0.0)
        cmd = np.array(trim, dtype=float)
        mode = out["mode"]
        if any_(prob):
            faults.extend(ptexts)
            waiting = prob & ~self._has_ref
            safe = prob & self._has_ref
            mode[waiting] = _WAIT
            mode[safe] = _SAFE
            self._needs_reset |= safe
            if self.safe_state == "hold":
                keep = safe & self._has_track
                cmd[keep] = self._last_track_cmd[keep]
        if any_(trk):
            self._track(
                t, trk, psi, z, sched, speed, trim, actual, have, href, zref, r_ref, zdot_ref, mon, cmd, out, faults
            )
        self._last_cmd = cmd
        if any_(have):
            self._last_actual = np.where(have[:, None], actual, self._last_actual)
            self._has_actual |= have
        # What the monitor judges next step.
        self._prev_ref[:, 0], self._prev_ref[:, 1] = out["href"], out["zref"]
        self._prev_inn = out["inn"][:, 1].copy()
        self._prev_tracking = mode == _TRACK
        out["faults"] = tuple(faults)
        return cmd, out

    def _track(
        self, t, trk, psi, z, sched, speed, trim, actual, have, href, zref, r_ref, zdot_ref, mon, cmd, out, faults
    ):
        """The tracking path of the rows ``trk``: errors, limits, integrator holds, feedforward,
        re-initialization, the compensator update, the recovery; fills ``cmd`` and ``out``."""
        nv = self.nv
        all_rows = all_(trk)
        dev = actual - trim
        e_psi = wrap_angle(href - psi)
        e_z = zref - z
        lp, lz = self._error_limits(sched)
        ep = np.minimum(np.maximum(e_psi, -lp), lp)
        ez = np.minimum(np.maximum(e_z, -lz), lz)
        if all_rows:  # every row tracks: no masking (the same values)
            out["e_psi"], out["e_z"] = e_psi, e_z
            out["lim_h"], out["lim_z"] = ep != e_psi, ez != e_z
        else:
            out["e_psi"] = np.where(trk, e_psi, 0.0)
            out["e_z"] = np.where(trk, e_z, 0.0)
            out["lim_h"] = trk & (ep != e_psi)
            out["lim_z"] = trk & (ez != e_z)
        ff, on = None, None
        if self.shaping is not None:
            rates = out["rates"]
            rates[:, 0], rates[:, 1] = r_ref, zdot_ref
            if not all_rows:
                rates[~trk] = 0.0
            # Anti-windup under shaping: an integrator rests while its own reference moves or
            # while its error is outside the integration band (conditional integration).
            band = self.shaping.integrator_band
            hold_h = (r_ref != 0.0) | (np.abs(ep) > band[0])
            hold_z = (zdot_ref != 0.0) | (np.abs(ez) > band[1])
            if self._feedforward:
                ff, on = self._feedforward_at(t, sched)
                on &= trk
                out["ff"] = np.where(on[:, None], ff, 0.0)
        else:
            hold_h = np.zeros(nv, dtype=bool)
            hold_z = np.zeros(nv, dtype=bool)
        rec = mon.recovery
        over = trk & self._in_recovery & ~rec  # recovery over: bumpless re-initialization
        if any_(over):
            self._in_recovery &= ~over
            self._needs_reset |= over
        hold_z = hold_z | rec  # in recovery the depth channel is not in charge
        lag_dev = dev[:, [0, 2]]
        reset = trk & self._needs_reset
        if any_(reset):
            rows = np.flatnonzero(reset)
            self._reinitialize(
                rows,
                lag_dev,
                ff if ff is not None else np.zeros((nv, 2)),
                on if on is not None else reset & False,
                sched,
            )
            self._needs_reset &= ~reset
            self._resets[rows] += 1
        lag_in = lag_dev if self.estimator_input == "actual" else self._naive_lag
        mbc = self.mbc
        if mbc.integral:
            # Anti-windup under saturation: a surface at its travel limit holds its channel.
            tr = self.travel_rad
            hold_z = hold_z | (np.abs(actual[:, 0]) >= tr[0] - _AT_TRAVEL_RAD)
            hold_h = hold_h | (np.abs(actual[:, 2]) >= tr[2] - _AT_TRAVEL_RAD)
        if self._const_limits is not None:
            limit = self._const_limits
        else:
            limit = np.stack([lp, lz], axis=1)
        if ff is not None and not any_(on):
            ff = on = None
        if all_rows:
            du = mbc.update(ep, ez, lag_in, speed, feedforward=ff, hold=(hold_h, hold_z), ff_on=on, limit=limit)
        else:
            rows = np.flatnonzero(trk)
            du_r = mbc.update(
                ep[rows],
                ez[rows],
                lag_in[rows],
                speed[rows],
                feedforward=None if ff is None else ff[rows],
                hold=(hold_h[rows], hold_z[rows]),
                ff_on=None if on is None else on[rows],
                limit=limit if np.ndim(limit) == 1 else limit[rows],
                rows=rows,
            )
            du = np.zeros((nv, 2))
            du[rows] = du_r
        fin = np.isfinite(du).all(axis=1)
        good = trk & fin
        all_good = all_(good)
        bad = trk & ~fin
        if not all_good and any_(bad):  # defensive: never pass on NaN
            self._text(faults, bad, lambda r: f"compensator output non-finite {du[r]!r}; safe state")
            out["mode"][bad] = _SAFE
            self._needs_reset |= bad
        if self.estimator_input == "commanded":
            nl = self._lag_decay * self._naive_lag + (1.0 - self._lag_decay) * du
            self._naive_lag = np.where(good[:, None], nl, self._naive_lag)
        mode = out["mode"]
        sensor = (out["code"] & (MONITOR_BIT["innovation_step"] | MONITOR_BIT["innovation_drift"])) != 0
        if all_good:  # every row: no masking (the same values)
            out["inn"], out["xi"] = mbc.INN.copy(), mbc.XI.copy()
            cmd[:, 0] = trim[:, 0] + du[:, 0]
            cmd[:, 2] = trim[:, 2] + du[:, 1]
            if any_(sensor):
                mode[sensor] = _SENSOR
        else:
            out["inn"] = np.where(good[:, None], mbc.INN, 0.0)
            out["xi"] = np.where(good[:, None], mbc.XI, 0.0)
            cmd[good, 0] = trim[good, 0] + du[good, 0]
            cmd[good, 2] = trim[good, 2] + du[good, 1]
            mode[good] = np.where(sensor[good], _SENSOR, _TRACK)
        recover = good & rec
        if any_(recover):
            rows = np.flatnonzero(recover)
            self._recovery_command(cmd, actual, mon.climb_angle_rad, rows)
            mode[rows] = _RECOVERY
            self._in_recovery |= recover
        self._last_track_cmd[good] = cmd[good]
        self._has_track |= good

    def step(self, t, measurement, delta_actual):
        """One period of every vehicle at time ``t`` s.

        Parameters
        ----------
        t : float
            Controller time, s (non-decreasing).
        measurement : FleetMeasurement or None
            Latest sensor samples (one stamp, (N,) arrays or values common to all).
        delta_actual : (N, 3) array or None
            Latest actual deflections [sternplane, fairwater, rudder], rad.

        Returns
        -------
        command : (N, 3) ndarray
            Lag-input commands, rad (finite).
        status : FleetStatus
        """
        cmd, o = self._step(t, measurement, delta_actual)
        tr = self._travel
        self.status = FleetStatus(
            t=float(t),
            mode=o["mode"],
            scheduled_speed_kt=o["sched"],
            heading_reference_unwrapped_rad=o["href"],
            depth_reference_ft=o["zref"],
            heading_error_rad=o["e_psi"],
            depth_error_ft=o["e_z"],
            heading_innovation_rad=o["inn"][:, 0],
            depth_innovation_ft=o["inn"][:, 1],
            heading_error_limited=o["lim_h"],
            depth_error_limited=o["lim_z"],
            sternplane_saturated=np.abs(cmd[:, 0]) > tr[0],
            rudder_saturated=np.abs(cmd[:, 2]) > tr[2],
            speed_clamped=o["clamped"],
            not_following=o["not_following"],
            integrators=o["xi"],
            command_rad=cmd.copy(),
            feedforward_rad=o["ff"],
            heading_rate_reference_rad_s=o["rates"][:, 0],
            depth_rate_reference_ft_s=o["rates"][:, 1],
            monitor_code=o["code"],
            estimator_resets=self._resets.copy(),
            measurement_age_s=o["age"],
            rejected_orders=o["rejected"],
            last_order_rejection=o["last_rejection"],
            faults=o["faults"],
        )
        return cmd.copy(), self.status


class Autopilot(FleetAutopilot):
    """The autopilot of one vehicle: :class:`FleetAutopilot` with N = 1, scalar in and out.

    Parameters
    ----------
    schedule, period_s, **kwargs
        As :class:`FleetAutopilot` (every keyword argument).
    """

    def __init__(self, schedule, period_s=0.1, **kwargs):
        super().__init__(1, schedule, period_s, **kwargs)
        self.status = Status()

    def step(self, t, measurement, delta_actual):
        """One controller period at time ``t`` s.

        Parameters
        ----------
        t : float
            Controller time, s (non-decreasing).
        measurement : Measurement or None
            Latest sensor sample received (its own stamp is checked for staleness).
        delta_actual : (3,) array or None
            Latest actual deflections [sternplane, fairwater, rudder], rad.

        Returns
        -------
        command : (3,) ndarray
            Lag-input command [sternplane, fairwater, rudder], rad (finite).
        status : Status
        """
        cmd, o = self._step(t, measurement, delta_actual)
        c = cmd[0]
        c0, c1, c2 = float(c[0]), float(c[1]), float(c[2])
        tr = self.travel_rad
        h = float(o["href"][0])
        ff = o["ff"][0]
        rates = o["rates"][0]
        inn = o["inn"][0]
        xi = o["xi"][0]
        st = Status(
            t=float(t),
            mode=MODES[int(o["mode"][0])],
            scheduled_speed_kt=float(o["sched"][0]),
            heading_reference_rad=wrap_angle(h),
            heading_reference_unwrapped_rad=h,
            depth_reference_ft=float(o["zref"][0]),
            heading_error_rad=float(o["e_psi"][0]),
            depth_error_ft=float(o["e_z"][0]),
            heading_innovation_rad=float(inn[0]),
            depth_innovation_ft=float(inn[1]),
            heading_error_limited=bool(o["lim_h"][0]),
            depth_error_limited=bool(o["lim_z"][0]),
            sternplane_saturated=abs(c0) > tr[0],
            rudder_saturated=abs(c2) > tr[2],
            speed_clamped=bool(o["clamped"][0]),
            faults=o["faults"],
            monitor_faults=fault_names(o["code"][0]),
            measurement_age_s=o["age"],
            rejected_orders=o["rejected"],
            last_order_rejection=o["last_rejection"],
            estimator_resets=int(self._resets[0]),
            command_rad=(c0, c1, c2),
            heading_rate_reference_rad_s=float(rates[0]),
            depth_rate_reference_ft_s=float(rates[1]),
            feedforward_rad=(float(ff[0]), float(ff[1])),
            integrators=(float(xi[0]), float(xi[1])),
        )
        self.status = st
        return c.copy(), st
