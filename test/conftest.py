"""Shared test harness: ROS isolation for the whole session and helpers to run nodes.

Everything here is usable by tests in ``test/unit``, ``test/ros`` and ``test/sil``.

Session isolation (done in :func:`pytest_configure`, before any test imports rclpy)
------------------------------------------------------------------------------------
* ``ROS_DOMAIN_ID``: a domain in 1..100 that no other test session on this machine holds
  (an exclusive ``flock`` on ``/tmp/sub_autopilot_ros_domain_<id>.lock`` for the session),
  so that parallel sessions (CI, other developers) never see each other's nodes.  Set
  ``SUB_TEST_DOMAIN_ID`` to force one.
* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no traffic off this machine).
* ``HOME`` (if unset) and ``ROS_LOG_DIR`` in a per-session temporary directory:
  ``rclpy.init()`` needs them, and the logs of the started nodes stay out of ``~``.
* The environment of ``scripts/env.sh`` (venv + ``install/setup.bash``) is merged in if
  the session was not started from it, so the installed packages are found.

Fixtures and helpers
--------------------
``ros_env`` (session)
    The environment (dict) the started nodes run in.
``install_dir`` (session)
    ``<repo>/install``; tests that need it skip with a clear reason when it is missing
    (run ``scripts/setup.sh``).
``ros_process`` (function)
    Factory that starts an installed executable (``install/sub_autopilot/lib/
    sub_autopilot/<exe>``, what ``ros2 run sub_autopilot <exe>`` runs) as a subprocess
    in a new session, output to a log file; every process it started is stopped at the
    end of the test (SIGINT, then SIGTERM, then SIGKILL of the process group), and Fast
    DDS shared-memory files of killed processes are cleaned.  Example::

        def test_plant_publishes(ros_process, ros_node, wait_for):
            plant = ros_process('plant_node', params_file=CONFIG / 'params/plant.yaml',
                                params={'speed_kt': 20.0})
            msgs = ros_node.collect('/sub/measurement', Measurement)
            wait_for(lambda: len(msgs) >= 5, timeout=20, what='5 measurements',
                     proc=plant)

    See :class:`RosProcess` for ``stop()``, ``kill()``, ``output()``, ``returncode``.
``ros_node`` (function, in test/ros/conftest.py)
    A test node in a private rclpy Context spinning in a thread.
:func:`wait_for` (also a fixture of that name)
    ``wait_for(predicate, timeout=20, what='...', proc=None)``: poll a predicate until
    true or fail with a message, at once if ``proc`` died (never sleep a fixed time for
    discovery: wait for ``pub.get_subscription_count() > 0`` or a first message).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Union

import pytest

REPO = Path(__file__).resolve().parent.parent
INSTALL = REPO / 'install'
PKG = 'sub_autopilot'
EXE_DIR = INSTALL / PKG / 'lib' / PKG
CONFIG_DIR = REPO / 'config'

_domain_lock = None  # kept open for the whole session
_session_tmp: Optional[Path] = None


# --------------------------------------------------------------------------- isolation
def _acquire_domain() -> int:
    global _domain_lock
    forced = os.environ.get('SUB_TEST_DOMAIN_ID')
    if forced:
        return int(forced)
    from sub_autopilot.sil.runner import lock_free_domain  # the same locks as the SIL runner

    domain, _domain_lock = lock_free_domain()
    return domain


def _env_sh_environment() -> Dict[str, str]:
    """The environment after ``source scripts/env.sh`` (empty if not set up)."""
    env_sh = REPO / 'scripts' / 'env.sh'
    if not (env_sh.is_file() and (INSTALL / 'setup.bash').is_file()):
        return {}
    out = subprocess.run(
        ['bash', '-c', f'source "{env_sh}" >/dev/null && env -0'], capture_output=True, timeout=60, env=dict(os.environ)
    )
    if out.returncode != 0:
        return {}
    env = {}
    for item in out.stdout.split(b'\0'):
        if b'=' in item:
            k, v = item.split(b'=', 1)
            env[k.decode()] = v.decode(errors='replace')
    return env


def pytest_configure(config):
    global _session_tmp
    _session_tmp = Path(tempfile.mkdtemp(prefix='sub_autopilot_test_'))
    os.environ['ROS_DOMAIN_ID'] = str(_acquire_domain())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.setdefault('HOME', str(_session_tmp / 'home'))
    Path(os.environ['HOME']).mkdir(parents=True, exist_ok=True)
    os.environ['ROS_LOG_DIR'] = str(_session_tmp / 'ros_log')
    # The compensator cache (sub_autopilot.mbc.cache_dir) of the session: never the user's.
    os.environ['SUB_AUTOPILOT_CACHE_DIR'] = str(_session_tmp / 'cache')
    os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    # Installed packages: merge scripts/env.sh's environment if we were not started from it.
    if str(INSTALL) not in os.environ.get('AMENT_PREFIX_PATH', ''):
        for key, value in _env_sh_environment().items():
            if key in (
                'AMENT_PREFIX_PATH',
                'CMAKE_PREFIX_PATH',
                'PYTHONPATH',
                'PATH',
                'LD_LIBRARY_PATH',
                'COLCON_PREFIX_PATH',
                'ROS_DISTRO',
                'ROS_VERSION',
                'ROS_PYTHON_VERSION',
                'VIRTUAL_ENV',
            ):
                os.environ[key] = value
        for p in reversed(os.environ.get('PYTHONPATH', '').split(os.pathsep)):
            if p and p not in sys.path:
                sys.path.insert(0, p)


def pytest_collection_modifyitems(config, items):
    """Parallel runs (scripts/run-tests.sh: pytest-xdist, ``--dist loadgroup``): the tests that
    share a module- or class-scoped fixture (a graph run, a bag, a built wheel) go to one worker
    together, so that the fixture is built once; every other test is scheduled on its own."""
    for item in items:
        info = getattr(item, '_fixtureinfo', None)
        if info is None:
            continue
        shared = any(
            defs and defs[-1].scope in ('module', 'class', 'package') for defs in info.name2fixturedefs.values()
        )
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split('::')[0]))


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"(LOCALHOST), install: {'yes' if EXE_DIR.is_dir() else 'missing'}"
    )


def pytest_unconfigure(config):
    global _domain_lock
    clean_fastdds_shm()
    if _domain_lock is not None:
        _domain_lock.close()
        _domain_lock = None
    if _session_tmp is not None:
        shutil.rmtree(_session_tmp, ignore_errors=True)


def clean_fastdds_shm() -> None:
    """Remove Fast DDS shared-memory files left by killed processes (live ones are kept)."""
    exe = shutil.which('fastdds')
    if exe:
        subprocess.run([exe, 'shm', 'clean'], capture_output=True, timeout=60)


# --------------------------------------------------------------------------- waiting
def wait_for(
    predicate: Callable[[], object],
    timeout: float = 20.0,
    interval: float = 0.02,
    what: str = 'condition',
    proc: Optional['RosProcess'] = None,
):
    """Poll ``predicate`` until it returns a true value (returned) or fail after ``timeout`` s.

    With ``proc``, fail at once (with its output) if that process exits meanwhile.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f'{proc.name} exited with {proc.returncode} while waiting for {what}:\n{proc.output()[-4000:]}')
        if time.monotonic() > deadline:
            extra = f'\n{proc.name} output:\n{proc.output()[-4000:]}' if proc is not None else ''
            pytest.fail(f'timed out after {timeout} s waiting for {what}{extra}')
        time.sleep(interval)


