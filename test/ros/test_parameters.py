"""Parameters declared once (sub_autopilot/nodes/config.py), over DDS: ``ros2 param set`` works or is
refused with a reason, run-time changes take effect at once, an unknown parameter is an error.
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest
import yaml

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from sub_interfaces.msg import ControllerStatus, DepthOrder, SurfaceDeflections, VehicleState  # noqa: E402

from sub_autopilot import graph  # noqa: E402
from sub_autopilot.nodes.config import ControllerConfig  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'
EXE_DIR = REPO / 'install' / 'sub_autopilot' / 'lib' / 'sub_autopilot'
REALTIME = {'time_mode': 'realtime', 'use_sim_time': False, 'autostart': True}


def _set(ros_node, wait_for, client, name, value, proc):
    fut = client.set_parameters([Parameter(name, value=value)])
    wait_for(fut.done, timeout=30, what=f'set {name}', proc=proc)
    r = fut.result().results[0]
    return r.successful, r.reason


@pytest.fixture
def controller(ros_process, ros_node, wait_for):
    n = ros_node
    feed = n.controller_inputs()
    status = n.collect(graph.CONTROLLER_STATUS.name, ControllerStatus, graph.STATUS.profile())
    # The thesis order mode: an accepted order is the reference at once (shaped references
    # take tens of seconds of wall time to get there in real time).
    proc = ros_process(
        'controller_node', params_file=PARAMS / 'controller.yaml', params=dict(REALTIME, order_mode='thesis')
    )
    n.wait_for_subscribers(feed.meas, proc=proc, timeout=180)
    client = AsyncParameterClient(n.node, 'controller')
    wait_for(client.services_are_ready, timeout=60, what='parameter services', proc=proc)
    return proc, client, status, feed


@pytest.fixture
def realtime_graph(ros_process, ros_node, wait_for):
    """Plant (linear), actuator and controller on wall timers: a boat that really moves, so the
    controller's measurement monitor sees a plausible vehicle (a fixed fake measurement with
    still surfaces reads as a frozen or stuck sensor once the boat manoeuvres)."""
    n = ros_node
    status = n.collect(graph.CONTROLLER_STATUS.name, ControllerStatus, graph.STATUS.profile())
    plant = ros_process('plant_node', params_file=PARAMS / 'plant.yaml', params=dict(REALTIME, plant='linear'))
    actuator = ros_process('actuator_node', params_file=PARAMS / 'actuator.yaml', params=REALTIME)
    proc = ros_process(
        'controller_node', params_file=PARAMS / 'controller.yaml', params=dict(REALTIME, order_mode='thesis')
    )
    client = AsyncParameterClient(n.node, 'controller')
    wait_for(client.services_are_ready, timeout=60, what='parameter services', proc=proc)
    for p in (plant, actuator):
        assert p.poll() is None, p.output()[-2000:]
    return proc, client, status, lambda: None


def _wait_status(wait_for, status, feed, pred, what, proc, start=0):
    def ok():
        feed()
        return any(pred(s) for s in status[start:])

    wait_for(ok, timeout=60, what=what, proc=proc)


def test_read_only_and_bad_values_are_refused_with_a_reason(controller, ros_node, wait_for):
    proc, client, status, feed = controller
    for name, value, word in (
        ('time_mode', 'bogus', 'read-only'),
        ('period_s', -1.0, 'read-only'),
        ('safe_state', 'banana', 'neutral'),
        ('max_depth_m', -5.0, 'out of range'),
        ('measurement_timeout_s', 'soon', 'must be a double'),
    ):
        ok, reason = _set(ros_node, wait_for, client, name, value, proc)
        assert not ok and word in reason, (name, value, reason)
    ok, reason = _set(ros_node, wait_for, client, 'min_depth_m', 400.0, proc)  # above max_depth_m
    assert not ok and 'min_depth_m < max_depth_m' in reason, reason
    # descriptors say what the code knows (what `ros2 param describe` shows)
    fut = client.describe_parameters(['max_depth_m', 'time_mode'])
    wait_for(fut.done, timeout=30, what='describe', proc=proc)
    d_max, d_mode = fut.result().descriptors
    assert not d_max.read_only and d_max.floating_point_range[0].to_value == pytest.approx(3000.0)
    assert d_mode.read_only and 'lockstep' in d_mode.description


def test_lowering_max_depth_takes_effect_at_once_and_rejects_the_order_in_force(realtime_graph, ros_node, wait_for):
    proc, client, status, feed = realtime_graph
    n = ros_node
    depth = n.publisher(graph.DEPTH_ORDER.name, DepthOrder, graph.DEPTH_ORDER.writer.profile())
    # /diagnostics is read from the start, so the WARN window below cannot pass before the
    # subscription is matched (discovery is slow on a loaded machine)
    diags = ros_node.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())
    _wait_status(wait_for, status, feed, lambda s: s.mode == 'tracking', 'tracking', proc)
    wait_for(lambda: len(diags) > 0, timeout=60, what='a first /diagnostics message', proc=proc)
    depth.publish(DepthOrder(depth=80.0))
    _wait_status(wait_for, status, feed, lambda s: s.depth_reference > 31.0, 'the 80 m order in force', proc)
    ok, reason = _set(n, wait_for, client, 'max_depth_m', 50.0, proc)
    assert ok, reason
    k = len(status)
    _wait_status(
        wait_for,
        status,
        feed,
        lambda s: any('outside the new envelope' in f for f in s.faults),
        'the order in force reported as rejected',
        proc,
        start=k,
    )
    rejected = [s for s in status[k:] if any('outside the new envelope' in f for f in s.faults)][0]
    text = next(f for f in rejected.faults if 'outside the new envelope' in f)
    assert '80.000 m' in text and '[0, 50] m' in text, text
    # the present depth (measured, inside the envelope) is held: the reference comes back to it
    held = re.search(r'holding the present depth ([0-9.]+) m', text)
    assert held, text
    held_m = float(held.group(1))
    assert 30.0 < held_m < 50.0, text
    _wait_status(
        wait_for,
        status,
        feed,
        lambda s: abs(s.depth_reference - held_m) < 1e-3,
        'the present depth held',
        proc,
        start=k,
    )
    # and the new limit is in effect for the next order: 60 m is refused, in metres
    k = len(status)
    depth.publish(DepthOrder(depth=60.0))
    _wait_status(
        wait_for,
        status,
        feed,
        lambda s: any('rejected' in f for f in s.faults),
        'the 60 m order refused',
        proc,
        start=k,
    )
    faults = [f for s in status[k:] for f in s.faults if 'rejected' in f]
    assert any(' m' in f for f in faults) and not any(' ft' in f for f in faults), faults
    # the status keeps the last rejection until the next accepted order ...
    # ... and /diagnostics says WARN with it (for 10 s after the rejection)
    first = next(i for i in range(k, len(status)) if any('60.000 m' in f for f in status[i].faults))
    _wait_status(wait_for, status, feed, lambda s: len(status) >= first + 4, '3 more status', proc)
    assert all(any('60.000 m' in f for f in s.faults) for s in status[first : first + 4]), status[-1].faults
    wait_for(
        lambda: any(
            st.level == DiagnosticStatus.WARN and '60.000 m' in st.message
            for d in diags
            for st in d.status
            if st.name.startswith('controller:')
        ),
        timeout=15,
        what='WARN on /diagnostics after the rejection',
        proc=proc,
    )
    depth.publish(DepthOrder(depth=40.0))  # accepted: the rejection is cleared
    k = len(status)
    _wait_status(
        wait_for, status, feed, lambda s: abs(s.depth_reference - 40.0) < 1e-6, 'the 40 m order', proc, start=k
    )
    _wait_status(
        wait_for,
        status,
        feed,
        lambda s: not any('rejected' in f for f in s.faults),
        'the rejection cleared by the accepted order',
        proc,
        start=k,
    )


def test_measurement_timeout_and_safe_state_take_effect_at_once(controller, ros_node, wait_for):
    proc, client, status, feed = controller
    _wait_status(wait_for, status, feed, lambda s: s.mode == 'tracking', 'tracking', proc)
    assert _set(ros_node, wait_for, client, 'measurement_timeout_s', 0.5, proc)[0]
    assert _set(ros_node, wait_for, client, 'safe_state', 'hold', proc)[0]
    k = len(status)
    # no more measurements: stale after 0.5 s (the core's own message names the new timeout)
    wait_for(lambda: any(s.mode == 'safe_hold' for s in status[k:]), timeout=30, what='safe hold', proc=proc)
    held = [s for s in status[k:] if s.mode == 'safe_hold'][0]
    assert any('timeout 0.5 s' in f for f in held.faults), held.faults
    fut = client.get_parameters(['safe_state', 'measurement_timeout_s'])
    wait_for(fut.done, timeout=30, what='get', proc=proc)
    assert [v.string_value for v in fut.result().values][:1] == ['hold']


def test_actuator_told_the_controller_is_lost_steps_the_safe_state_on_the_plant_tick(ros_process, ros_node, wait_for):
    """Lockstep: without a command the chain waits; once ``controller_lost_s`` is set, each period
    from it is stepped with the safe state as soon as the plant's measurement of that period is out."""
    from sub_interfaces.msg import Measurement

    from sub_autopilot.stamps import set_stamp, stamp_ns

    n = ros_node
    state = n.publisher(graph.STATE.name, VehicleState, graph.STREAM_WRITER.profile())
    meas = n.publisher(graph.MEASUREMENT.name, Measurement, graph.STREAM_WRITER.profile())
    cmd = n.publisher(graph.COMMAND.name, SurfaceDeflections, graph.STREAM_WRITER.profile())
    act = n.collect(graph.ACTUAL.name, SurfaceDeflections, graph.STREAM_READER.profile())
    proc = ros_process('actuator_node', params_file=PARAMS / 'actuator.yaml', params={'autostart': True})
    for p in (state, meas, cmd):
        n.wait_for_subscribers(p, proc=proc, timeout=60)
    client = AsyncParameterClient(n.node, 'actuator')
    wait_for(client.services_are_ready, timeout=60, what='parameter services', proc=proc)
    s0 = VehicleState()
    s0.surfaces.rudder = 0.1
    state.publish(s0)
    wait_for(lambda: act, timeout=30, what='delta_0', proc=proc)
    # One command for period 0, with the trim the controller would send (rudder -0.05 rad).
    c = SurfaceDeflections(rudder=0.2, safe_sternplane=0.0, safe_fairwater=0.0, safe_rudder=-0.05)
    cmd.publish(c)
    wait_for(lambda: len(act) >= 2, timeout=30, what='delta_1', proc=proc)
    for k in (0, 1, 2):  # the plant's ticks: nothing happens while the controller is present
        m = Measurement()
        set_stamp(m.header.stamp, k * 100_000_000)
        meas.publish(m)
    ok, reason = _set(n, wait_for, client, 'controller_lost_s', -2.0, proc)
    assert not ok and 'out of range' in reason, reason
    assert len(act) == 2
    assert _set(n, wait_for, client, 'controller_lost_s', 0.1, proc)[0]
    # Periods 1 and 2 (the plant has published both) are stepped with the trim, then it waits.
    wait_for(lambda: len(act) >= 4, timeout=30, what='the safe state stepped', proc=proc)
    assert [stamp_ns(m.header.stamp) for m in act] == [k * 100_000_000 for k in range(4)]
    assert act[2].rudder < act[1].rudder  # turning towards the trim at -0.05 rad
    assert all(math.isnan(m.safe_rudder) for m in act)  # an actual deflection carries no safe state


