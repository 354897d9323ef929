"""Recorder node: every topic of a run into the bag directory ``bags/<run>/`` (rosbag2 MCAP layout).

A thin rclpy shell around :class:`sub_autopilot.bagio.BagWriter`: it subscribes with
``raw=True`` (the CDR bytes go to the file untouched) to a configured list of topics,
registers each topic's channel on its first message with the QoS profiles its
publishers offer, and writes every message with its receive time (the node clock:
simulated time under ``use_sim_time``) as ``log_time`` and the sender's source
timestamp as ``publish_time``.

Parameters (``config/params/recorder.yaml``)
--------------------------------------------
``bag_path`` (string)
    Output: a bag directory as ``ros2 bag record`` writes it (``metadata.yaml`` and
    ``<name>_0.mcap``, split into ``<name>_1.mcap``, ... on long runs), or one file if it ends
    in ``.mcap``.  Empty: the directory ``<bag_dir>/<run_name>``.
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
``heap_trim_interval_s`` (double, 10)
    Every this much wall time the process hands its free native heap pages back to the
    system (:func:`sub_autopilot.heap.trim`, glibc ``malloc_trim``); 0: never.  A 10 h
    lockstep recording then levels off 1.2 MB lower (bench/README.md, the recorder's memory).
``scenario``, ``speed_kt``, ``run_parameters`` (YAML string), ``git_revision``
    The run's description (``git_revision`` empty: taken from the source tree): written as
    the ``sub_autopilot_run`` metadata record at configure and published on activation as
    one latched ``/sub/run_info`` message (reliable, transient_local, depth 1), which the
    recorder also writes into the bag itself, so that any other recording of the graph and
    any conversion of the bag keep it.  ``run_parameters`` may be set at run time (the SIL
    runner sets it to the parameters the running nodes report): the record and the message
    are written again, and readers take the last.
``foxglove_port`` (int, -1: off), ``foxglove_host`` (string, ``127.0.0.1``)
    Live view: every recorded message is also sent, as received (CDR, with its ``ros2msg``
    schema), over Foxglove's WebSocket protocol (:class:`sub_autopilot.live_view.LiveView`);
    0 takes any free port, reported on ``/diagnostics`` (key ``foxglove``).

QoS: orders are requested reliable + transient_local (their publishers are latched, so a
recorder started after the order still records it), everything else (``/clock`` too)
reliable + volatile.  If a publisher turns out incompatible (a best-effort one), the
subscription is re-created best effort + volatile (matches every publisher) and a
warning logged.  Nothing is lost as long as each publisher's own history (keep_last N)
is deeper than the recorder's lag behind it: a reliable writer overwrites its oldest
unacknowledged samples when its history is full.

Managed node: ``configure`` creates the bag and subscribes, ``activate`` starts writing,
``deactivate`` pauses, ``cleanup`` (and ``shutdown``) close the bag.  A bag that cannot be
created (directory missing or unwritable, disk full, file exists) fails ``configure`` with
the reason, before any subscription (with ``autostart``: message on stderr, exit code 2).
Exit: SIGINT or SIGTERM closes the bag cleanly (summary and footer) and exits 0.  A write
error during the run (disk full) is logged and exits with code 3 after closing what can
be closed.  Diagnostics on ``/diagnostics`` every second: bag path, messages per topic.

Copies: a stalled lockstep node sends its last hand-shake message again
(:class:`sub_autopilot.nodes.lockstep.Redelivery`: same stamp, byte-identical).  On the
hand-shake topics (:data:`COPY_TOPICS`) a message byte-identical to the one recorded just
before it on the same topic is such a copy: it is counted (diagnostics ``copies dropped``),
not written, so that whether a loaded machine made a node re-send never changes the bag.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import math
import os
import sys
from pathlib import Path
from typing import Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile

from .. import bagio, graph, heap
from ..graph import import_type
from .config import RecorderConfig
from .shell import ManagedNode, run_main, spin_node

__all__ = ['RecorderNode', 'DEFAULT_TOPICS', 'TOPIC_TYPES', 'COPY_TOPICS', 'main']

#: The lockstep hand-shake topics, whose stall re-sends are copies (not written twice).
COPY_TOPICS = frozenset((graph.MEASUREMENT.name, graph.STATE.name, graph.COMMAND.name, graph.ACTUAL.name))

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
        profiles.append(
            bagio.qos_profile(
                reliability=q.reliability,
                durability=q.durability,
                history=q.history,
                depth=q.depth,
                deadline=q.deadline,
                lifespan=q.lifespan,
                liveliness=q.liveliness,
                liveliness_lease_duration=q.liveliness_lease_duration,
                avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions,
            )
        )
    return profiles


def _publisher_type_hash(node: Node, topic: str) -> Optional[str]:
    for info in node.get_publishers_info_by_topic(topic):
        h = str(info.topic_type_hash)
        if h.startswith('RIHS'):
            return h
    return None


class RecorderNode(ManagedNode):
    """Subscribe raw to the configured topics and write them to one MCAP bag.

    configure: create the bag (a bag that cannot be created fails the transition with the
    reason) and subscribe; activate: write what arrives; deactivate: stop writing (the bag
    stays open); cleanup and shutdown: close the bag (summary and footer).
    """

    CONFIG = RecorderConfig

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.writer = None
        self.bag_path = None
        self.write_error: Optional[BaseException] = None
        self._subs: Dict[str, object] = {}
        self._types: Dict[str, str] = {}
        self._fallback: set = set()
        self._pending: List[str] = []
        self.live = None  # the Foxglove live view (foxglove_port >= 0)
        self._last_copy_data: Dict[str, bytes] = {}  # COPY_TOPICS: the last message recorded
        self.copies_dropped = 0
        self.heap_trims = 0  # heap.trim calls (heap_trim_interval_s), reported on /diagnostics
        self._run_info_pub = None
        self._diag_pub = self.create_publisher(
            DiagnosticArray, graph.DIAGNOSTICS.name, graph.DIAGNOSTICS.writer.profile()
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    def configure(self):
        c = self.cfg
        self._last_copy_data, self.copies_dropped = {}, 0  # a new bag
        path = c.bag_path
        if not path:
            run = c.run_name or _dt.datetime.now(_dt.timezone.utc).strftime('run_%Y%m%d_%H%M%S')
            path = os.path.join(c.bag_dir, run)
        self.depth = int(c.depth)
        max_mb = float(c.max_bag_size_mb)
        if not (math.isfinite(max_mb) and max_mb >= 0.0):
            raise ValueError(f'max_bag_size_mb must be finite and >= 0 (0: no cap), got {max_mb!r}')
        self.max_bytes = int(max_mb * 1e6)
        self.capped = False
        topics = list(c.topics)
        # Raises bagio.BagWriteError (an OSError: the transition fails with the reason)
        # before anything is subscribed.
        self.bag_path = Path(path)
        try:
            self.writer = bagio.BagWriter(
                self.bag_path,
                flush_interval_s=float(c.flush_interval_s),
                min_free_bytes=int(float(c.min_free_mb) * 1e6),
            )
        except bagio.BagWriteError as exc:
            raise OSError(f'cannot record: {exc}') from None
        self._add_run_metadata()
        self._run_info_pub = self.own(
            self.create_publisher(graph.RUN_INFO.msg_type(), graph.RUN_INFO.name, graph.RUN_INFO.writer.profile())
        )
        if int(c.foxglove_port) >= 0:
            self._start_live_view(int(c.foxglove_port), c.foxglove_host)
        self.write_error = None
        self._subs, self._types, self._fallback, self._pending = {}, {}, set(), []
        for topic in topics:
            if topic == graph.RUN_INFO.name:
                continue  # published and written by this node itself (_publish_run_info)
            if topic == '/tf' and not _tf_available():
                self.get_logger().info('not recording /tf: tf2_msgs is not installed here')
                continue
            if topic in TOPIC_TYPES:
                self._subscribe(topic, TOPIC_TYPES[topic])
            else:
                self._pending.append(topic)
        if graph.ACCEPTED_ORDER.name in topics:  # hold the accepted orders for a restarted controller
            from .order_keeper import OrderKeeper  # noqa: PLC0415

            self.order_keeper = OrderKeeper(self)
            self.own(self.order_keeper.pub)
            self.own(self.order_keeper.sub)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.own(self.create_timer(0.25, self._on_flush_timer, clock=steady))
        self.own(self.create_timer(0.5, self._discover, clock=steady))
        self.heap_trims = 0
        if float(c.heap_trim_interval_s) > 0 and heap.available():
            self.own(self.create_timer(float(c.heap_trim_interval_s), self._trim_heap, clock=steady))
        self.get_logger().info(
            f'recording {len(self._subs)} topics (+{len(self._pending)} on discovery) to {self.bag_path}'
        )

    def activate(self):
        self._publish_run_info()

    def _add_run_metadata(self) -> None:
        """The ``sub_autopilot_run`` record from the parameters (the message is ours: _publish_run_info)."""
        c = self.cfg
        self.writer.add_run_metadata(
            scenario=c.scenario,
            speed_kt=float(c.speed_kt),
            parameters=c.run_parameters,
            git_revision=c.git_revision or None,
            message=False,
        )

    def _publish_run_info(self) -> None:
        """Publish the run's description on /sub/run_info (latched) and write the same bytes into the bag.

        The CDR bytes are rosbags' (:func:`bagio.run_info_cdr`: padding zeroed, so two runs give
        identical bags; rclpy's serializer leaves the alignment padding uninitialised), published
        as a serialized message."""
        rec = self.writer.run_record
        now = self.get_clock().now()
        try:
            data = bagio.run_info_cdr(
                self.writer.definitions,
                rec['scenario'],
                float(rec['speed_kt']),
                rec['parameters'],
                rec['git_revision'],
                stamp_ns=now.nanoseconds,
            )
        except bagio.DefinitionNotFound as exc:
            self._fail(exc)
        self._run_info_pub.publish(data)
        topic = graph.RUN_INFO.name
        try:
            if not self.writer.has_topic(topic):
                self.writer.add_topic(topic, graph.RUN_INFO.type_name, [bagio.RUN_INFO_QOS])
            self.writer.write(topic, data, now.nanoseconds)
        except (bagio.BagWriteError, bagio.DefinitionNotFound) as exc:
            self._fail(exc)
        self._live(topic, graph.RUN_INFO.type_name, data, now.nanoseconds)

    def _start_live_view(self, port: int, host: str) -> None:
        from ..live_view import LiveView

        try:
            self.live = LiveView(port, host, definitions=self.writer.definitions)
        except RuntimeError as exc:  # foxglove-sdk missing, or the port is taken
            raise OSError(f'live view on {host}:{port}: {exc}') from None
        self.get_logger().info(f'live view: ws://{host}:{self.live.port} (Foxglove WebSocket)')

    def _live(self, topic: str, type_name: str, data, log_time_ns: int) -> None:
        if self.live is not None:
            self.live.add_topic(topic, type_name)
            self.live.log(topic, data, log_time_ns)

    def cleanup(self):
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs = {}
        if self.live is not None:
            self.live.close()
            self.live = None
        if self.writer is not None:
            try:
                self.close()
                print(
                    f'[recorder] closed {self.bag_path}: {self.writer.message_count} messages',
                    file=sys.stderr,
                    flush=True,
                )
            finally:
                self.writer = None

    def apply_runtime(self, name, value):
        """Effective at once: the bag-size cap (raising it above the present size resumes writing)."""
        if name == 'run_parameters' and self.writer is not None:
            self._add_run_metadata()
            if self.active:
                self._publish_run_info()
        if name == 'max_bag_size_mb':
            self.max_bytes = int(float(value) * 1e6)
            if self.capped and (not self.max_bytes or self._bag_bytes() < self.max_bytes):
                self.capped = False
        self.get_logger().info(f'parameter {name} = {value!r}: in effect')

    def _bag_bytes(self) -> int:
        """Bytes of the bag on disk so far (every file of a bag directory; the open chunk aside)."""
        directory = getattr(self.writer, 'directory', None)
        paths = sorted(Path(directory).glob('*.mcap')) if directory is not None else [Path(self.writer.path)]
        total = 0
        for f in paths:
            try:
                total += f.stat().st_size
            except OSError:
                pass
        return total

    def spin(self):
        # The fast loop (a wait set on the recorded topics, the executor every 20 ms for
        # timers and services), whatever the time mode: through the executor each message
        # costs a callback round trip, about 0.8 ms on the 2-core machine (bench_sil: the
        # recorder at 5.1 ms of CPU per lockstep period, 79 % of a core, before).
        spin_node(self, fast_subscriptions=lambda: list(self._subs.values()), lockstep=True)

    # ---------------------------------------------------------------- subscriptions
    def _qos(self, topic: str, fallback: bool) -> QoSProfile:
        if fallback or topic in BEST_EFFORT_TOPICS:
            return graph.Qos('best_effort', 'volatile', self.depth).profile()
        if topic in LATCHED_TOPICS:  # the controller's own reader QoS (graph contract)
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
            incompatible_qos=lambda info, topic=topic: self._on_incompatible(topic, info)
        )
        self._subs[topic] = self.create_subscription(
            msg_type,
            topic,
            lambda data, info, topic=topic: self._on_message(topic, data, info),
            self._qos(topic, fallback),
            raw=True,
            event_callbacks=events,
        )

    def _on_incompatible(self, topic: str, info) -> None:
        if topic in self._fallback:
            return
        self._fallback.add(topic)
        self.get_logger().warning(
            f'{topic}: a publisher offers QoS incompatible with the request '
            f'(policy {getattr(info, "last_policy_kind", "?")}); re-subscribing best effort + volatile'
        )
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
    def _is_copy(self, topic: str, data: bytes) -> bool:
        """True (and counted) if ``data`` repeats the last message recorded on ``topic``."""
        if self._last_copy_data.get(topic) == data:
            self.copies_dropped += 1
            return True
        self._last_copy_data[topic] = bytes(data)
        return False

    def _on_message(self, topic: str, data: bytes, info) -> None:
        if self.write_error is not None or not self.active or self.writer is None or self.capped:
            return
        clock = self.get_clock()
        writer = self.writer
        try:
            if not writer.has_topic(topic):
                writer.add_topic(
                    topic,
                    self._types[topic],
                    _offered_profiles(self, topic),
                    type_hash=_publisher_type_hash(self, topic),
                )
            copies = topic in COPY_TOPICS
            if copies and self._is_copy(topic, data):
                return
            now_ns = clock.now().nanoseconds
            writer.write(topic, data, now_ns, info.get('source_timestamp') or None)
            live = self.live
            if live is not None:
                self._live(topic, self._types[topic], data, now_ns)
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
                    if copies and self._is_copy(topic, data):
                        continue
                    now_ns = clock.now().nanoseconds
                    writer.write(topic, data, now_ns, info.get('source_timestamp') or None)
                    if live is not None:
                        live.log(topic, data, now_ns)
        except (bagio.BagWriteError, bagio.DefinitionNotFound) as exc:
            self._fail(exc)

    def _on_flush_timer(self) -> None:
        if self.write_error is not None or self.writer is None:
            return
        try:
            self.writer.flush_if_due()
        except bagio.BagWriteError as exc:
            self._fail(exc)
            return
        # The size cap (max_bag_size_mb): bytes on disk so far, the open chunk aside.
        if self.max_bytes and not self.capped and self._bag_bytes() >= self.max_bytes:
            self.capped = True
            self.get_logger().warning(
                f'{self.bag_path} reached max_bag_size_mb = {self.max_bytes / 1e6:g} MB: recording stopped '
                '(the bag is closed properly at the end)'
            )

    def _trim_heap(self) -> None:
        heap.trim()
        self.heap_trims += 1

    def _fail(self, exc: BaseException) -> None:
        self.write_error = exc
        self.get_logger().fatal(f'recording stopped: {exc}')
        raise SystemExit(3)

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(name='recorder', hardware_id=str(self.bag_path or ''))
        if self.write_error or (self.last_error and self.writer is None):
            st.level, st.message = DiagnosticStatus.ERROR, f'recording error: {self.write_error or self.last_error}'
        elif getattr(self, 'capped', False):
            st.level, st.message = DiagnosticStatus.WARN, 'max_bag_size_mb reached: not recording'
        else:
            st.level = DiagnosticStatus.OK
            st.message = 'recording' if self.active else self.lifecycle_state
        st.values = [KeyValue(key='lifecycle_state', value=self.lifecycle_state)]
        if self.writer is not None:
            counts = {t.name: t.count for t in self.writer._topics.values()}
            if self.live is not None:
                st.values.append(KeyValue(key='foxglove', value=f'ws://{self.cfg.foxglove_host}:{self.live.port}'))
            st.values += [
                KeyValue(key='bag', value=str(self.bag_path)),
                KeyValue(key='messages', value=str(self.writer.message_count)),
                KeyValue(key='copies dropped', value=str(self.copies_dropped)),
                KeyValue(key='heap trims', value=str(self.heap_trims)),
            ]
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
    return run_main(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
