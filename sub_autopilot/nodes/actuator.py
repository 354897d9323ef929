"""Actuator node: the surfaces' lag, rate and travel limits (and optional servo) as a ROS 2 node.

A thin adapter around :class:`sub_autopilot.actuator.ActuatorModel`.

Topics
    sub  ``/sub/surfaces/command``  SurfaceDeflections (the controller's lag input, rad)
    sub  ``/sub/state``             VehicleState (only until initialized: the surfaces start where
                                    the plant's are, i.e. at its trim)
    pub  ``/sub/surfaces/actual``   SurfaceDeflections (the physical deflections, rad)
    pub  ``/diagnostics``

Non-finite command components never reach the surfaces: the model holds that surface and
counts the rejection (reported in the diagnostics and logged); the travel and rate limits
hold whatever arrives.

Time modes (parameter ``time_mode``)
    ``lockstep``: on the first ``/sub/state`` (stamp ``t_k``) the model starts at the plant's
    deflection and ``delta_k`` is published; then each command stamped ``t_k`` advances the model
    one period, ``delta_{k+1} = step(u_k, Ts)``, published stamped ``t_{k+1}``.  While no command
    arrives for ``lockstep_resend_s`` wall seconds and a subscriber joined since the last send
    (a restarted controller needs ``delta_k``), or for 5 times as long in any case, it is sent again
    (:class:`~sub_autopilot.nodes.lockstep.Redelivery`).  Once the controller is lost from a
    simulated time (``controller_lost_s``, set by the runner when the controller's process
    exits), every period from it is stepped with the safe state instead of a command, as soon
    as the plant has published that period's measurement (``/sub/measurement`` is the tick):
    the chain waits, simulated time stands still, until the actuator has either the command for
    period ``k`` or knows the controller is gone, so the outcome never depends on how long the
    detection took.  Set back to -1 (a restarted controller is active), the actuator waits for
    commands again and sends its last deflection once more.
    ``realtime``: a wall timer of ``period_s`` advances the model with the latest command held,
    stamped with the ROS clock; no command for ``command_timeout_s`` drives the surfaces to the
    safe state (:func:`sub_autopilot.watchdog.safe_command`), reported on ``/diagnostics`` as ERROR.

Safe state (parameter ``safe_state``): ``trim`` (default: the trim deflections the controller
sends with every command in the ``safe_*`` fields, i.e. the trim at the present speed),
``neutral`` (0 rad) or ``hold``.  The surfaces go there at the rate limit, through the model.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from sub_interfaces.msg import Measurement, SurfaceDeflections, VehicleState

from .. import graph
from ..actuator import SURFACES, ActuatorModel
from ..stamps import period_ns_of, set_stamp, stamp_ns
from ..watchdog import LossSchedule, Watchdog, safe_command
from .lockstep import HandshakePublisher
from .config import ActuatorConfig
from .shell import Diagnostics, ManagedNode, RateMeter, run_main, spin_node

__all__ = ['ActuatorNode', 'main']


class ActuatorNode(ManagedNode):
    """See the module docstring."""

    CONFIG = ActuatorConfig

    def __init__(self, **kwargs):
        super().__init__('actuator', **kwargs)
        # Structural: the spin loop is chosen from it before configure.
        self.time_mode = graph.check_time_mode(self.get_parameter('time_mode').value)
        self.sub_cmd = self.sub_state = self.sub_meas = None
        self.model = None
        self.diagnostics = Diagnostics(self, 'actuator', self._diag)

    # ------------------------------------------------------------- lifecycle
    def configure(self):
        """Read and check the parameters, create the endpoints (the model starts at the
        plant's deflections, from its first state after activation)."""

        c = self.cfg
        self.period_s = float(c.period_s)
        self.period_ns = period_ns_of(self.period_s)
        lag = float(c.lag_rad_s)
        rate = float(c.rate_limit_rad_s)
        travel = [float(v) for v in c.travel_rad]
        servo = bool(c.servo)
        self.frame_id = c.frame_id
        self.resend_s = float(c.lockstep_resend_s)
        self.command_timeout_s = Watchdog.check_timeout(c.command_timeout_s)
        self.safe_state = c.safe_state
        self.lost = LossSchedule(float(c.controller_lost_s))
        self.watchdog = None  # realtime: the age of the last command (started at initialization)
        self.trim = None  # the trim deflections sent with the last command (3,) or None
        self.safe = ''  # what the safe state commands while it is in force ('' : commands)
        self.safe_steps = 0
        self.plant_k = -1  # lockstep: the latest period the plant has published
        self.duration_s = float(c.duration_s)
        # Injected jams (SIL): YAML list of sub_autopilot.sil.faults (core units).
        from sub_autopilot.sil.faults import FaultInjector, faults_from_yaml

        self.injector = FaultInjector(faults_from_yaml(c.faults), self.period_s)
        if len(travel) != 3:
            raise ValueError(f'travel_rad must have 3 values {SURFACES}, got {travel!r}')
        # Validate now (ValueError names the value): the real model is built at initialization.
        ActuatorModel(lag_rad_s=lag, rate_limit_rad_s=rate, travel_rad=travel, servo=servo)
        self._model_args = dict(lag_rad_s=lag, rate_limit_rad_s=rate, travel_rad=travel, servo=servo)
        self.model = None
        self.k = None  # step index of the last published deflection (lockstep)
        self.command = None  # last command received (3,)
        self.rejected_logged = 0
        self.rate_in = RateMeter()
        self.unexpected = 0
        # The actual deflection is on the hand-shake chain (to the plant and the controller).
        self.hs_act = HandshakePublisher(self, graph.ACTUAL, self.resend_s)
        self.own(self.hs_act.pub)
        self._msg = SurfaceDeflections()
        self._state_waiting = None  # a state received while inactive
        self.sub_cmd = self.own(
            self.create_subscription(
                SurfaceDeflections, graph.COMMAND.name, self._on_command, graph.COMMAND.reader.profile()
            )
        )
        self.sub_state = self.own(
            self.create_subscription(VehicleState, graph.STATE.name, self._on_state, graph.STATE.reader.profile())
        )
        if self.time_mode == 'lockstep':
            # The tick of the periods stepped without the controller (the plant's measurement).
            self.sub_meas = self.own(
                self.create_subscription(
                    Measurement, graph.MEASUREMENT.name, self._on_measurement, graph.MEASUREMENT.reader.profile()
                )
            )
        self.get_logger().info(
            f'actuator: lag {lag:g} rad/s, rate limit {math.degrees(rate):.3g} deg/s, travel +-'
            f'{", ".join(f"{math.degrees(v):.3g}" for v in travel)} deg, servo {servo}, {self.time_mode} mode'
        )

    def activate(self):
        """Start: realtime starts the wall timer; a state that came while inactive starts the model."""
        if self.time_mode == 'realtime':
            self.start_timer(self.period_s, self._on_timer)
        if self._state_waiting is not None:
            msg, self._state_waiting = self._state_waiting, None
            self._on_state(msg)

    def cleanup(self):
        self.sub_cmd = self.sub_state = self.sub_meas = None
        self.model = None

    def apply_runtime(self, name, value):
        """Effective at once: the re-send stall, the watchdog timeout, the safe state, the lost controller."""
        if name == 'lockstep_resend_s':
            self.hs_act.redelivery.stall_s = float(value)
        elif name == 'command_timeout_s':
            self.command_timeout_s = float(value)
            if self.watchdog is not None:
                self.watchdog.timeout_s = float(value)
        elif name == 'safe_state':
            self.safe_state = value
        elif name == 'controller_lost_s':
            was_lost = not self.lost.present
            self.lost = LossSchedule(float(value))
            if self.lost.present and was_lost:
                self.safe = ''
                # A restarted controller is active: it needs the deflection of the period it starts at.
                if self.hs_act.last is not None:
                    self.hs_act.publish(self.hs_act.last)
            else:
                self._advance_lost()
        self.get_logger().info(f'parameter {name} = {value!r}: in effect')

    # ------------------------------------------------------------- inputs
    def _on_state(self, msg):
        if self.model is not None:
            return
        if not self.active:
            self._state_waiting = msg
            return
        s = msg.surfaces
        self.model = ActuatorModel(initial_rad=(s.sternplane, s.fairwater, s.rudder), **self._model_args)
        self.command = self.model.actual
        if self.time_mode == 'realtime':
            self.watchdog = Watchdog(self.command_timeout_s, start_s=time.monotonic())
        ns = stamp_ns(msg.header.stamp)
        self.get_logger().info(
            f'initialized at the plant deflections {np.degrees(self.model.actual).round(4).tolist()} '
            f'deg (t = {ns * 1e-9:g} s)'
        )
        if self.time_mode == 'lockstep':
            k, rem = divmod(ns, self.period_ns)
            if rem:
                self.get_logger().error(f'/sub/state stamp {ns} ns is not a multiple of the period')
                return
            self.k = k
            self.plant_k = max(self.plant_k, k)
            self._publish(self.model.actual, ns)
        # Only needed once: stop receiving the full state.
        self.destroy_subscription(self.sub_state)
        self.sub_state = None

    def _on_command(self, msg):
        self.rate_in.tick()
        u = np.array((msg.sternplane, msg.fairwater, msg.rudder), dtype=float)
        if self.model is None or not self.active:
            return
        trim = (msg.safe_sternplane, msg.safe_fairwater, msg.safe_rudder)
        if self.time_mode == 'realtime':
            self.command = u
            self.trim = trim
            self.watchdog.feed(time.monotonic())
            return
        ns = stamp_ns(msg.header.stamp)
        k, rem = divmod(ns, self.period_ns)
        if rem or k != self.k or self.lost.lost_at(k * self.period_s):
            if k != self.k - 1:  # k-1: a duplicate of the command already used
                self.unexpected += 1
            return
        self.command = u
        self.trim = trim
        self._advance(u)

    def _on_measurement(self, msg):
        """Lockstep: the plant has published period k (the tick of the periods without a controller)."""
        ns = stamp_ns(msg.header.stamp)
        k, rem = divmod(ns, self.period_ns)
        if not rem and k > self.plant_k:
            self.plant_k = k
            self._advance_lost()

    def _advance_lost(self):
        """Lockstep: step every period the plant has reached from which the controller is lost."""
        if self.model is None or self.k is None or not self.active:
            return
        while self.plant_k >= self.k and self.lost.lost_at(self.k * self.period_s):
            if self.duration_s > 0 and self.k * self.period_s > self.duration_s + 1e-9:
                return  # the run is over (its last deflection, t_n+1, is out)
            self._advance(self._safe_command(f'controller lost from t = {self.lost.lost_from_s:g} s'))

    def _safe_command(self, why):
        u, what = safe_command(self.safe_state, self.trim, self.model.actual)
        if self.safe != what:
            self.get_logger().error(
                f'{why}: surfaces to the safe state ({what}: {np.degrees(u).round(3).tolist()} deg)'
            )
        self.safe = what
        self.safe_steps += 1
        return np.array(u, dtype=float)

    def _advance(self, u):
        if self.injector.jams:
            t = self.k * self.period_s if self.time_mode == 'lockstep' else self.get_clock().now().nanoseconds * 1e-9
            for e in self.injector.apply_jams(t, self.model):
                self.get_logger().warning(f'fault injected: {e}')
        before = self.model.status.rejected_count
        d = self.model.step(u, self.period_s)
        if self.model.status.rejected_count != before:
            self.rejected_logged += 1
            self.get_logger().warning(
                f'non-finite command {u.tolist()} rad rejected (surface held); '
                f'{self.model.status.rejected_count} rejections so far',
                throttle_duration_sec=1.0,
            )
        if self.time_mode == 'lockstep':
            self.k += 1
            self._publish(d, self.k * self.period_ns)
        else:
            self._publish(d, None)

    def _publish(self, d, ns):
        m = self._msg  # reused: publish() serializes at once
        if ns is None:
            m.header.stamp = self.get_clock().now().to_msg()
        else:
            set_stamp(m.header.stamp, ns)
        m.header.frame_id = self.frame_id
        m.sternplane, m.fairwater, m.rudder = (float(v) for v in d)
        m.safe_sternplane = m.safe_fairwater = m.safe_rudder = math.nan  # not a command
        self.hs_act.publish(m)

    def on_idle(self):
        if self.model is None or self.k is None or not self.active:
            return
        if self.duration_s > 0 and self.k * self.period_s > self.duration_s + 1e-9:
            return  # the run is over: nothing more will come
        self.hs_act.resend_if_due()

    def _on_timer(self):
        if self.model is None or not self.active:
            return
        if self.watchdog.lost(time.monotonic()):
            age = self.watchdog.age_s(time.monotonic())
            self._advance(self._safe_command(f'no command for {age:.2f} s > command_timeout_s'))
            return
        self.safe = ''
        self._advance(self.command)

    def _diag(self):
        self.rate_in.roll()
        self.hs_act.rate.roll()
        if self.model is None:
            return (
                Diagnostics.OK if not self.active else Diagnostics.WARN,
                'waiting for the plant state (initial deflections)',
                {'actual_subscribers': self.hs_act.pub.get_subscription_count()},
            )
        st = self.model.status
        level, msg = Diagnostics.OK, 'ok'
        if st.faults:
            level, msg = Diagnostics.WARN, '; '.join(st.faults)
        if self.safe:
            why = (
                f'controller lost from t = {self.lost.lost_from_s:g} s'
                if not self.lost.present
                else f'no command for {self.rate_in.age_s():.1f} s'
            )
            level, msg = Diagnostics.ERROR, f'{why}: surfaces to the safe state ({self.safe})'
        elif self.rate_in.age_s() > 2.0:
            level, msg = Diagnostics.WARN, f'no command for {self.rate_in.age_s():.1f} s'
        a = self.model.actual
        vals = {
            'time_mode': self.time_mode,
            'command_rate_hz': self.rate_in.rate_hz,
            'actual_rate_hz': self.hs_act.rate.rate_hz,
            'sternplane_deg': math.degrees(a[0]),
            'fairwater_deg': math.degrees(a[1]),
            'rudder_deg': math.degrees(a[2]),
            'rejected_commands': st.rejected_count,
            'rate_limited': list(st.rate_limited),
            'travel_limited': list(st.travel_limited),
            'jammed': list(st.jammed),
            'unexpected_command_stamps': self.unexpected,
            'safe_state': self.safe or 'off',
            'safe_steps': self.safe_steps,
            'controller_lost_s': self.lost.lost_from_s,
            'step': self.k if self.k is not None else -1,
            'actual_subscribers': self.hs_act.pub.get_subscription_count(),
        }
        return level, msg, vals

    def spin(self):
        spin_node(
            self,
            lambda: (self.sub_cmd, self.sub_state, self.sub_meas),
            lockstep=self.time_mode == 'lockstep',
            on_idle=self.on_idle,
        )


def main(args=None):
    sys.exit(run_main(ActuatorNode, args))


if __name__ == '__main__':
    main()