def test_an_unknown_parameter_in_a_params_file_fails_configure_with_one_line(ros_env, tmp_path):
    bad = tmp_path / 'typo.yaml'
    bad.write_text(yaml.safe_dump({'controller': {'ros__parameters': {'max_dept_m': 100.0}}}))
    out = subprocess.run(
        [
            str(EXE_DIR / 'controller_node'),
            '--ros-args',
            '--params-file',
            str(PARAMS / 'controller.yaml'),
            '--params-file',
            str(bad),
            '-p',
            'autostart:=true',
        ],
        env=dict(ros_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stdout + out.stderr
    err = [ln for ln in out.stderr.splitlines() if ln.startswith('error:')]
    assert len(err) == 1 and 'max_dept_m' in err[0] and 'unknown parameter' in err[0], out.stderr
    assert 'Traceback' not in out.stderr


def test_a_value_that_does_not_fit_in_a_params_file_fails_configure_with_its_reason(ros_env, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'controller': {'ros__parameters': {'safe_state': 'banana', 'period_s': 5}}}))
    out = subprocess.run(
        [str(EXE_DIR / 'controller_node'), '--ros-args', '--params-file', str(bad), '-p', 'autostart:=true'],
        env=dict(ros_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stdout + out.stderr
    assert 'safe_state' in out.stderr and 'banana' in out.stderr and 'Traceback' not in out.stderr, out.stderr


def test_the_runner_checks_its_overrides_against_the_same_dataclasses():
    from sub_autopilot.errors import ConfigError

    assert ControllerConfig.overrides(max_depth_m=100) == {'max_depth_m': 100.0}
    with pytest.raises(ConfigError, match='max_dept_m'):
        ControllerConfig.overrides(max_dept_m=100.0)
    with pytest.raises(ConfigError, match='safe_state'):
        ControllerConfig.overrides(safe_state='banana')
    assert math.isclose(ControllerConfig().max_depth_m, 304.8)


def test_core_messages_reach_the_graph_in_metres():
    from sub_autopilot.nodes.controller import si_text

    assert (
        si_text('depth order 196.85039370078738 ft is outside the operating envelope [0.0, 164.04199475065616] ft')
        == 'depth order 60.000 m is outside the operating envelope [0, 50] m'
    )
    assert si_text('rate 3.2808398950131235 ft/s') == 'rate 1.000 m/s'
    assert si_text('heading 0.5 rad') == 'heading 0.5 rad'


def test_the_recorder_size_cap_stops_writing_and_raising_it_at_run_time_resumes(
    ros_process, ros_node, wait_for, tmp_path
):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sub_interfaces.msg import Measurement
    from sub_autopilot import bagio

    n = ros_node
    bag = tmp_path / 'capped.mcap'
    pub = n.publisher(graph.MEASUREMENT.name, Measurement, graph.STREAM_WRITER.profile())
    diags = n.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())
    rec = ros_process(
        'recorder_node',
        params_file=PARAMS / 'recorder.yaml',
        params={'autostart': True, 'bag_path': str(bag), 'max_bag_size_mb': 0.002, 'flush_interval_s': 0.05},
    )
    n.wait_for_subscribers(pub, proc=rec)

    def capped():
        pub.publish(Measurement())
        return any(
            st.name == 'recorder' and st.level == DiagnosticStatus.WARN and 'max_bag_size_mb' in st.message
            for d in diags
            for st in d.status
        )

    wait_for(capped, timeout=60, what='the cap reached (WARN)', proc=rec)
    client = AsyncParameterClient(n.node, 'recorder')
    wait_for(client.services_are_ready, timeout=60, what='parameter services', proc=rec)
    assert _set(n, wait_for, client, 'max_bag_size_mb', 0.0, rec)[0]  # no cap: writing resumes
    k = len(diags)
    wait_for(
        lambda: (
            pub.publish(Measurement()),
            any(st.name == 'recorder' and st.message == 'recording' for d in diags[k:] for st in d.status),
        )[1],
        timeout=30,
        what='recording again',
        proc=rec,
    )
    assert rec.stop() == 0 and bagio.is_complete(bag)


def test_realtime_actuator_drives_the_surfaces_to_the_trim_when_the_commands_stop(ros_process, ros_node, wait_for):
    """Realtime watchdog: no command for command_timeout_s -> the trim sent with the last command,
    reported on /diagnostics as ERROR."""
    n = ros_node
    state = n.publisher(graph.STATE.name, VehicleState, graph.STREAM_WRITER.profile())
    cmd = n.publisher(graph.COMMAND.name, SurfaceDeflections, graph.STREAM_WRITER.profile())
    act = n.collect(graph.ACTUAL.name, SurfaceDeflections, graph.STREAM_READER.profile())
    diag = n.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.DIAGNOSTICS.reader.profile())
    proc = ros_process(
        'actuator_node',
        params_file=PARAMS / 'actuator.yaml',
        params={'autostart': True, 'time_mode': 'realtime', 'use_sim_time': False, 'command_timeout_s': 0.3},
    )
    for p in (state, cmd):
        n.wait_for_subscribers(p, proc=proc, timeout=60)
    state.publish(VehicleState())  # surfaces at 0
    wait_for(lambda: act, timeout=30, what='the actuator running', proc=proc)
    # A command to 0.3 rad rudder with the trim at -0.1 rad, then silence.
    cmd.publish(SurfaceDeflections(rudder=0.3, safe_sternplane=0.0, safe_fairwater=0.0, safe_rudder=-0.1))

    def errors():
        return [
            st.message
            for d in diag
            for st in d.status
            if st.name.startswith('actuator') and st.level == DiagnosticStatus.ERROR
        ]

    wait_for(lambda: errors(), timeout=60, what='the watchdog ERROR', proc=proc)
    assert 'no command for' in errors()[0] and 'trim' in errors()[0], errors()
    # The surfaces turned back towards the trim: the rudder ends below its largest deflection.
    wait_for(lambda: act[-1].rudder < max(m.rudder for m in act) - 1e-6, timeout=60, what='towards trim', proc=proc)
    assert max(m.rudder for m in act) > 0.0
