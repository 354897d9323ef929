"""The graph's nodes (plant, controller, actuator) as installed executables over DDS.

Each test starts ``install/sub_autopilot/lib/sub_autopilot/<exe>`` (what ``ros2 run`` runs)
with ``--params-file config/params/<node>.yaml`` and talks to it from a test node in this
process (see test/ros/conftest.py).  At most three processes take part in a test (plus the
test node): Fast DDS's LOCALHOST discovery only reaches four participants per domain.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sub_interfaces.msg import (
    ControllerStatus,
    DepthOrder,
    HeadingOrder,
    Measurement,  # noqa: E402
    SurfaceDeflections,
    VehicleState,
)
from nav_msgs.msg import Odometry  # noqa: E402

from sub_autopilot import graph  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'
EXE = {'plant': 'plant_node', 'controller': 'controller_node', 'actuator': 'actuator_node'}
REALTIME = {'time_mode': 'realtime', 'use_sim_time': False, 'autostart': True}  # no lifecycle manager here


def _file_params(node):
    data = yaml.safe_load((PARAMS / f'{node}.yaml').read_text())
    assert list(data) == [node], f'{node}.yaml must hold exactly the node {node!r}'
    return data[node]['ros__parameters']


def _value(pv):
    t = pv.type
    return {
        ParameterType.PARAMETER_BOOL: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: pv.double_value,
        ParameterType.PARAMETER_STRING: pv.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: list(pv.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: list(pv.string_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: list(pv.integer_array_value),
    }.get(t)


@pytest.mark.parametrize('node', sorted(EXE))
def test_node_starts_from_its_parameter_file(node, ros_process, ros_node, wait_for):
    """Every parameter of config/params/<node>.yaml is declared by the node, with the file's value."""
    proc = ros_process(EXE[node], params_file=PARAMS / f'{node}.yaml', params=REALTIME)
    expected = dict(_file_params(node), **REALTIME)
    client = AsyncParameterClient(ros_node.node, node)
    wait_for(lambda: client.services_are_ready(), timeout=120, what=f'{node} parameter services', proc=proc)
    names = sorted(expected)
    fut = client.get_parameters(names)
    wait_for(fut.done, timeout=30, what=f'{node} parameters', proc=proc)
    values = fut.result().values
    assert len(values) == len(names)
    for name, pv in zip(names, values):
        assert pv.type != ParameterType.PARAMETER_NOT_SET, f'{node} does not declare {name!r} (in its file)'
        want, got = expected[name], _value(pv)
        if isinstance(want, float):
            assert got == pytest.approx(want), name
        else:
            assert got == want, name


def test_realtime_graph_flows_and_obeys_an_order(ros_process, ros_node, wait_for):
    """Plant, actuator and controller on wall timers: measurements, commands, actual deflections,
    status and odometry flow; the controller follows a transient-local order sent before it started."""
    n = ros_node
    heading = n.publisher('/sub/orders/heading', HeadingOrder, graph.ORDER_WRITER.profile())
    depth = n.publisher('/sub/orders/depth', DepthOrder, graph.ORDER_WRITER.profile())
    heading.publish(HeadingOrder(heading=math.radians(10.0)))
    depth.publish(DepthOrder(depth=100.0 * 0.3048))
    meas = n.collect('/sub/measurement', Measurement, graph.STREAM_READER.profile())
    odom = n.collect('/sub/odom', Odometry, graph.STATUS.profile())
    cmd = n.collect('/sub/surfaces/command', SurfaceDeflections, graph.STREAM_READER.profile())
    act = n.collect('/sub/surfaces/actual', SurfaceDeflections, graph.STREAM_READER.profile())
    status = n.collect('/sub/controller/status', ControllerStatus, graph.STATUS.profile())
    plant = ros_process('plant_node', params_file=PARAMS / 'plant.yaml', params=dict(REALTIME, plant='linear'))
    actuator = ros_process('actuator_node', params_file=PARAMS / 'actuator.yaml', params=REALTIME)
    # The thesis order mode: the reference is the order at once (the shaped mode's references
    # are tested through the lockstep graph, test/sil).
    ctl = ros_process(
        'controller_node', params_file=PARAMS / 'controller.yaml', params=dict(REALTIME, order_mode='thesis')
    )
    wait_for(lambda: len(meas) >= 5, timeout=60, what='measurements', proc=plant)
    assert meas[0].header.frame_id == 'map_ned'
    assert meas[0].depth == pytest.approx(30.48, abs=1e-6)  # initial_depth_m of plant.yaml
    assert meas[0].speed == pytest.approx(20.0 * 1852 / 3600, rel=0.02)
    wait_for(lambda: len(act) >= 5, timeout=60, what='actual deflections', proc=actuator)
    wait_for(lambda: any(s.mode == 'tracking' for s in status), timeout=180, what='tracking status', proc=ctl)
    wait_for(lambda: len(cmd) >= 5, timeout=30, what='commands', proc=ctl)
    tracking = [s for s in status if s.mode == 'tracking']
    assert tracking[-1].heading_reference == pytest.approx(math.radians(10.0))
    assert tracking[-1].depth_reference == pytest.approx(30.48)
    # The rudder command turns the boat to starboard (+psi): negative rudder (+rudder turns to port).
    try:
        wait_for(lambda: min(c.rudder for c in cmd) < -math.radians(1.0), timeout=60, what='a starboard rudder command')
    except BaseException:
        seen = sorted({(s.mode, tuple(s.faults)) for s in status})
        print(f'statuses seen: {seen}; rudder commands {[round(c.rudder, 4) for c in cmd[-20:]]}')
        print(ctl.output()[-3000:])
        raise
    assert odom and (odom[-1].header.frame_id, odom[-1].child_frame_id) == ('map_ned', 'base_link_fsd')


