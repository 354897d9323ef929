"""Recorder node: every topic of a run into ``bags/<run>.mcap`` (rosbag2 MCAP layout).

A thin rclpy shell around :class:`sub_autopilot.bagio.BagWriter`: it subscribes with
``raw=True`` (the CDR bytes go to the file untouched) to a configured list of topics,
registers each topic's channel on its first message with the QoS profiles its
publishers offer, and writes every message with its receive time (the node clock:
simulated time under ``use_sim_time``) as ``log_time`` and the sender's source
timestamp as ``publish_time``.

Parameters (``config/params/recorder.yaml``)
--------------------------------------------
``bag_path`` (string)
    Output file.  Empty: ``<bag_dir>/<run_name>.mcap``.
``bag_dir`` (string, ``bags``), ``run_name`` (string; empty: ``run_<UTC date-time>``)
``topics`` (string array)
    Topics to record; default every topic of docs/ARCHITECTURE.md (``/tf`` only where
    tf2_msgs is installed).  Topics not in the built-in type table are subscribed as
    soon as they appear in the graph.
``depth`` (int, 10000)
    Subscription history (reliable, keep_last): deep enough that a lockstep run at
    50x real time loses nothing while the recorder is briefly busy.
``flush_interval_s`` (double, 0.5)
    Wall-clock bound on unwritten data: what a SIGKILL can lose (see bagio).
``min_free_mb`` (double, 64)
    Refuse to start (exit 2) when the bag's file system has less free space.
``scenario``, ``speed_kt``, ``run_parameters`` (YAML string), ``git_revision``
    Written at start as the ``sub_autopilot_run`` metadata record (``git_revision``
    empty: taken from the source tree).

QoS: orders are requested reliable + transient_local (their publishers are latched, so a
recorder started after the order still records it), everything else (``/clock`` too)
reliable + volatile.  If a publisher turns out incompatible (a best-effort one), the
subscription is re-created best effort + volatile (matches every publisher) and a
warning logged.  Nothing is lost as long as each publisher's own history (keep_last N)
is deeper than the recorder's lag behind it: a reliable writer overwrites its oldest
unacknowledged samples when its history is full.

Exit: SIGINT or SIGTERM closes the bag cleanly (summary and footer) and exits 0.  A bag
that cannot be created (directory missing or unwritable, disk full, file exists) is a
fatal error at start: message on stderr, exit code 2, before any subscription.  A write
error during the run (disk full) is logged and exits with code 3 after closing what can
be closed.  Diagnostics on ``/diagnostics`` every second: bag path, messages per topic.
"""
from __future__ import annotations

import datetime as _dt
import importlib
import os
import sys
from pathlib import Path
from typing import Dict, List, Optional

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.event_handler import SubscriptionEventCallbacks

from .. import bagio, graph
from ..graph import import_type

__all__ = ['RecorderNode', 'DEFAULT_TOPICS', 'TOPIC_TYPES', 'main']

#: Topic -> type of every topic of the graph (sub_autopilot.graph).
TOPIC_TYPES: Dict[str, str] = graph.topic_types()
DRAIN_BATCH = 500  # messages taken per callback, at most
LATCHED_TOPICS = frozenset(graph.ORDER_TOPICS)
BEST_EFFORT_TOPICS: frozenset = frozenset()  # requested best effort from the start


def _tf_available() -> bool:
    try:
        importlib.import_module('tf2_msgs.msg')
        return True
    except ImportError:
        return False


def default_topics() -> List[str]:
    """Every topic of the graph; ``/tf`` only where tf2_msgs is importable."""
    return [t for t in TOPIC_TYPES if t != '/tf' or _tf_available()]


DEFAULT_TOPICS = default_topics()


def _offered_profiles(node: Node, topic: str) -> List[dict]:
    profiles = []
    for info in node.get_publishers_info_by_topic(topic):
        q = info.qos_profile
        profiles.append(bagio.qos_profile(
            reliability=q.reliability, durability=q.durability, history=q.history,
            depth=q.depth, deadline=q.deadline, lifespan=q.lifespan, liveliness=q.liveliness,
            liveliness_lease_duration=q.liveliness_lease_duration,
            avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions))
    return profiles


def _publisher_type_hash(node: Node, topic: str) -> Optional[str]:
    for info in node.get_publishers_info_by_topic(topic):
        h = str(info.topic_type_hash)
        if h.startswith('RIHS'):
            return h
    return None


