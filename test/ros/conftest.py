"""ROS test helpers: a test node in a private rclpy Context, spinning in a thread.

Every test under ``test/ros`` is marked ``ros`` automatically and skipped (with the
reason) when rclpy or the colcon install is missing.  Session isolation (domain id,
LOCALHOST discovery, HOME/ROS_LOG_DIR) and the ``ros_process`` factory are in
``test/conftest.py``.

``ros_node`` fixture -> :class:`TestNode`
    ``node``            the rclpy Node (create publishers, clients, ... on it)
    ``collect(topic, msg_type, qos=10, raw=False)`` -> list filled by a subscription
    ``publisher(topic, msg_type, qos=10)`` -> publisher
    ``wait_for_subscribers(pub, count=1, timeout=20)`` / ``wait_for_publishers(topic, ...)``
    ``qos(depth=..., transient_local=False, best_effort=False)`` -> QoSProfile

Callbacks run in a ``MultiThreadedExecutor`` thread bound to the private Context;
lists returned by ``collect`` may be read from the test thread.  Teardown order (the
one that does not abort the process): executor shutdown, thread join, node destroy,
context shutdown.
"""

from __future__ import annotations

import threading
from typing import List

import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402


def pytest_collection_modifyitems(config, items):
    for item in items:
        if '/test/ros/' in str(item.fspath).replace('\\', '/'):
            item.add_marker(pytest.mark.ros)


def make_qos(
    depth: int = 10, transient_local: bool = False, best_effort: bool = False, keep_all: bool = False
) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
    )


class TestNode:
    """A node in its own Context with an executor thread (see module docstring)."""

    __test__ = False  # not a pytest test class

    def __init__(self, wait_for, name: str = 'test_harness'):
        self._wait_for = wait_for
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f'{name}-spin', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # shutdown races end the spin; the test sees its own failures
            pass

    qos = staticmethod(make_qos)

    def publisher(self, topic: str, msg_type, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def collect(self, topic: str, msg_type, qos=10, raw: bool = False) -> List:
        received: List = []
        self.node.create_subscription(msg_type, topic, received.append, qos, raw=raw)
        return received

    def wait_for_subscribers(self, pub, count: int = 1, timeout: float = 20.0, proc=None) -> None:
        self._wait_for(
            lambda: pub.get_subscription_count() >= count,
            timeout=timeout,
            what=f'{count} subscriber(s) on {pub.topic_name}',
            proc=proc,
        )

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 20.0, proc=None) -> None:
        self._wait_for(
            lambda: self.node.count_publishers(topic) >= count,
            timeout=timeout,
            what=f'{count} publisher(s) on {topic}',
            proc=proc,
        )

    def controller_inputs(self, depth_m: float = 30.48, speed_mps: float = 20 * 1852 / 3600) -> 'ControllerInputs':
        """A :class:`ControllerInputs` on this node."""
        return ControllerInputs(self, depth_m, speed_mps)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        self._thread.join(timeout=10.0)
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)


class ControllerInputs:
    """Stands in for the plant and the actuator in front of a realtime controller: each call
    publishes one measurement (``depth_m``, ``speed_mps``, stamped now) and one actual deflection (0)."""

    def __init__(self, test_node: TestNode, depth_m: float, speed_mps: float):
        from sub_autopilot import graph
        from sub_interfaces.msg import Measurement, SurfaceDeflections

        self._Measurement, self._SurfaceDeflections = Measurement, SurfaceDeflections
        self.meas = test_node.publisher(graph.MEASUREMENT.name, Measurement, graph.STREAM_WRITER.profile())
        self.act = test_node.publisher(graph.ACTUAL.name, SurfaceDeflections, graph.STREAM_WRITER.profile())
        self.depth_m, self.speed_mps = depth_m, speed_mps
        self._clock = test_node.node.get_clock()

    def __call__(self) -> None:
        m = self._Measurement(depth=self.depth_m, speed=self.speed_mps)
        m.header.stamp = self._clock.now().to_msg()
        self.meas.publish(m)
        self.act.publish(self._SurfaceDeflections())


@pytest.fixture
def ros_node(install_dir, wait_for):
    tn = TestNode(wait_for)
    try:
        yield tn
    finally:
        tn.close()
