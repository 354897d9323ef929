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
    actuator), the last command is sent again (:class:`~sub_autopilot.node_common.Redelivery`).
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from sub_sim.units import ft_to_m, kt_to_mps, m_to_ft, mps_to_kt

__all__ = ['ControllerNode', 'main']


def _make_node_class():
    from rclpy.node import Node
    from sub_interfaces.msg import (ControllerStatus, DepthOrder, HeadingOrder, Measurement,
                                    SurfaceDeflections)

    from sub_autopilot import node_common as nc
    from sub_autopilot import orders as core_orders
    from sub_autopilot.autopilot import Autopilot
    from sub_autopilot.autopilot import Measurement as CoreMeasurement
    from sub_autopilot.schedule import load_schedule

    class ControllerNode(Node):
        """See the module docstring."""

        def __init__(self, **kwargs):
            super().__init__('controller', **kwargs)
            p = self.declare_parameter
            self.time_mode = nc.check_time_mode(p('time_mode', 'lockstep').value)
            self.period_s = float(p('period_s', 0.1).value)
            self.period_ns = nc.period_ns_of(self.period_s)
            schedule_name = str(p('schedule', 'plant').value)
            order_mode = str(p('order_mode', 'shaped').value)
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

            t0 = time.monotonic()
            self.schedule = load_schedule(schedule_name)
            envelope = core_orders.Envelope(min_depth_ft=min_depth, max_depth_ft=max_depth)
            # The error_limit_* parameters are the thesis's clip: they apply in the thesis order mode.
            self.autopilot = Autopilot(self.schedule, period_s=self.period_s, order_mode=order_mode,
                                       error_limits=limits if order_mode == 'thesis' else None,
                                       measurement_timeout_s=timeout, envelope=envelope,
                                       safe_state=safe_state, estimator_input=estimator_input)
            self.get_logger().info(
                f'schedule {schedule_name} over {self.schedule.speed_range_kt} kt, {order_mode} orders, period '
                f'{self.period_s:g} s, {self.time_mode} mode (compensator built in {time.monotonic() - t0:.1f} s)')
            self._meas = {}          # lockstep: stamp ns -> CoreMeasurement
            self._act = {}           # lockstep: stamp ns -> (3,) deflections
            self._last_ns = -1       # stamp of the last step
            self._t_last = None      # time of the last step, s
            self._latest_meas = None  # realtime
            self._latest_act = None
            self._pending = []       # messages waiting for the actuator to match (lockstep start)
            self._last_cmd_msg = None
            self.redelivery = nc.Redelivery(self, ('/sub/surfaces/command',), self.resend_s)
            self.resends = 0
            self._order_faults = []
            self.orders_accepted = 0
            self.orders_rejected = 0
            self.steps = 0
            self.sat_steps = [0, 0]
            self._window = [0, 0, 0]  # steps, sternplane saturated, rudder saturated (diagnostic window)
            self.rate_meas = nc.RateMeter()
            self.rate_act = nc.RateMeter()
            self.rate_cmd = nc.RateMeter()
            q = nc.qos_stream()
            self.pub_cmd = self.create_publisher(SurfaceDeflections, '/sub/surfaces/command', nc.qos_stream_writer())
            self.pub_status = self.create_publisher(ControllerStatus, '/sub/controller/status', nc.qos_stream_writer())
            qo = nc.qos_order_reader()
            self.sub_heading = self.create_subscription(HeadingOrder, '/sub/orders/heading', self._on_heading, qo)
            self.sub_depth = self.create_subscription(DepthOrder, '/sub/orders/depth', self._on_depth, qo)
            self.sub_act = self.create_subscription(SurfaceDeflections, '/sub/surfaces/actual', self._on_actual, q)
            self.sub_meas = self.create_subscription(Measurement, '/sub/measurement', self._on_measurement, q)
            self.diagnostics = nc.Diagnostics(self, 'controller', self._diag)
            self._ControllerStatus, self._SurfaceDeflections = ControllerStatus, SurfaceDeflections
            self._cmd_msg, self._status = SurfaceDeflections(), ControllerStatus()
            self._HeadingOrder, self._DepthOrder = core_orders.HeadingOrder, core_orders.DepthOrder
            self._CoreMeasurement = CoreMeasurement
            if self.time_mode == 'realtime':
                self.timer = self.create_timer(self.period_s, self._on_timer)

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
            ns = nc.stamp_ns(stamp)
            return nc.stamp_time_s(ns, self.period_ns, self.period_s)

        def _on_heading(self, msg):
            o = self._HeadingOrder(heading_rad=float(msg.heading), ramp=bool(msg.ramp), rate_rad_s=float(msg.rate),
                                   t=self._order_time(msg.header.stamp), frame_id=msg.header.frame_id)
            self._submit(o, f'heading {math.degrees(o.heading_rad):.3f} deg'
                         + (f' at {math.degrees(o.rate_rad_s):.4g} deg/s' if o.ramp else ' (step)')
                         + f' from t = {o.t:g} s')

        def _on_depth(self, msg):
            o = self._DepthOrder(depth_ft=m_to_ft(float(msg.depth)), ramp=bool(msg.ramp),
                                 rate_ft_s=m_to_ft(float(msg.rate)), t=self._order_time(msg.header.stamp),
                                 frame_id=msg.header.frame_id)
            self._submit(o, f'depth {float(msg.depth):.3f} m'
                         + (f' at {float(msg.rate):.4g} m/s' if o.ramp else ' (step)') + f' from t = {o.t:g} s')

        # ------------------------------------------------------------- inputs
        def _to_core(self, msg, t):
            return self._CoreMeasurement(t=t, heading_rad=float(msg.heading), depth_ft=m_to_ft(float(msg.depth)),
                                         speed_kt=mps_to_kt(float(msg.speed)))

        def _on_measurement(self, msg):
            self.rate_meas.tick()
            ns = nc.stamp_ns(msg.header.stamp)
            if self.time_mode == 'realtime':
                self._latest_meas = self._to_core(msg, ns * 1e-9)
                return
            if ns <= self._last_ns:
                return                          # duplicate (re-sent while the chain was stalled)
            self._meas[ns] = self._to_core(msg, nc.stamp_time_s(ns, self.period_ns, self.period_s))
            self._try_step()

        def _on_actual(self, msg):
            self.rate_act.tick()
            d = (float(msg.sternplane), float(msg.fairwater), float(msg.rudder))
            if self.time_mode == 'realtime':
                self._latest_act = d
                return
            ns = nc.stamp_ns(msg.header.stamp)
            if ns <= self._last_ns:
                return
            self._act[ns] = d
            self._try_step()

        def _try_step(self):
            if self._pending:
                return
            common = self._meas.keys() & self._act.keys()
            if not common:
                return
            for ns in sorted(common):
                m = self._meas.pop(ns)
                self._step(ns, m.t, m, self._act.pop(ns))
                if self._pending:
                    break
            for d in (self._meas, self._act):
                for old in [s for s in d if s <= self._last_ns]:
                    del d[old]

        # ------------------------------------------------------------- step
        def _step(self, ns, t, m, delta):
            inj = self.injector
            if inj and delta is not None:
                # Injected faults (SIL): the controller's view of its inputs, the actuator's of the command.
                m, delta = inj.controller_view(t, m, np.asarray(delta, dtype=float))
            cmd, st = self.autopilot.step(t, m, delta)
            if inj:
                cmd = inj.command_view(t, cmd)
            self._last_ns = ns
            self._t_last = t
            self.steps += 1
            c = self._cmd_msg                    # reused: publish() serializes at once
            if self.time_mode == 'lockstep':
                nc.set_stamp(c.header.stamp, ns)
            else:
                c.header.stamp = self.get_clock().now().to_msg()
            c.header.frame_id = self.frame_id
            c.sternplane, c.fairwater, c.rudder = float(cmd[0]), float(cmd[1]), float(cmd[2])
            s = self._status_msg(st, c.header.stamp)
            if self.time_mode == 'lockstep' and self.pub_cmd.get_subscription_count() < self.wait_subs:
                self._pending = [c, s]
                return
            self.pub_cmd.publish(c)              # first: it is on the handshake chain
            self.rate_cmd.tick()
            self.pub_status.publish(s)
            self._last_cmd_msg = c
            self.redelivery.sent()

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
            if self._pending:
                if self.pub_cmd.get_subscription_count() >= self.wait_subs:
                    c, s = self._pending
                    self._pending = []
                    self.pub_cmd.publish(c)
                    self.rate_cmd.tick()
                    self.pub_status.publish(s)
                    self._last_cmd_msg = c
                    self.redelivery.sent()
                    self._try_step()
                return
            # Chain stalled (e.g. a restarted actuator missed our command): send it again.
            ended = self.duration_s > 0 and self._t_last is not None and self._t_last >= self.duration_s - 1e-9
            if self._last_cmd_msg is not None and not ended and self.redelivery.due():
                self.pub_cmd.publish(self._last_cmd_msg)
                self.resends += 1

        def _on_timer(self):
            t = self.get_clock().now().nanoseconds * 1e-9
            self._step(None, t, self._latest_meas, self._latest_act)

        # ------------------------------------------------------------- diagnostics
        def _diag(self):
            for r in (self.rate_meas, self.rate_act, self.rate_cmd):
                r.roll()
            n, ss, rs = self._window
            self._window = [0, 0, 0]
            st = self.autopilot.status
            level, msg = nc.Diagnostics.OK, st.mode
            if st.mode == 'safe_hold':
                level, msg = nc.Diagnostics.ERROR, 'safe hold: ' + '; '.join(st.faults)
            elif st.faults:
                level, msg = nc.Diagnostics.WARN, '; '.join(st.faults)
            elif self.steps == 0:
                level, msg = nc.Diagnostics.WARN, 'waiting for measurement and actual deflections'
            vals = {
                'time_mode': self.time_mode, 'mode': st.mode, 'steps': self.steps,
                'measurement_rate_hz': self.rate_meas.rate_hz, 'actual_rate_hz': self.rate_act.rate_hz,
                'command_rate_hz': self.rate_cmd.rate_hz,
                'measurement_wall_age_s': self.rate_meas.age_s(), 'actual_wall_age_s': self.rate_act.age_s(),
                'measurement_age_s': st.measurement_age_s,
                'sternplane_saturation_duty': ss / n if n else 0.0,
                'rudder_saturation_duty': rs / n if n else 0.0,
                'scheduled_speed_kt': st.scheduled_speed_kt, 'speed_clamped': st.speed_clamped,
                'orders_accepted': self.orders_accepted, 'orders_rejected': self.orders_rejected,
                'last_order_rejection': st.last_order_rejection, 'estimator_resets': st.estimator_resets,
                'stalled_resends': self.resends,
            }
            return level, msg, vals

        def spin(self):
            nc.spin_node(self, (self.sub_heading, self.sub_depth, self.sub_act, self.sub_meas),
                         lockstep=self.time_mode == 'lockstep', on_idle=self.on_idle)

    return ControllerNode


def ControllerNode(**kwargs):   # noqa: N802
    return _make_node_class()(**kwargs)


def main(args=None):
    from sub_autopilot.node_common import run_main
    sys.exit(run_main(ControllerNode, args))


if __name__ == '__main__':
    main()
