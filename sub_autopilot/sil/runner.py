"""Scenario runner through the ROS 2 node graph: separate processes, one bag per run.

:func:`run` starts the installed executables (``<prefix>/lib/sub_autopilot/<exe>``, what
``ros2 run sub_autopilot <exe>`` runs), each with ``--ros-args --params-file
config/params/<node>.yaml`` and a second, generated parameter file with the run's
overrides, in a ROS domain of its own (``ROS_DOMAIN_ID`` taken with the same lock files as
the test harness).  Discovery: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no discovery traffic leaves the
machine; ``SUB_SIL_DISCOVERY_RANGE`` overrides it), and the domain id keeps runs apart:

1. the recorder, confirmed subscribed to every topic before anything else starts;
2. the actuator and the controller; once the controller's order subscriptions are matched,
   the orders due at t = 0 are published (reliable, transient_local) and acknowledged;
3. the plant, which starts the lockstep chain when the graph is matched.

In lockstep mode every valid order of the scenario is published before the run starts,
stamped with the time it takes effect (the controller schedules it; nothing depends on
delivery times); a restarted controller therefore receives the last order of each kind.
Faults of the scenario that the graph can inject are applied at their simulated time
(read from ``/clock``): ``kill`` of a node (SIGKILL; ``restart_after_s`` starts it again)
and ``order`` (a raw, possibly invalid, order).  Topic faults go to the controller and jams to
the actuator as their ``faults`` parameter, a speed profile to the plant as ``speed_profile``;
the nodes apply them with the batch runner's core (:mod:`sub_autopilot.sil.faults`).  The bag's
run metadata records the full effective parameters of every node (shipped file + overrides).  The run ends when the plant has published
its last period and the recorder has counted it; the nodes get SIGINT (then SIGTERM,
then SIGKILL of their process group), the recorder last.

Realtime mode (``realtime=True``) runs the same graph on wall-clock timers for the
scenario's duration; orders are sent at their wall time after start.
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import math
import os
import random
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import yaml

from sub_sim.units import FT, ft_to_m, kt_to_mps

from .. import graph
from ..errors import RunnerError, ScenarioError
from ..stamps import period_ns_of, set_stamp
from .scenarios import Scenario, load_scenario

__all__ = ['RunResult', 'RunnerError', 'run', 'executable', 'params_dir', 'effective_parameters', 'GRAPH_FAULTS',
           'NODES']

PACKAGE = 'sub_autopilot'
REPO = Path(__file__).resolve().parents[2]
#: Node name -> executable, in start order after the recorder.
NODES = {'recorder': 'recorder_node', 'actuator': 'actuator_node', 'controller': 'controller_node',
         'plant': 'plant_node'}
#: Fault kinds the graph runner injects (kind, node-or-"*").
GRAPH_FAULTS = {('kill', 'controller'), ('kill', 'actuator'), ('kill', 'recorder'), ('order', '*'),
                ('drop', '*'), ('freeze', '*'), ('stuck', '*'), ('nan', '*'), ('bias', '*'), ('jam', '*')}
#: The topics the recorder must be subscribed to before the run starts (/tf is optional).
TOPICS_RECORDED = tuple(t for t in graph.TOPICS if t != graph.TF.name)


@dataclass
class RunResult:
    """What a graph run produced."""

    bag: Path
    scenario: str
    speed_kt: float
    plant: str
    time_mode: str
    sim_s: float
    wall_s: float                 # from the plant's first period to its last
    total_wall_s: float           # whole run, start-up and shut-down included
    x_real_time: float
    domain_id: int
    log_dir: Path
    returncodes: Dict[str, Optional[int]] = field(default_factory=dict)
    events: List[str] = field(default_factory=list)


# --------------------------------------------------------------------------- locations
def _prefix() -> Path:
    try:
        from ament_index_python.packages import get_package_prefix
        return Path(get_package_prefix(PACKAGE))
    except Exception:  # noqa: BLE001  (not sourced: the workspace next to the sources)
        return REPO / 'install' / PACKAGE


def executable(name: str) -> Path:
    """``<prefix>/lib/sub_autopilot/<name>`` (RunnerError if it is not there)."""
    p = _prefix() / 'lib' / PACKAGE / name
    if not p.is_file():
        raise RunnerError(f'executable {p} not found: build the workspace (scripts/setup.sh)')
    return p


def params_dir() -> Path:
    """``config/params`` of the source tree, else of the installed package share directory."""
    src = REPO / 'config' / 'params'
    if src.is_dir():
        return src
    share = _prefix() / 'share' / PACKAGE / 'config' / 'params'
    if share.is_dir():
        return share
    raise RunnerError(f'no config/params in {REPO} or {share}')


# --------------------------------------------------------------------------- domain
def lock_free_domain(lock_dir: str = '/tmp'):
    """Take an exclusive ROS domain id in 1..100; returns ``(id, open lock file)``.

    The lock is a ``flock`` on ``<lock_dir>/sub_autopilot_ros_domain_<id>.lock``, held as long
    as the file stays open; the SIL runner and the test harness (test/conftest.py) share it, so
    runs and test sessions running side by side never meet in one domain.
    """
    ids = list(range(1, 101))
    random.Random(os.getpid() ^ time.time_ns()).shuffle(ids)
    for d in ids:
        f = open(os.path.join(lock_dir, f'sub_autopilot_ros_domain_{d}.lock'), 'a+')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return d, f
    raise RunnerError('no free ROS domain id in 1..100')


class _Domain:
    """An exclusive ROS domain id for one run (:func:`lock_free_domain`), or a forced one."""

    def __init__(self, forced: Optional[int] = None):
        self.file = None
        if forced is not None:
            self.id = int(forced)
            return
        self.id, self.file = lock_free_domain()

    def release(self):
        if self.file is not None:
            self.file.close()
            self.file = None


# --------------------------------------------------------------------------- processes
class _Proc:
    def __init__(self, name, argv, env, log_path):
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, 'ab')
        self.p = subprocess.Popen(argv, env=env, cwd=str(REPO), stdin=subprocess.DEVNULL, stdout=self._log,
                                  stderr=subprocess.STDOUT, start_new_session=True)

    def alive(self):
        return self.p.poll() is None

    def tail(self, n=2000):
        try:
            return self.log_path.read_text(errors='replace')[-n:]
        except OSError:
            return ''

    def signal(self, sig):
        if self.alive():
            try:
                os.killpg(self.p.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout):
        try:
            return self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, grace_s=10.0):
        """SIGINT, then SIGTERM, then SIGKILL of the process group; returns the exit code."""
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if not self.alive():
                break
            self.signal(sig)
            self.wait(wait_s)
        self._log.close()
        return self.p.poll()


def _clean_shm():
    import shutil
    exe = shutil.which('fastdds')
    if exe:
        subprocess.run([exe, 'shm', 'clean'], capture_output=True, timeout=60)


# --------------------------------------------------------------------------- the run
def effective_parameters(node: str, overrides: dict, pdir=None) -> dict:
    """``config/params/<node>.yaml``'s ``ros__parameters`` with ``overrides`` on top (what the node runs with)."""
    path = Path(pdir if pdir is not None else params_dir()) / f'{node}.yaml'
    shipped = {}
    if path.is_file():
        data = yaml.safe_load(path.read_text()) or {}
        shipped = dict((data.get(node) or {}).get('ros__parameters') or {})
    shipped.update(overrides or {})
    return shipped


