"""Orders as an action (sub_interfaces/action/Order on /sub/order), over DDS against the real controller.

The test node stands in for the plant and the actuator (ControllerInputs: the boat sits at
30.48 m, heading 0), so what is checked is the action's contract: a rejected goal with its
reason, feedback, a settled result, a cancel that holds the reference, preemption by a new
goal and by a topic order.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip('sub_interfaces.action', reason='sub_interfaces not built: run scripts/setup.sh')
from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from sub_interfaces.action import Order  # noqa: E402
from sub_interfaces.msg import ControllerStatus, HeadingOrder  # noqa: E402

from sub_autopilot import graph  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'


@pytest.fixture
def setup(request, ros_process, ros_node, wait_for):
    n = ros_node
    feed = n.controller_inputs()
    status = n.collect(graph.CONTROLLER_STATUS.name, ControllerStatus, graph.STATUS.profile())
    mode = getattr(request, 'param', 'shaped')  # the controller's order_mode
    proc = ros_process(
        'controller_node',
        params_file=PARAMS / 'controller.yaml',
        params={'time_mode': 'realtime', 'use_sim_time': False, 'autostart': True, 'order_mode': mode},
    )
    n.wait_for_subscribers(feed.meas, proc=proc, timeout=180)

    def tracking():
        feed()
        return any(s.mode == 'tracking' for s in status)

    wait_for(tracking, timeout=60, what='tracking', proc=proc)
    client = ActionClient(n.node, Order, graph.ORDER_ACTION)
    wait_for(lambda: client.server_is_ready(), timeout=60, what='the action server', proc=proc)
    return proc, client, status, feed


def _send(client, wait_for, feed, proc, feedback=None, **goal):
    fut = client.send_goal_async(Order.Goal(**goal), feedback_callback=feedback)

    def done():
        feed()
        return fut.done()

    wait_for(done, timeout=30, what='the goal response', proc=proc)
    return fut.result()


def _result(handle, wait_for, feed, proc, timeout=60):
    fut = handle.get_result_async()

    def done():
        feed()
        return fut.done()

    wait_for(done, timeout=timeout, what='the result', proc=proc)
    return fut.result()


def test_an_invalid_goal_is_rejected_with_its_reason(setup, wait_for):
    proc, client, status, feed = setup
    k = len(status)
    handle = _send(client, wait_for, feed, proc, set_depth=True, depth=-5.0)
    assert not handle.accepted
    wait_for(
        lambda: (feed(), any(any('goal rejected' in f for f in s.faults) for s in status[k:]))[1],
        timeout=30,
        what='the reason in the status',
        proc=proc,
    )
    reason = [f for s in status[k:] for f in s.faults if 'goal rejected' in f][0]
    assert '-5.000 m' in reason and ' ft' not in reason, reason
    assert not _send(client, wait_for, feed, proc).accepted  # nothing ordered


def test_a_goal_at_the_present_depth_settles_and_reports(setup, wait_for):
    proc, client, status, feed = setup
    fbs = []
    handle = _send(client, wait_for, feed, proc, feedback=fbs.append, set_depth=True, depth=30.48, settle_window=0.5)
    assert handle.accepted
    res = _result(handle, wait_for, feed, proc)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res
    r = res.result
    assert r.settled and r.message == 'settled' and r.settle_time >= 0.0
    assert r.depth_overshoot == pytest.approx(0.0, abs=1e-6)
    assert fbs and fbs[-1].feedback.time_to_go == 0.0 and fbs[-1].feedback.depth_reference == pytest.approx(30.48)


@pytest.mark.parametrize('setup', ['shaped', 'thesis'], indirect=True)
def test_a_cancel_brings_the_reference_to_rest_with_bounded_deceleration(setup, wait_for):
    from sub_autopilot.goal import CANCEL_DECEL_DEPTH_M_S2

    proc, client, status, feed = setup
    fbs = []
    handle = _send(client, wait_for, feed, proc, feedback=fbs.append, set_depth=True, depth=80.0, depth_rate=0.1)
    assert handle.accepted
    wait_for(lambda: (feed(), len(fbs) >= 5)[1], timeout=30, what='feedback', proc=proc)
    ttg = [f.feedback.time_to_go for f in fbs]
    assert 480.0 < ttg[0] <= (80.0 - 30.48) / 0.1 + 1e-6 and ttg[-1] < ttg[0]  # a ramp at 0.1 m/s
    cancel = handle.cancel_goal_async()
    wait_for(lambda: (feed(), cancel.done())[1], timeout=30, what='the cancel answer', proc=proc)
    ref_at_cancel = fbs[-1].feedback.depth_reference
    res = _result(handle, wait_for, feed, proc)
    assert res.status == GoalStatus.STATUS_CANCELED and res.result.message == 'canceled'
    # The reference comes to rest (shaped mode: braking at the shaping acceleration; thesis
    # mode: at CANCEL_DECEL_DEPTH_M_S2) without turning back, a little beyond where it was.
    k = len(status)

    def at_rest():
        feed()
        refs = [s.depth_reference for s in status[k:]]
        return len(refs) >= 10 and max(refs[-10:]) - min(refs[-10:]) < 1e-9

    wait_for(at_rest, timeout=60, what='the reference at rest', proc=proc)
    refs = [s.depth_reference for s in status[k:]]
    assert all(b >= a - 1e-9 for a, b in zip(refs, refs[1:])), refs  # never back
    travel = refs[-1] - ref_at_cancel
    assert 0.0 < travel < 0.1**2 / (2 * CANCEL_DECEL_DEPTH_M_S2) + 0.05, travel


def test_a_new_goal_or_a_topic_order_preempts_the_active_goal(setup, ros_node, wait_for):
    proc, client, status, feed = setup
    first = _send(client, wait_for, feed, proc, set_depth=True, depth=80.0, depth_rate=0.1)
    second = _send(client, wait_for, feed, proc, set_heading=True, heading=0.2, heading_rate=0.001)
    assert first.accepted and second.accepted
    r1 = _result(first, wait_for, feed, proc)
    assert r1.status == GoalStatus.STATUS_ABORTED and r1.result.message == 'preempted'
    topic = ros_node.publisher(graph.HEADING_ORDER.name, HeadingOrder, graph.HEADING_ORDER.writer.profile())
    ros_node.wait_for_subscribers(topic, proc=proc)
    topic.publish(HeadingOrder(heading=math.radians(5.0)))
    r2 = _result(second, wait_for, feed, proc)
    assert r2.status == GoalStatus.STATUS_ABORTED and r2.result.message == 'preempted'


def test_sub_order_sends_a_goal_waits_for_the_result_and_shows_progress(setup, ros_env, wait_for):
    import subprocess

    proc, client, status, feed = setup
    exe = REPO / 'install' / 'sub_autopilot' / 'lib' / 'sub_autopilot' / 'sub-order'
    p = subprocess.Popen(
        [str(exe), '--action', '--wait', '--depth-ft', '100', '--settle-window-s', '2', '--timeout-s', '60'],
        env=dict(ros_env),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for(lambda: (feed(), p.poll() is not None)[1], timeout=120, what='sub-order to finish', proc=proc)
    out, err = p.communicate()
    assert p.returncode == 0, out + err
    assert 'goal accepted' in out and 'time to go' in out and 'result: settled; settled True' in out, out
    bad = subprocess.run(
        [str(exe), '--action', '--depth-ft', '-20', '--timeout-s', '60'],
        env=dict(ros_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 1 and 'goal rejected' in bad.stderr, bad.stdout + bad.stderr
