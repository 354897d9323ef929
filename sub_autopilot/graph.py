"""The SIL graph's contract: topic names, message types, QoS, frames and time modes.

The one definition of what travels between the nodes.  The nodes, the recorder, the
runner, ``sub-order`` and the analysis import it; nothing here imports rclpy at import
time (the analysis runs without ROS): :meth:`Qos.profile` and :func:`import_type` build
the rclpy objects on demand.

Every topic is SI (REP-103): metres, radians, m/s; depth positive down; heading in NED.

========================  ==========================================  ======================
topic                     type                                        writer / reader QoS
========================  ==========================================  ======================
/sub/measurement          sub_interfaces/msg/Measurement              stream
/sub/state                sub_interfaces/msg/VehicleState             stream
/sub/odom                 nav_msgs/msg/Odometry                       stream / status
/tf                       tf2_msgs/msg/TFMessage                      (only with tf2_msgs)
/sub/orders/heading       sub_interfaces/msg/HeadingOrder             order (latched)
/sub/orders/depth         sub_interfaces/msg/DepthOrder               order (latched)
/sub/orders/accepted      sub_interfaces/msg/AcceptedOrder            accepted (latched, deep)
/sub/surfaces/command     sub_interfaces/msg/SurfaceDeflections       stream
/sub/surfaces/actual      sub_interfaces/msg/SurfaceDeflections       stream
/sub/controller/status    sub_interfaces/msg/ControllerStatus         stream / status
/diagnostics              diagnostic_msgs/msg/DiagnosticArray         status
/clock                    rosgraph_msgs/msg/Clock                     clock (lockstep only)
/sub/run_info             sub_interfaces/msg/RunInfo                  run info (latched)
/parameter_events         rcl_interfaces/msg/ParameterEvent           parameter events
========================  ==========================================  ======================

QoS (all reliable):

* stream: volatile; writers keep_last :data:`WRITER_DEPTH` (a recorder that falls behind
  the lockstep chain loses nothing), readers keep_last 100.
* order: transient_local (latched); writers keep_last 1 (the order in force), readers
  keep_last 10 (orders sent in quick succession are all kept until taken).  A publisher
  from the command line must ask for the same:
  ``ros2 topic pub --once -w 2 --qos-reliability reliable --qos-durability transient_local
  /sub/orders/depth sub_interfaces/msg/DepthOrder "{depth: 40.0}"`` (docs/ros.md).
* accepted: transient_local (latched), writer and reader keep_last :data:`ACCEPTED_DEPTH`.
  Every order the controller accepted, from any source (topic, action, its own holds), one
  message per order (the axes it sets).  A latched writer of depth 1 would give a late reader
  (a recorder, a restarted controller) only the last order: when heading and depth orders
  alternate, the other axis's order in force would be lost.  The orders in force are at most
  one per axis plus the future-stamped ones waiting (``Envelope.max_pending``, 16), so the
  history holds 100, and the controller re-publishes an order still in force before it
  would fall out of the window (:class:`sub_autopilot.order_log.ResumeBook`): however many
  orders of one axis follow, the last ``ACCEPTED_DEPTH`` messages hold every order in force.
* status: volatile, keep_last 10.
* clock: volatile, keep_last :data:`WRITER_DEPTH` (rclpy's best-effort time source matches).
* run info: transient_local, keep_last 1: the run's description (scenario, speed, the nodes'
  parameters, git revision), published by the recorder, so that any recording of the graph
  (and any conversion of the bag) keeps it.
* parameter events: rclpy's own ``/parameter_events`` (every node publishes its parameter
  changes there; reliable, volatile, keep_last 1000 as rclpy's ``qos_profile_parameter_events``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Dict, Tuple

__all__ = [
    'MAP_FRAME',
    'BODY_FRAME',
    'TIME_MODES',
    'WRITER_DEPTH',
    'Qos',
    'Topic',
    'STREAM_WRITER',
    'STREAM_READER',
    'ORDER_WRITER',
    'ORDER_READER',
    'ACCEPTED_DEPTH',
    'ACCEPTED_QOS',
    'STATUS',
    'CLOCK_WRITER',
    'MEASUREMENT',
    'STATE',
    'ODOM',
    'TF',
    'HEADING_ORDER',
    'DEPTH_ORDER',
    'ACCEPTED_ORDER',
    'COMMAND',
    'ACTUAL',
    'CONTROLLER_STATUS',
    'DIAGNOSTICS',
    'CLOCK',
    'RUN_INFO',
    'PARAMETER_EVENTS',
    'ORDER_ACTION',
    'ORDER_ACTION_TYPE',
    'TOPICS',
    'ORDER_TOPICS',
    'ANALYSIS_TOPICS',
    'topic_types',
    'import_type',
    'check_time_mode',
]

#: World frame: north-east-down (REP-103 / draft REP-156).
MAP_FRAME = 'map_ned'
#: Body frame: forward-starboard-down.
BODY_FRAME = 'base_link_fsd'
#: Time modes of the graph (parameter ``time_mode`` of every node).
TIME_MODES = ('lockstep', 'realtime')
#: History of the writers of per-period topics.  With keep_last 100 on the writer a recorder
#: 100 periods (0.2 s at 50x real time) behind lost samples (measured: 49 measurements of a
#: 300 s run on the loaded 2-core machine; /clock with depth 1: 65 of 601 lost).
WRITER_DEPTH = 10000


def check_time_mode(value: str) -> str:
    """The validated ``time_mode`` (ValueError naming the allowed values)."""
    if value not in TIME_MODES:
        raise ValueError(f'time_mode must be one of {TIME_MODES}, got {value!r}')
    return value


@dataclass(frozen=True)
class Qos:
    """A QoS profile as data: ``reliability`` ('reliable' or 'best_effort'), ``durability``
    ('volatile' or 'transient_local'), keep_last ``depth``."""

    reliability: str
    durability: str
    depth: int

    def profile(self):
        """The rclpy ``QoSProfile`` (imports rclpy)."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        rel = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT}
        dur = {'volatile': DurabilityPolicy.VOLATILE, 'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=int(self.depth),
            reliability=rel[self.reliability],
            durability=dur[self.durability],
        )


