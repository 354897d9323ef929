"""SIGTERM and SIGINT end every node cleanly (exit 0, bag closed), in both time modes.

Each test starts an installed executable with ``autostart`` (configured and active), waits
until its diagnostics say ``active`` (so a lockstep node is inside its fast loop), sends the
signal and checks the exit code and the output (no traceback).  ``SIGINT ignored at start``
is what a non-interactive shell does to ``node &``: rclpy's handler still ends the node.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from sub_autopilot import bagio, graph  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params'
EXE_DIR = REPO / 'install' / 'sub_autopilot' / 'lib' / 'sub_autopilot'
NODES = ('plant', 'controller', 'actuator', 'recorder')


def _start(node, mode, tmp_path, ros_env, ignore_sigint=False):
    params = ['-p', 'autostart:=true', '-p', f'time_mode:={mode}'] if node != 'recorder' else ['-p', 'autostart:=true']
    if node == 'recorder':
        params += ['-p', f'bag_path:={tmp_path / "sig.mcap"}', '-p', f'use_sim_time:={str(mode == "lockstep").lower()}']
    else:
        params += ['-p', f'use_sim_time:={str(mode == "lockstep").lower()}']
    if node == 'plant':
        params += ['-p', 'plant:=linear']
    argv = [str(EXE_DIR / f'{node}_node'), '--ros-args', '--params-file', str(PARAMS / f'{node}.yaml')] + params
    if ignore_sigint:  # as `node &` in a non-interactive shell
        argv = ['bash', '-c', 'trap "" INT; exec "$@"', 'bash'] + argv
    log = open(tmp_path / f'{node}.log', 'wb')
    p = subprocess.Popen(
        argv, env=dict(ros_env), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    return p, tmp_path / f'{node}.log'


def _wait_active(ros_node, wait_for, node, proc, log):
    diags = ros_node.collect(graph.DIAGNOSTICS.name, DiagnosticArray, graph.STATUS.profile())

    def active():
        if proc.poll() is not None:
            pytest.fail(f'{node} exited with {proc.returncode}:\n{log.read_text(errors="replace")[-3000:]}')
        return any(
            kv.key == 'lifecycle_state' and kv.value == 'active'
            for d in diags
            for st in d.status
            if st.name.split(':')[0] == node
            for kv in st.values
        )

    wait_for(active, timeout=120, what=f'{node} active')


def _end(proc, sig, log):
    os.killpg(proc.pid, sig)
    try:
        code = proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        pytest.fail(f'still running 30 s after {sig!r}:\n{log.read_text(errors="replace")[-3000:]}')
    out = log.read_text(errors='replace')
    return code, out


def _check_clean_end(node, mode, sig, ros_env, ros_node, wait_for, tmp_path, ignore_sigint=False):
    proc, log = _start(node, mode, tmp_path, ros_env, ignore_sigint=ignore_sigint)
    _wait_active(ros_node, wait_for, node, proc, log)
    code, out = _end(proc, sig, log)
    assert code == 0, out[-3000:]
    assert 'Traceback' not in out and 'RCLError' not in out, out[-3000:]
    if node == 'recorder':
        assert bagio.is_complete(tmp_path / 'sig.mcap')


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
@pytest.mark.parametrize('node', NODES)
def test_sigterm_ends_the_node_with_exit_0(node, mode, ros_env, ros_node, wait_for, tmp_path):
    _check_clean_end(node, mode, signal.SIGTERM, ros_env, ros_node, wait_for, tmp_path)


@pytest.mark.parametrize('node', NODES)
def test_sigint_ends_the_node_also_when_sigint_was_ignored_at_start(node, ros_env, ros_node, wait_for, tmp_path):
    _check_clean_end(node, 'lockstep', signal.SIGINT, ros_env, ros_node, wait_for, tmp_path, ignore_sigint=True)
