"""Each node of the graph through its managed-node lifecycle, over DDS (lifecycle services).

Every test starts an installed executable without ``autostart`` and drives it with
``/<node>/change_state`` and ``/<node>/get_state`` from the test node, as the runner and
launch_ros do: unconfigured -> configure -> inactive -> activate -> active -> deactivate ->
inactive -> cleanup -> unconfigured -> shutdown -> finalized (the process then exits 0).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from sub_interfaces.msg import Measurement, SurfaceDeflections, VehicleState  # noqa: E402

from sub_autopilot import graph  # noqa: E402
from sub_autopilot.stamps import stamp_ns  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'


class Lifecycle:
    """Client of one node's lifecycle services."""

    def __init__(self, ros_node, wait_for, name, proc):
        self.n, self.wait_for, self.name, self.proc = ros_node, wait_for, name, proc
        self.change_client = ros_node.node.create_client(ChangeState, f'/{name}/change_state')
        self.state_client = ros_node.node.create_client(GetState, f'/{name}/get_state')
        wait_for(
            lambda: self.change_client.service_is_ready() and self.state_client.service_is_ready(),
            timeout=120,
            what=f'{name} lifecycle services',
            proc=proc,
        )

    def _call(self, client, req):
        fut = client.call_async(req)
        self.wait_for(fut.done, timeout=120, what=f'{self.name} service answer', proc=self.proc)
        return fut.result()

    def state(self) -> str:
        return self._call(self.state_client, GetState.Request()).current_state.label

    def change(self, label) -> bool:
        req = ChangeState.Request()
        req.transition.label = label
        return self._call(self.change_client, req).success


def _walk_down_and_finalize(lc, proc):
    assert lc.change('deactivate') and lc.state() == 'inactive'
    assert lc.change('cleanup') and lc.state() == 'unconfigured'
    assert lc.change('configure') and lc.state() == 'inactive'  # configurable again
    assert lc.change('shutdown')
    assert proc.wait(timeout=30) == 0, proc.output()


def test_plant_lockstep_publishes_y0_only_when_activated_then_walks_the_whole_lifecycle(
    ros_process, ros_node, wait_for
):
    n = ros_node
    meas = n.collect(graph.MEASUREMENT.name, Measurement, graph.STREAM_READER.profile())
    proc = ros_process('plant_node', params_file=PARAMS / 'plant.yaml', params={'plant': 'linear'})
    lc = Lifecycle(n, wait_for, 'plant', proc)
    assert lc.state() == 'unconfigured'
    assert n.node.count_publishers(graph.MEASUREMENT.name) == 0  # nothing is built before configure
    assert lc.change('configure') and lc.state() == 'inactive'
    n.wait_for_publishers(graph.MEASUREMENT.name, proc=proc)
    wait_for(lambda: n.node.get_publishers_info_by_topic(graph.MEASUREMENT.name), what='the writer', proc=proc)
    assert meas == []  # inactive: no output
    assert lc.change('activate') and lc.state() == 'active'
    wait_for(lambda: meas, timeout=30, what='y_0 after activation', proc=proc)
    assert stamp_ns(meas[0].header.stamp) == 0  # the run starts at t = 0
    assert meas[0].depth == pytest.approx(30.48)
    _walk_down_and_finalize(lc, proc)


def test_actuator_starts_from_the_plant_state_once_active(ros_process, ros_node, wait_for):
    n = ros_node
    state = n.publisher(graph.STATE.name, VehicleState, graph.STREAM_WRITER.profile())
    act = n.collect(graph.ACTUAL.name, SurfaceDeflections, graph.STREAM_READER.profile())
    proc = ros_process('actuator_node', params_file=PARAMS / 'actuator.yaml')
    lc = Lifecycle(n, wait_for, 'actuator', proc)
    assert lc.change('configure') and lc.state() == 'inactive'
    n.wait_for_subscribers(state, proc=proc)
    s = VehicleState()
    s.surfaces.sternplane = math.radians(3.0)
    state.publish(s)  # kept while inactive
    assert lc.change('activate') and lc.state() == 'active'
    wait_for(lambda: act, timeout=30, what='delta_0 from the state received while inactive', proc=proc)
    assert act[0].sternplane == pytest.approx(math.radians(3.0))
    assert stamp_ns(act[0].header.stamp) == 0
    _walk_down_and_finalize(lc, proc)


