"""ROS glue shared by the SIL graph's nodes (plant, controller, actuator): QoS, stamps, spin loop.

No control or plant logic lives here: the nodes are thin adapters around the cores
(:mod:`sub_sim.plant`, :mod:`sub_autopilot.autopilot`, :mod:`sub_autopilot.actuator`),
and this module holds what the three adapters have in common.

* QoS profiles of docs/ARCHITECTURE.md (one place, so every endpoint matches).
* Stamps as integer nanoseconds: lockstep times are ``k * period_ns`` exactly, and
  :func:`stamp_time_s` turns a stamp back into the ``k * Ts`` float the batch runner uses.
* :func:`spin_node`: the process's main loop.  In ``realtime`` mode a plain
  :class:`~rclpy.executors.SingleThreadedExecutor`.  In ``lockstep`` mode the
  subscriptions on the handshake chain are waited on and taken directly with an rcl wait set
  (the executor's per-callback overhead, about 0.4 ms in rclpy, would otherwise be larger
  than the DDS hop itself and cap the graph near 45x real time); everything else (parameter
  services, timers, the ``/clock`` time source, diagnostics) is serviced by the executor
  every ``service_period_s`` of wall time.  Both paths call the same callbacks, so a
  message is handled once whichever path takes it.
* :class:`Diagnostics`: a ``/diagnostics`` publisher with one status per node.
"""
from __future__ import annotations

import math
import os
import sys
import time
from typing import Callable, Optional, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['TIME_MODES', 'WRITER_DEPTH', 'qos_stream', 'qos_stream_writer', 'qos_order', 'qos_order_reader', 'qos_status', 'qos_clock',
           'stamp_ns', 'set_stamp', 'stamp_time_s', 'period_ns_of', 'spin_node', 'Diagnostics',
           'RateMeter', 'Redelivery', 'check_time_mode']

#: Time modes of the graph (parameter ``time_mode`` of every node).
TIME_MODES = ('lockstep', 'realtime')


def check_time_mode(value: str) -> str:
    """The validated ``time_mode`` parameter (ValueError naming the allowed values)."""
    if value not in TIME_MODES:
        raise ValueError(f'time_mode must be one of {TIME_MODES}, got {value!r}')
    return value


# --------------------------------------------------------------------------- QoS
def qos_stream(depth: int = 100) -> QoSProfile:
    """Measurement, state, commands, actual deflections: reliable, volatile, keep_last 100."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


#: History of the graph's publishers of per-period topics.  The recorder may fall behind the
#: lockstep chain (it writes every message of every topic): with the contract's keep_last 100 on
#: the writer, a recorder 100 periods (0.2 s at 50x real time) behind lost samples (measured: 49
#: measurements of a 300 s run on the loaded 2-core machine).  Readers keep depth 100.
WRITER_DEPTH = 10000


def qos_stream_writer() -> QoSProfile:
    """Publishers of measurement, state, commands, actual deflections, status, odometry:
    reliable, volatile, keep_last :data:`WRITER_DEPTH` (lossless recording, see above)."""
    return qos_stream(WRITER_DEPTH)


def qos_order() -> QoSProfile:
    """Order publishers: reliable, transient_local, depth 1 (a late subscriber gets the current order)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_order_reader() -> QoSProfile:
    """Order subscriptions: reliable, transient_local, depth 10 (orders sent in quick succession are
    all kept until taken; compatible with the depth-1 publishers)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_status() -> QoSProfile:
    """Controller status, odometry, diagnostics: reliable, volatile, keep_last 10."""
    return qos_stream(10)


def qos_clock() -> QoSProfile:
    """/clock publisher: reliable, keep_last :data:`WRITER_DEPTH` (matches rclpy's best-effort
    time source too).  A shallow writer history loses /clock samples in the bag whenever the
    recorder falls behind the lockstep chain (measured with depth 1: 65 of 601 lost under load)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=WRITER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


