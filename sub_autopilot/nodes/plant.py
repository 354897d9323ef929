"""Plant node: the simulated vehicle (nonlinear or linear) as a ROS 2 node.

A thin adapter around :mod:`sub_sim.plant` and the step semantics of
:mod:`sub_autopilot.sil.lockstep` (``sense`` and ``integrate_period``): no dynamics here.

Topics (SI units, REP-103 / draft REP-156 frames ``map_ned`` and ``base_link_fsd``)
    sub  ``/sub/surfaces/actual``  SurfaceDeflections  (reliable, keep_last 100)
    pub  ``/sub/measurement``      Measurement (heading rad, depth m, speed m/s)
    pub  ``/sub/state``            VehicleState (full state; ``surfaces`` = deflection at the stamp)
    pub  ``/sub/odom``             nav_msgs/Odometry (pose in map_ned, twist in base_link_fsd)
    pub  ``/tf``                   map_ned -> base_link_fsd (only where tf2_msgs is installed)
    pub  ``/clock``                simulated time (lockstep mode only)
    pub  ``/diagnostics``

Time modes (parameter ``time_mode``)
    ``lockstep``: the plant owns simulated time.  It publishes ``y_0`` (and ``/sub/state``,
    whose deflection the actuator starts from) once the graph is matched, then integrates
    ``[t_k, t_{k+1}]`` each time the actual deflection stamped ``t_{k+1}`` arrives and publishes
    ``y_{k+1}`` and ``/clock``; ``t_k = k * period_s`` exactly.  It stops after ``duration_s``
    (0: runs until stopped).  While the chain is stalled for ``lockstep_resend_s`` of wall time
    and a subscriber has joined since the last send (a restarted controller or actuator), it
    sends its last measurement and state again (same stamp; live nodes ignore the copy); a
    merely slow peer causes no copy unless the stall lasts 5 times as long (a sample lost in
    discovery; :class:`~sub_autopilot.nodes.lockstep.Redelivery`).
    Fault breakpoints (``breakpoints_s``): at each the plant holds the clock before publishing
    that period (diagnostics ``held_s`` at once) until ``release_through_s`` reaches it; the
    runner kills or restarts a node meanwhile, so a fault lands at its exact simulated time.
    Nothing is re-sent while held.  A lost actuator (``actuator_lost_s``, set by the runner):
    from that simulated time the plant keeps the last deflections and steps on the controller's
    command of each period (``/sub/surfaces/command`` is the tick).
    ``realtime``: a wall timer of ``period_s`` integrates one period with the latest actual
    deflection held and publishes, stamped with the ROS clock.

Parameters: see ``config/params/plant.yaml`` (SI, unit in every name; speed in knots, the
schedule's variable).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sub_interfaces.msg import Measurement, SurfaceDeflections, VehicleState

from sub_sim.environment import Environment
from sub_sim.units import deg, ft_to_m, kt_to_mps, m_to_ft, mps_to_kt, wrap_angle

from .. import graph
from ..sil.batch import make_plant
from ..sil.lockstep import integrate_period, sense
from ..stamps import period_ns_of, set_stamp, stamp_ns
from ..watchdog import LossSchedule
from .lockstep import HandshakePublisher
from .config import PlantConfig
from .shell import Diagnostics, ManagedNode, RateMeter, run_main, spin_node

__all__ = ['PlantNode', 'main']


def _quaternion_zyx(roll, pitch, yaw):
    """(x, y, z, w) of the ZYX Euler angles (the body-to-NED rotation of REP-103)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


try:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs wheel: /tf is not published (docs/sil.md)
    TFMessage = TransformStamped = None


