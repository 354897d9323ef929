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
* :class:`ManagedNode`: the managed (lifecycle) node the four nodes derive from.
* :class:`Diagnostics`: a ``/diagnostics`` publisher with one status per node;
  :class:`RateMeter`: wall-clock message rates for it.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from typing import Callable, Optional, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import TransitionCallbackReturn
from rcl_interfaces.msg import ParameterDescriptor

from .. import graph
from .end_guard import EndGuard

__all__ = ['spin_node', 'run_main', 'ManagedNode', 'Diagnostics', 'RateMeter']


# --------------------------------------------------------------------------- spinning
def spin_node(
    node,
    fast_subscriptions: Sequence = (),
    lockstep: bool = False,
    service_period_s: float = 0.02,
    on_idle: Optional[Callable[[], None]] = None,
) -> None:
    """Spin ``node`` until it is finalized or the context ends (SIGINT/SIGTERM, ``rclpy.shutdown``).

    Parameters
    ----------
    node : ManagedNode
    fast_subscriptions : sequence of Subscription, or a callable returning one
        The subscriptions taken directly in the fast loop (None entries are skipped; the
        list may grow, e.g. the recorder's on discovery), in this order of priority
        (earlier ones are drained first on each wake-up): the handshake chain's, or
        every recorded topic's.
    lockstep : bool
        Use the fast loop (else a plain executor spin).
    service_period_s : float
        Wall time between two executor passes in the fast loop, s.
    on_idle : callable or None
        Called after each fast-loop wake-up (e.g. to re-send a message while stalled).

    A signal shuts the context down from rclpy's handler, possibly between the loop's check
    and its next rcl call: an error raised once the context is no longer valid ends the loop
    quietly (the same path for SIGINT and SIGTERM, also when SIGINT was ignored at start).
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    ctx = node.context
    try:
        if not lockstep:
            while ctx.ok() and not node.finalized:
                executor.spin_once(timeout_sec=0.1)
            return
        get_subs = fast_subscriptions if callable(fast_subscriptions) else (lambda: fast_subscriptions)
        capacity = 8
        ws = _rclpy.WaitSet(capacity, 0, 0, 0, 0, 0, ctx.handle)
        timeout_ns = int(min(service_period_s, 0.05) * 1e9)
        next_service = time.monotonic()
        while ctx.ok() and not node.finalized:
            subs = [s for s in get_subs() if s is not None]
            if len(subs) > capacity:
                capacity = max(2 * capacity, len(subs))
                ws = _rclpy.WaitSet(capacity, 0, 0, 0, 0, 0, ctx.handle)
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
                        # (msg, MessageInfo) to a callback that takes both, as the executor does.
                        s.callback(*r) if s._callback_type is s.CallbackType.WithMessageInfo else s.callback(r[0])
                        progressed = True
                        break
                if progressed:
                    subs = [s for s in get_subs() if s is not None]
            if on_idle is not None:
                on_idle()
            now = time.monotonic()
            if now >= next_service:
                # One executor pass (it rebuilds its whole wait set on each call, ~0.5 ms):
                # timers, parameter and lifecycle services, the /clock time source.
                executor.spin_once(timeout_sec=0.0)
                next_service = time.monotonic() + service_period_s
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if ctx.ok():
            raise  # a real error, not the end of the context
    finally:
        try:
            executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001  (context already gone)
            pass


def run_main(node_class: Callable[[], 'ManagedNode'], args=None) -> int:
    """``main()`` of a node executable: init, build the node, spin, end cleanly; the exit code.

    * 0: finalized (the ``shutdown`` transition), or ended by SIGINT or SIGTERM; the node is
      deactivated and cleaned up first (the recorder closes its bag).
    * 2: a bad parameter at start, or with ``autostart`` a failed ``configure``: one line on
      stderr, no traceback.  A parameter file rcl cannot parse (missing, invalid YAML) is left
      out of ``rclpy.init`` (:func:`~sub_autopilot.nodes.config.split_params_files`) and makes
      ``configure`` fail with its reason; anything else rcl refuses is one line and exit 2.
    * the code of a ``SystemExit`` raised while running (the recorder's write error: 3).
    * 1: the clean stop outlasted ``end_guard.END_TIMEOUT_S`` (20 s) after SIGINT, SIGTERM or the end of
      the spin loop; the Python stacks of every thread are in the log first
      (:mod:`~sub_autopilot.nodes.end_guard`: no node outlives a killed runner).

    With ``SUB_NODE_PROFILE_DIR`` set, the spin loop runs under cProfile and
    ``<dir>/<node>.prof`` is written at exit.
    """
    from .config import split_params_files

    cfg = getattr(node_class, 'CONFIG', None)
    argv, file_errors = split_params_files(sys.argv if args is None else args, cfg.NODE if cfg else '')
    guard = EndGuard().install() if threading.current_thread() is threading.main_thread() else None
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # noqa: BLE001  (rcl refused its arguments: one line, no traceback)
        print(f'error: {" ".join(str(exc).split())}', file=sys.stderr, flush=True)
        return 2
    if guard is not None:
        guard.ros_started()
    ManagedNode.startup_errors = file_errors  # configure fails with them (the node still starts)
    node = None
    code = 0
    try:
        try:
            node = node_class()
        except ValueError as exc:  # a bad or unknown parameter: say which, no traceback
            print(f'error: {exc}', file=sys.stderr, flush=True)
            return 2
        if node.autostart and not node.start_by_itself():
            print(f'error: {node.get_name()}: {node.last_error}', file=sys.stderr, flush=True)
            return 2
        prof_dir = os.environ.get('SUB_NODE_PROFILE_DIR')
        if prof_dir:  # developer aid: cProfile of the spin loop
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
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        if guard is not None:
            guard.arm()  # the clean stop below, and the interpreter's exit, are bounded
        if node is not None:
            node.end()
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001  (the context may be gone)
                pass
        if rclpy.ok():
            rclpy.shutdown()
    return code


# --------------------------------------------------------------------------- managed node
class ManagedNode(LifecycleNode):
    """Base of the graph's nodes: a ROS 2 managed (lifecycle) node around four hooks.

    Subclasses implement ``configure()`` (read the parameters, build the core, create the
    publishers, timers and subscriptions; raise ``ValueError`` with the reason on a bad
    value or file), ``activate()`` (start stepping and publishing), ``deactivate()`` (stop)
    and ``cleanup()`` (release what ``configure()`` built).  The transitions follow the
    managed-node design (design.ros2.org/articles/node_lifecycle.html):

    ============  ===============================  ====================================
    transition    from -> to                       here
    ============  ===============================  ====================================
    configure     unconfigured -> inactive         ``configure()``; a ValueError fails the
                                                   transition (the node stays unconfigured,
                                                   the reason is logged and kept in
                                                   :attr:`last_error` and the diagnostics)
    activate      inactive -> active               ``activate()``
    deactivate    active -> inactive               ``deactivate()``
    cleanup       inactive -> unconfigured         ``cleanup()``
    shutdown      any -> finalized                 deactivate and cleanup as needed; the
                                                   executable then exits 0
    ============  ===============================  ====================================

    An error raised inside a transition callback lands in ``on_error``, which cleans up and
    returns the node to unconfigured.
    """

    #: The node's config dataclass (sub_autopilot.nodes.config): its parameters, declared once.
    CONFIG = None
    #: Reasons of parameter files left out at start (:func:`run_main`); ``configure`` fails with them.
    startup_errors: list = []

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self._declare_errors = []
        self.cfg = None  # the CONFIG instance read at configure
        if self.CONFIG is not None:
            self._declare_config()
        #: True between activate and deactivate (stepping and publishing).
        self.active = False
        #: True once configured (the core exists).
        self.configured = False
        #: True once finalized (the spin loop ends).
        self.finalized = False
        #: The reason of the last failed transition ('' if none).
        self.last_error = ''
        #: The wall timer of realtime stepping (started by activate(), stopped by deactivate).
        self.timer = None
        self._owned: list = []
        self.autostart = bool(
            self.declare_parameter(
                'autostart',
                False,
                ParameterDescriptor(
                    description='configure and activate at start, without a lifecycle manager '
                    '(a failed configure then exits 2)',
                    read_only=True,
                ),
            ).value
        )

    # -- hooks (subclasses)
    def configure(self) -> None:
        raise NotImplementedError

    def spin(self) -> None:
        spin_node(self)

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        pass

    def cleanup(self) -> None:
        pass

    # -- transitions
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            if self.CONFIG is not None:
                self.cfg = self._read_config()
            self.configure()
        except (ValueError, OSError, LookupError) as exc:  # a bad parameter or file: say which
            self.last_error = f'configure failed: {exc}'
            self.get_logger().error(self.last_error)
            self._safe_cleanup()
            return TransitionCallbackReturn.FAILURE
        self.configured = True
        self.last_error = ''
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active = True
        self.activate()
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.stop_timer()
        self.deactivate()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._safe_cleanup()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        if self.active:
            self.active = False
            self.stop_timer()
            self.deactivate()
        self._safe_cleanup()
        self.finalized = True
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        self.get_logger().error(f'error in a transition from {state.label}: cleaning up')
        self.active = False
        self._safe_cleanup()
        return TransitionCallbackReturn.SUCCESS

    def _safe_cleanup(self) -> None:
        try:
            self.stop_timer()
            self.cleanup()
        except Exception as exc:  # noqa: BLE001  (release what can be released, say what failed)
            self.get_logger().error(f'cleanup: {type(exc).__name__}: {exc}')
        finally:
            for e in reversed(self._owned):
                try:
                    self._destroy(e)
                except Exception:  # noqa: BLE001  (the context may be gone at exit)
                    pass
            self._owned = []
            self.configured = False

    def start_by_itself(self) -> bool:
        """``autostart``: configure, then activate; False (reason in :attr:`last_error`) if either fails."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            self.last_error = self.last_error or 'configure failed'
            return False
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            self.last_error = self.last_error or 'activate failed'
            return False
        return True

    def end(self) -> None:
        """At process exit (a signal, or finalized): deactivate and clean up what is left."""
        if self.finalized:
            return
        try:
            if self.active:
                self.active = False
                self.stop_timer()
                self.deactivate()
        finally:
            self._safe_cleanup()
            self.finalized = True

    def start_timer(self, period_s: float, callback) -> None:
        """Start the stepping timer (ROS clock: simulated time under use_sim_time)."""
        self.stop_timer()
        self.timer = self.create_timer(period_s, callback)

    def stop_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None

    # -- entities built by configure() and released by cleanup
    def own(self, entity):
        """Register a publisher, subscription or timer made in ``configure()``; returns it."""
        self._owned.append(entity)
        return entity

    def _destroy(self, e) -> None:
        from rclpy.publisher import Publisher
        from rclpy.subscription import Subscription
        from rclpy.timer import Timer

        if isinstance(e, Publisher):
            self.destroy_publisher(e)
        elif isinstance(e, Subscription):
            self.destroy_subscription(e)
        elif isinstance(e, Timer):
            self.destroy_timer(e)

    # -- parameters, from the config dataclass
    def _declare_config(self) -> None:
        """Declare every field of :attr:`CONFIG` with its descriptor; a value from a parameter
        file or the command line that does not fit is kept as an error (``configure`` fails
        with it) and the default declared instead."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, SetParametersResult
        from rclpy.exceptions import ParameterException

        self._SetParametersResult = SetParametersResult
        for name, (default, spec) in self.CONFIG.specs().items():
            # dynamic_typing: the type is checked by CONFIG.check (with a reason that names the
            # parameter and both types) instead of rclpy's "Wrong parameter type".
            desc = ParameterDescriptor(description=spec.description, read_only=not spec.runtime, dynamic_typing=True)
            if spec.choices:
                desc.additional_constraints = f'one of {list(spec.choices)}'
            if (
                spec.lo is not None
                and isinstance(default, float)
                or (spec.lo is not None and isinstance(default, list) and default and isinstance(default[0], float))
            ):
                if isinstance(default, float):
                    desc.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi))]
                else:
                    desc.additional_constraints = f'each in [{spec.lo:g}, {spec.hi:g}]'
            elif spec.lo is not None and isinstance(default, int) and not isinstance(default, bool):
                desc.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
            override = self._parameter_overrides.get(name)
            if override is not None:
                reason = self.CONFIG.check(name, override.value)
                if reason is not None:
                    self._declare_errors.append(reason)
            try:
                self.declare_parameter(name, default, desc)
            except ParameterException as exc:  # an override rclpy itself refuses (type, range)
                if not self._declare_errors:
                    self._declare_errors.append(f'{name}: {exc}')
                self.declare_parameter(name, default, desc, ignore_override=True)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if hasattr(self, 'add_post_set_parameters_callback'):
            self.add_post_set_parameters_callback(self._after_set_parameters)

    def _read_config(self):
        """The parameters as a :attr:`CONFIG` instance (ConfigError: an unknown parameter in a
        parameter file, or a value that did not fit at start)."""
        from ..errors import ConfigError
        from .config import ROS_OWN_PARAMETERS

        if self.startup_errors:
            raise ConfigError('; '.join(self.startup_errors))
        known = set(self.CONFIG.specs()) | ROS_OWN_PARAMETERS | {'autostart'}
        unknown = sorted(n for n in self._parameter_overrides if n not in known and not n.startswith('qos_overrides.'))
        if unknown:
            raise ConfigError(
                f'unknown parameter(s) {unknown} for {self.get_name()} (known: {", ".join(self.CONFIG.specs())})'
            )
        if self._declare_errors:
            raise ConfigError('; '.join(self._declare_errors))
        return self.CONFIG(**{n: self.get_parameter(n).value for n in self.CONFIG.specs()})

    def _on_set_parameters(self, params):
        """Validate a change (read-only ones are refused by rclpy itself, with the reason)."""
        for p in params:
            if self.CONFIG is None or p.name not in self.CONFIG.specs():
                continue
            reason = self.CONFIG.check(p.name, p.value)
            if reason is None and self.cfg is not None:
                reason = self.check_runtime(p.name, p.value)
            if reason is not None:
                return self._SetParametersResult(successful=False, reason=reason)
        return self._SetParametersResult(successful=True)

    def _after_set_parameters(self, params):
        for p in params:
            if self.CONFIG is not None and p.name in self.CONFIG.specs() and self.cfg is not None:
                value = float(p.value) if isinstance(getattr(self.cfg, p.name), float) else p.value
                setattr(self.cfg, p.name, value)
                self.apply_runtime(p.name, value)

    def check_runtime(self, name: str, value):
        """Subclass hook: a reason to refuse a run-time change that passed its own range (e.g. a
        cross-field rule), or None."""
        return None

    def apply_runtime(self, name: str, value) -> None:
        """Subclass hook: make an accepted run-time change effective at once."""

    @property
    def lifecycle_state(self) -> str:
        """The present state's label (``unconfigured``, ``inactive``, ``active``, ``finalized``)."""
        return self._state_machine.current_state[1]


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

    OK, WARN, ERROR, STALE = (
        DiagnosticStatus.OK,
        DiagnosticStatus.WARN,
        DiagnosticStatus.ERROR,
        DiagnosticStatus.STALE,
    )

    def __init__(self, node, name: str, fill: Callable[[], tuple], period_s: float = 1.0):
        from rclpy.clock import Clock, ClockType

        self._node = node
        self._name = name
        self._fill = fill
        self._pub = node.create_publisher(DiagnosticArray, graph.DIAGNOSTICS.name, graph.DIAGNOSTICS.writer.profile())
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(period_s, self.publish, clock=self._wall)

    def publish(self) -> None:
        node = self._node
        if getattr(node, 'configured', True):
            level, message, values = self._fill()
        elif node.last_error:
            level, message, values = self.ERROR, node.last_error, {}
        else:
            level, message, values = self.OK, 'unconfigured', {}
        if hasattr(node, 'lifecycle_state'):
            values = dict(values, lifecycle_state=node.lifecycle_state)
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
