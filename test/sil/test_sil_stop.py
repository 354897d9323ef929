"""``sub-sil run`` stops its whole graph on SIGINT and SIGTERM (no orphaned node processes)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

pytestmark = [pytest.mark.sil, pytest.mark.ros]
REPO = Path(__file__).resolve().parents[2]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for our purpose
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except OSError:
        return False


def _started(err: Path):
    """``[(node, pid, log path)]`` of the runner's "started <node> (pid N), log PATH" lines."""
    lines = re.findall(r'started (\w+) \(pid (\d+)\), log (\S+)', err.read_text(errors='replace'))
    return [(name, int(pid), Path(log)) for name, pid, log in lines]


def _survivors(err: Path, pids) -> str:
    """What each node still alive was doing: its name, log tail, threads' states and, when
    py-spy is on PATH, its Python stacks (a failure must say which node hung, and where)."""
    started = _started(err)
    names = {pid: name for name, pid, _ in started}
    logs = {pid: log for _, pid, log in started}
    out = []
    for pid in pids:
        if not _alive(pid):
            continue
        out.append(f'--- {names.get(pid, "?")} (pid {pid}) still running')
        try:
            out.append(logs[pid].read_text(errors='replace')[-1500:])
        except (KeyError, OSError):
            pass
        for task in sorted(Path(f'/proc/{pid}/task').glob('*')):
            try:
                comm = (task / 'comm').read_text().strip()
                wchan = (task / 'wchan').read_text().strip()
                state = (task / 'stat').read_text().rsplit(')', 1)[1].split()[0]
            except OSError:
                continue
            out.append(f'thread {task.name} {comm}: state {state}, wchan {wchan}')
        spy = shutil.which('py-spy')
        if spy:
            r = subprocess.run([spy, 'dump', '--pid', str(pid)], capture_output=True, text=True, timeout=60)
            out.append(r.stdout + r.stderr)
    return '\n'.join(out)


def _start_run(tmp_path, ros_env):
    """``(process, stderr path, node pids)`` of a real-time ``sub-sil run`` once its plant is active."""
    exe = REPO / '.venv' / 'bin' / 'sub-sil'
    if not exe.is_file():
        pytest.skip(f'{exe} missing: run scripts/setup.sh')
    err = tmp_path / 'stderr.log'
    with open(err, 'wb') as f:
        p = subprocess.Popen(
            [str(exe), 'run', '--scenario', 'step', '--plant', 'linear', '--realtime', '--bag-dir', str(tmp_path)],
            env=dict(ros_env),
            stdout=subprocess.DEVNULL,
            stderr=f,
            start_new_session=True,
        )
    try:
        deadline = time.monotonic() + 180
        while 'activate: plant' not in err.read_text(errors='replace'):
            assert p.poll() is None, err.read_text(errors='replace')
            assert time.monotonic() < deadline, 'the run did not start:\n' + err.read_text(errors='replace')
            time.sleep(0.1)
        pids = [pid for _, pid, _ in _started(err)]
        assert len(pids) == 4 and all(_alive(x) for x in pids)
    except BaseException:
        os.killpg(p.pid, signal.SIGKILL)
        raise
    return p, err, pids


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_sub_sil_run_stops_every_node_on_a_signal(sig, tmp_path, ros_env):
    p, err, pids = _start_run(tmp_path, ros_env)
    try:
        p.send_signal(sig)  # to sub-sil only, not its process group
        code = p.wait(timeout=60)
        assert code == 128 + sig, err.read_text(errors='replace')
        assert f'stopped by {signal.Signals(sig).name}' in err.read_text()
        assert not [x for x in pids if _alive(x)], 'node processes left running:\n' + _survivors(err, pids)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)


def test_the_nodes_end_when_sub_sil_run_is_killed(tmp_path, ros_env):
    """SIGKILL cannot be handled: the nodes get SIGTERM from the kernel (parent-death signal)
    and end instead of running on as orphans: cleanly, or, should a clean stop hang, by their
    end guard (sub_autopilot.nodes.end_guard) within END_TIMEOUT_S, which this test reports as
    a warning with the stacks the guard wrote to the node's log."""
    from sub_autopilot.nodes.end_guard import END_TIMEOUT_S

    p, err, pids = _start_run(tmp_path, ros_env)
    try:
        p.kill()
        assert p.wait(timeout=60) == -signal.SIGKILL
        deadline = time.monotonic() + 60
        while [x for x in pids if _alive(x)] and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [x for x in pids if _alive(x)], (
            'node processes left running after the runner was killed:\n' + _survivors(err, pids)
        )
        for name, _, log in _started(err):
            text = log.read_text(errors='replace')
            if 'Timeout (' in text:
                warnings.warn(
                    f'{name}: its clean stop outlasted {END_TIMEOUT_S} s; its end guard ended it ({log}):\n'
                    + text[text.index('Timeout (') :][:3000]
                )
    finally:
        for x in pids:
            if _alive(x):
                os.kill(x, signal.SIGKILL)


def test_a_node_that_refuses_its_parameters_fails_the_run_with_its_reason_in_one_line(tmp_path):
    from sub_autopilot.errors import ConfigError
    from sub_autopilot.sil import runner

    with pytest.raises(ConfigError) as exc:
        runner.run(
            'step',
            plant='linear',
            bag_dir=tmp_path,
            run_name='bad_schedule',
            overrides={'controller': {'schedule': 'no_such_design.yaml'}},
        )
    msg = str(exc.value)
    assert msg.startswith('controller: ') and 'no_such_design.yaml' in msg and '\n' not in msg, msg
    # a misspelt override never starts a process
    with pytest.raises(ConfigError, match='max_dept_m'):
        runner.run(
            'step', plant='linear', bag_dir=tmp_path, run_name='typo', overrides={'controller': {'max_dept_m': 100.0}}
        )
    assert not (tmp_path / 'typo.logs' / 'controller.log').exists()