# --------------------------------------------------------------------------- processes
class RosProcess:
    """One installed executable running in its own session (process group)."""

    def __init__(
        self, name: str, argv: List[str], env: Mapping[str, str], log_path: Path, cwd: Optional[Union[str, Path]] = None
    ):
        self.name = name
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.proc = subprocess.Popen(
            argv,
            env=dict(env),
            cwd=str(cwd or REPO),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.pid = self.proc.pid

    @property
    def returncode(self) -> Optional[int]:
        return self.proc.poll()

    def poll(self) -> Optional[int]:
        return self.proc.poll()

    def output(self) -> str:
        """Everything the process wrote to stdout and stderr so far."""
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    def send_signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL of the group; returns the exit code."""
        for sig, wait_s in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0)):
            if self.proc.poll() is not None:
                break
            self.send_signal(sig)
            try:
                self.proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
        if self.proc.poll() is None:
            self.kill()
        return self.proc.returncode

    def close(self) -> None:
        """Stop (if running) and release the log file handle."""
        self.stop()
        self._log.close()

    def kill(self) -> int:
        """SIGKILL the whole group (and clean the shared memory it leaves)."""
        self.send_signal(signal.SIGKILL)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        clean_fastdds_shm()
        return self.proc.returncode


def _ros_args(
    params: Optional[Mapping[str, object]],
    params_file: Optional[Union[str, Path]],
    remaps: Optional[Mapping[str, str]],
    node_args: Sequence[str],
) -> List[str]:
    args = list(node_args)
    ros = []
    if params_file is not None:
        ros += ['--params-file', str(params_file)]
    for key, value in (params or {}).items():
        ros += ['-p', f'{key}:={_param_literal(value)}']
    for src, dst in (remaps or {}).items():
        ros += ['-r', f'{src}:={dst}']
    if ros:
        args += ['--ros-args'] + ros
    return args


def _param_literal(value) -> str:
    """A ``-p name:=value`` literal (YAML) for bool, number, string or list."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param_literal(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"  # YAML single-quoted: always a string
    return repr(value)


@pytest.fixture(name='wait_for', scope='session')
def wait_for_fixture():
    """The :func:`wait_for` function, as a fixture (``conftest`` modules are not importable
    reliably from test files: use this)."""
    return wait_for


def gain_difference(a, b) -> float:
    """Largest relative difference of one channel's gains: ``max_i |a_i - b_i| / |b_i|`` over the
    rows ``i`` of two gain matrices (the command of channel i is ``a_i @ x``).

    Shipped design records are compared with a fresh design this way, not entry by entry: the
    LTR Riccati solutions (small mu) are ill-conditioned, and the entries that are tiny next to
    their row move with the CPU's LAPACK/BLAS kernels.  Seen on an AMD EPYC against the
    records' machine: single entries of the 5 kt plant G 2.4 % apart (relative to themselves),
    every row within 2.1e-6; the thesis records' within 1.2e-6 (G, 5 kt).  A record of another
    design differs by O(1).
    """
    import numpy as np

    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)))