def test_controller_builds_its_compensator_in_configure_and_steps_only_when_active(ros_process, ros_node, wait_for):
    n = ros_node
    meas = n.publisher(graph.MEASUREMENT.name, Measurement, graph.STREAM_WRITER.profile())
    act = n.publisher(graph.ACTUAL.name, SurfaceDeflections, graph.STREAM_WRITER.profile())
    cmd = n.collect(graph.COMMAND.name, SurfaceDeflections, graph.STREAM_READER.profile())
    proc = ros_process('controller_node', params_file=PARAMS / 'controller.yaml')
    lc = Lifecycle(n, wait_for, 'controller', proc)
    assert n.node.count_subscribers(graph.MEASUREMENT.name) == 0
    assert lc.change('configure') and lc.state() == 'inactive'
    n.wait_for_subscribers(meas, proc=proc)
    n.wait_for_subscribers(act, proc=proc)
    # y_0 and delta_0 while inactive: they wait in the stamp join, no command goes out ...
    meas.publish(Measurement(depth=30.48, speed=20 * 1852 / 3600))
    act.publish(SurfaceDeflections())
    assert lc.change('activate') and lc.state() == 'active'
    # ... until activation, which steps on them: u_0, stamped t = 0.
    wait_for(lambda: cmd, timeout=30, what='u_0 after activation', proc=proc)
    assert [stamp_ns(c.header.stamp) for c in cmd] == [0]
    _walk_down_and_finalize(lc, proc)


def test_recorder_creates_its_bag_in_configure_and_closes_it_in_cleanup(ros_process, ros_node, wait_for, tmp_path):
    from sub_autopilot import bagio

    n = ros_node
    bag = tmp_path / 'lc.mcap'
    pub = n.publisher(graph.MEASUREMENT.name, Measurement, graph.STREAM_WRITER.profile())
    proc = ros_process('recorder_node', params_file=PARAMS / 'recorder.yaml', params={'bag_path': str(bag)})
    lc = Lifecycle(n, wait_for, 'recorder', proc)
    assert not bag.exists()
    assert lc.change('configure') and lc.state() == 'inactive'
    assert bag.exists() and not bagio.is_complete(bag)
    assert lc.change('activate')
    n.wait_for_subscribers(pub, proc=proc)
    diags = n.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())
    for i in range(5):
        pub.publish(Measurement(heading=float(i)))

    def recorded():
        for d in diags:
            for st in d.status:
                if st.name == 'recorder':
                    v = {kv.key: kv.value for kv in st.values}
                    if int(v.get(f'count {graph.MEASUREMENT.name}', 0)) >= 5:
                        return True
        return False

    wait_for(recorded, timeout=30, what='5 recorded measurements', proc=proc)
    assert lc.change('deactivate') and lc.change('cleanup') and lc.state() == 'unconfigured'
    assert bagio.is_complete(bag)  # closed by cleanup
    assert lc.change('shutdown')
    assert proc.wait(timeout=30) == 0, proc.output()


@pytest.mark.parametrize(
    'node,bad', [('plant', {'plant': 'banana'}), ('controller', {'schedule': 'no_such_design.yaml'})]
)
def test_a_bad_parameter_fails_configure_with_its_reason_and_the_node_stays_unconfigured(
    node, bad, ros_process, ros_node, wait_for
):
    n = ros_node
    diags = n.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())
    proc = ros_process(f'{node}_node', params_file=PARAMS / f'{node}.yaml', params=bad)
    lc = Lifecycle(n, wait_for, node, proc)
    assert not lc.change('configure')
    assert lc.state() == 'unconfigured' and proc.poll() is None
    word = next(iter(bad.values()))
    word = word[0] if isinstance(word, list) else word
    assert 'configure failed: ' in proc.output() and word in proc.output(), proc.output()
    wait_for(
        lambda: any(
            st.level == DiagnosticStatus.ERROR and word in st.message
            for d in diags
            for st in d.status
            if st.name.startswith(f'{node}:')
        ),
        timeout=30,
        what='the reason on /diagnostics as ERROR',
        proc=proc,
    )
    assert lc.change('shutdown')
    assert proc.wait(timeout=30) == 0, proc.output()