def test_actuator_never_passes_a_non_finite_command_and_holds_its_limits(ros_process, ros_node, wait_for):
    n = ros_node
    state = n.publisher('/sub/state', VehicleState, graph.STREAM_READER.profile())
    cmd = n.publisher('/sub/surfaces/command', SurfaceDeflections, graph.STREAM_READER.profile())
    act = n.collect('/sub/surfaces/actual', SurfaceDeflections, graph.STREAM_READER.profile())
    diags = n.collect('/diagnostics', DiagnosticArray, graph.STATUS.profile())
    proc = ros_process('actuator_node', params_file=PARAMS / 'actuator.yaml', params=REALTIME)
    n.wait_for_subscribers(state, proc=proc, timeout=60)
    n.wait_for_subscribers(cmd, proc=proc, timeout=60)

    def send_state():
        s = VehicleState()
        s.surfaces.sternplane = math.radians(2.0)
        state.publish(s)
        return bool(act)

    wait_for(send_state, timeout=30, what='the actuator to initialize from /sub/state', proc=proc)
    assert act[0].sternplane == pytest.approx(math.radians(2.0))
    bad = SurfaceDeflections(sternplane=math.nan, fairwater=math.inf, rudder=100.0)
    start = len(act)

    def flood():
        cmd.publish(bad)
        return len(act) >= start + 60

    wait_for(flood, timeout=60, what='60 deflections under bad commands', proc=proc)
    seen = act[start:]
    for m in seen:
        assert all(math.isfinite(v) for v in (m.sternplane, m.fairwater, m.rudder)), m
        assert abs(m.rudder) <= math.radians(40.0) + 1e-12
    # NaN / inf surfaces held where they were; the rudder moved at most 12 deg/s x 0.1 s per step.
    assert {round(m.sternplane, 12) for m in seen} == {round(math.radians(2.0), 12)}
    assert {m.fairwater for m in seen} == {0.0}
    steps = [abs(b.rudder - a.rudder) for a, b in zip(seen, seen[1:])]
    assert max(steps) <= math.radians(12.0) * 0.1 + 1e-12
    assert max(abs(m.rudder) for m in seen) > math.radians(5.0)
    wait_for(
        lambda: any(
            kv.key == 'rejected_commands' and int(kv.value) > 0 for d in diags for st in d.status for kv in st.values
        ),
        timeout=10,
        what='rejections reported on /diagnostics',
        proc=proc,
    )