STREAM_WRITER = Qos('reliable', 'volatile', WRITER_DEPTH)
STREAM_READER = Qos('reliable', 'volatile', 100)
ORDER_WRITER = Qos('reliable', 'transient_local', 1)
ORDER_READER = Qos('reliable', 'transient_local', 10)
#: History of /sub/orders/accepted (writer and reader): see the module text.
ACCEPTED_DEPTH = 100
ACCEPTED_QOS = Qos('reliable', 'transient_local', ACCEPTED_DEPTH)
STATUS = Qos('reliable', 'volatile', 10)
CLOCK_WRITER = Qos('reliable', 'volatile', WRITER_DEPTH)


@dataclass(frozen=True)
class Topic:
    """One topic of the graph: its name, type (``pkg/msg/Type``) and the QoS of its writers and readers."""

    name: str
    type_name: str
    writer: Qos
    reader: Qos

    @property
    def latched(self) -> bool:
        """True for transient_local topics (a late reader gets the last sample)."""
        return self.writer.durability == 'transient_local'

    def msg_type(self):
        """The generated message class (imports the interface package)."""
        return import_type(self.type_name)


MEASUREMENT = Topic('/sub/measurement', 'sub_interfaces/msg/Measurement', STREAM_WRITER, STREAM_READER)
STATE = Topic('/sub/state', 'sub_interfaces/msg/VehicleState', STREAM_WRITER, STREAM_READER)
ODOM = Topic('/sub/odom', 'nav_msgs/msg/Odometry', STREAM_WRITER, STATUS)
TF = Topic('/tf', 'tf2_msgs/msg/TFMessage', Qos('reliable', 'volatile', 100), Qos('reliable', 'volatile', 100))
HEADING_ORDER = Topic('/sub/orders/heading', 'sub_interfaces/msg/HeadingOrder', ORDER_WRITER, ORDER_READER)
DEPTH_ORDER = Topic('/sub/orders/depth', 'sub_interfaces/msg/DepthOrder', ORDER_WRITER, ORDER_READER)
#: Every order the controller accepted (the analysis judges these; a restarted controller resumes from them).
ACCEPTED_ORDER = Topic('/sub/orders/accepted', 'sub_interfaces/msg/AcceptedOrder', ACCEPTED_QOS, ACCEPTED_QOS)
COMMAND = Topic('/sub/surfaces/command', 'sub_interfaces/msg/SurfaceDeflections', STREAM_WRITER, STREAM_READER)
ACTUAL = Topic('/sub/surfaces/actual', 'sub_interfaces/msg/SurfaceDeflections', STREAM_WRITER, STREAM_READER)
CONTROLLER_STATUS = Topic('/sub/controller/status', 'sub_interfaces/msg/ControllerStatus', STREAM_WRITER, STATUS)
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', STATUS, STATUS)
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_WRITER, Qos('reliable', 'volatile', 10))
RUN_INFO = Topic('/sub/run_info', 'sub_interfaces/msg/RunInfo', Qos('reliable', 'transient_local', 1), ORDER_READER)
PARAMETER_EVENTS = Topic(
    '/parameter_events',
    'rcl_interfaces/msg/ParameterEvent',
    Qos('reliable', 'volatile', 1000),
    Qos('reliable', 'volatile', 1000),
)

#: The order action (heading, depth or both; feedback and result): name and type.
ORDER_ACTION = '/sub/order'
ORDER_ACTION_TYPE = 'sub_interfaces/action/Order'

#: Every topic of the graph, by name, in the order the recorder lists them.
TOPICS: Dict[str, Topic] = {
    t.name: t
    for t in (
        MEASUREMENT,
        STATE,
        ODOM,
        TF,
        HEADING_ORDER,
        DEPTH_ORDER,
        ACCEPTED_ORDER,
        COMMAND,
        ACTUAL,
        CONTROLLER_STATUS,
        DIAGNOSTICS,
        CLOCK,
        RUN_INFO,
        PARAMETER_EVENTS,
    )
}
#: The order topics (latched): the two order inputs and the accepted orders.
ORDER_TOPICS: Tuple[str, ...] = (HEADING_ORDER.name, DEPTH_ORDER.name, ACCEPTED_ORDER.name)
#: The topics the analysis decodes from a bag (sub_autopilot.analysis.bag.TOPICS).
ANALYSIS_TOPICS: Dict[str, str] = {
    t.name: t.type_name
    for t in (STATE, MEASUREMENT, HEADING_ORDER, DEPTH_ORDER, ACCEPTED_ORDER, ACTUAL, COMMAND, CONTROLLER_STATUS)
}


def topic_types() -> Dict[str, str]:
    """Topic name -> type name of every topic of the graph."""
    return {name: t.type_name for name, t in TOPICS.items()}


def import_type(type_name: str):
    """``'pkg/msg/Type'`` -> the generated Python class (ValueError for a malformed name)."""
    parts = type_name.split('/')
    if len(parts) != 3:
        raise ValueError(f"type {type_name!r} is not 'pkg/msg/Type'")
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    return getattr(module, parts[2])
