"""The shell every node of the graph shares: the spin loop, ``main()``, diagnostics.

No control or plant logic lives here: the nodes are thin adapters around the cores
(:mod:`sub_sim.plant`, :mod:`sub_autopilot.autopilot`, :mod:`sub_autopilot.actuator`).
The topics and QoS are in :mod:`sub_autopilot.graph`, the stamps in
:mod:`sub_autopilot.stamps`, the lockstep hand-shake in :mod:`sub_autopilot.nodes.lockstep`.

* :func:`spin_node`: the process's main loop.  In ``realtime`` mode a plain
  :class:`~rclpy.executors.SingleThreadedExecutor`.  In ``lockstep`` mode the
  subscriptions on the handshake chain are waited on and taken directly with an rcl wait set
  (the executor's per-callback overhead, about 0.4 ms in rclpy, would otherwise be larger
  than the DDS hop itself and cap the graph near 45x real time); everything else (parameter
  services, timers, the ``/clock`` time source, diagnostics) is serviced by the executor
  every ``service_period_s`` of wall time.  Both paths call the same callbacks, so a
  message is handled once whichever path takes it.
* :func:`run_main`: ``main()`` of a node executable.
* :class:`Diagnostics`: a ``/diagnostics`` publisher with one status per node;
  :class:`RateMeter`: wall-clock message rates for it.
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

from .. import graph

__all__ = ['spin_node', 'run_main', 'Diagnostics', 'RateMeter']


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
        self._pub = node.create_publisher(DiagnosticArray, graph.DIAGNOSTICS.name, graph.DIAGNOSTICS.writer.profile())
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