@pytest.fixture(name='gain_difference', scope='session')
def gain_difference_fixture():
    """The :func:`gain_difference` function, as a fixture."""
    return gain_difference


@pytest.fixture(scope='session')
def install_dir() -> Path:
    if not EXE_DIR.is_dir():
        pytest.skip(f'{EXE_DIR} missing: run scripts/setup.sh to build the workspace')
    return INSTALL


@pytest.fixture(scope='session')
def ros_env(install_dir) -> Dict[str, str]:
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def ros_process(ros_env, tmp_path):
    """Factory: ``ros_process(exe, *node_args, params=None, params_file=None, remaps=None,
    env=None, cwd=None) -> RosProcess``; all stopped at teardown."""
    started: List[RosProcess] = []

    def start(
        exe: str,
        *node_args: str,
        params: Optional[Mapping[str, object]] = None,
        params_file: Optional[Union[str, Path]] = None,
        remaps: Optional[Mapping[str, str]] = None,
        env: Optional[Mapping[str, str]] = None,
        cwd: Optional[Union[str, Path]] = None,
    ) -> RosProcess:
        path = EXE_DIR / exe
        if not os.access(path, os.X_OK):
            pytest.fail(f'{path} is not an installed executable (run scripts/setup.sh)')
        full_env = dict(ros_env)
        full_env.update(env or {})
        log = tmp_path / f'{exe}-{len(started)}.log'
        p = RosProcess(exe, [str(path)] + _ros_args(params, params_file, remaps, node_args), full_env, log, cwd=cwd)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        p.close()
