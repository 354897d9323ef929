"""The colcon install is what ``ros2 run`` / ``ros2 launch`` on a real ROS 2 resolve."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PKG = 'sub_autopilot'
NODE_EXES = ['plant_node', 'controller_node', 'actuator_node', 'recorder_node']
CLI_EXES = ['sub-sim', 'sub-design', 'sub-analyze', 'sub-sil', 'sub-order']
ROS_FREE_CLIS = {
    'sub-sim': 'sub_sim.cli:main',
    'sub-design': 'sub_autopilot.design.cli:main',
    'sub-analyze': 'sub_autopilot.analysis.cli:main',
}
MESSAGES = [
    'ControllerStatus',
    'DepthOrder',
    'HeadingOrder',
    'Measurement',
    'RunInfo',
    'SurfaceDeflections',
    'VehicleState',
]


def test_ament_index_lists_both_packages(install_dir):
    from ament_index_python.packages import get_packages_with_prefixes

    pkgs = get_packages_with_prefixes()
    assert Path(pkgs[PKG]) == install_dir / PKG
    assert Path(pkgs['sub_interfaces']) == install_dir / 'sub_interfaces'


@pytest.mark.parametrize('exe', NODE_EXES + CLI_EXES)
def test_executable_is_where_ros2_run_finds_it(install_dir, exe):
    # ros2run: <package prefix>/lib/<package>/<executable>, executable bit set.
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(PKG)) / 'lib' / PKG / exe
    assert path.is_file() and os.access(path, os.X_OK), path
    shebang = path.read_text().splitlines()[0]
    assert shebang.startswith('#!') and 'python' in shebang, shebang
    interpreter = shebang[2:].strip().split()[0]
    assert os.access(interpreter, os.X_OK), f'{exe}: interpreter {interpreter} missing'


def test_share_holds_package_xml_config_and_launch(install_dir):
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory(PKG))
    assert (share / 'package.xml').is_file()
    for sub in ('config', 'launch'):
        src = REPO / sub
        if not src.is_dir():
            continue
        expected = sorted(p.relative_to(src) for p in src.rglob('*') if p.is_file() and '__pycache__' not in p.parts)
        installed = sorted(p.relative_to(share / sub) for p in (share / sub).rglob('*') if p.is_file())
        assert installed == expected, f'share/{PKG}/{sub} differs from {sub}/ (rerun scripts/setup.sh)'
    if (REPO / 'config').is_dir():
        assert (share / 'config').is_dir()


def test_interface_types_import_and_carry_their_definitions(install_dir):
    import importlib
    from ament_index_python.packages import get_package_share_directory

    msg = importlib.import_module('sub_interfaces.msg')
    share = Path(get_package_share_directory('sub_interfaces'))
    for name in MESSAGES:
        cls = getattr(msg, name)
        cls()  # the type support loads
        assert (share / 'msg' / f'{name}.msg').is_file()


# The wheel itself (metadata, a bare-venv install, every non-ROS command) is tested in
# test/unit/test_pip_install.py.


@pytest.mark.parametrize('script', sorted(ROS_FREE_CLIS))
def test_ros_free_cli_runs_where_rclpy_cannot_be_imported(script, tmp_path):
    """`sub-sim`, `sub-design`, `sub-analyze` must work after a plain `pip install .`."""
    module, func = ROS_FREE_CLIS[script].split(':')
    code = (
        'import sys\n'
        'for name in ("rclpy", "rosidl_runtime_py", "sub_interfaces", "std_msgs"):\n'
        '    sys.modules[name] = None  # any import of them raises ImportError\n'
        f'sys.argv = ["{script}", "--help"]\n'
        f'from {module} import {func}\n'
        f'sys.exit({func}())\n'
    )
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert 'usage' in out.stdout.lower(), out.stdout[:500]


@pytest.mark.parametrize('script', ['scripts/env.sh', 'install/setup.bash'])
def test_sourcing_gives_the_whole_workspace_on_ament_prefix_path(install_dir, script):
    root = install_dir.parent
    env = {'HOME': os.environ.get('HOME', '/tmp'), 'PATH': '/usr/bin:/bin'}
    out = subprocess.run(
        ['bash', '-c', f'source "{root / script}" >/dev/null && echo "$AMENT_PREFIX_PATH"'],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    entries = out.stdout.strip().split(':')
    want = [str(install_dir / 'sub_autopilot'), str(install_dir / 'sub_interfaces'), str(root / '.venv')]
    assert all(w in entries for w in want), entries
    assert entries.index(want[0]) < entries.index(want[2]) and entries.index(want[1]) < entries.index(want[2])
