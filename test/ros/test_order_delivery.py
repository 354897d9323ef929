"""One latched order, published once as ``ros2 topic pub --once -w 2 --qos-reliability reliable
--qos-durability transient_local --qos-depth 1`` does it, reaches BOTH readers: the controller
and the recorder (README, docs/ros.md).

The publisher here behaves as that command: a node of its own, the QoS of the command's flags,
wait for 2 matched subscriptions, publish once, go away at once.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sub_interfaces.msg import ControllerStatus, DepthOrder  # noqa: E402

from sub_autopilot import bagio, graph  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'
AUTO = {'autostart': True}


def test_a_single_latched_order_reaches_the_controller_and_the_recorder(ros_process, ros_node, wait_for, tmp_path):
    n = ros_node
    bag = tmp_path / 'order.mcap'
    rec = ros_process(
        'recorder_node', params_file=PARAMS / 'recorder.yaml', params=dict(AUTO, bag_path=str(bag), use_sim_time=False)
    )
    ctl = ros_process(
        'controller_node',
        params_file=PARAMS / 'controller.yaml',  # the reference is the order
        params=dict(AUTO, time_mode='realtime', use_sim_time=False, order_mode='thesis'),
    )
    # The command's QoS: --qos-reliability reliable --qos-durability transient_local --qos-depth 1.
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    import rclpy
    from rclpy.duration import Duration

    cli = rclpy.create_node('ros2cli_like_publisher', context=n.context)
    pub = cli.create_publisher(DepthOrder, graph.DEPTH_ORDER.name, qos)
    wait_for(lambda: pub.get_subscription_count() >= 2, timeout=180, what='-w 2: both readers matched', proc=ctl)
    m = DepthOrder(depth=45.72)
    m.header.frame_id = graph.MAP_FRAME
    pub.publish(m)
    assert pub.wait_for_all_acked(Duration(seconds=10))
    cli.destroy_node()  # the command exits right after publishing

    # the controller follows it ...
    inputs = n.controller_inputs()
    status = n.collect(graph.CONTROLLER_STATUS.name, ControllerStatus, graph.STATUS.profile())
    n.wait_for_subscribers(inputs.meas, proc=ctl)

    def tracking_the_order():
        inputs()
        return any(s.mode == 'tracking' and abs(s.depth_reference - 45.72) < 1e-6 for s in status)

    wait_for(tracking_the_order, timeout=60, what='the controller on the 45.72 m order', proc=ctl)
    # ... and the recorder has it, once
    diags = n.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())

    def recorded():
        return any(
            st.name == 'recorder'
            and any(kv.key == f'count {graph.DEPTH_ORDER.name}' and kv.value == '1' for kv in st.values)
            for d in diags
            for st in d.status
        )

    wait_for(recorded, timeout=30, what='the order in the bag', proc=rec)
    rec.stop()
    assert bagio.is_complete(bag)