def _git_revision() -> str:
    try:
        out = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=str(REPO), capture_output=True, text=True,
                             timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ''
    except (OSError, subprocess.SubprocessError):
        return ''


def run(scenario, speed_kt=None, plant='nonlinear', realtime=False, bag_dir=None, run_name=None,
        period_s=0.1, substeps=1, domain_id=None, timeout_s=None, startup_timeout_s=180.0,
        overrides=None, log=None) -> RunResult:
    """Run ``scenario`` through the node graph; see the module docstring.

    Parameters
    ----------
    scenario : Scenario, str or path
    speed_kt : float or None
        Initial speed, kt (default the scenario's).
    plant : {"nonlinear", "linear"}
    realtime : bool
        Wall-clock mode instead of lockstep.
    bag_dir : path or None
        Default ``<repo>/bags``; the bag is ``<bag_dir>/<run_name>.mcap``.
    run_name : str or None
        Default ``<scenario>_<speed>kt_<plant>_<UTC time>``.
    period_s, substeps : float, int
        Controller period and plant RK4 substeps per period.
    domain_id : int or None
        Force a ROS domain id (default: a free one, locked for the run).
    timeout_s : float or None
        Wall-time limit of the run proper (default ``120 + duration`` s).
    startup_timeout_s : float
        Wall-time limit for each start-up wait (discovery, building the compensator).
    overrides : dict or None
        ``{node: {parameter: value}}`` added to the generated parameter files.
    log : callable or None
        ``log(str)`` for progress lines (default silent).

    Returns
    -------
    RunResult

    Raises
    ------
    ScenarioError
        The scenario asks for a fault the graph cannot inject (use the batch runner).
    RunnerError
        A node died or a wait timed out (the message carries the node's log tail).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    spd = float(sc.speed_kt if speed_kt is None else speed_kt)
    if not (5.0 <= spd <= 30.0):
        raise ValueError(f'speed_kt must be in [5, 30] kt, got {speed_kt!r}')
    if plant not in ('nonlinear', 'linear'):
        raise ValueError(f"plant must be 'nonlinear' or 'linear', got {plant!r}")
    unsupported = [f for f in sc.faults
                   if (f.kind, f.node if f.kind == 'kill' else '*') not in GRAPH_FAULTS]
    if unsupported:
        raise ScenarioError(f'{sc.source or sc.name}: the graph runner cannot inject '
                            f'{[(f.kind, f.node or f.topic) for f in unsupported]} yet; '
                            'use the batch runner (sub_autopilot.sil.batch)')
    if sc.speed_profile and plant != 'nonlinear':
        raise ScenarioError(f'{sc.source or sc.name}: speed_profile needs the nonlinear plant (plant={plant!r})')
    say = log or (lambda s: None)
    mode = 'realtime' if realtime else 'lockstep'
    period_ns = period_ns_of(period_s)
    n_steps = int(round(sc.duration_s / period_s))
    if abs(n_steps * period_s - sc.duration_s) > 1e-9:
        raise ValueError(f'scenario duration {sc.duration_s} s is not a whole number of periods {period_s} s')
    bag_dir = Path(bag_dir) if bag_dir is not None else REPO / 'bags'
    bag_dir.mkdir(parents=True, exist_ok=True)
    if run_name is None:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%S%f')[:-3]
        run_name = f'{sc.name}_{spd:g}kt_{plant}_{mode}_{stamp}'
    bag = bag_dir / f'{run_name}.mcap'
    log_dir = bag_dir / f'{run_name}.logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    kills_controller = any(f.kind == 'kill' and f.node == 'controller' for f in sc.faults)
    from .faults import faults_to_yaml, jam_faults, topic_faults
    # Topic faults act in the controller's view (measurement, actual feedback) and on the command it
    # publishes; jams in the actuator: the same core as the batch runner (sub_autopilot.sil.faults).
    faults_controller = faults_to_yaml(topic_faults(sc.faults)) if topic_faults(sc.faults) else ''
    faults_actuator = faults_to_yaml(jam_faults(sc.faults)) if jam_faults(sc.faults) else ''
    profile = yaml.safe_dump([[float(t), float(v)] for t, v in sc.speed_profile]) if sc.speed_profile else ''

    # ---- parameters: the shipped files, plus one generated override file per node
    common = {'time_mode': mode, 'use_sim_time': not realtime}
    over = {
        'recorder': {'bag_path': str(bag), 'scenario': sc.name, 'speed_kt': spd, 'use_sim_time': not realtime,
                     'git_revision': _git_revision()},
        'actuator': dict(common, period_s=period_s, lockstep_wait_subscribers=3, duration_s=sc.duration_s,
                         lockstep_command_timeout_s=0.05 if kills_controller else 0.0, faults=faults_actuator),
        # The batch runner's default schedules: the thesis's own designs for its linear models.
        'controller': dict(common, period_s=period_s, lockstep_wait_subscribers=2, duration_s=sc.duration_s,
                           schedule_files=['thesis_schedule.yaml' if plant == 'linear' else ''],
                           min_depth_m=ft_to_m(sc.min_depth_ft), max_depth_m=ft_to_m(sc.max_depth_ft),
                           faults=faults_controller),
        'plant': dict(common, plant=plant, speed_kt=spd, initial_heading_rad=sc.initial_heading_rad,
                      initial_depth_m=ft_to_m(sc.initial_depth_ft), period_s=period_s, substeps=int(substeps),
                      duration_s=sc.duration_s,
                      current_north_mps=kt_to_mps(sc.current_north_kt),
                      current_east_mps=kt_to_mps(sc.current_east_kt),
                      noise_heading_rad=sc.noise_heading_rad, noise_depth_m=ft_to_m(sc.noise_depth_ft),
                      seed=int(sc.seed), odom_decimation=10, speed_profile=profile, lockstep_wait_measurement_subscribers=2,
                      lockstep_wait_state_subscribers=2,
                      # the runner and the recorder: /clock is recorded from t = 0 too
                      lockstep_wait_clock_subscribers=0 if realtime else 2),
    }
    for node, extra in (overrides or {}).items():
        over.setdefault(node, {}).update(extra)
    pdir = params_dir()
    # The full effective parameters of each node (shipped file merged with the overrides), so
    # that a bag alone rebuilds the run (sub-analyze replay).
    run_params = {n: effective_parameters(n, v, pdir) for n, v in over.items() if n != 'recorder'}
    run_params['runner'] = {'scenario': sc.name, 'speed_kt': spd, 'plant': plant, 'time_mode': mode,
                            'period_s': period_s, 'substeps': int(substeps)}
    over['recorder']['run_parameters'] = yaml.safe_dump(run_params, sort_keys=True)

    def argv(node):
        f = log_dir / f'{node}_overrides.yaml'
        f.write_text(yaml.safe_dump({node: {'ros__parameters': over[node]}}, sort_keys=True))
        return [str(executable(NODES[node])), '--ros-args', '--params-file', str(pdir / f'{node}.yaml'),
                '--params-file', str(f)]

    domain = _Domain(domain_id)
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain.id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = os.environ.get('SUB_SIL_DISCOVERY_RANGE', 'LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.setdefault('HOME', tempfile.gettempdir())
    env['ROS_LOG_DIR'] = str(log_dir / 'ros_log')
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    procs: Dict[str, _Proc] = {}
    restarts = {}
    events: List[str] = []
    t_start = time.monotonic()

    def start(node):
        n = restarts.get(node, 0)
        restarts[node] = n + 1
        lp = log_dir / (f'{node}.log' if n == 0 else f'{node}.{n}.log')
        procs[node] = _Proc(node, argv(node), env, lp)
        say(f'started {node} (pid {procs[node].p.pid}), log {lp}')

    import rclpy
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from diagnostic_msgs.msg import DiagnosticArray
    from sub_interfaces.msg import DepthOrder as DepthOrderMsg, HeadingOrder as HeadingOrderMsg

    ctx = Context()
    saved = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    try:
        rclpy.init(context=ctx, domain_id=domain.id)
    finally:
        if saved is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = saved
    node = rclpy.create_node('sil_runner', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    state = {'clock_ns': -1, 'rec_counts': {}}

    def on_clock(m):
        state['clock_ns'] = max(state['clock_ns'], m.clock.sec * 1_000_000_000 + m.clock.nanosec)

    def on_diag(m):
        for st in m.status:
            if st.name == 'recorder':
                state['rec_counts'] = {kv.key[6:]: int(kv.value) for kv in st.values if kv.key.startswith('count ')}
            elif st.name.startswith('plant:'):
                for kv in st.values:
                    if kv.key == 'step':
                        state['plant_step'] = max(state.get('plant_step', -1), int(kv.value))
    # /clock arrives at hundreds of Hz: it lives on a second node that no executor serves and
    # is taken directly in pump(); an executor would rebuild its wait set for every message.
    clock_node = rclpy.create_node('sil_runner_clock', context=ctx)
    clock_sub = clock_node.create_subscription(Clock, graph.CLOCK.name, on_clock,
                                               graph.CLOCK.reader.profile())
    node.create_subscription(DiagnosticArray, graph.DIAGNOSTICS.name, on_diag, graph.DIAGNOSTICS.reader.profile())
    pub_h = node.create_publisher(HeadingOrderMsg, graph.HEADING_ORDER.name, graph.HEADING_ORDER.writer.profile())
    pub_d = node.create_publisher(DepthOrderMsg, graph.DEPTH_ORDER.name, graph.DEPTH_ORDER.writer.profile())

    def pump():
        """Take every /clock message directly, then serve the rest (diagnostics) for up to 20 ms."""
        while True:
            r = clock_sub.handle.take_message(Clock, False)
            if r is None:
                break
            on_clock(r[0])
        ex.spin_once(timeout_sec=0.02)

    def spin_until(pred, timeout, what, watch=()):
        deadline = time.monotonic() + timeout
        while not pred():
            for name in watch:
                pr = procs.get(name)
                if pr is not None and not pr.alive():
                    raise RunnerError(f'{name} exited with {pr.p.returncode} while waiting for {what}; '
                                      f'log {pr.log_path}:\n{pr.tail()}')
            if time.monotonic() > deadline:
                tails = ''.join(f'\n--- {n} ({p.log_path}):\n{p.tail(1200)}' for n, p in procs.items())
                raise RunnerError(f'timed out after {timeout:g} s waiting for {what}{tails}')
            pump()

    def send_order(o, stamp_s):
        if o.kind == 'heading':
            m = HeadingOrderMsg(heading=float(o.heading_rad), ramp=bool(o.ramp), rate=float(o.rate_rad_s))
            pub = pub_h
        else:
            m = DepthOrderMsg(depth=float(o.depth_ft) * FT, ramp=bool(o.ramp), rate=float(o.rate_ft_s) * FT)
            pub = pub_d
        set_stamp(m.header.stamp, max(0, int(round(stamp_s * 1e9))))
        m.header.frame_id = o.frame_id
        pub.publish(m)
        if not pub.wait_for_all_acked(Duration(seconds=30)):
            raise RunnerError(f'{o.kind} order not acknowledged by every subscriber within 30 s')
        events.append(f'order {o.kind} t={o.t:g}s sent')

    live = ('recorder', 'actuator', 'controller', 'plant')
    ended_ok = False
    t_run0 = t_run1 = None
    try:
        start('recorder')
        own = (graph.CLOCK.name, graph.DIAGNOSTICS.name)       # the runner subscribes to these itself
        spin_until(lambda: all(node.count_subscribers(t) >= (2 if t in own else 1) for t in TOPICS_RECORDED),
                   startup_timeout_s,
                   'the recorder to subscribe to every topic', watch=('recorder',))
        start('actuator')
        start('controller')
        spin_until(lambda: pub_h.get_subscription_count() >= 2 and pub_d.get_subscription_count() >= 2,
                   startup_timeout_s, 'the controller (building its compensator) to subscribe to the orders',
                   watch=('recorder', 'actuator', 'controller'))
        # Lockstep: every valid order of the scenario is sent now, stamped with the time it takes
        # effect, one after the other, each acknowledged by every reader (the controller's keeps
        # 10 per topic), so that the run does not depend on delivery times.  Injected raw orders
        # (faults; they cannot change the trajectory, only be rejected) go at their time.
        # Realtime: every order at its wall time after the start.
        valid = sorted(((o.t, 0, o) for o in sc.orders), key=lambda e: e[0])
        raw = sorted(((f.t, 1, f.order) for f in sc.faults if f.kind == 'order'), key=lambda e: e[0])
        if realtime:
            pending = sorted(valid + raw, key=lambda e: (e[0], e[1]))
        else:
            for t_o, _, o in valid:
                send_order(o, t_o)
            pending = raw
        start('plant')
        kills = sorted((f for f in sc.faults if f.kind == 'kill'), key=lambda f: f.t)
        restart_at = []
        end_ns = n_steps * period_ns

        def sim_s():
            if realtime:
                return time.monotonic() - t_run0 if t_run0 is not None else -1.0
            t_clock = state['clock_ns'] * 1e-9 if state['clock_ns'] >= 0 else -1.0
            return max(t_clock, state.get('plant_step', -1) * period_s)

        # (The plant's diagnostics count too: a short lockstep run can be over before the
        # runner's /clock reader has matched the plant's writer.)
        spin_until(lambda: state['clock_ns'] >= 0 or state.get('plant_step', -1) >= 0
                   or (realtime and node.count_publishers(graph.MEASUREMENT.name) > 0),
                   startup_timeout_s, 'the plant to start the run', watch=live)
        t_run0 = time.monotonic()
        limit = timeout_s if timeout_s is not None else 120.0 + sc.duration_s * (1.5 if realtime else 1.0)
        deadline = t_run0 + limit
        while True:
            now_sim = sim_s()
            if realtime and now_sim >= sc.duration_s:
                break
            # The end: the last /clock, or (should it be missed) the plant's diagnostics.
            if not realtime and (state['clock_ns'] >= end_ns or state.get('plant_step', -1) >= n_steps):
                break
            while pending and now_sim >= pending[0][0] - 1e-9:
                t_o, _, o = pending.pop(0)
                send_order(o, 0.0 if realtime else t_o)
            while kills and now_sim >= kills[0].t - 1e-9:
                f = kills.pop(0)
                pr = procs[f.node]
                pr.signal(signal.SIGKILL)
                pr.wait(5.0)
                events.append(f'kill {f.node} at t={now_sim:.2f}s')
                say(events[-1])
                if f.restart_after_s is not None:
                    restart_at.append((f.t + f.restart_after_s, f.node))
            for item in list(restart_at):
                if now_sim >= item[0] - 1e-9:
                    restart_at.remove(item)
                    start(item[1])
                    events.append(f'restart {item[1]} at t={now_sim:.2f}s')
                    say(events[-1])
            for name in live:
                pr = procs[name]
                killed = any(e.startswith(f'kill {name}') for e in events)
                if not pr.alive() and not killed:
                    raise RunnerError(f'{name} exited with {pr.p.returncode} during the run; log {pr.log_path}:\n'
                                      f'{pr.tail()}')
            if time.monotonic() > deadline:
                raise RunnerError(f'run not complete after {limit:g} s of wall time (simulated time '
                                  f'{now_sim:.2f} of {sc.duration_s:g} s)' +
                                  ''.join(f'\n--- {n}:\n{p.tail(800)}' for n, p in procs.items()))
            pump()
        t_run1 = time.monotonic()
        say(f'run complete: {sc.duration_s:g} s simulated in {t_run1 - t_run0:.2f} s of wall time')
        # Let the recorder take what is still queued: wait until it has counted the last period.
        if procs['recorder'].alive():
            want = n_steps + 1 if not realtime else 1
            try:
                spin_until(lambda: state['rec_counts'].get(graph.MEASUREMENT.name, 0) >= want
                           and state['rec_counts'].get(graph.ACTUAL.name, 0) >= want, 30.0,
                           'the recorder to write the last period', watch=('recorder',))
            except RunnerError as exc:
                events.append(f'warning: {exc}')
        ended_ok = True
    finally:
        codes = {}
        for name in ('plant', 'controller', 'actuator', 'recorder'):
            if name in procs:
                codes[name] = procs[name].stop()
        ex.shutdown(timeout_sec=2.0)
        clock_node.destroy_node()
        node.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        domain.release()
        _clean_shm()
    if ended_ok and not bag.is_file():
        raise RunnerError(f'the recorder left no bag at {bag}; log {procs["recorder"].log_path}:\n'
                          f'{procs["recorder"].tail()}')
    wall = (t_run1 - t_run0) if (t_run0 is not None and t_run1 is not None) else math.nan
    return RunResult(bag=bag, scenario=sc.name, speed_kt=spd, plant=plant, time_mode=mode, sim_s=sc.duration_s,
                     wall_s=wall, total_wall_s=time.monotonic() - t_start,
                     x_real_time=sc.duration_s / wall if wall and wall > 0 else math.nan,
                     domain_id=domain.id, log_dir=log_dir, returncodes=codes, events=events)
