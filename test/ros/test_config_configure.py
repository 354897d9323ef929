"""A parameter file rcl cannot parse does not kill a managed node: over DDS, the node comes up
unconfigured, ``configure`` fails with the file's reason (also on ``/diagnostics`` as ERROR),
and the node still shuts down cleanly (issue 11, item 6)."""

from __future__ import annotations

import pytest

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402

from sub_autopilot import graph  # noqa: E402


def test_a_malformed_parameter_file_fails_configure_over_dds_with_its_reason(ros_process, ros_node, wait_for, tmp_path):
    bad = tmp_path / 'malformed.yaml'
    bad.write_text('controller:\n  ros__parameters:\n    period_s: [0.1\n', encoding='utf-8')
    diags = ros_node.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())
    proc = ros_process('controller_node', params_file=bad)
    change = ros_node.node.create_client(ChangeState, '/controller/change_state')
    state = ros_node.node.create_client(GetState, '/controller/get_state')
    wait_for(
        lambda: change.service_is_ready() and state.service_is_ready(),
        timeout=120,
        what='lifecycle services',
        proc=proc,
    )

    def call(client, req):
        fut = client.call_async(req)
        wait_for(fut.done, timeout=120, what='service answer', proc=proc)
        return fut.result()

    req = ChangeState.Request()
    req.transition.label = 'configure'
    assert not call(change, req).success
    assert call(state, GetState.Request()).current_state.label == 'unconfigured' and proc.poll() is None
    reason = 'malformed.yaml: not valid YAML'
    assert 'configure failed: parameter file' in proc.output() and reason in proc.output(), proc.output()
    assert 'Traceback' not in proc.output(), proc.output()
    wait_for(
        lambda: any(
            st.level == DiagnosticStatus.ERROR and reason in st.message
            for d in diags
            for st in d.status
            if st.name.startswith('controller:')
        ),
        timeout=30,
        what='the reason on /diagnostics as ERROR',
        proc=proc,
    )
    req.transition.label = 'shutdown'
    assert call(change, req).success
    assert proc.wait(timeout=30) == 0, proc.output()