class PlantNode(ManagedNode):
    """See the module docstring."""

    CONFIG = PlantConfig

    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        # Structural: the spin loop is chosen from it before configure.
        self.time_mode = graph.check_time_mode(self.get_parameter('time_mode').value)
        self.sub_actual = self.sub_cmd = None
        self.diagnostics = Diagnostics(self, 'plant', self._diag)
        self.started = False
        self.finished = False

    # ------------------------------------------------------------- lifecycle
    def configure(self):
        """Read the parameters, build the vehicle at its trim, create the endpoints."""

        c = self.cfg
        self.time_mode = graph.check_time_mode(c.time_mode)
        kind = c.plant
        vortex = bool(c.vortex)
        self.speed_kt = float(c.speed_kt)
        heading0 = float(c.initial_heading_rad)
        depth0_m = float(c.initial_depth_m)
        self.period_s = float(c.period_s)
        self.period_ns = period_ns_of(self.period_s)
        self.substeps = int(c.substeps)
        self.duration_s = float(c.duration_s)
        cur_n = float(c.current_north_mps)
        cur_e = float(c.current_east_mps)
        drift = float(c.current_drift_period_s)
        noise_psi = float(c.noise_heading_rad)
        noise_z = float(c.noise_depth_m)
        seed = int(c.seed)
        self.frame_id = c.frame_id
        self.child_frame_id = c.child_frame_id
        self.odom_decimation = int(c.odom_decimation)
        self.resend_s = float(c.lockstep_resend_s)
        # Shaft-speed command profile (scenario speed_profile): YAML [[t_s, speed_kt], ...], "" none.
        self.speed_profile = self._parse_profile(c.speed_profile)
        self.breakpoints = self._parse_breakpoints(c.breakpoints_s)
        self.release_through_s = float(c.release_through_s)
        self.actuator_lost = LossSchedule(float(c.actuator_lost_s))
        self._held = None  # (k, deflection) of the period held at a breakpoint
        self._cmd_k = -1  # lockstep: the latest period the controller has answered
        self.held_s = -1.0
        for name, v, lo, hi in (
            ('substeps', self.substeps, 1, 1000),
            ('odom_decimation', self.odom_decimation, 1, 100000),
        ):
            if not lo <= v <= hi:
                raise ValueError(f'{name} must be in [{lo}, {hi}], got {v!r}')
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0.0):
            raise ValueError(f'duration_s must be finite and >= 0 s (0: no end), got {self.duration_s!r}')
        for name, v in (('initial_heading_rad', heading0), ('initial_depth_m', depth0_m)):
            if not math.isfinite(v):
                raise ValueError(f'{name} must be finite, got {v!r}')
        self.n_steps = int(round(self.duration_s / self.period_s)) if self.duration_s > 0 else None

        env = Environment(
            current_north_fps=m_to_ft(cur_n),
            current_east_fps=m_to_ft(cur_e),
            current_drift_period_s=drift if drift > 0 else None,
            noise_psi_rad=noise_psi,
            noise_z_ft=m_to_ft(noise_z),
            seed=seed,
        )
        if kind == 'nonlinear':
            from sub_sim.plant import NonlinearPlant

            self.plant = NonlinearPlant(environment=env, vortex=vortex)
        elif kind == 'linear':
            self.plant = make_plant('linear', self.speed_kt, env)
        else:
            raise ValueError(f"plant must be 'nonlinear' or 'linear', got {kind!r}")
        self.plant_kind = kind
        if self.speed_profile is not None and not hasattr(self.plant, 'set_speed_command'):
            raise ValueError(f'speed_profile needs the nonlinear plant, got plant={kind!r}')
        tr = self.plant.trim(self.speed_kt)  # ValueError outside 5..30 kt
        self.x = np.array(tr.x, dtype=float)
        self.x[8] = heading0
        self.x[9] = m_to_ft(depth0_m)
        self.delta = np.array(tr.delta, dtype=float)  # deflection at t_k (trim at k = 0)
        self.k = 0
        self.started = False
        self.finished = False
        self.fault = ''

        # The measurement is on the hand-shake chain; the state goes with it (a restarted
        # actuator starts from its deflection).
        self.hs_meas = HandshakePublisher(self, graph.MEASUREMENT, self.resend_s, watch=(graph.STATE.name,))
        self.own(self.hs_meas.pub)
        self.pub_state = self.own(self.create_publisher(VehicleState, graph.STATE.name, graph.STATE.writer.profile()))
        self.pub_odom = self.own(self.create_publisher(Odometry, graph.ODOM.name, graph.ODOM.writer.profile()))
        self.pub_tf = (
            self.own(self.create_publisher(TFMessage, graph.TF.name, graph.TF.writer.profile()))
            if TFMessage is not None
            else None
        )
        self.pub_clock = (
            self.own(self.create_publisher(Clock, graph.CLOCK.name, graph.CLOCK.writer.profile()))
            if self.time_mode == 'lockstep'
            else None
        )
        self.sub_actual = self.own(
            self.create_subscription(
                SurfaceDeflections, graph.ACTUAL.name, self._on_actual, graph.ACTUAL.reader.profile()
            )
        )
        if self.time_mode == 'lockstep':
            # The tick of the periods stepped without the actuator (the controller's command).
            self.sub_cmd = self.own(
                self.create_subscription(
                    SurfaceDeflections, graph.COMMAND.name, self._on_command, graph.COMMAND.reader.profile()
                )
            )
        self._latest_actual = None  # realtime: (3,) latest actual deflection
        self.rate_in = RateMeter()
        self.stale_actual = 0  # messages with an unexpected stamp (lockstep)
        self._mm, self._clk, self._st, self._od = Measurement(), Clock(), VehicleState(), Odometry()
        self.get_logger().info(
            f'{kind} plant at {self.speed_kt:g} kt, heading {deg(heading0):.2f} deg, depth '
            f'{depth0_m:.3f} m, {self.time_mode} mode, period {self.period_s:g} s x {self.substeps} '
            f'RK4 substeps, duration {self.duration_s:g} s'
        )

    def _parse_profile(self, text):
        """The speed profile as a Scenario (its piecewise-linear ``speed_command_kt``), or None."""
        import yaml
        from sub_autopilot.sil.scenarios import Scenario

        if not text or not str(text).strip():
            return None
        pts = yaml.safe_load(text)
        if not pts:
            return None
        try:
            prof = tuple((float(t), float(v)) for t, v in pts)
        except (TypeError, ValueError):
            raise ValueError(f'speed_profile must be a YAML list of [t_s, speed_kt] pairs, got {text!r}') from None
        for (t0, _), (t1, _) in zip(prof[:-1], prof[1:]):
            if not t1 > t0:
                raise ValueError(f'speed_profile times must increase, got {prof!r}')
        for _, v in prof:
            if not 5.0 <= v <= 30.0:
                raise ValueError(f'speed_profile speeds must be in [5, 30] kt, got {prof!r}')
        self.get_logger().info(f'shaft-speed command profile {prof} (t_s, kt)')
        return Scenario(
            name='speed_profile',
            duration_s=max(self.duration_s, prof[-1][0], 1.0),
            speed_kt=self.speed_kt,
            speed_profile=prof,
        )

    def _parse_breakpoints(self, text):
        """The breakpoint times as sorted period indices (a time between periods: the next period)."""
        import yaml

        if not text or not str(text).strip():
            return []
        pts = yaml.safe_load(text)
        try:
            times = [float(t) for t in (pts or [])]
        except (TypeError, ValueError):
            raise ValueError(f'breakpoints_s must be a YAML list of simulated times, s, got {text!r}') from None
        if not all(math.isfinite(t) and t > 0.0 for t in times):
            raise ValueError(f'breakpoints_s must be finite and > 0 s, got {times!r}')
        return sorted({int(math.ceil(t / self.period_s - 1e-9)) for t in times})

    def activate(self):
        """Start simulated time: lockstep publishes ``y_0`` at once (or, resumed, the last
        measurement again); realtime starts the wall timer."""
        if self.time_mode == 'realtime':
            self.start_timer(self.period_s, self._on_timer)
        elif not self.started:
            self.started = True
            self.get_logger().info('activated: lockstep run starts at t = 0')
            self._publish_all(0)
        elif self.hs_meas.last is not None and not self.finished:
            self.hs_meas.pub.publish(self.hs_meas.last)  # copies are dropped by stamp
            self.pub_state.publish(self._st)

    def cleanup(self):
        self.sub_actual = self.sub_cmd = None
        self.started = self.finished = False

    def apply_runtime(self, name, value):
        """Effective at once: the re-send stall, the release of breakpoints, the lost actuator."""
        if name == 'lockstep_resend_s':
            self.hs_meas.redelivery.stall_s = float(value)
        elif name == 'release_through_s':
            self.release_through_s = float(value)
        elif name == 'actuator_lost_s':
            self.actuator_lost = LossSchedule(float(value))
        self.get_logger().info(f'parameter {name} = {value!r}: in effect')
        if self._held is not None and self._held[0] * self.period_s <= self.release_through_s + 1e-9:
            k, d = self._held
            self._held, self.held_s = None, -1.0
            self.get_logger().info(f'breakpoint t = {k * self.period_s:g} s released')
            self._advance(d)
        else:
            self._step_without_actuator()

    # ------------------------------------------------------------- lockstep
    def _on_actual(self, msg):
        self.rate_in.tick()
        d = np.array((msg.sternplane, msg.fairwater, msg.rudder), dtype=float)
        if self.time_mode == 'realtime':
            if np.all(np.isfinite(d)):
                self._latest_actual = d
            return
        if not (self.active and self.started) or self.finished:
            return
        ns = stamp_ns(msg.header.stamp)
        k_msg, rem = divmod(ns, self.period_ns)
        if rem or k_msg != self.k + 1:
            if k_msg != self.k:  # k: the actuator's initial deflection, expected
                self.stale_actual += 1
            return
        if not np.all(np.isfinite(d)):
            # The actuator never passes a non-finite deflection; refuse to integrate one.
            self.fault = f'non-finite actual deflection at step {k_msg}: {d.tolist()} rad'
            self.get_logger().error(self.fault)
            return
        if self.actuator_lost.lost_at(self.k * self.period_s):
            return  # the actuator is lost for this period: the deflections stay
        self._advance(d)

    def _on_command(self, msg):
        """Lockstep: the controller's command of period k (the tick while the actuator is lost)."""
        ns = stamp_ns(msg.header.stamp)
        k, rem = divmod(ns, self.period_ns)
        if not rem and k > self._cmd_k:
            self._cmd_k = k
            self._step_without_actuator()

    def _step_without_actuator(self):
        """Lockstep: advance with the deflections held while the actuator is lost and the controller
        has answered the present period."""
        if not (self.active and self.started) or self.finished or self._held is not None:
            return
        if self.actuator_lost.lost_at(self.k * self.period_s) and self._cmd_k >= self.k:
            self._advance(self.delta.copy())

    def _advance(self, d):
        """Integrate [t_k, t_k+1] towards the deflection ``d`` and publish period k+1, unless a
        breakpoint holds period k+1 (then it waits for the release)."""
        if self._held is not None:
            return  # a copy while held: the held period goes on at the release
        k_next = self.k + 1
        if k_next in self.breakpoints and k_next * self.period_s > self.release_through_s + 1e-9:
            self._held = (k_next, d)
            self.held_s = k_next * self.period_s
            self.get_logger().info(f'breakpoint: holding the clock before t = {self.held_s:g} s')
            self.diagnostics.publish()  # the runner acts on it
            return
        t = self.k * self.period_s
        self.x = integrate_period(self.plant, t, self.x, self.delta, d, self.period_s, self.substeps)
        self.delta = d
        self.k = k_next
        self._publish_all(self.k)
        self._step_without_actuator()

    def _publish_all(self, k):
        ns = k * self.period_ns
        t = k * self.period_s
        if self.speed_profile is not None:
            # The shaft-speed command at t_k, before sensing (as the batch runner).
            self.x = self.plant.set_speed_command(self.x, self.speed_profile.speed_command_kt(t))
        m = sense(self.plant, self.x, t)
        mm = self._mm  # messages are reused: publish() serializes at once
        if self.time_mode == 'lockstep':
            set_stamp(mm.header.stamp, ns)
        else:
            mm.header.stamp = self.get_clock().now().to_msg()
        stamp = mm.header.stamp
        mm.header.frame_id = self.frame_id
        mm.heading = float(wrap_angle(m.heading_rad))
        mm.depth = ft_to_m(float(m.depth_ft))
        mm.speed = kt_to_mps(float(m.speed_kt))
        companions = []
        if self.pub_clock is not None:
            c = self._clk
            c.clock = stamp
            companions.append((self.pub_clock, c))
        x = self.x
        s = self._st
        s.header.stamp = stamp
        s.header.frame_id = self.frame_id
        s.u, s.v, s.w = ft_to_m(float(x[0])), ft_to_m(float(x[1])), ft_to_m(float(x[2]))
        s.p, s.q, s.r = float(x[3]), float(x[4]), float(x[5])
        s.roll, s.pitch = float(x[6]), float(x[7])
        s.heading = float(wrap_angle(float(x[8])))
        s.heading_unwrapped = float(x[8])
        s.depth = ft_to_m(float(x[9]))
        s.north, s.east = ft_to_m(float(x[10])), ft_to_m(float(x[11]))
        s.surfaces.header.stamp = stamp
        s.surfaces.header.frame_id = self.child_frame_id
        s.surfaces.sternplane, s.surfaces.fairwater, s.surfaces.rudder = (float(v) for v in self.delta)
        self.hs_meas.publish(mm, *companions, (self.pub_state, s))
        if k % self.odom_decimation == 0:
            o = self._od
            o.header.stamp = stamp
            o.header.frame_id = self.frame_id
            o.child_frame_id = self.child_frame_id
            o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = s.north, s.east, s.depth
            qx, qy, qz, qw = _quaternion_zyx(s.roll, s.pitch, float(x[8]))
            ori = o.pose.pose.orientation
            ori.x, ori.y, ori.z, ori.w = qx, qy, qz, qw
            o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z = s.u, s.v, s.w
            o.twist.twist.angular.x, o.twist.twist.angular.y, o.twist.twist.angular.z = s.p, s.q, s.r
            self.pub_odom.publish(o)
            if self.pub_tf is not None:
                tfs = TransformStamped()
                tfs.header = o.header
                tfs.child_frame_id = self.child_frame_id
                tfs.transform.translation.x = s.north
                tfs.transform.translation.y = s.east
                tfs.transform.translation.z = s.depth
                tfs.transform.rotation = o.pose.pose.orientation
                self.pub_tf.publish(TFMessage(transforms=[tfs]))
        if self.n_steps is not None and k >= self.n_steps:
            self.finished = True
            self.get_logger().info(f'run complete at t = {t:g} s ({k} periods)')

    def on_idle(self):
        """Fast-loop hook: re-send the last measurement while stalled."""
        if not (self.active and self.started):
            return
        if not self.finished and self._held is None and self.hs_meas.resend_if_due():
            self.pub_state.publish(self._st)  # a restarted actuator starts from it

    # ------------------------------------------------------------- realtime
    def _on_timer(self):
        if self.finished or not self.active:
            return
        if self.k == 0 and not self.started:
            self.started = True
            self._publish_all(0)
            return
        d = self.delta if self._latest_actual is None else self._latest_actual
        t = self.k * self.period_s
        self.x = integrate_period(self.plant, t, self.x, self.delta, d, self.period_s, self.substeps)
        self.delta = np.array(d, dtype=float)
        self.k += 1
        self._publish_all(self.k)

    # ------------------------------------------------------------- diagnostics
    def _diag(self):
        self.rate_in.roll()
        self.hs_meas.rate.roll()
        t = self.k * self.period_s
        level = Diagnostics.OK
        msg = (
            'complete'
            if self.finished
            else 'running'
            if self.active and self.started
            else 'active'
            if self.active
            else 'inactive'
        )
        if self.fault:
            level, msg = Diagnostics.ERROR, self.fault
        elif self._held is not None:
            msg = f'held at the breakpoint t = {self.held_s:g} s'
        elif self.started and not self.finished and self.rate_in.age_s() > 2.0:
            level, msg = Diagnostics.WARN, f'no actual deflection for {self.rate_in.age_s():.1f} s (chain stalled)'
        vals = {
            'time_mode': self.time_mode,
            'plant': self.plant_kind,
            'sim_time_s': t,
            'step': self.k,
            'measurement_rate_hz': self.hs_meas.rate.rate_hz,
            'actual_rate_hz': self.rate_in.rate_hz,
            'unexpected_actual_stamps': self.stale_actual,
            'held_s': self.held_s,
            'actuator_lost_s': self.actuator_lost.lost_from_s,
            'stalled_resends': self.hs_meas.resends,
            # Matched readers of the hand-shake writers (the runner activates the plant
            # once every reader of the graph is matched).
            'measurement_subscribers': self.hs_meas.pub.get_subscription_count(),
            'state_subscribers': self.pub_state.get_subscription_count(),
            'clock_subscribers': self.pub_clock.get_subscription_count() if self.pub_clock else 0,
            'speed_kt': mps_to_kt(ft_to_m(float(self.x[0]))),
            'depth_m': ft_to_m(float(self.x[9])),
            'heading_deg': float(deg(wrap_angle(float(self.x[8])))),
        }
        return level, msg, vals

    def spin(self):
        spin_node(
            self, lambda: (self.sub_actual, self.sub_cmd), lockstep=self.time_mode == 'lockstep', on_idle=self.on_idle
        )


def main(args=None):
    sys.exit(run_main(PlantNode, args))


if __name__ == '__main__':
    main()