def test_controller_rejects_a_bad_order_and_keeps_the_previous_one(ros_process, ros_node, wait_for):
    n = ros_node
    heading = n.publisher('/sub/orders/heading', HeadingOrder, graph.ORDER_WRITER.profile())
    heading.publish(HeadingOrder(heading=math.radians(20.0)))  # before the controller exists
    inputs = n.controller_inputs()
    status = n.collect('/sub/controller/status', ControllerStatus, graph.STATUS.profile())
    proc = ros_process(
        'controller_node', params_file=PARAMS / 'controller.yaml', params=dict(REALTIME, order_mode='thesis')
    )  # the reference is the order
    n.wait_for_subscribers(inputs.meas, proc=proc, timeout=180)

    def feed():
        inputs()
        return any(s.mode == 'tracking' for s in status)

    wait_for(feed, timeout=60, what='tracking', proc=proc)
    assert [s for s in status if s.mode == 'tracking'][-1].heading_reference == pytest.approx(math.radians(20.0))
    heading.publish(HeadingOrder(heading=math.nan))
    k = len(status)

    def rejected():
        feed()
        return any(any('rejected' in f for f in s.faults) for s in status[k:])

    wait_for(rejected, timeout=30, what='the NaN order reported as rejected', proc=proc)
    feed()
    wait_for(lambda: len(status) > k + 3 or not feed(), timeout=10, what='more status')
    assert status[-1].mode == 'tracking'
    assert status[-1].heading_reference == pytest.approx(math.radians(20.0))
    # Stale measurements (none for longer than the 2 s timeout) put the controller in safe hold.
    wait_for(lambda: status[-1].mode == 'safe_hold', timeout=15, what='safe_hold on stale measurements', proc=proc)
    assert any('stale' in f for f in status[-1].faults)


def test_sub_order_sends_degrees_and_feet_as_si_transient_local_orders(ros_env, ros_node, wait_for):
    import subprocess

    exe_dir = REPO / 'install' / 'sub_autopilot' / 'lib' / 'sub_autopilot'
    n = ros_node
    got_h = n.collect('/sub/orders/heading', HeadingOrder, graph.ORDER_READER.profile())
    got_d = n.collect('/sub/orders/depth', DepthOrder, graph.ORDER_READER.profile())
    out = subprocess.run(
        [
            str(exe_dir / 'sub-order'),
            '--heading-deg',
            '30',
            '--rate-deg-s',
            '0.3',
            '--depth-ft',
            '150',
            '--timeout-s',
            '60',
        ],
        env=dict(ros_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    wait_for(lambda: got_h and got_d, timeout=20, what='both orders')
    h, d = got_h[-1], got_d[-1]
    assert (h.heading, h.ramp, h.rate) == (pytest.approx(math.radians(30)), True, pytest.approx(math.radians(0.3)))
    assert (d.depth, d.ramp, d.rate) == (pytest.approx(150 * 0.3048), False, 0.0)
    assert h.header.frame_id == 'map_ned' and (h.header.stamp.sec, h.header.stamp.nanosec) == (0, 0)
    bad = subprocess.run(
        [str(exe_dir / 'sub-order'), '--rate-deg-s', '1'], env=dict(ros_env), capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and 'heading' in bad.stderr


@pytest.mark.parametrize('files', ['thesis_20kt.yaml', 'thesis'])
def test_controller_takes_a_single_design_record_or_a_schedule_file(files, ros_process, ros_node, wait_for):
    """``schedule`` naming one design record (a schedule of one design) or a schedule (``thesis``)."""
    n = ros_node
    inputs = n.controller_inputs(speed_mps=12 * 1852 / 3600)
    status = n.collect('/sub/controller/status', ControllerStatus, graph.STATUS.profile())
    proc = ros_process('controller_node', params_file=PARAMS / 'controller.yaml', params=dict(REALTIME, schedule=files))
    n.wait_for_subscribers(inputs.meas, proc=proc, timeout=180)

    def feed():
        inputs()
        return any(s.mode == 'tracking' for s in status)

    wait_for(feed, timeout=60, what='tracking', proc=proc)
    assert proc.poll() is None
    sched_kt = [s for s in status if s.mode == 'tracking'][-1].scheduled_speed * 3600 / 1852
    # One 20 kt record: the schedule is that design at every speed (12 kt clamped to 20 kt);
    # the 5/10/20 kt schedule interpolates at 12 kt.
    assert sched_kt == pytest.approx(20.0 if files == 'thesis_20kt.yaml' else 12.0, abs=1e-6)
