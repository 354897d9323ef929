"""Controller node: the gain-scheduled discrete MBC autopilot as a ROS 2 node.

A thin adapter around :class:`sub_autopilot.autopilot.Autopilot` (reference generator,
error limits, :class:`~sub_autopilot.mbc.DiscreteMBC`, safe state): message conversion
(SI on the topics, the cores' ft/kt inside, via :mod:`sub_sim.units`) and timing only.

Topics
    sub  ``/sub/measurement``       Measurement (heading rad, depth m, speed m/s)
    sub  ``/sub/surfaces/actual``   SurfaceDeflections (the estimator's lag input: anti-windup)
    sub  ``/sub/orders/heading``    HeadingOrder  (reliable, transient_local: a late or restarted
    sub  ``/sub/orders/depth``      DepthOrder     controller gets the current order)
    pub  ``/sub/orders/accepted``   AcceptedOrder (latched, deep): every order it accepted, from
    sub                             any source; read back at start to resume the orders in force
    pub  ``/sub/surfaces/command``  SurfaceDeflections (lag input, rad; stamp = t_k, held to t_{k+1})
    pub  ``/sub/controller/status`` ControllerStatus
    pub  ``/diagnostics``           rates, stale inputs, saturation duty, schedule point

An order's stamp is the time it takes effect (0 or past: at once).  Invalid orders (NaN,
infinite, outside the depth envelope, rate <= 0, unknown frame) are rejected by the core
with a logged reason, listed in the status ``faults`` and the diagnostics; the previous
order stays in force.  The log of orders is rate limited: at most one line per second per
kind (accepted or rejected, heading, depth, goal), with the count of the lines held back
(:class:`sub_autopilot.order_log.LogLimiter`).

Every accepted order goes out on ``/sub/orders/accepted``.  A restarted controller takes the
orders in force from that history (:class:`sub_autopilot.order_log.ResumeBook`; a keeper in
the recorder holds it while no controller runs, :mod:`.order_keeper`), and ignores a latched
topic order that the history shows was accepted before: it does not fall back to an older
topic order after an action goal.

Time modes (parameter ``time_mode``)
    ``lockstep``: the controller steps when it holds BOTH the measurement and the actual
    deflection stamped with the same ``t_k`` (matched by stamp, oldest first), so its
    output depends on the data only, never on arrival order.  ``realtime``: a wall timer of
    ``period_s`` steps with the latest measurement and deflection (staleness checked by the
    core against the measurement's stamp).  While the lockstep chain is stalled for
    ``lockstep_resend_s`` wall seconds and a subscriber joined since the last send (a restarted
    actuator), or for 5 times as long in any case, the last command is sent again (:class:`~sub_autopilot.nodes.lockstep.Redelivery`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import time

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future
from sub_interfaces.action import Order as OrderAction
from sub_interfaces.msg import (
    AcceptedOrder,
    ControllerStatus,
    DepthOrder,
    HeadingOrder,
    Measurement,
    SurfaceDeflections,
)

from sub_sim.units import ft_to_m, kt_to_mps, m_to_ft, mps_to_kt, wrap_angle

from .. import graph
from .. import orders as core_orders
from ..autopilot import Autopilot
from ..goal import CANCEL_DECEL_DEPTH_M_S2, CANCEL_DECEL_HEADING_RAD_S2, GoalProgress, RampStop
from ..order_log import SOURCE_CONTROLLER, AcceptedRecord, LogLimiter, ResumeBook
from ..autopilot import Measurement as CoreMeasurement
from ..schedule import load_schedule
from ..stamps import StampJoin, period_ns_of, set_stamp, stamp_ns, stamp_time_s
from .lockstep import HandshakePublisher
from .order_keeper import accepted_msg, records_of
from .config import ControllerConfig
from .shell import Diagnostics, ManagedNode, RateMeter, run_main, spin_node

__all__ = ['ControllerNode', 'build_autopilot', 'main']


#: Wall seconds /diagnostics stays WARN after a rejected order.
REJECTION_WARN_S = 10.0
#: Wall seconds between two log lines of one kind of order event (accepted/rejected heading, ...).
ORDER_LOG_INTERVAL_S = 1.0

_FT_RANGE = re.compile(r'\[\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\]\s*ft\b')
_FT = re.compile(r'([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*ft(/s)?\b')


def si_text(text: str) -> str:
    """A core message with its feet turned into metres (the cores keep the thesis's ft inside;
    the graph speaks SI): ``'196.85 ft'`` -> ``'60.000 m'``, ``'[0.0, 164.04] ft'`` -> ``'[0, 50] m'``."""
    text = _FT_RANGE.sub(lambda m: f'[{ft_to_m(float(m.group(1))):.4g}, {ft_to_m(float(m.group(2))):.4g}] m', text)
    return _FT.sub(lambda m: f'{ft_to_m(float(m.group(1))):.3f} m' + ('/s' if m.group(2) else ''), text)


def build_autopilot(cfg: ControllerConfig):
    """The controller's core from its configuration: ``(GainSchedule, Autopilot)``.

    The one place the node turns its SI parameters into the core's arguments (ft inside);
    ValueError (the node's ``configure`` fails with it) for a missing file or a bad value.
    """
    lim_hi = (float(cfg.error_limit_heading_high_rad), m_to_ft(float(cfg.error_limit_depth_high_m)))
    lim_lo = (float(cfg.error_limit_heading_low_rad), m_to_ft(float(cfg.error_limit_depth_low_m)))
    lim_speed = float(cfg.error_limit_speed_kt)

    def limits(speed_kt, _s=lim_speed, _hi=lim_hi, _lo=lim_lo):
        return _hi if speed_kt >= _s else _lo

    schedule = load_schedule(cfg.schedule)  # ValueError naming the schedule
    envelope = core_orders.Envelope(min_depth_ft=m_to_ft(cfg.min_depth_m), max_depth_ft=m_to_ft(cfg.max_depth_m))
    # The error_limit_* parameters are the thesis's clip: they apply in the thesis order mode.
    autopilot = Autopilot(
        schedule,
        period_s=float(cfg.period_s),
        order_mode=cfg.order_mode,
        error_limits=limits if cfg.order_mode == 'thesis' else None,
        measurement_timeout_s=float(cfg.measurement_timeout_s),
        envelope=envelope,
        safe_state=cfg.safe_state,
        estimator_input=cfg.estimator_input,
    )
    return schedule, autopilot


class ControllerNode(ManagedNode):
    """See the module docstring."""

    CONFIG = ControllerConfig

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        # Structural: the spin loop is chosen from it before configure.
        self.time_mode = graph.check_time_mode(self.get_parameter('time_mode').value)
        self.sub_heading = self.sub_depth = self.sub_act = self.sub_meas = self.sub_accepted = None
        self._goal = None
        self._stops = None
        self._action = None
        self.diagnostics = Diagnostics(self, 'controller', self._diag)

    # ------------------------------------------------------------- lifecycle
    def configure(self):
        """Load the schedule, build the compensator (:func:`build_autopilot`), create the endpoints."""
        c = self.cfg
        self.period_s = float(c.period_s)
        self.period_ns = period_ns_of(self.period_s)
        self.resend_s = float(c.lockstep_resend_s)
        self.duration_s = float(c.duration_s)
        self.frame_id = c.frame_id
        # Injected topic faults (SIL): YAML list of sub_autopilot.sil.faults (core units).
        from sub_autopilot.sil.faults import FaultInjector, faults_from_yaml

        self.injector = FaultInjector(faults_from_yaml(c.faults), self.period_s)
        t0 = time.monotonic()
        self.schedule, self.autopilot = build_autopilot(c)
        self.get_logger().info(
            f'schedule {c.schedule} over {self.schedule.speed_range_kt} kt, {c.order_mode} orders, '
            f'period {self.period_s:g} s, {self.time_mode} mode (compensator built in {time.monotonic() - t0:.1f} s)'
        )
        self._last_depth_ft = None  # the last measured depth the core stepped with
        self._last_heading_rad = None
        self._join = StampJoin()  # lockstep: measurement (a) and actual deflection (b) by stamp
        self._t_last = None  # time of the last step, s
        self._latest_meas = None  # realtime
        self._latest_act = None
        self._setup_actuator_watch(c)
        self._last_rejection = ''  # SI text of the last rejected order, until the next accepted one
        self._t_rejection = -math.inf  # wall time of it (diagnostics WARN for REJECTION_WARN_S)
        self.orders_accepted = 0
        self.orders_rejected = 0
        self.orders_resumed = 0  # orders in force taken from /sub/orders/accepted (after a restart)
        self.book = ResumeBook(graph.ACCEPTED_DEPTH, (graph.HEADING_ORDER.name, graph.DEPTH_ORDER.name))
        self._early = []  # (record, order) accepted before the first step: effective at it
        self.order_log = LogLimiter(ORDER_LOG_INTERVAL_S)
        self.steps = 0
        self.sat_steps = [0, 0]
        self._window = [0, 0, 0]  # steps, sternplane saturated, rudder saturated (diagnostic window)
        self.rate_meas = RateMeter()
        self.rate_act = RateMeter()
        # The command is on the hand-shake chain; the status goes with it.
        self.hs_cmd = HandshakePublisher(self, graph.COMMAND, self.resend_s)
        self.own(self.hs_cmd.pub)
        st = graph.CONTROLLER_STATUS
        self.pub_status = self.own(self.create_publisher(ControllerStatus, st.name, st.writer.profile()))
        acc = graph.ACCEPTED_ORDER
        self.pub_accepted = self.own(self.create_publisher(AcceptedOrder, acc.name, acc.writer.profile()))
        self._cmd_msg, self._status = SurfaceDeflections(), ControllerStatus()
        # Subscriptions last, once the core exists: a message that arrives from now on is
        # kept (inactive: orders are submitted, inputs wait in the join until activation).
        sub = lambda *a: self.own(self.create_subscription(*a))  # noqa: E731
        self.sub_heading = sub(
            HeadingOrder, graph.HEADING_ORDER.name, self._on_heading, graph.HEADING_ORDER.reader.profile()
        )
        self.sub_depth = sub(DepthOrder, graph.DEPTH_ORDER.name, self._on_depth, graph.DEPTH_ORDER.reader.profile())
        # The accepted history (a restarted controller resumes from it; its own copies change nothing).
        self.sub_accepted = sub(AcceptedOrder, acc.name, self._on_accepted, acc.reader.profile())
        self.sub_act = sub(SurfaceDeflections, graph.ACTUAL.name, self._on_actual, graph.ACTUAL.reader.profile())
        self.sub_meas = sub(
            Measurement, graph.MEASUREMENT.name, self._on_measurement, graph.MEASUREMENT.reader.profile()
        )
        # Orders as an action too (sub_interfaces/action/Order), served by the executor pass.
        self._goal = None  # [goal_handle, GoalProgress, Future of the outcome label]
        self._stops = None  # a canceled goal's axes being brought to rest (RampStop)
        self._action = ActionServer(
            self,
            OrderAction,
            graph.ORDER_ACTION,
            self._execute_goal,
            goal_callback=self._on_goal,
            cancel_callback=lambda _h: CancelResponse.ACCEPT,
        )

    def activate(self):
        """Start stepping: realtime starts the wall timer; lockstep steps on what is waiting."""
        if self.time_mode == 'realtime':
            self.start_timer(self.period_s, self._on_timer)
        else:
            self._try_step()

    def cleanup(self):
        if getattr(self, 'order_log', None) is None:  # configure failed before the core was built
            return
        self._flush_order_log(force=True)
        self._end_goal('aborted', 'the controller was cleaned up')
        if getattr(self, '_action', None) is not None:
            self._action.destroy()
            self._action = None
        self.sub_heading = self.sub_depth = self.sub_act = self.sub_meas = self.sub_accepted = None

    # ------------------------------------------------------------- run-time parameters
    def check_runtime(self, name, value):
        """The depth envelope must stay min < max."""
        if name in ('min_depth_m', 'max_depth_m'):
            lo = float(value) if name == 'min_depth_m' else self.cfg.min_depth_m
            hi = float(value) if name == 'max_depth_m' else self.cfg.max_depth_m
            if not lo < hi:
                return f'the depth envelope needs min_depth_m < max_depth_m, got [{lo:g}, {hi:g}] m'
        return None

    def apply_runtime(self, name, value):
        """Effective at once: the envelope (re-validating the depth order in force), the safe
        state, the measurement timeout, the re-send stall."""
        ap = self.autopilot
        if name in ('min_depth_m', 'max_depth_m'):
            self._set_envelope(self.cfg.min_depth_m, self.cfg.max_depth_m)
        elif name == 'safe_state':
            ap.safe_state = value
        elif name == 'measurement_timeout_s':
            ap.measurement_timeout_s = float(value)
        elif name == 'lockstep_resend_s':
            self.hs_cmd.redelivery.stall_s = float(value)
        elif name in ('actuator_lost_s', 'actual_timeout_s'):
            self._setup_actuator_watch(self.cfg)
        self.get_logger().info(f'parameter {name} = {value!r}: in effect')

    def _set_envelope(self, lo_m, hi_m):
        """A new depth envelope for orders; a depth order in force outside it is rejected and
        the present depth (inside the envelope) is held, reported like a rejected order."""
        ap = self.autopilot
        # Only the depth limits change (the envelope's other bounds stay as configured).
        env = dataclasses.replace(ap.envelope, min_depth_ft=m_to_ft(lo_m), max_depth_ft=m_to_ft(hi_m))
        # The orders waiting (for the first measurement or their future stamp) are checked again.
        dropped = ap.set_envelope(env)
        ref = ap.reference
        for res in dropped:
            self._reject(
                f'order rejected: {si_text(res.reason)} (the envelope is now [{lo_m:g}, {hi_m:g}] m)',
                kind=f'rejected {res.order.kind} orders',
            )
        if ref is None:
            return
        order = ref.active.get('depth')
        if order is None or core_orders.validate_order(order, env) is None:
            return
        present_ft = self._last_depth_ft if self._last_depth_ft is not None else float(order.depth_ft)
        hold_ft = min(max(present_ft, env.min_depth_ft), env.max_depth_ft)
        reason = (
            f'depth order in force {ft_to_m(order.depth_ft):.3f} m outside the new envelope '
            f'[{lo_m:g}, {hi_m:g}] m: rejected, holding the present depth {ft_to_m(hold_ft):.3f} m'
        )
        hold = core_orders.DepthOrder(depth_ft=hold_ft, ramp=False, rate_ft_s=0.0, t=0.0, frame_id='')
        rec = self._submit(hold, 'envelope hold', SOURCE_CONTROLLER, f'envelope hold {time.time_ns()}', log=False)
        self._reject(f'order rejected: {reason}', kind='rejected depth orders')
        if rec is None:  # (its reason is logged by _submit)
            self.get_logger().warning(f'{reason}; the hold order failed')

    # ------------------------------------------------------------- orders
    def _submit(self, order, what, source, source_id, publish=True, log=True):
        """Submit ``order`` to the core; accepted: the book notes it and (``publish``) it goes
        out on /sub/orders/accepted.  Returns its :class:`AcceptedRecord`, or None if rejected."""
        res = self.autopilot.submit(order, self._t_last)
        if not res.accepted:
            self._reject(f'order rejected ({what}): {si_text(res.reason)}', kind=f'rejected {order.kind} orders')
            return None
        self.orders_accepted += 1
        self._last_rejection = ''
        value, rate = (
            (order.heading_rad, order.rate_rad_s) if order.kind == 'heading' else (order.depth_ft, order.rate_ft_s)
        )
        t_now = self._t_last
        rec = AcceptedRecord(
            order.kind,
            float(value),
            bool(order.ramp),
            float(rate),
            float(order.t) if t_now is None else max(float(order.t), float(t_now)),
            time.time_ns(),
            source,
            source_id,
        )
        if t_now is None:
            self._early.append(rec)  # effective at the first step: noted in the book then
        elif rec.t > t_now:
            self.book.accepted_waiting(rec)
        else:
            self.book.accepted(rec)
        if publish:
            self._publish_accepted([rec])
        if log:
            self._log(f'accepted {order.kind} orders', f'order accepted: {what}')
        return rec

    def _publish_accepted(self, records):
        """One AcceptedOrder for ``records`` (the axes of one order), then the orders in force
        the latched history would soon drop, again."""
        self.pub_accepted.publish(accepted_msg(records, int(round(records[0].t * 1e9))))
        self.book.published(*records)
        for r in self.book.refresh(self._t_last if self._t_last is not None else records[0].t):
            self.pub_accepted.publish(accepted_msg([r], int(round(r.t * 1e9))))
            self.book.published(r)

    def _log(self, kind, text, warning=False):
        """Log an order event, at most one line per ORDER_LOG_INTERVAL_S per ``kind`` (with a count)."""
        for line in self.order_log.event(kind, kind, text):
            self._log_line(line, warning)

    def _log_line(self, line, warning):
        # (rclpy: one severity per call site)
        if warning:
            self.get_logger().warning(line)
        else:
            self.get_logger().info(line)

    def _flush_order_log(self, force=False):
        for line in self.order_log.flush(force=force):
            self._log_line(line, 'rejected' in line.split(';', 1)[0])

    def _reject(self, text, kind='rejected orders'):
        """Report a rejected order: log (rate limited), status (until the next accepted order), diagnostics WARN."""
        self.orders_rejected += 1
        self._last_rejection = text
        self._t_rejection = time.monotonic()
        self._log(kind, f'{text}; previous order stays in force', warning=True)

    def _topic_known(self, topic, kind, msg, info):
        """``(source_id, known)``: the topic order's identity, and whether the accepted history
        says it was accepted before (by this controller, or by the one before a restart)."""
        src_ts = int(info.get('source_timestamp') or 0) if info else 0
        sid = f'{stamp_ns(msg.header.stamp)}@{src_ts}'
        # Without a source timestamp a message cannot be told from another one: always new.
        known = src_ts > 0 and self.book.known((topic, sid, kind))
        if known:
            self._log(
                'orders already accepted',
                f'{kind} order on {topic} (stamp@source {sid}) was accepted before: the accepted history holds it',
            )
        return sid, known

    def _on_accepted(self, msg):
        """The accepted history (the keeper's after a restart, or our own copies): resume the
        orders in force (:meth:`ResumeBook.offer`); before the first step they are noted and
        resolved at it (:meth:`_resume_at`)."""
        for rec in records_of(msg, self._order_time_ns):
            if self._t_last is None:
                self.book.note(rec)
                continue
            for r in self.book.offer(rec, self._t_last):
                self._resume(r)

    def _resume_at(self, t):
        """The first step at ``t``: this controller's early orders take effect now; submit the
        orders in force of the whole history (:meth:`ResumeBook.resolve`)."""
        for rec in self._early:
            self.book.accepted(dataclasses.replace(rec, t=max(rec.t, t)))
        self._early = []
        for r in self.book.resolve(t):
            self._resume(r)

    def _resume(self, rec):
        if rec.kind == 'heading':
            o = core_orders.HeadingOrder(
                heading_rad=rec.value, ramp=rec.ramp, rate_rad_s=rec.rate, t=rec.t, frame_id=''
            )
        else:
            o = core_orders.DepthOrder(depth_ft=rec.value, ramp=rec.ramp, rate_ft_s=rec.rate, t=rec.t, frame_id='')
        res = self.autopilot.submit(o, self._t_last)
        if res.accepted:
            self.orders_resumed += 1
            self._log(
                'resumed orders', f'resumed from the accepted history: {rec.kind} order of {rec.source} {rec.source_id}'
            )
        else:
            self._reject(f'resumed order rejected ({rec.source} {rec.source_id}): {si_text(res.reason)}')

    def _order_time_ns(self, ns):
        return stamp_time_s(ns, self.period_ns, self.period_s) if self.time_mode == 'lockstep' else ns * 1e-9

    def _order_time(self, stamp):
        return stamp_time_s(stamp_ns(stamp), self.period_ns, self.period_s)

    def _on_heading(self, msg, info):
        sid, known = self._topic_known(graph.HEADING_ORDER.name, 'heading', msg, info)
        if known:
            return
        self._end_goal('aborted', 'preempted')  # a topic order replaces the active goal
        o = core_orders.HeadingOrder(
            heading_rad=float(msg.heading),
            ramp=bool(msg.ramp),
            rate_rad_s=float(msg.rate),
            t=self._order_time(msg.header.stamp),
            frame_id=msg.header.frame_id,
        )
        self._submit(
            o,
            f'heading {o.heading_rad:.4f} rad'
            + (f' at {o.rate_rad_s:.4g} rad/s' if o.ramp else ' (step)')
            + f' from t = {o.t:g} s',
            graph.HEADING_ORDER.name,
            sid,
        )

    def _on_depth(self, msg, info):
        sid, known = self._topic_known(graph.DEPTH_ORDER.name, 'depth', msg, info)
        if known:
            return
        self._end_goal('aborted', 'preempted')
        o = core_orders.DepthOrder(
            depth_ft=m_to_ft(float(msg.depth)),
            ramp=bool(msg.ramp),
            rate_ft_s=m_to_ft(float(msg.rate)),
            t=self._order_time(msg.header.stamp),
            frame_id=msg.header.frame_id,
        )
        self._submit(
            o,
            f'depth {float(msg.depth):.3f} m'
            + (f' at {float(msg.rate):.4g} m/s' if o.ramp else ' (step)')
            + f' from t = {o.t:g} s',
            graph.DEPTH_ORDER.name,
            sid,
        )

    # ------------------------------------------------------------- the order action
    def _goal_orders(self, goal):
        """The core orders of an action goal (at once: stamp 0)."""
        out = []
        frame = goal.header.frame_id
        if goal.set_heading:
            out.append(
                core_orders.HeadingOrder(
                    heading_rad=float(goal.heading),
                    ramp=goal.heading_rate > 0,
                    rate_rad_s=float(goal.heading_rate),
                    t=0.0,
                    frame_id=frame,
                )
            )
        if goal.set_depth:
            out.append(
                core_orders.DepthOrder(
                    depth_ft=m_to_ft(float(goal.depth)),
                    ramp=goal.depth_rate > 0,
                    rate_ft_s=m_to_ft(float(goal.depth_rate)),
                    t=0.0,
                    frame_id=frame,
                )
            )
        return out

    def _on_goal(self, goal):
        """Accept a valid goal; reject an invalid one with its reason (log, status, diagnostics)."""
        orders = self._goal_orders(goal)
        reason = 'a goal must set the heading, the depth or both' if not orders else None
        for o in orders:
            reason = reason or core_orders.validate_order(o, self.autopilot.envelope)
        if reason is not None:
            self._reject(f'goal rejected: {si_text(reason)}', kind='rejected goals')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute_goal(self, handle):
        """Run one goal: submit its orders, report progress each step, end settled, canceled or preempted."""
        self._end_goal('aborted', 'preempted')  # a new goal replaces the active one
        goal = handle.request
        gid = bytes(handle.goal_id.uuid).hex()
        recs = [
            self._submit(o, f'goal {o.kind} ({gid})', graph.ORDER_ACTION, gid, publish=False)
            for o in self._goal_orders(goal)
        ]
        recs = [r for r in recs if r is not None]
        if recs:
            self._publish_accepted(recs)  # one message: the goal's axes
        st = self.autopilot.status
        psi0 = float(self._last_heading_rad if self._last_heading_rad is not None else st.heading_reference_rad)
        z0 = ft_to_m(self._last_depth_ft) if self._last_depth_ft is not None else ft_to_m(st.depth_reference_ft)
        progress = GoalProgress(
            self._t_last or 0.0,
            psi0,
            z0,
            heading_rad=float(goal.heading) if goal.set_heading else None,
            depth_m=float(goal.depth) if goal.set_depth else None,
            heading_rate_rad_s=max(0.0, goal.heading_rate),
            depth_rate_m_s=max(0.0, goal.depth_rate),
            settle_window_s=goal.settle_window,
        )
        done = Future()
        self._goal = [handle, progress, done]
        label, message = await done
        out = progress.outcome()
        result = OrderAction.Result(
            settled=out.settled,
            settle_time=out.settle_time_s,
            heading_overshoot=out.heading_overshoot_rad,
            depth_overshoot=out.depth_overshoot_m,
            depth_excursion=out.depth_excursion_m,
            message=message,
        )
        getattr(handle, {'succeeded': 'succeed', 'canceled': 'canceled', 'aborted': 'abort'}[label])()
        return result

    def _plan_stops(self, t, progress, status_msg):
        """On a cancel: bring each moving reference to rest with a bounded deceleration.

        Shaped order mode: one step order to where the reference comes to rest braking at the
        shaping table's acceleration (the core's shaped path then brakes exactly there); nothing
        is left to do per step.  Thesis mode (constant-rate ramps): a RampStop per ramping axis,
        ordered step by step (:meth:`_bring_to_rest`).
        """
        stops = {}
        href, zref = float(status_msg.heading_reference), float(status_msg.depth_reference)
        ap = self.autopilot
        if getattr(ap, 'order_mode', 'thesis') == 'shaped' and ap.reference is not None:
            # The shaped axes' own state (value, rate) at the last step, in the core's units.
            lim = ap.shaping.at(mps_to_kt(float(status_msg.scheduled_speed)))
            for axis, accel in (('heading', lim.turn_accel_rad_s2), ('depth', lim.depth_accel_ft_s2)):
                if (progress.heading_rad if axis == 'heading' else progress.depth_m) is None:
                    continue
                shaped = getattr(ap.reference, f'_{axis}', None)
                if shaped is None or not hasattr(shaped, 'state'):
                    continue
                x, v, _ = shaped.state(self._t_last)
                rest = x + math.copysign(v * v / (2.0 * accel), v)
                o = (
                    core_orders.HeadingOrder(heading_rad=rest, ramp=False, rate_rad_s=0.0, t=0.0, frame_id='')
                    if axis == 'heading'
                    else core_orders.DepthOrder(depth_ft=rest, ramp=False, rate_ft_s=0.0, t=0.0, frame_id='')
                )
                self._submit(o, f'cancel: {axis} at rest', SOURCE_CONTROLLER, f'cancel {time.time_ns()}')
            return stops
        if (
            progress.heading_rad is not None
            and progress.heading_rate > 0
            and abs(float(wrap_angle(progress.heading_rad - href))) > 1e-9
        ):
            direction = math.copysign(1.0, float(wrap_angle(progress.heading_rad - href)))
            stops['heading'] = RampStop(t, href, direction * progress.heading_rate, CANCEL_DECEL_HEADING_RAD_S2)
        if progress.depth_m is not None and progress.depth_rate > 0 and abs(progress.depth_m - zref) > 1e-9:
            direction = math.copysign(1.0, progress.depth_m - zref)
            stops['depth'] = RampStop(t, zref, direction * progress.depth_rate, CANCEL_DECEL_DEPTH_M_S2)
        return stops

    def _bring_to_rest(self, t) -> bool:
        """One step of the cancel: order each stopping axis a ramp to its rest point at its present
        (decreasing) speed; True while an axis is still moving."""
        moving = False
        for axis, stop in list(self._stops.items()):
            step = stop.at(t)
            if step is None:  # at rest: hold the rest point (the accepted order: one, at the end)
                rest, speed = stop.rest, 0.0
                del self._stops[axis]
                o = (
                    core_orders.HeadingOrder(heading_rad=rest, ramp=False, rate_rad_s=0.0, t=0.0, frame_id='')
                    if axis == 'heading'
                    else core_orders.DepthOrder(depth_ft=m_to_ft(rest), ramp=False, rate_ft_s=0.0, t=0.0, frame_id='')
                )
                self._submit(o, f'cancel: {axis} at rest', SOURCE_CONTROLLER, f'cancel {time.time_ns()}')
                continue
            else:
                (rest, speed), moving = step, True
            if axis == 'heading':
                o = core_orders.HeadingOrder(heading_rad=rest, ramp=speed > 0, rate_rad_s=speed, t=0.0, frame_id='')
            else:
                o = core_orders.DepthOrder(
                    depth_ft=m_to_ft(rest), ramp=speed > 0, rate_ft_s=m_to_ft(speed), t=0.0, frame_id=''
                )
            self.autopilot.submit(o, self._t_last)  # quietly: one order per step while stopping
        return moving

    def _end_goal(self, label, message):
        """End the active goal (if any) with ``label`` ('succeeded', 'canceled', 'aborted')."""
        if self._goal is not None:
            handle, _, done = self._goal
            self._goal = None
            self._stops = None
            if not done.done():
                done.set_result((label, message))

    def _goal_step(self, t, status_msg, m):
        """Per controller step: feedback, settling, a requested cancel (the references are held)."""
        handle, progress, _ = self._goal
        if handle.is_cancel_requested:
            if self._stops is None:
                self._stops = self._plan_stops(t, progress, status_msg)
            if self._bring_to_rest(t):
                return
            self._stops = None
            self._end_goal('canceled', 'canceled')
            return
        psi, z = float(m.heading_rad), ft_to_m(float(m.depth_ft))
        href, zref = float(status_msg.heading_reference), float(status_msg.depth_reference)
        fb = OrderAction.Feedback(
            heading_reference=href,
            depth_reference=zref,
            heading_error=float(status_msg.heading_error),
            depth_error=float(status_msg.depth_error),
            time_to_go=progress.time_to_go(href, zref),
        )
        handle.publish_feedback(fb)
        if progress.update(t, href, zref, psi, z):
            self._end_goal('succeeded', 'settled')

    # ------------------------------------------------------------- inputs
    def _to_core(self, msg, t):
        return CoreMeasurement(
            t=t,
            heading_rad=float(msg.heading),
            depth_ft=m_to_ft(float(msg.depth)),
            speed_kt=mps_to_kt(float(msg.speed)),
        )

    def _on_measurement(self, msg):
        self.rate_meas.tick()
        ns = stamp_ns(msg.header.stamp)
        if self.time_mode == 'realtime':
            self._latest_meas = self._to_core(msg, ns * 1e-9)
            return
        # A copy re-sent while the chain was stalled is ignored by the join.
        if self._join.put_a(ns, self._to_core(msg, stamp_time_s(ns, self.period_ns, self.period_s))):
            if self._actuator_lost.lost_at(ns * 1e-9):
                self._join.put_b(ns, None)  # the actuator is lost: step on the measurement alone
            self._try_step()

    def _on_actual(self, msg):
        self.rate_act.tick()
        d = (float(msg.sternplane), float(msg.fairwater), float(msg.rudder))
        if self.time_mode == 'realtime':
            self._latest_act = d
            self._actual_watch.feed(time.monotonic())
            return
        ns = stamp_ns(msg.header.stamp)
        if self._actuator_lost.lost_at(ns * 1e-9):
            return  # a period without the actuator: its feedback is not used
        if self._join.put_b(ns, d):
            self._try_step()

    # ------------------------------------------------------------- the actuator watch (issue 11)
    def _setup_actuator_watch(self, c):
        """Stale feedback on /sub/surfaces/actual: realtime, older than ``actual_timeout_s``
        (:class:`sub_autopilot.watchdog.Watchdog`); lockstep, every period from ``actuator_lost_s``
        (set by the runner when the actuator's process exits).  Either way the controller steps
        without the feedback (the estimator's actuator model) and reports "actuator lost"."""
        from ..watchdog import LossSchedule, Watchdog

        self._actuator_lost = LossSchedule(float(c.actuator_lost_s))
        old = getattr(self, '_actual_watch', None)
        self._actual_watch = Watchdog(float(c.actual_timeout_s), start_s=time.monotonic())
        if old is not None and old.fed:
            self._actual_watch.feed(old.last_s)
        if self.time_mode == 'lockstep' and not self._actuator_lost.present:
            # The periods from the loss are stepped on the measurement alone.
            for ns in [n for n in self._join._a if self._actuator_lost.lost_at(n * 1e-9)]:
                self._join.put_b(ns, None)
            self._try_step()

    def _actuator_lost_fault(self, ns, t):
        """The "actuator lost" text for the step at ``t`` (lockstep stamp ``ns``), or ''."""
        if self.time_mode == 'lockstep':
            if self._actuator_lost.lost_at(ns * 1e-9):
                return f'actuator lost from t = {self._actuator_lost.lost_from_s:g} s: no actual deflections'
            return ''
        now = time.monotonic()
        if self._actual_watch.lost(now):
            return (
                f'actuator lost: no actual deflection for {self._actual_watch.age_s(now):.2f} s '
                f'> actual_timeout_s {self._actual_watch.timeout_s:g} s'
            )
        return ''

    def _try_step(self):
        while self.active:
            pair = self._join.pop()
            if pair is None:
                return
            ns, m, delta = pair
            self._step(ns, m.t, m, delta)

    # ------------------------------------------------------------- step
    def _step(self, ns, t, m, delta):
        lost = self._actuator_lost_fault(ns, t)
        if lost:
            delta = None  # stale feedback: the estimator uses its actuator model
        inj = self.injector
        if inj and delta is not None:
            # Injected faults (SIL): the controller's view of its inputs, the actuator's of the command.
            m, delta = inj.controller_view(t, m, np.asarray(delta, dtype=float))
        if self._t_last is None:
            self._resume_at(t)  # the orders in force of the accepted history, from the first step
        cmd, st = self.autopilot.step(t, m, delta)
        if m is not None and math.isfinite(getattr(m, 'depth_ft', math.nan)):
            self._last_depth_ft = float(m.depth_ft)
            self._last_heading_rad = float(m.heading_rad)
        if inj:
            cmd = inj.command_view(t, cmd)
        self._t_last = t
        self.steps += 1
        c = self._cmd_msg  # reused: publish() serializes at once
        if self.time_mode == 'lockstep':
            set_stamp(c.header.stamp, ns)
        else:
            c.header.stamp = self.get_clock().now().to_msg()
        c.header.frame_id = self.frame_id
        c.sternplane, c.fairwater, c.rudder = float(cmd[0]), float(cmd[1]), float(cmd[2])
        # The safe state the actuator falls back to should the commands stop: the trim in use.
        trim = self.autopilot.trim_at(st.scheduled_speed_kt)
        c.safe_sternplane, c.safe_fairwater, c.safe_rudder = float(trim[0]), float(trim[1]), float(trim[2])
        s = self._status_msg(st, c.header.stamp)
        self._lost_text = lost
        if lost:
            s.faults.append(lost)
        self.hs_cmd.publish(c, (self.pub_status, s))
        if self._goal is not None and m is not None:
            self._goal_step(t, s, m)

    def _status_msg(self, st, stamp):
        s = self._status
        s.header.stamp = stamp
        s.header.frame_id = 'map_ned'
        s.mode = st.mode
        s.scheduled_speed = kt_to_mps(st.scheduled_speed_kt)
        s.heading_reference = float(st.heading_reference_rad)
        s.depth_reference = ft_to_m(st.depth_reference_ft)
        s.heading_error = float(st.heading_error_rad)
        s.depth_error = ft_to_m(st.depth_error_ft)
        s.heading_innovation = float(st.heading_innovation_rad)
        s.depth_innovation = ft_to_m(st.depth_innovation_ft)
        s.heading_error_limited = bool(st.heading_error_limited)
        s.depth_error_limited = bool(st.depth_error_limited)
        s.sternplane_saturated = bool(st.sternplane_saturated)
        s.rudder_saturated = bool(st.rudder_saturated)
        s.speed_clamped = bool(st.speed_clamped)
        s.faults = [si_text(f) for f in st.faults]
        s.monitor_faults = list(st.monitor_faults)
        if self._last_rejection:
            s.faults.append(self._last_rejection)
        self._window[0] += 1
        self._window[1] += int(st.sternplane_saturated)
        self._window[2] += int(st.rudder_saturated)
        return s

    def on_idle(self):
        if not self.active:
            return
        # Chain stalled (e.g. a restarted actuator missed our command): send it again.
        ended = self.duration_s > 0 and self._t_last is not None and self._t_last >= self.duration_s - 1e-9
        if not ended:
            self.hs_cmd.resend_if_due()

    def _on_timer(self):
        t = self.get_clock().now().nanoseconds * 1e-9
        self._step(None, t, self._latest_meas, self._latest_act)

    # ------------------------------------------------------------- diagnostics
    def _diag(self):
        self._flush_order_log()
        for r in (self.rate_meas, self.rate_act, self.hs_cmd.rate):
            r.roll()
        n, ss, rs = self._window
        self._window = [0, 0, 0]
        st = self.autopilot.status
        level, msg = Diagnostics.OK, st.mode
        if st.mode == 'safe_hold':
            level, msg = Diagnostics.ERROR, 'safe hold: ' + '; '.join(si_text(f) for f in st.faults)
        elif st.mode in ('sensor_fault', 'recovery') or st.monitor_faults:
            # A detected sensor fault or the envelope recovery (sub_autopilot.monitor).
            level, msg = Diagnostics.ERROR, f'{st.mode}: ' + '; '.join(si_text(f) for f in st.faults)
        elif getattr(self, '_lost_text', ''):
            level, msg = Diagnostics.ERROR, self._lost_text
        elif self._last_rejection and time.monotonic() - self._t_rejection < REJECTION_WARN_S:
            level, msg = Diagnostics.WARN, self._last_rejection
        elif st.faults:
            level, msg = Diagnostics.WARN, '; '.join(si_text(f) for f in st.faults)
        elif self.steps == 0:
            level, msg = Diagnostics.WARN, 'waiting for measurement and actual deflections'
        vals = {
            'time_mode': self.time_mode,
            'mode': st.mode,
            'steps': self.steps,
            'measurement_rate_hz': self.rate_meas.rate_hz,
            'actual_rate_hz': self.rate_act.rate_hz,
            'command_rate_hz': self.hs_cmd.rate.rate_hz,
            'measurement_wall_age_s': self.rate_meas.age_s(),
            'actual_wall_age_s': self.rate_act.age_s(),
            'measurement_age_s': st.measurement_age_s,
            'sternplane_saturation_duty': ss / n if n else 0.0,
            'rudder_saturation_duty': rs / n if n else 0.0,
            'scheduled_speed_kt': st.scheduled_speed_kt,
            'speed_clamped': st.speed_clamped,
            'orders_accepted': self.orders_accepted,
            'orders_rejected': self.orders_rejected,
            'orders_resumed': self.orders_resumed,
            'last_order_rejection': self._last_rejection,
            'estimator_resets': st.estimator_resets,
            'monitor_faults': ','.join(st.monitor_faults),
            'stalled_resends': self.hs_cmd.resends,
            'command_subscribers': self.hs_cmd.pub.get_subscription_count(),
        }
        return level, msg, vals

    def spin(self):
        spin_node(
            self,
            lambda: (self.sub_heading, self.sub_depth, self.sub_act, self.sub_meas),
            lockstep=self.time_mode == 'lockstep',
            on_idle=self.on_idle,
        )


def main(args=None):
    sys.exit(run_main(ControllerNode, args))


if __name__ == '__main__':
    main()
