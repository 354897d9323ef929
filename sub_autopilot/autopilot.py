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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sub_sim.units import wrap_angle

from .actuator import DEFAULT_LAG_RAD_S, DEFAULT_RATE_LIMIT_RAD_S, DEFAULT_TRAVEL_RAD, SURFACES, lag_rate_step
from .mbc import DiscreteMBC
from .monitor import BIT as MONITOR_BIT
from .monitor import MonitorState, default_monitor_config, fault_names, monitor_step
from .orders import Envelope, ReferenceGenerator
from .schedule import error_limits as thesis_error_limits

__all__ = ["MODES", "ORDER_MODES", "Measurement", "Status", "Autopilot"]

MODES = ("waiting", "tracking", "safe_hold", "sensor_fault", "recovery")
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


_SHAPING = []


def _default_shaping():
    """``config/shaping.yaml``, read once per process."""
    if not _SHAPING:
        from .orders import load_shaping_table  # noqa: PLC0415

        _SHAPING.append(load_shaping_table())
    return _SHAPING[0]


def _check_range(name, value, lo, hi, unit):
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} must be in [{lo}, {hi}] {unit}, got {value!r}")
    return v


class Autopilot:
    """References, error limits, the scheduled discrete MBC and the safe state.

    Parameters
    ----------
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
        self.mbc = mbc if mbc is not None else DiscreteMBC(schedule, period_s=self.period_s)
        if abs(self.mbc.period_s - self.period_s) > 1e-12:
            raise ValueError(f"mbc.period_s {self.mbc.period_s} differs from period_s {self.period_s}")
        if order_mode == "shaped":
            self.shaping = shaping if shaping is not None else _default_shaping()
        else:
            self.shaping = None
        self._feedforward = bool(feedforward) and order_mode == "shaped" and schedule.has_feedforward
        if error_limits is None:
            if order_mode == "thesis":
                self._limits = thesis_error_limits
            else:
                self._limits = lambda _s, _l=self.shaping.error_limits: _l
        elif callable(error_limits):
            self._limits = error_limits
        else:
            lp, lz = (float(v) for v in error_limits)
            if not (lp > 0 and lz > 0 and math.isfinite(lp) and math.isfinite(lz)):
                raise ValueError(f"error_limits must be positive finite (rad, ft), got {error_limits!r}")
            self._limits = lambda _s, _l=(lp, lz): _l
        self._trim_checked = trim is not None
        if trim is None:
            self._trim = schedule.trim_deflections
        elif callable(trim):
            self._trim = trim
        else:
            try:
                t = np.asarray(trim, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                t = np.zeros(0)
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise ValueError(f"trim must be 3 finite deflections {SURFACES} rad, got {trim!r}")
            self._trim = lambda _s, _t=t.copy(): _t
        self._trim_cache = (None, None)
        self._shaping_key = None
        self.travel_rad = tuple(float(v) for v in travel_rad)
        self.rate_limit_rad_s = float(rate_limit_rad_s)
        self.lag_rad_s = float(lag_rad_s)
        self.surface_check_tol_rad = surface_check_tol_rad
        self.surface_check_s = float(surface_check_s)
        self._lag_decay = math.exp(-self.lag_rad_s * self.period_s)
        self.reference = None  # ReferenceGenerator, created at the first valid measurement
        self._pending_orders = []  # orders submitted before the first valid measurement
        self._t = -math.inf
        self._speed_kt = None  # last valid speed
        self._needs_reset = True
        self._reinit_speed = None
        self._last_cmd = None  # last command issued (3,)
        self._last_track_cmd = None
        self._last_actual = None  # last valid actual deflections (3,)
        self._naive_lag = None  # naive variant's lag states (2,), deviations
        self._follow_bad_s = [0.0, 0.0, 0.0]
        self.status = Status()
        self._rejected = 0
        self._last_rejection = ""
        self._resets = 0
        self.monitor = MonitorState(monitor if monitor is not None else default_monitor_config())
        self._mon_code = 0
        self._monitor_text = []
        self._monitor_names = ()
        self._in_recovery = False
        self._since_reset = 0  # compensator updates since its last re-initialization
        self._climb_angle = math.nan

    # ------------------------------------------------------------------ orders
    def submit(self, order, t_now=None):
        """Validate and queue an order (:class:`HeadingOrder` or :class:`DepthOrder`).

        Returns :class:`sub_autopilot.orders.OrderResult`; a rejected order leaves the
        previous order in force and is reported in the next :class:`Status`.
        """
        from .orders import OrderResult, validate_order  # noqa: PLC0415

        if self.reference is None:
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
        else:
            res = self.reference.submit(order, t_now)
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
        return np.array(self._trim_floats(s))

    def _trim_floats(self, sched_speed):
        if sched_speed != self._trim_cache[0]:
            v = self._trim(sched_speed)
            out = (float(v[0]), float(v[1]), float(v[2]))
            if self._trim_checked and (len(v) != 3 or not all(math.isfinite(x) for x in out)):
                raise ValueError(f"trim at {sched_speed} kt must be 3 finite deflections rad, got {v!r}")
            self._trim_cache = (sched_speed, out)
        return self._trim_cache[1]

    def _measurement_problem(self, t, m):
        if m is None:
            return "no measurement received"
        try:
            mt, psi, z = float(m.t), float(m.heading_rad), float(m.depth_ft)
        except (TypeError, ValueError, AttributeError):
            return f"malformed measurement {m!r}"
        if not math.isfinite(mt):
            return f"measurement stamp non-finite ({mt!r} s)"
        age = t - mt
        if age > self.measurement_timeout_s:
            return f"measurement stale: {age:.3f} s old > timeout {self.measurement_timeout_s:g} s"
        if age < -self.period_s:
            return f"measurement stamped {-age:.3f} s in the future"
        bad = [n for n, v in (("heading", psi), ("depth", z)) if not math.isfinite(v)]
        if bad:
            return f"measurement {' and '.join(bad)} non-finite (heading {psi!r} rad, depth {z!r} ft)"
        return None

    @staticmethod
    def _actual_ok(delta_actual):
        """The deflections as a (3,) float array, or None if missing, malformed or non-finite."""
        if delta_actual is None:
            return None
        try:
            a, b, c = (float(v) for v in delta_actual)
        except (TypeError, ValueError):
            return None
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            return None
        return (a, b, c)

    def _predict_actual(self, prev, cmd):
        """Exact lag/rate/travel prediction of the deflections one period after ``prev`` under ``cmd``."""
        out = []
        a, R, h = self.lag_rad_s, self.rate_limit_rad_s, self.period_s
        for i in range(3):
            d, _ = lag_rate_step(prev[i], cmd[i], a, R, h)
            T = self.travel_rad[i]
            out.append(T if d > T else (-T if d < -T else d))
        return tuple(out)

    # ------------------------------------------------------------------ step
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
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"autopilot time must be finite, got {t!r}")
        if t < self._t:
            raise ValueError(f"autopilot time went backwards: {t!r} s < {self._t!r} s")
        self._t = t
        faults = []
        st = Status(t=t, rejected_orders=self._rejected, last_order_rejection=self._last_rejection)

        problem = self._measurement_problem(t, measurement)
        mon = self._monitor_step(problem, measurement, delta_actual, faults)
        # Actual deflections: measured, or the exact actuator model of our own commands.
        # (Frozen feedback, found by the monitor, counts as missing.)
        actual = self._actual_ok(delta_actual) if mon.use_feedback else None
        if actual is None:
            if self._last_cmd is not None and self._last_actual is not None:
                actual = self._predict_actual(self._last_actual, self._last_cmd)
            elif self._last_actual is not None:
                actual = self._last_actual
            if mon.use_feedback:
                faults.append("actual deflections missing or non-finite; estimator uses the actuator model")
        else:
            self._check_following(actual, faults)
        if problem is None and not mon.use_measurement:
            problem = "measurement not used: " + "; ".join(self._monitor_text)
        # Speed for the schedule.
        spd = None
        if measurement is not None:
            try:
                spd = float(measurement.speed_kt)
            except (TypeError, ValueError, AttributeError):
                spd = None
        if spd is not None and math.isfinite(spd) and not mon.use_speed and problem is None:
            if self._speed_kt is None:
                problem = f"speed {spd:g} kt implausible and no valid speed seen yet"
            else:
                faults.append(f"speed {spd:g} kt implausible; schedule held at {self._speed_kt:.3f} kt")
        elif spd is not None and math.isfinite(spd) and problem is None:
            self._speed_kt = spd
        elif problem is None:
            if self._speed_kt is None:
                problem = f"speed non-finite ({spd!r} kt) and no valid speed seen yet"
            else:
                faults.append(f"speed non-finite ({spd!r} kt); schedule held at {self._speed_kt:.3f} kt")
        speed = self._speed_kt if self._speed_kt is not None else self.schedule.speed_range_kt[0]
        lo, hi = self.operating_range_kt
        if speed < lo or speed > hi:
            st.speed_clamped = True
            faults.append(
                f"speed {speed:.3f} kt outside the operating range [{lo:g}, {hi:g}] kt; "
                f"schedule clamped to {self.schedule.clamp(speed)[0]:g} kt"
            )
        sched_speed, _ = self.schedule.clamp(speed)
        st.scheduled_speed_kt = sched_speed
        trim = self._trim_floats(sched_speed)
        if measurement is not None:
            try:
                st.measurement_age_s = t - float(measurement.t)
            except (TypeError, ValueError, AttributeError):
                pass

        if problem is not None:
            faults.append(problem)
            if self.reference is None:
                st.mode = "waiting"
                cmd = trim
            else:
                st.mode = "safe_hold"
                self._needs_reset = True
                if self.safe_state == "hold" and self._last_track_cmd is not None:
                    cmd = self._last_track_cmd
                else:
                    cmd = trim
                h, d, _, _ = self._advance_reference(t, sched_speed)
                self._fill_reference(st, h, d)
            return self._finish(st, cmd, actual, faults)

        psi_m, z_m = float(measurement.heading_rad), float(measurement.depth_ft)
        if self.reference is None:
            self.reference = ReferenceGenerator(
                psi_m, z_m, t=t, envelope=self.envelope, shaping=self._shaping_at(sched_speed)
            )
            for o in self._pending_orders:
                self.reference.submit(o, t)
            self._pending_orders = []
        if actual is None:  # first step ever and no deflections: assume at trim
            actual = trim
        dev = (actual[0] - trim[0], actual[1] - trim[1], actual[2] - trim[2])
        self._reinit_speed = sched_speed
        h_ref, z_ref, r_ref, zdot_ref = self._advance_reference(t, sched_speed)
        self._fill_reference(st, h_ref, z_ref)
        e_psi = wrap_angle(h_ref - psi_m)
        e_z = z_ref - z_m
        lp, lz = self._limits(sched_speed)
        ep = min(max(e_psi, -lp), lp)
        ez = min(max(e_z, -lz), lz)
        st.heading_error_rad, st.depth_error_ft = e_psi, e_z
        st.heading_error_limited, st.depth_error_limited = ep != e_psi, ez != e_z
        mbc = self.mbc
        ff = None
        hold_h = hold_z = False
        if self.shaping is not None:
            st.heading_rate_reference_rad_s, st.depth_rate_reference_ft_s = r_ref, zdot_ref
            # Anti-windup under shaping: an integrator rests while its own reference moves or
            # while its error is outside the integration band (conditional integration).
            band = self.shaping.integrator_band
            hold_h = r_ref != 0.0 or abs(ep) > band[0]
            hold_z = zdot_ref != 0.0 or abs(ez) > band[1]
            if self._feedforward and not self.reference.heading_at_rest(t):
                ref = self.reference
                rs, as_ = ref.heading_motion(t + self.shaping.sternplane_preview_s)
                ff = self.schedule.feedforward(
                    sched_speed, rs, as_, rudder_turn=ref.heading_motion(t + self.shaping.rudder_preview_s)
                )
                st.feedforward_rad = ff
        if self._in_recovery and not mon.recovery:  # recovery over: bumpless re-initialization
            self._in_recovery = False
            self._needs_reset = True
        if mon.recovery:
            hold_z = True  # the depth channel is not in charge
        self._since_reset += 1
        if self._needs_reset:
            self._since_reset = 0
            self._reinitialize((dev[0], dev[2]), ff)
            self._needs_reset = False
            self._resets += 1
        lag_in = (dev[0], dev[2]) if self.estimator_input == "actual" else self._naive_lag
        if mbc.integral:
            # Anti-windup under saturation: a surface at its travel limit holds its channel.
            tr = self.travel_rad
            hold_z = hold_z or abs(actual[0]) >= tr[0] - _AT_TRAVEL_RAD
            hold_h = hold_h or abs(actual[2]) >= tr[2] - _AT_TRAVEL_RAD
            mbc.integrator_limit = (lp, lz)
        du = mbc.update(ep, ez, lag_in, speed, feedforward=ff, hold=(hold_h, hold_z))
        if not (math.isfinite(du[0]) and math.isfinite(du[1])):  # defensive: never pass on NaN
            faults.append(f"compensator output non-finite {du!r}; safe state")
            st.mode = "safe_hold"
            self._needs_reset = True
            return self._finish(st, trim, actual, faults)
        if self.estimator_input == "commanded":
            self._naive_lag = self._lag_decay * np.asarray(self._naive_lag) + (1.0 - self._lag_decay) * du
        inn = mbc.innovation
        st.heading_innovation_rad, st.depth_innovation_ft = float(inn[0]), float(inn[1])
        st.integrators = (mbc.xi[0], mbc.xi[1])
        cmd = (trim[0] + float(du[0]), trim[1], trim[2] + float(du[1]))
        st.mode = "sensor_fault" if self._mon_code & MONITOR_BIT["innovation_step"] else "tracking"
        if mon.recovery:
            cmd = self._recovery_command(cmd, actual)
            st.mode = "recovery"
            self._in_recovery = True
        self._last_track_cmd = cmd
        return self._finish(st, cmd, actual, faults)

    # ------------------------------------------------------------------ monitor
    def _monitor_step(self, problem, m, delta_actual, faults):
        """One :func:`sub_autopilot.monitor.monitor_step` on this period's inputs; appends the
        detectors' named faults to ``faults`` (the gates' go into the safe-hold reason) and
        returns the :class:`~sub_autopilot.monitor.MonitorResult`."""
        nan = math.nan
        prev = self.status
        fresh = problem is None
        mt = psi = z = 0.0
        spd = nan
        if fresh:
            mt, psi, z = float(m.t), float(m.heading_rad), float(m.depth_ft)
            try:
                spd = float(m.speed_kt)
            except (TypeError, ValueError, AttributeError):
                spd = nan
        d = self._actual_ok(delta_actual)
        motion = (0.0, 0.0, 0.0)
        if self._last_cmd is not None and self._last_actual is not None:
            pred = self._predict_actual(self._last_actual, self._last_cmd)
            motion = tuple(abs(pred[i] - self._last_actual[i]) for i in range(3))
        started = self.reference is not None
        ms = self.monitor
        z_ok, psi_ok, t_ok = float(ms.z_ok), float(ms.psi_ok), float(ms.t_ok)
        res = monitor_step(
            ms,
            mt,
            psi,
            z,
            spd,
            fresh=fresh,
            ref=(prev.heading_reference_unwrapped_rad, prev.depth_reference_ft) if started else (nan, nan),
            innovation_ft=prev.depth_innovation_ft,
            tracking=prev.mode == "tracking",
            delta=d if d is not None else (nan, nan, nan),
            expected_motion_rad=motion,
            pitch_rad=None,
            max_depth_ft=self.envelope.max_depth_ft,
        )
        code = int(res.code)
        self._mon_code = code
        self._climb_angle = float(res.climb_angle_rad)
        names = fault_names(code)
        cfg = ms.cfg
        gate_text, texts = [], []
        for n in names:
            if n == "depth_range":
                gate_text.append(
                    f"depth_range: measured depth {z:.1f} ft outside [-{cfg.surface_tolerance_ft:g}, "
                    f"{cfg.crush_depth_ft:g}] ft (surface, crush depth)"
                )
            elif n == "depth_jump":
                gate_text.append(
                    f"depth_jump: measured depth {z:.1f} ft, {z - z_ok:+.1f} ft from the last plausible one"
                )
            elif n == "heading_jump":
                gate_text.append(
                    f"heading_jump: measured heading {math.degrees(wrap_angle(psi - psi_ok)):+.1f} deg "
                    "from the last plausible one"
                )
            elif n == "stamp_backwards":
                gate_text.append(f"stamp_backwards: measurement stamped {mt:.3f} s, before the last one {t_ok:.3f} s")
            elif n == "stuck":
                gate_text.append(
                    f"stuck: heading and depth unchanged for {int(ms.stuck_n)} fresh samples while the references move"
                )
            elif n == "frozen_feedback":
                texts.append(
                    "frozen_feedback: actual deflections unchanged while the actuator model moves them; "
                    "estimator uses the actuator model"
                )
            elif n == "innovation_step":
                texts.append("innovation_step: depth innovation stepped: depth sensor suspect (latched alarm)")
            elif n == "envelope":
                texts.append(
                    f"envelope: depth {float(ms.z_ok):.1f} ft beyond {self.envelope.max_depth_ft:g} + "
                    f"{cfg.depth_overshoot_ft:g} ft or diving steeper than {math.degrees(cfg.pitch_limit_rad):g} deg; "
                    "emergency rise, heading held"
                )
            # "speed" is reported where the speed is handled (Autopilot.step)
        faults.extend(texts)
        self._monitor_text = gate_text
        self._monitor_names = names
        return res

    def _recovery_command(self, cmd, actual):
        """Emergency rise: sternplane and fairwater lag inputs that would take each surface to its
        rise angle in one period (the actuator's rate limit makes it move at 12 deg/s); the rudder
        keeps the compensator's command (heading held)."""
        cfg = self.monitor.cfg
        g = 1.0 / -math.expm1(-self.lag_rad_s * self.period_s)
        s0, f0 = actual[0], actual[1]
        climb = self._climb_angle if math.isfinite(self._climb_angle) else 0.0
        # Rise at the recovery climb angle: sternplane proportional to the path-angle shortfall,
        # within [rise, -rise] (no climb steeper than asked for, no broach).
        lim = abs(cfg.rise_sternplane_rad)
        target = min(max(-cfg.recovery_gain * (cfg.recovery_climb_rad - climb), -lim), lim)
        us = s0 + (target - s0) * g
        uf = f0 + (cfg.rise_fairwater_rad - f0) * g
        return (us, uf, cmd[2])

    def _shaping_at(self, sched_speed):
        """The shaping limits at ``sched_speed`` (None in the thesis mode), on a 0.5 kt grid."""
        if self.shaping is None:
            return None
        return self.shaping.at(round(sched_speed * 2.0) / 2.0)

    def _advance_reference(self, t, sched_speed):
        """Advance the references to ``t``: ``(heading, depth, heading rate, depth rate)``; in the
        shaped mode re-limit them when the speed moved.

        The limits follow the scheduled speed on a 0.5 kt grid, so that the small speed changes
        of a manoeuvre do not replan the references every period.  The rates are 0 in the thesis
        mode (not used there).
        """
        if self.shaping is None:
            h, z = self.reference.advance(t)
            return h, z, 0.0, 0.0
        key = round(sched_speed * 2.0) / 2.0
        if key != self._shaping_key:
            self._shaping_key = key
            self.reference.set_shaping(t, self.shaping.at(key))
        return self.reference.advance_shaped(t)

    def _reinitialize(self, lag_dev, ff=None):
        """Re-initialize the estimate from the actual deflections (deviations from trim, rad).

        :meth:`DiscreteMBC.reset` (state deviations and integrators zero, lag states =
        deflections); the feedforward ``ff`` of this period counts as already applied (its lag
        state is ``ff``, so the estimator sees ``delta - ff``); then the plant-state part of the
        estimate that is not measured (all but psi, z and the integrators) is set to the
        least-norm solution of ``-G z = delta - ff``, so that the first command equals the
        present deflection (the lag is at rest: no surface motion is commanded by the
        re-initialization itself; a restart in mid-turn keeps the turn's rudder).
        """
        if ff is not None:
            lag_dev = (lag_dev[0] - ff[0], lag_dev[1] - ff[1])
        self.mbc.reset(lag_dev)
        if ff is not None:
            self.mbc.ff_lag = [float(ff[0]), float(ff[1])]
        z = self.mbc.z
        G = self.schedule.at(self._reinit_speed)[1]
        n = z.size
        free = [i for i in range(n - 2) if not np.any(self.schedule.C[:, i])]
        rhs = -np.asarray(lag_dev, dtype=float) - G[:, n - 2 :] @ z[n - 2 :]
        sol, *_ = np.linalg.lstsq(G[:, free], rhs, rcond=None)
        if np.all(np.isfinite(sol)):
            z[free] = sol
        self._naive_lag = np.array(lag_dev, dtype=float)

    def _fill_reference(self, st, h, d):
        st.heading_reference_unwrapped_rad = h
        st.heading_reference_rad = wrap_angle(h)
        st.depth_reference_ft = d

    def _check_following(self, actual, faults):
        tol = self.surface_check_tol_rad
        if tol is not None and self._last_cmd is not None and self._last_actual is not None:
            pred = self._predict_actual(self._last_actual, self._last_cmd)
            for i in range(3):
                if abs(actual[i] - pred[i]) > tol:
                    self._follow_bad_s[i] += self.period_s
                else:
                    self._follow_bad_s[i] = 0.0
                if self._follow_bad_s[i] >= self.surface_check_s - 1e-9:
                    faults.append(
                        f"{SURFACES[i]} not following its command (at {math.degrees(actual[i]):.2f} deg, "
                        f"expected {math.degrees(pred[i]):.2f} deg): jammed?"
                    )

    def _finish(self, st, cmd, actual, faults):
        """Flags, bookkeeping; ``cmd`` and ``actual`` are 3-tuples of floats."""
        st.sternplane_saturated = abs(cmd[0]) > self.travel_rad[0]
        st.rudder_saturated = abs(cmd[2]) > self.travel_rad[2]
        st.faults = tuple(faults)
        st.monitor_faults = self._monitor_names
        st.estimator_resets = self._resets
        st.command_rad = cmd
        self._last_cmd = cmd
        if actual is not None:
            self._last_actual = (float(actual[0]), float(actual[1]), float(actual[2]))
        self.status = st
        return np.array(cmd), st
