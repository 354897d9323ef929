"""Controller node: the gain-scheduled discrete MBC autopilot as a ROS 2 node.

A thin adapter around :class:`sub_autopilot.autopilot.Autopilot` (reference generator,
error limits, :class:`~sub_autopilot.mbc.DiscreteMBC`, safe state): message conversion
(SI on the topics, the cores' ft/kt inside, via :mod:`sub_sim.units`) and timing only.

Topics
    sub  ``/sub/measurement``       Measurement (heading rad, depth m, speed m/s)
    sub  ``/sub/surfaces/actual``   SurfaceDeflections (the estimator's lag input: anti-windup)
    sub  ``/sub/orders/heading``    HeadingOrder  (reliable, transient_local: a late or restarted
    sub  ``/sub/orders/depth``      DepthOrder     controller gets the current order)
    pub  ``/sub/surfaces/command``  SurfaceDeflections (lag input, rad; stamp = t_k, held to t_{k+1})
    pub  ``/sub/controller/status`` ControllerStatus
    pub  ``/diagnostics``           rates, stale inputs, saturation duty, schedule point

An order's stamp is the time it takes effect (0 or past: at once).  Invalid orders (NaN,
infinite, outside the depth envelope, rate <= 0, unknown frame) are rejected by the core
with a logged reason, listed in the status ``faults`` and the diagnostics; the previous
order stays in force.

Time modes (parameter ``time_mode``)
    ``lockstep``: the controller steps when it holds BOTH the measurement and the actual
    deflection stamped with the same ``t_k`` (matched by stamp, oldest first), so its
    output depends on the data only, never on arrival order.  ``realtime``: a wall timer of
    ``period_s`` steps with the latest measurement and deflection (staleness checked by the
    core against the measurement's stamp).  While the lockstep chain is stalled for
    ``lockstep_resend_s`` wall seconds and a subscriber joined since the last send (a restarted
    actuator), the last command is sent again (:class:`~sub_autopilot.nodes.lockstep.Redelivery`).
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from rclpy.node import Node
from sub_interfaces.msg import ControllerStatus, DepthOrder, HeadingOrder, Measurement, SurfaceDeflections

from sub_sim.units import ft_to_m, kt_to_mps, m_to_ft, mps_to_kt

from .. import graph
from .. import orders as core_orders
from ..autopilot import Autopilot
from ..autopilot import Measurement as CoreMeasurement
from ..schedule import GainSchedule
from ..stamps import StampJoin, period_ns_of, set_stamp, stamp_ns, stamp_time_s
from .lockstep import HandshakePublisher
from .shell import Diagnostics, RateMeter, run_main, spin_node

__all__ = ['ControllerNode', 'main']



class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        p = self.declare_parameter
        self.time_mode = graph.check_time_mode(p('time_mode', 'lockstep').value)
        self.period_s = float(p('period_s', 0.1).value)
        self.period_ns = period_ns_of(self.period_s)
        files = list(p('schedule_files', ['']).value)
        lim_speed = float(p('error_limit_speed_kt', 15.0).value)
        lim_hi = (float(p('error_limit_heading_high_rad', math.radians(10.0)).value),
                  m_to_ft(float(p('error_limit_depth_high_m', ft_to_m(10.0)).value)))
        lim_lo = (float(p('error_limit_heading_low_rad', math.radians(5.0)).value),
                  m_to_ft(float(p('error_limit_depth_low_m', ft_to_m(4.0)).value)))
        timeout = float(p('measurement_timeout_s', 2.0).value)
        safe_state = p('safe_state', 'neutral').value
        estimator_input = p('estimator_input', 'actual').value
        min_depth = m_to_ft(float(p('min_depth_m', 0.0).value))
        max_depth = m_to_ft(float(p('max_depth_m', ft_to_m(1000.0)).value))
        self.wait_subs = int(p('lockstep_wait_subscribers', 1).value)
        self.resend_s = float(p('lockstep_resend_s', 1.0).value)
        self.duration_s = float(p('duration_s', 0.0).value)
        self.frame_id = p('frame_id', 'base_link_fsd').value
        # Injected topic faults (SIL): YAML list of sub_autopilot.sil.faults (core units).
        from sub_autopilot.sil.faults import FaultInjector, faults_from_yaml
        self.injector = FaultInjector(faults_from_yaml(p('faults', '').value), self.period_s)
        for v in lim_hi + lim_lo:
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'error limits must be finite and > 0, got {lim_hi + lim_lo!r}')

        def limits(speed_kt, _s=lim_speed, _hi=lim_hi, _lo=lim_lo):
            return _hi if speed_kt >= _s else _lo

        files = [self._design_path(f) for f in files if f]
        t0 = time.monotonic()
        if not files:
            self.schedule = GainSchedule.default()
        else:                               # one schedule file (records: [...]), one record, or records
            self.schedule = GainSchedule.from_records(files)
        envelope = core_orders.Envelope(min_depth_ft=min_depth, max_depth_ft=max_depth)
        self.autopilot = Autopilot(self.schedule, period_s=self.period_s, error_limits=limits,
                                   measurement_timeout_s=timeout, envelope=envelope,
                                   safe_state=safe_state, estimator_input=estimator_input)
        self.get_logger().info(
            f'schedule {files or "default"} over {self.schedule.speed_range_kt} kt, period '
            f'{self.period_s:g} s, {self.time_mode} mode (compensator built in {time.monotonic() - t0:.1f} s)')
        self._join = StampJoin()  # lockstep: measurement (a) and actual deflection (b) by stamp
        self._t_last = None      # time of the last step, s
        self._latest_meas = None  # realtime
        self._latest_act = None
        self._order_faults = []
        self.orders_accepted = 0
        self.orders_rejected = 0
        self.steps = 0
        self.sat_steps = [0, 0]
        self._window = [0, 0, 0]  # steps, sternplane saturated, rudder saturated (diagnostic window)
        self.rate_meas = RateMeter()
        self.rate_act = RateMeter()
        # The command is on the hand-shake chain; the status goes with it.
        self.hs_cmd = HandshakePublisher(self, graph.COMMAND, self.resend_s,
                                         wait_subscribers=self.wait_subs if self.time_mode == 'lockstep' else 0)
        st = graph.CONTROLLER_STATUS
        self.pub_status = self.create_publisher(ControllerStatus, st.name, st.writer.profile())
        sub = self.create_subscription
        self.sub_heading = sub(HeadingOrder, graph.HEADING_ORDER.name, self._on_heading,
                               graph.HEADING_ORDER.reader.profile())
        self.sub_depth = sub(DepthOrder, graph.DEPTH_ORDER.name, self._on_depth, graph.DEPTH_ORDER.reader.profile())
        self.sub_act = sub(SurfaceDeflections, graph.ACTUAL.name, self._on_actual, graph.ACTUAL.reader.profile())
        self.sub_meas = sub(Measurement, graph.MEASUREMENT.name, self._on_measurement,
                            graph.MEASUREMENT.reader.profile())
        self.diagnostics = Diagnostics(self, 'controller', self._diag)
        self._cmd_msg, self._status = SurfaceDeflections(), ControllerStatus()
        if self.time_mode == 'realtime':
            self.timer = self.create_timer(self.period_s, self._on_timer)

    @staticmethod
    def _design_path(f):
        """A design or schedule file: as given, else relative to config/designs."""
        import os
        if os.path.exists(f):
            return f
        from sub_autopilot.design.records import config_dir
        alt = os.path.join(config_dir(), f)
        if os.path.exists(alt):
            return alt
        raise ValueError(f'schedule_files: {f!r} not found (nor in {config_dir()})')

    # ------------------------------------------------------------- orders
    def _submit(self, order, what):
        res = self.autopilot.submit(order, self._t_last)
        if res.accepted:
            self.orders_accepted += 1
            self.get_logger().info(f'order accepted: {what}')
        else:
            self.orders_rejected += 1
            self._order_faults.append(f'order rejected ({what}): {res.reason}')
            self.get_logger().warning(f'order rejected ({what}): {res.reason}; previous order stays in force')

    def _order_time(self, stamp):
        return stamp_time_s(stamp_ns(stamp), self.period_ns, self.period_s)

    def _on_heading(self, msg):
        o = core_orders.HeadingOrder(heading_rad=float(msg.heading), ramp=bool(msg.ramp), rate_rad_s=float(msg.rate),
                               t=self._order_time(msg.header.stamp), frame_id=msg.header.frame_id)
        self._submit(o, f'heading {math.degrees(o.heading_rad):.3f} deg'
                     + (f' at {math.degrees(o.rate_rad_s):.4g} deg/s' if o.ramp else ' (step)')
                     + f' from t = {o.t:g} s')

    def _on_depth(self, msg):
        o = core_orders.DepthOrder(depth_ft=m_to_ft(float(msg.depth)), ramp=bool(msg.ramp),
                             rate_ft_s=m_to_ft(float(msg.rate)), t=self._order_time(msg.header.stamp),
                             frame_id=msg.header.frame_id)
        self._submit(o, f'depth {float(msg.depth):.3f} m'
                     + (f' at {float(msg.rate):.4g} m/s' if o.ramp else ' (step)') + f' from t = {o.t:g} s')

    # ------------------------------------------------------------- inputs
    def _to_core(self, msg, t):
        return CoreMeasurement(t=t, heading_rad=float(msg.heading), depth_ft=m_to_ft(float(msg.depth)),
                                     speed_kt=mps_to_kt(float(msg.speed)))

    def _on_measurement(self, msg):
        self.rate_meas.tick()
        ns = stamp_ns(msg.header.stamp)
        if self.time_mode == 'realtime':
            self._latest_meas = self._to_core(msg, ns * 1e-9)
            return
        # A copy re-sent while the chain was stalled is ignored by the join.
        if self._join.put_a(ns, self._to_core(msg, stamp_time_s(ns, self.period_ns, self.period_s))):
            self._try_step()

    def _on_actual(self, msg):
        self.rate_act.tick()
        d = (float(msg.sternplane), float(msg.fairwater), float(msg.rudder))
        if self.time_mode == 'realtime':
            self._latest_act = d
            return
        if self._join.put_b(stamp_ns(msg.header.stamp), d):
            self._try_step()

    def _try_step(self):
        while self.hs_cmd.pending is None:
            pair = self._join.pop()
            if pair is None:
                return
            ns, m, delta = pair
            self._step(ns, m.t, m, delta)

    # ------------------------------------------------------------- step
    def _step(self, ns, t, m, delta):
        inj = self.injector
        if inj and delta is not None:
            # Injected faults (SIL): the controller's view of its inputs, the actuator's of the command.
            m, delta = inj.controller_view(t, m, np.asarray(delta, dtype=float))
        cmd, st = self.autopilot.step(t, m, delta)
        if inj:
            cmd = inj.command_view(t, cmd)
        self._t_last = t
        self.steps += 1
        c = self._cmd_msg                    # reused: publish() serializes at once
        if self.time_mode == 'lockstep':
            set_stamp(c.header.stamp, ns)
        else:
            c.header.stamp = self.get_clock().now().to_msg()
        c.header.frame_id = self.frame_id
        c.sternplane, c.fairwater, c.rudder = float(cmd[0]), float(cmd[1]), float(cmd[2])
        s = self._status_msg(st, c.header.stamp)
        self.hs_cmd.publish(c, (self.pub_status, s))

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
        s.faults = list(st.faults) + self._order_faults
        self._order_faults = []
        self._window[0] += 1
        self._window[1] += int(st.sternplane_saturated)
        self._window[2] += int(st.rudder_saturated)
        return s

    def on_idle(self):
        if self.hs_cmd.pending is not None:
            if self.hs_cmd.flush():
                self._try_step()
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
        for r in (self.rate_meas, self.rate_act, self.hs_cmd.rate):
            r.roll()
        n, ss, rs = self._window
        self._window = [0, 0, 0]
        st = self.autopilot.status
        level, msg = Diagnostics.OK, st.mode
        if st.mode == 'safe_hold':
            level, msg = Diagnostics.ERROR, 'safe hold: ' + '; '.join(st.faults)
        elif st.faults:
            level, msg = Diagnostics.WARN, '; '.join(st.faults)
        elif self.steps == 0:
            level, msg = Diagnostics.WARN, 'waiting for measurement and actual deflections'
        vals = {
            'time_mode': self.time_mode, 'mode': st.mode, 'steps': self.steps,
            'measurement_rate_hz': self.rate_meas.rate_hz, 'actual_rate_hz': self.rate_act.rate_hz,
            'command_rate_hz': self.hs_cmd.rate.rate_hz,
            'measurement_wall_age_s': self.rate_meas.age_s(), 'actual_wall_age_s': self.rate_act.age_s(),
            'measurement_age_s': st.measurement_age_s,
            'sternplane_saturation_duty': ss / n if n else 0.0,
            'rudder_saturation_duty': rs / n if n else 0.0,
            'scheduled_speed_kt': st.scheduled_speed_kt, 'speed_clamped': st.speed_clamped,
            'orders_accepted': self.orders_accepted, 'orders_rejected': self.orders_rejected,
            'last_order_rejection': st.last_order_rejection, 'estimator_resets': st.estimator_resets,
            'stalled_resends': self.hs_cmd.resends,
        }
        return level, msg, vals

    def spin(self):
        spin_node(self, (self.sub_heading, self.sub_depth, self.sub_act, self.sub_meas),
                     lockstep=self.time_mode == 'lockstep', on_idle=self.on_idle)




def main(args=None):
    sys.exit(run_main(ControllerNode, args))


if __name__ == '__main__':
    main()
