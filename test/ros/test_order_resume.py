"""Every accepted order on /sub/orders/accepted, and a killed controller that resumes from it,
over DDS: the real controller_node and recorder_node (which keeps the accepted history while
no controller runs); the test node stands in for the plant and the actuator."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path

import pytest

pytest.importorskip('sub_interfaces.action', reason='sub_interfaces not built: run scripts/setup.sh')
from rclpy.action import ActionClient  # noqa: E402
from sub_interfaces.action import Order  # noqa: E402
from sub_interfaces.msg import AcceptedOrder, ControllerStatus, HeadingOrder  # noqa: E402

from sub_autopilot import graph  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'
CONTROLLER = {'time_mode': 'realtime', 'use_sim_time': False, 'autostart': True, 'order_mode': 'shaped'}


def _controller(ros_process):
    return ros_process('controller_node', params_file=PARAMS / 'controller.yaml', params=dict(CONTROLLER))


def _wait_tracking(ros_node, feed, status, proc, wait_for):
    ros_node.wait_for_subscribers(feed.meas, proc=proc, timeout=180)
    k = len(status)
    wait_for(lambda: (feed(), any(s.mode == 'tracking' for s in status[k:]))[1], timeout=60, what='tracking', proc=proc)


def test_a_controller_killed_after_an_action_goal_resumes_the_goal_not_the_older_topic_order(
    ros_process, ros_node, wait_for, tmp_path
):
    n = ros_node
    feed = n.controller_inputs()
    status = n.collect(graph.CONTROLLER_STATUS.name, ControllerStatus, graph.STATUS.profile())
    accepted = n.collect(graph.ACCEPTED_ORDER.name, AcceptedOrder, graph.ACCEPTED_ORDER.reader.profile())
    rec = ros_process(
        'recorder_node',
        params_file=PARAMS / 'recorder.yaml',
        params={'bag_path': str(tmp_path / 'resume.mcap'), 'autostart': True, 'use_sim_time': False},
    )
    ctl = _controller(ros_process)
    _wait_tracking(n, feed, status, ctl, wait_for)
    # The older order: a latched topic order (its writer stays, as a sender's would).
    topic = n.publisher(graph.HEADING_ORDER.name, HeadingOrder, graph.HEADING_ORDER.writer.profile())
    n.wait_for_subscribers(topic, proc=ctl)
    topic.publish(HeadingOrder(heading=math.radians(2.0)))
    wait_for(
        lambda: (feed(), any(a.source == graph.HEADING_ORDER.name for a in accepted))[1],
        timeout=30,
        what='the topic order',
        proc=ctl,
    )
    # The newer order: an action goal (the client does not wait for its end).
    client = ActionClient(n.node, Order, graph.ORDER_ACTION)
    wait_for(lambda: client.server_is_ready(), timeout=60, what='the action server', proc=ctl)
    fut = client.send_goal_async(Order.Goal(set_heading=True, heading=math.radians(8.0)))
    wait_for(lambda: (feed(), fut.done())[1], timeout=30, what='the goal response', proc=ctl)
    assert fut.result().accepted
    wait_for(
        lambda: (feed(), any(a.source == graph.ORDER_ACTION for a in accepted))[1],
        timeout=30,
        what='the goal',
        proc=ctl,
    )
    goal = [a for a in accepted if a.source == graph.ORDER_ACTION][0]
    assert goal.set_heading and not goal.set_depth and goal.heading == pytest.approx(math.radians(8.0))
    assert len(goal.source_id) == 32  # the goal id
    # The keeper (in the recorder) holds both: its copies are on the topic too.
    wait_for(
        lambda: sum(a.source == graph.ORDER_ACTION for a in accepted) >= 2,
        timeout=30,
        what="the keeper's copy",
        proc=rec,
    )

    os.killpg(ctl.pid, signal.SIGKILL)  # a crash: the controller's writer and its history are gone
    wait_for(lambda: ctl.poll() is not None, timeout=30, what='the controller to die')
    k = len(status)
    ctl2 = _controller(ros_process)
    _wait_tracking(n, feed, status, ctl2, wait_for)

    def at(target_deg):
        feed()
        refs = [s.heading_reference for s in status[k:]]
        return bool(refs) and abs(refs[-1] - math.radians(target_deg)) < 1e-6

    wait_for(lambda: at(8.0), timeout=120, what='the restarted controller at the goal heading', proc=ctl2)
    refs = [s.heading_reference for s in status[k:]]
    # Never turned back towards the older 2 deg order: the reference only grows from 0 to 8 deg
    # (the shaped reference runs in real time here: a small turn keeps the test short).
    assert all(b >= a - 1e-9 for a, b in zip(refs, refs[1:])), refs
    out = ctl2.output()
    assert 'resumed from the accepted history' in out, out[-3000:]