# --------------------------------------------------------------------------- stamps
def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int) -> None:
    """Write integer nanoseconds ``ns`` (>= 0) into a ``builtin_interfaces/Time``."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def period_ns_of(period_s: float) -> int:
    """The period in integer nanoseconds (ValueError unless finite, > 0 and a whole number of ns)."""
    p = float(period_s)
    if not (math.isfinite(p) and 0.0 < p <= 10.0):
        raise ValueError(f'period_s must be in (0, 10] s, got {period_s!r}')
    ns = int(round(p * 1e9))
    if abs(ns * 1e-9 - p) > 1e-12:
        raise ValueError(f'period_s must be a whole number of nanoseconds, got {period_s!r}')
    return ns


def stamp_time_s(ns: int, period_ns: int, period_s: float) -> float:
    """Seconds of a stamp: ``k * period_s`` when the stamp is the k-th period exactly (as the
    batch runner computes ``t_k``), else ``ns * 1e-9``."""
    k, rem = divmod(int(ns), int(period_ns))
    return k * period_s if rem == 0 else ns * 1e-9


# --------------------------------------------------------------------------- spinning
def spin_node(node, fast_subscriptions: Sequence = (), lockstep: bool = False,
              service_period_s: float = 0.02, on_idle: Optional[Callable[[], None]] = None) -> None:
    """Spin ``node`` until shutdown (SIGINT/SIGTERM or ``rclpy.shutdown``); see the module docstring.

    Parameters
    ----------
    node : rclpy.node.Node
    fast_subscriptions : sequence of Subscription, or a callable returning one
        The handshake-chain subscriptions (at most 8; None entries are skipped), taken directly in lockstep mode, in this order of
        priority (earlier ones are drained first on each wake-up).
    lockstep : bool
        Use the fast loop (else a plain executor spin).
    service_period_s : float
        Wall time between two executor passes in the fast loop, s.
    on_idle : callable or None
        Called after each fast-loop wake-up (e.g. to flush a deferred publication).
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        if not lockstep or not fast_subscriptions:
            executor.spin()
            return
        get_subs = fast_subscriptions if callable(fast_subscriptions) else (lambda: fast_subscriptions)
        ctx = node.context
        ws = _rclpy.WaitSet(8, 0, 0, 0, 0, 0, ctx.handle)
        timeout_ns = int(min(service_period_s, 0.05) * 1e9)
        next_service = time.monotonic()
        while ctx.ok():
            subs = [s for s in get_subs() if s is not None]
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.wait(timeout_ns)
            # Drain in priority order: after each message start again from the first
            # subscription (a callback may also destroy a subscription: re-read the list).
            progressed = True
            while progressed:
                progressed = False
                for s in subs:
                    r = s.handle.take_message(s.msg_type, s.raw)
                    if r is not None:
                        s.callback(r[0])
                        progressed = True
                        break
                if progressed:
                    subs = [s for s in get_subs() if s is not None]
            if on_idle is not None:
                on_idle()
            now = time.monotonic()
            if now >= next_service:
                # One executor pass (it rebuilds its whole wait set on each call, ~0.5 ms):
                # timers, parameter services, the /clock time source (keep_last: only the
                # latest clock matters).
                executor.spin_once(timeout_sec=0.0)
                next_service = time.monotonic() + service_period_s
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=1.0)


