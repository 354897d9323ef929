"""``pip install`` of the wheel into a bare venv: every non-ROS command works from it.

The wheel is built from a copy of the source tree (``pip wheel --no-build-isolation``, so
no download), installed with ``pip install --no-index --no-deps`` into a fresh venv made
from the base interpreter.  Its dependencies are the ones of ``requirements/core.txt``
only, taken from the project's venv without copying: a ``.pth`` file of the fresh venv
points at a directory of symlinks to exactly the installed files of those distributions
(and of what they require, recursively).  Nothing of ROS is reachable there, and the
commands run with a clean environment (no PYTHONPATH, no AMENT_PREFIX_PATH) from a
directory outside the repository, so the data they need can come only from the wheel.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from analysis_bagfactory import first_order_run, write_bag  # noqa: E402

#: What a wheel build reads (setup.py data_files, MANIFEST.in).
TREE = [
    'setup.py',
    'setup.cfg',
    'pyproject.toml',
    'MANIFEST.in',
    'package.xml',
    'README.md',
    'resource',
    'requirements',
    'config',
    'launch',
    'sub_sim',
    'sub_autopilot',
]
# Building the wheel and running every command takes 83 s on two idle cores, three to four
# times that beside scripts/load.sh: more than pytest.ini's 300 s hang guard (and the
# `sub-sil matrix` command alone passed the 180 s that _run allowed each command then).
pytestmark = pytest.mark.timeout(1500)

NODE_EXES = ['plant_node', 'controller_node', 'actuator_node', 'recorder_node', 'sub-order']


def _requirement_names(path):
    names = []
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            names.append(re.split(r'[\[<>=!~; ]', line, maxsplit=1)[0])
    return names


def _closure(names):
    """Distributions ``names`` and everything they require (markers evaluated, no extras)."""
    from packaging.requirements import Requirement

    seen, todo, dists = set(), list(names), []
    while todo:
        name = todo.pop()
        key = re.sub(r'[-_.]+', '-', name).lower()
        if key in seen:
            continue
        seen.add(key)
        dist = metadata.distribution(name)
        dists.append(dist)
        for r in dist.requires or []:
            req = Requirement(r)
            if req.marker is None or req.marker.evaluate({'extra': ''}):
                todo.append(req.name)
    return dists


def _link_site(dists, dest):
    """A directory of symlinks to the top-level files/directories of ``dists``."""
    site = Path(sysconfig.get_paths()['purelib'])
    dest.mkdir()
    for dist in dists:
        root = Path(dist.locate_file(''))
        for f in dist.files or []:
            top = Path(f).parts[0]
            if top in ('..', '__pycache__') or top.endswith('.pth'):
                continue
            src, dst = root / top, dest / top
            if src.exists() and not dst.exists():
                dst.symlink_to(src)
    assert (dest / 'numpy').exists() and site.exists()
    return dest


@pytest.fixture(scope='module')
def bare_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('wheel')
    src = tmp / 'src'
    src.mkdir()
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info')
    for name in TREE:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        elif p.is_file():
            shutil.copy2(p, src / name)
    out = subprocess.run(
        [
            sys.executable,
            '-m',
            'pip',
            'wheel',
            '--no-deps',
            '--no-build-isolation',
            '--no-index',
            '-q',
            '-w',
            str(tmp / 'dist'),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    wheel = next((tmp / 'dist').glob('sub_autopilot-*.whl'))
    venv = tmp / 'venv'
    base = getattr(sys, '_base_executable', sys.executable)
    out = subprocess.run([base, '-m', 'venv', '--without-pip', str(venv)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    py = venv / 'bin' / 'python'
    deps = _link_site(_closure(_requirement_names(REPO / 'requirements' / 'core.txt')), tmp / 'deps')
    purelib = subprocess.run(
        [str(py), '-c', 'import sysconfig; print(sysconfig.get_paths()["purelib"])'],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(purelib, 'core_deps.pth').write_text(str(deps) + '\n')
    out = subprocess.run(
        [
            sys.executable,
            '-m',
            'pip',
            '--python',
            str(py),
            'install',
            '--no-index',
            '--no-deps',
            '-q',
            '--disable-pip-version-check',
            str(wheel),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    work = tmp / 'work'
    work.mkdir()
    env = {
        'PATH': f'{venv / "bin"}:/usr/bin:/bin',
        'HOME': str(work),
        'MPLBACKEND': 'Agg',
        'LANG': 'C.UTF-8',
        'OPENBLAS_NUM_THREADS': '1',
    }
    return {'venv': venv, 'wheel': wheel, 'work': work, 'env': env, 'tmp': tmp}


def _run(bare, cmd, timeout=600):
    return subprocess.run(
        cmd, shell=True, capture_output=True, text=True, timeout=timeout, cwd=bare['work'], env=bare['env']
    )


def test_wheel_metadata_entry_points_and_data(bare_venv):
    with zipfile.ZipFile(bare_venv['wheel']) as z:
        names = z.namelist()
        dist = next(n.split('/')[0] for n in names if n.endswith('.dist-info/METADATA'))
        entry_points = z.read(f'{dist}/entry_points.txt').decode()
        meta = z.read(f'{dist}/METADATA').decode()
    for script in ('sub-sim', 'sub-design', 'sub-analyze', 'sub-sil'):
        assert f'{script} = ' in entry_points
    for exe in NODE_EXES:  # the ROS executables go through the "needs ROS 2" guard
        assert re.search(rf'^{re.escape(exe)} = sub_autopilot\.ros_entry:', entry_points, re.M), exe
    requires = [l for l in meta.splitlines() if l.startswith('Requires-Dist:')]
    hard = [r for r in requires if 'extra ==' not in r]
    assert any('numpy' in r for r in hard) and not [r for r in hard if 'ros-' in r or 'rclpy' in r]
    assert not any(n.startswith(('test/', 'scripts/')) for n in names)
    for kind in ('vehicle', 'designs', 'scenarios', 'criteria', 'params'):
        assert any(f'/share/sub_autopilot/config/{kind}/' in n for n in names), kind


def test_every_non_ros_command_works_from_the_wheel(bare_venv, tmp_path):
    """The verbs that failed from a wheel (issue 13) and the rest, run for real."""
    work = bare_venv['work']
    bag = work / 'run.mcap'
    write_bag(bag, *first_order_run())
    checks = {
        # command: text that stdout must contain
        # No ROS reachable in this venv.
        (
            'python -c "import importlib.util as u; print(u.find_spec(\'rclpy\') is None, '
            'u.find_spec(\'sub_interfaces\') is None)"'
        ): 'True True',
        'sub-sim trim --speed-kt 10': '',
        'sub-sim linearize --speed-kt 10 --json': '',
        'sub-sim maneuver --speed-kt 10 --rudder-deg 5 --duration 5 --every 50': '',
        'sub-sim report': '',
        'sub-design plots --out plots --no-schedule && test -s plots/step_20kt.png': '',
        'sub-design verify --speeds 10 --no-ramps': '',
        'sub-design grid --lo 19 --hi 21 --step 1': '',
        'sub-design reproduce --no-grid': '',
        'sub-sil list': 'step',
        (
            'sub-sil matrix --backend batch --speeds 20 --scenarios step --no-speed-ramp --no-extra '
            '--no-thesis-gains --no-progress --out matrix && test -s matrix/summary.md'
        ): '',
        f'sub-analyze {bag}': 'heading',
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = dict(zip(checks, pool.map(lambda c: _run(bare_venv, c), checks)))
    failed = []
    for cmd, want in checks.items():
        r = results[cmd]
        if r.returncode not in (0, 1) or (want and want not in r.stdout) or 'Traceback' in r.stderr:
            failed.append(f'$ {cmd}\nexit {r.returncode}\n{r.stdout[-800:]}\n{r.stderr[-1500:]}')
    assert not failed, '\n\n'.join(failed)
    # The data came from the installed share/, not from a source tree.
    r = _run(bare_venv, 'python -c "from sub_sim.config_data import config_dir; print(config_dir(\'scenarios\'))"')
    assert r.returncode == 0 and str(bare_venv['venv']) in r.stdout, r.stdout + r.stderr
    assert str(REPO) not in r.stdout


@pytest.mark.parametrize('exe', NODE_EXES)
def test_ros_executables_say_they_need_ros(bare_venv, exe):
    r = _run(bare_venv, exe, timeout=60)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{exe} needs ROS 2: '), r.stderr


def test_sub_sil_run_says_it_needs_ros(bare_venv):
    r = _run(bare_venv, 'sub-sil run --scenario step --speed-kt 20', timeout=60)
    assert r.returncode == 2 and 'needs ROS 2' in r.stderr and 'Traceback' not in r.stderr, r.stderr