class RecorderNode(Node):
    """Subscribe raw to the configured topics and write them to one MCAP bag."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.declare_parameter('bag_path', '')
        self.declare_parameter('bag_dir', 'bags')
        self.declare_parameter('run_name', '')
        self.declare_parameter('topics', list(DEFAULT_TOPICS))
        self.declare_parameter('depth', 10000)
        self.declare_parameter('flush_interval_s', 0.5)
        self.declare_parameter('min_free_mb', 64.0)
        self.declare_parameter('scenario', '')
        self.declare_parameter('speed_kt', 0.0)
        self.declare_parameter('run_parameters', '')
        self.declare_parameter('git_revision', '')

        gp = self.get_parameter
        path = gp('bag_path').value
        if not path:
            run = gp('run_name').value or _dt.datetime.now(_dt.timezone.utc).strftime('run_%Y%m%d_%H%M%S')
            path = os.path.join(gp('bag_dir').value, run + '.mcap')
        self.bag_path = Path(path)
        self.depth = int(gp('depth').value)
        # Raises bagio.BagWriteError before anything is subscribed (see main()).
        self.writer = bagio.BagWriter(
            self.bag_path, flush_interval_s=float(gp('flush_interval_s').value),
            min_free_bytes=int(float(gp('min_free_mb').value) * 1e6))
        self.writer.add_run_metadata(
            scenario=gp('scenario').value, speed_kt=float(gp('speed_kt').value),
            parameters=gp('run_parameters').value,
            git_revision=gp('git_revision').value or None)
        self.write_error: Optional[BaseException] = None

        self._subs: Dict[str, object] = {}
        self._types: Dict[str, str] = {}
        self._fallback: set = set()
        self._pending: List[str] = []
        for topic in gp('topics').value:
            if topic == '/tf' and not _tf_available():
                self.get_logger().info('not recording /tf: tf2_msgs is not installed here')
                continue
            if topic in TOPIC_TYPES:
                self._subscribe(topic, TOPIC_TYPES[topic])
            else:
                self._pending.append(topic)

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(0.25, self._on_flush_timer, clock=steady)
        self._discovery_timer = self.create_timer(0.5, self._discover, clock=steady)
        self._diag_timer = None
        try:
            from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401
            self._diag_pub = self.create_publisher(DiagnosticArray, graph.DIAGNOSTICS.name, graph.DIAGNOSTICS.writer.profile())
            self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        except ImportError:
            self._diag_pub = None
        self.get_logger().info(
            f'recording {len(self._subs)} topics (+{len(self._pending)} on discovery) to {self.bag_path}')

    # ---------------------------------------------------------------- subscriptions
    def _qos(self, topic: str, fallback: bool) -> QoSProfile:
        if fallback or topic in BEST_EFFORT_TOPICS:
            return graph.Qos('best_effort', 'volatile', self.depth).profile()
        if topic in LATCHED_TOPICS:            # the controller's own reader QoS (graph contract)
            return graph.TOPICS[topic].reader.profile()
        return graph.Qos('reliable', 'volatile', self.depth).profile()

    def _subscribe(self, topic: str, type_name: str, fallback: bool = False) -> None:
        try:
            msg_type = import_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self.get_logger().error(f'not recording {topic}: type {type_name} not importable ({exc})')
            return
        old = self._subs.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old)
        self._types[topic] = type_name
        events = SubscriptionEventCallbacks(
            incompatible_qos=lambda info, topic=topic: self._on_incompatible(topic, info))
        self._subs[topic] = self.create_subscription(
            msg_type, topic, lambda data, info, topic=topic: self._on_message(topic, data, info),
            self._qos(topic, fallback), raw=True, event_callbacks=events)

    def _on_incompatible(self, topic: str, info) -> None:
        if topic in self._fallback:
            return
        self._fallback.add(topic)
        self.get_logger().warning(
            f'{topic}: a publisher offers QoS incompatible with the request '
            f'(policy {getattr(info, "last_policy_kind", "?")}); re-subscribing best effort + volatile')
        self._subscribe(topic, self._types[topic], fallback=True)

    def _discover(self) -> None:
        if not self._pending:
            return
        known = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            types = known.get(topic)
            if types:
                self._pending.remove(topic)
                self._subscribe(topic, types[0])

    # ---------------------------------------------------------------- writing
    def _on_message(self, topic: str, data: bytes, info) -> None:
        if self.write_error is not None:
            return
        clock = self.get_clock()
        writer = self.writer
        try:
            if not writer.has_topic(topic):
                writer.add_topic(topic, self._types[topic], _offered_profiles(self, topic),
                                 type_hash=_publisher_type_hash(self, topic))
            writer.write(topic, data, clock.now().nanoseconds, info.get('source_timestamp') or None)
            # Drain what else is queued on this subscription without a round trip through
            # the executor per message (the executor's per-message cost dominates at the
            # rates of a lockstep run at 50x real time).  Bounded so timers still run.
            sub = self._subs.get(topic)
            if sub is None:
                return
            with sub.handle:
                for _ in range(DRAIN_BATCH):
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    writer.write(topic, data, clock.now().nanoseconds,
                                 info.get('source_timestamp') or None)
        except (bagio.BagWriteError, bagio.DefinitionNotFound) as exc:
            self._fail(exc)

    def _on_flush_timer(self) -> None:
        if self.write_error is not None:
            return
        try:
            self.writer.flush_if_due()
        except bagio.BagWriteError as exc:
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        self.write_error = exc
        self.get_logger().fatal(f'recording stopped: {exc}')
        raise SystemExit(3)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(name='recorder', hardware_id=str(self.bag_path))
        st.level = DiagnosticStatus.ERROR if self.write_error else DiagnosticStatus.OK
        st.message = f'recording error: {self.write_error}' if self.write_error else 'recording'
        counts = {t.name: t.count for t in self.writer._topics.values()}
        st.values = [KeyValue(key='bag', value=str(self.bag_path)),
                     KeyValue(key='messages', value=str(self.writer.message_count))]
        st.values += [KeyValue(key=f'count {t}', value=str(counts.get(t, 0))) for t in sorted(self._types)]
        arr.status = [st]
        self._diag_pub.publish(arr)

    def close(self) -> None:
        """Write the summary and footer (idempotent)."""
        try:
            self.writer.close()
        except bagio.BagWriteError as exc:
            self.get_logger().error(f'closing {self.bag_path} failed: {exc}')
            raise


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        try:
            node = RecorderNode()
        except bagio.BagWriteError as exc:
            print(f'recorder_node: cannot record: {exc}', file=sys.stderr, flush=True)
            return 2
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        if node is not None:
            try:
                node.close()
                # The context is shut down by now: log to stderr, not through rosout.
                print(f'[recorder] closed {node.bag_path}: {node.writer.message_count} messages',
                      file=sys.stderr, flush=True)
            except bagio.BagWriteError:
                code = code or 3
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