def run_main(make_node: Callable[[], object], args=None) -> int:
    """``main()`` of a node executable: init, build the node, spin, shut down cleanly.

    ``make_node()`` returns the node; it must have ``spin()`` (its own spin loop).
    A ValueError while building the node (bad parameter) is printed and exits 2; an
    exception while running propagates (traceback, exit 1).  With ``SUB_NODE_PROFILE_DIR``
    set, the spin loop runs under cProfile and ``<dir>/<node>.prof`` is written at exit.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except ValueError as exc:           # a bad parameter: say which, no traceback
            print(f'error: {exc}', file=sys.stderr)
            return 2
        prof_dir = os.environ.get('SUB_NODE_PROFILE_DIR')
        if prof_dir:                         # developer aid: cProfile of the spin loop
            import cProfile
            prof = cProfile.Profile()
            try:
                prof.runcall(node.spin)
            finally:
                prof.dump_stats(os.path.join(prof_dir, f'{node.get_name()}.prof'))
        else:
            node.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001  (shutdown races)
                pass
        if rclpy.ok():
            rclpy.shutdown()
    return code


# --------------------------------------------------------------------------- diagnostics
class Redelivery:
    """When a stalled lockstep node sends its last message again.

    The handshake topics are reliable, so live peers lose nothing; a message needs sending
    again only when a subscriber appeared that cannot have received it: a restarted node,
    seen as a subscription endpoint GID that was not there before.  A peer that is merely
    slow (a loaded machine) therefore never causes a duplicate in the bag, which keeps
    lockstep bags identical run to run.

    Parameters
    ----------
    node : rclpy.node.Node
    topics : sequence of str
        Topics whose subscribers the last message went to.
    stall_s : float
        Wall seconds without a send before new subscribers are looked for.
    check_every_s : float
        Smallest wall interval between two graph queries.
    """

    def __init__(self, node, topics: Sequence[str], stall_s: float, check_every_s: float = 0.2):
        self.node = node
        self.topics = tuple(topics)
        self.stall_s = float(stall_s)
        self.check_every_s = float(check_every_s)
        self.count = 0
        self._known = None
        self._t_send = time.monotonic()
        self._t_known = -math.inf
        self._t_check = -math.inf

    def _gids(self) -> set:
        return {(topic, bytes(info.endpoint_gid)) for topic in self.topics
                for info in self.node.get_subscriptions_info_by_topic(topic)}

    def sent(self) -> None:
        """Call after every publish of the message that may need sending again."""
        now = time.monotonic()
        self._t_send = now
        if now - self._t_known > 0.5:       # refresh the receivers at most twice a second
            self._known = self._gids()
            self._t_known = now

    def due(self) -> bool:
        """True when the node is stalled and a subscriber joined after the last send."""
        now = time.monotonic()
        if now - self._t_send <= self.stall_s or now - self._t_check < self.check_every_s:
            return False
        self._t_check = now
        gids = self._gids()
        fresh = self._known is not None and bool(gids - self._known)
        self._known, self._t_known = gids, now
        if fresh:
            self.count += 1
            self._t_send = now
        return fresh


class RateMeter:
    """Messages per second of wall time over the last window (for diagnostics)."""

    def __init__(self):
        self.count = 0
        self._window_count = 0
        self._window_start = time.monotonic()
        self.rate_hz = 0.0
        self.last_wall = None

    def tick(self) -> None:
        self.count += 1
        self._window_count += 1
        self.last_wall = time.monotonic()

    def roll(self) -> float:
        now = time.monotonic()
        dt = now - self._window_start
        if dt > 0:
            self.rate_hz = self._window_count / dt
        self._window_count = 0
        self._window_start = now
        return self.rate_hz

    def age_s(self) -> float:
        """Wall seconds since the last message (inf if none)."""
        return math.inf if self.last_wall is None else time.monotonic() - self.last_wall


class Diagnostics:
    """One ``diagnostic_msgs/DiagnosticStatus`` per node on ``/diagnostics``, every ``period_s`` wall s.

    ``fill()`` returns ``(level, message, {key: value})``; level 0 OK, 1 WARN, 2 ERROR, 3 STALE.
    The timer is a wall-clock timer (diagnostics describe the process, not the simulation).
    """

    OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                              DiagnosticStatus.STALE)

    def __init__(self, node, name: str, fill: Callable[[], tuple], period_s: float = 1.0):
        from rclpy.clock import Clock, ClockType
        self._node = node
        self._name = name
        self._fill = fill
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', qos_status())
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(period_s, self.publish, clock=self._wall)

    def publish(self) -> None:
        level, message, values = self._fill()
        st = DiagnosticStatus()
        st.level = level if isinstance(level, bytes) else bytes([int(level)])
        st.name = f'{self._node.get_name()}: {self._name}'
        st.message = str(message)
        st.hardware_id = 'sil'
        st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status = [st]
        self._pub.publish(arr)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f'{v:.6g}'
    if isinstance(v, (list, tuple)):
        return ', '.join(_fmt(x) for x in v)
    return str(v)
