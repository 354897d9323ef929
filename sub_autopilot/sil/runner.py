"""Scenario runner through the ROS 2 node graph: separate processes, one bag per run.

Two parts:

* :func:`node_overrides` (pure): the parameters a run sets on top of the shipped
  ``config/params/<node>.yaml`` files, from the scenario and the run's settings.
* :class:`GraphSession`: the processes of the installed executables
  (``<prefix>/lib/sub_autopilot/<exe>``, what ``ros2 run sub_autopilot <exe>`` runs), each with
  ``--ros-args --params-file config/params/<node>.yaml`` and a generated second parameter
  file, in a ROS domain of its own (``ROS_DOMAIN_ID`` taken with the same lock files as the
  test harness; discovery ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``SUB_SIL_DISCOVERY_RANGE``
  overrides it), driven through their lifecycle services.

:func:`run` starts the four processes (before its own ROS context, so that their start-up
overlaps it) and brings the managed nodes up in this order:

1. every node: configure, each as soon as its lifecycle service is up (the recorder creates the
   bag, the plant trims, the controller builds or reads its compensator, all at the same time;
   a bad parameter or an unwritable bag fails here with the node's reason, raised as
   ConfigError, the recorder's first); then the recorder: activate.  Nothing is published
   before: the nodes publish only once active;
2. once the controller's and the recorder's order subscriptions are matched, the orders are
   published (reliable, transient_local) and acknowledged;
3. the actuator and the controller: activate; then, once the nodes' diagnostics show every
   reader of the hand-shake writers matched (:data:`MATCHED_READERS`), the plant: activate,
   which starts the lockstep chain at t = 0.  No node waits for subscribers itself.

In lockstep mode every valid order of the scenario is published before the run starts,
stamped with the time it takes effect (the controller schedules it; nothing depends on
delivery times); a restarted controller therefore receives the last order of each kind.
Faults of the scenario that the graph can inject are applied at their simulated time
(read from ``/clock``): ``kill`` of a node (SIGKILL; ``restart_after_s`` starts it again and
brings it up through configure and activate) and ``order`` (a raw, possibly invalid,
order).  Topic faults go to the controller and jams to the actuator as their ``faults``
parameter, a speed profile to the plant as ``speed_profile``; the nodes apply them with the
batch runner's core (:mod:`sub_autopilot.sil.faults`).  Before the plant is activated, the
runner asks every node for its parameters through its parameter services
(:func:`dump_parameters`) and hands them to the recorder (its ``run_parameters``), which writes
them into the bag's run description (``/sub/run_info`` and the ``sub_autopilot_run`` record);
run-time changes during the run (``parameter_changes``) go through the nodes'
``set_parameters`` services and are recorded on ``/parameter_events``.  The run ends when the
plant has published its last period and the recorder has counted it; the nodes get SIGINT
(then SIGTERM, then SIGKILL of their process group), the plant, controller and actuator together,
the recorder last (:attr:`RunResult.phases` times each phase of the start-up and shut-down).
A bag its recorder did not close (the recorder killed, or dead at shut-down) is rewritten
complete from its readable part, the files as they were kept in ``<run>.logs/unclosed/``, with
a warning in :attr:`RunResult.events` (:func:`sub_autopilot.bagio.repair_bag`).
SIGINT or SIGTERM of
the runner's own process stops the whole graph the same way (:class:`GraphStopped`).

Realtime mode (``realtime=True``) runs the same graph on wall-clock timers for the
scenario's duration; orders are sent at their wall time after start.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import math
import os
import random
import shutil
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
from ..errors import ConfigError, GraphStopped, RunnerError, ScenarioError
from ..stamps import period_ns_of, set_stamp
from .faults import TOPIC_KINDS
from .scenarios import Scenario, load_scenario

__all__ = [
    'RunResult',
    'RunnerError',
    'GraphSession',
    'node_overrides',
    'fault_actions',
    'fault_breakpoints',
    'MATCHED_READERS',
    'run',
    'executable',
    'params_dir',
    'dump_parameters',
    'set_parameter',
    'GRAPH_FAULTS',
    'NODES',
]

PACKAGE = 'sub_autopilot'
REPO = Path(__file__).resolve().parents[2]
#: Node name -> executable, in start order after the recorder.
NODES = {
    'recorder': 'recorder_node',
    'actuator': 'actuator_node',
    'controller': 'controller_node',
    'plant': 'plant_node',
}
#: Fault kinds the graph runner injects (kind, node-or-"*"): kills of the nodes it can restart,
#: orders, every topic fault of the shared injector (sub_autopilot.sil.faults) and jams.
GRAPH_FAULTS = {
    ('kill', 'controller'),
    ('kill', 'actuator'),
    ('kill', 'recorder'),
    ('order', '*'),
    ('jam', '*'),
} | {(kind, '*') for kind in TOPIC_KINDS}
#: The topics the recorder must be subscribed to before the run starts (/tf is optional;
#: /sub/run_info is the recorder's own).
TOPICS_RECORDED = tuple(t for t in graph.TOPICS if t not in (graph.TF.name, graph.RUN_INFO.name))


@dataclass
class RunResult:
    """What a graph run produced."""

    bag: Path  # the bag directory (metadata.yaml + <name>_0.mcap, ...)
    scenario: str
    speed_kt: float
    plant: str
    time_mode: str
    sim_s: float
    wall_s: float  # from the plant's first period to its last
    total_wall_s: float  # whole run, start-up and shut-down included
    x_real_time: float
    domain_id: int
    log_dir: Path
    returncodes: Dict[str, Optional[int]] = field(default_factory=dict)
    events: List[str] = field(default_factory=list)
    kill_wall_ns: Dict[str, int] = field(default_factory=dict)  # node -> system clock of its SIGKILL, ns
    parameters: Dict[str, dict] = field(default_factory=dict)  # what the nodes reported at activation
    #: Wall s from the call of :func:`run` to the end of each start-up and shut-down phase, in order.
    phases: Dict[str, float] = field(default_factory=dict)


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
    """The shipped ``config/params`` (:func:`sub_sim.config_data.config_dir`: the source tree, else
    the installed package's share directory)."""
    from sub_sim.config_data import ConfigNotFound, config_dir

    try:
        return Path(config_dir('params'))
    except ConfigNotFound as exc:
        raise RunnerError(str(exc)) from None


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
#: A node process gets SIGTERM when the runner dies, even by SIGKILL (Linux's parent-death
#: signal, set by util-linux's setpriv before the node's exec): no orphaned graph.
_SETPRIV = shutil.which('setpriv')


def _die_with_runner(argv):
    return [_SETPRIV, '--pdeathsig', 'TERM', '--', *argv] if _SETPRIV else list(argv)


class _Proc:
    def __init__(self, name, argv, env, log_path):
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, 'ab')
        self.p = subprocess.Popen(
            _die_with_runner(argv),
            env=env,
            cwd=str(REPO),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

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
        return _stop_together([self], grace_s)[self.name]


#: Wall s after a lifecycle request before the node's diagnostics may stand in for a lost
#: service response (GraphSession._outcome; the diagnostics come every 1 s).
LOST_RESPONSE_S = 5.0
#: The state a lifecycle transition ends in when it succeeds.
TRANSITION_TARGET = {
    'configure': 'inactive',
    'activate': 'active',
    'deactivate': 'inactive',
    'cleanup': 'unconfigured',
    'shutdown': 'finalized',
}

#: Stop escalation: (signal, wall s to wait for the processes to exit after it).
STOP_SIGNALS = ((signal.SIGINT, None), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0))


def _repair(bag, log_dir, code, events, say) -> None:
    """A bag its recorder did not close (killed by a fault, or died at shut-down): rewrite its
    readable part complete (:func:`sub_autopilot.bagio.repair_bag`), keep the files as they
    were in ``<log_dir>/unclosed/``, and say so in the run's events."""
    from .. import bagio  # noqa: PLC0415  (mcap and the definitions: only when needed)

    try:
        n = bagio.repair_bag(bag, log_dir / 'unclosed')
    except (bagio.BagError, OSError) as exc:
        events.append(f'warning: the recorder (exit {code}) left {bag} unclosed; repairing it failed: {exc}')
        say(events[-1])
        return
    if n is not None:
        events.append(
            f'warning: the recorder (exit {code}) left {bag} unclosed: its readable part ({n} messages) '
            f'was rewritten complete; the files as they were are in {log_dir / "unclosed" / bag.name}'
        )
        say(events[-1])


def _stop_together(procs, grace_s=10.0) -> Dict[str, Optional[int]]:
    """Stop ``procs`` at the same time: SIGINT to every one, wait up to ``grace_s`` for all of them,
    then SIGTERM to those still alive, then SIGKILL; ``{name: exit code}``.  (One after the other,
    each process's own shutdown, about 0.3 s of rclpy and DDS tear-down, would add up.)"""
    procs = list(procs)
    for sig, wait_s in STOP_SIGNALS:
        alive = [pr for pr in procs if pr.alive()]
        if not alive:
            break
        for pr in alive:
            pr.signal(sig)
        deadline = time.monotonic() + (grace_s if wait_s is None else wait_s)
        for pr in alive:
            pr.wait(max(0.0, deadline - time.monotonic()))
    codes = {}
    for pr in procs:
        pr._log.close()
        codes[pr.name] = pr.p.poll()
    return codes


#: Fast DDS participant profile of the graph's processes (the default RMW, rmw_fastrtps_cpp).  The
#: graph is 5 participants (the runner and 4 nodes) on localhost; with
#: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` the RMW makes 127.0.0.1 the only initial peer, to
#: which Fast DDS sends its announcements for participant ids 0-3 only (``maxInitialPeersRange``,
#: default 4), and it sends 5 initial announcements 100 ms apart (``initialAnnouncements``), then one
#: every 3 s.  On the loaded 2-core machine a participant was then found only at the next 3 s
#: announcement in 10 of 13 runs (a node's lifecycle service ready 4.1-4.5 s after start instead of
#: about 2 s).  Here: peers up to id 11 and 40 initial announcements (4 s); the transports are the
#: default ones (shared memory, UDPv4) declared explicitly so that the UDP one takes the range.
#: Measured: every service ready within 2.2 s in 4 of 4 runs (neither setting alone was enough).
#: Written to the session's log directory; not used when ``FASTDDS_DEFAULT_PROFILES_FILE`` is set
#: already (the user's own profile wins).
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>sil_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>sil_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>12</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="sub_autopilot_sil" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>sil_shm</transport_id>
          <transport_id>sil_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>40</count>
              <period><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def _clean_shm():
    import shutil

    exe = shutil.which('fastdds')
    if exe:
        subprocess.run([exe, 'shm', 'clean'], capture_output=True, timeout=60)


# --------------------------------------------------------------------------- parameter files
def check_parameter_files(nodes, pdir=None) -> None:
    """Each node's ``config/params/<node>.yaml`` read and checked as the node will (names,
    types, ranges): a ConfigError (one line) before any process starts."""
    from ..nodes.config import check_params_file

    for node in nodes:
        check_params_file(Path(pdir if pdir is not None else params_dir()) / f'{node}.yaml', node)


# --------------------------------------------------------------------------- parameter services
def _parameter_client(session, node):
    from rclpy.parameter_client import AsyncParameterClient

    clients = session.__dict__.setdefault('_parameter_clients', {})
    if node not in clients:
        clients[node] = AsyncParameterClient(session.node, node)
    return clients[node]


def _await(session, future, timeout, what, node):
    session.spin_until(future.done, timeout, what, watch=(node,))
    return future.result()


def dump_parameters(session, nodes, timeout) -> Dict[str, dict]:
    """``{node: {name: value}}``: every parameter of each running node, asked through its
    parameter services (``list_parameters`` then ``get_parameters``), i.e. what the node
    actually runs with, not what the parameter files say."""
    from rclpy.parameter import parameter_value_to_python

    out = {}
    for node in nodes:
        client = _parameter_client(session, node)
        session.spin_until(client.services_are_ready, timeout, f'the parameter services of {node}', watch=(node,))
        names = sorted(
            _await(session, client.list_parameters(), timeout, f'{node}: list_parameters', node).result.names
        )
        values = _await(session, client.get_parameters(names), timeout, f'{node}: get_parameters', node).values
        out[node] = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
    return out


def set_parameter(session, node, name, value, timeout) -> None:
    """Set one parameter of a running node through its ``set_parameters`` service (RunnerError
    with the node's reason if it refuses)."""
    from rclpy.parameter import Parameter

    client = _parameter_client(session, node)
    session.spin_until(client.services_are_ready, timeout, f'the parameter services of {node}', watch=(node,))
    res = _await(session, client.set_parameters([Parameter(name, value=value)]), timeout, f'set {node}.{name}', node)
    r = res.results[0]
    if not r.successful:
        raise RunnerError(f'{node} refused {name} = {value!r}: {r.reason}')


def _record_running_parameters(session, run_settings, timeout) -> Dict[str, dict]:
    """The parameter dump at activation: every node's parameters from its parameter services
    (plus the runner's own settings) into the recorder's ``run_parameters``, which writes the
    run description into the bag again and publishes it on ``/sub/run_info``."""
    params = dump_parameters(session, ('actuator', 'controller', 'plant'), timeout)
    params['runner'] = dict(run_settings)
    set_parameter(session, 'recorder', 'run_parameters', yaml.safe_dump(params, sort_keys=True), timeout)
    session.events.append('parameters of actuator, controller, plant recorded from their parameter services')
    return params


def _git_revision() -> str:
    try:
        out = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=str(REPO), capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ''
    except (OSError, subprocess.SubprocessError):
        return ''


# --------------------------------------------------------------------------- parameters (pure)
def node_overrides(
    sc: Scenario,
    speed_kt: float,
    plant: str,
    realtime: bool,
    period_s: float,
    substeps: int,
    bag: Path,
    git_revision: str = '',
    schedule=None,
    order_mode='shaped',
) -> Dict[str, dict]:
    """``{node: {parameter: value}}``: what a run of ``sc`` sets on top of the shipped parameter files.

    Pure (no process, no ROS): the values follow from the scenario and the run's settings, and
    are checked against each node's config dataclass (:mod:`sub_autopilot.nodes.config`; a bad
    name or value is a ConfigError before any process starts).  ``schedule`` (default ``thesis``
    for the linear plant, ``plant`` otherwise) and ``order_mode`` are the controller's.
    """
    from ..nodes.config import CONFIGS

    mode = 'realtime' if realtime else 'lockstep'
    from .faults import faults_to_yaml, jam_faults, topic_faults

    # Topic faults act in the controller's view (measurement, actual feedback) and on the command it
    # publishes; jams in the actuator: the same core as the batch runner (sub_autopilot.sil.faults).
    faults_controller = faults_to_yaml(topic_faults(sc.faults)) if topic_faults(sc.faults) else ''
    faults_actuator = faults_to_yaml(jam_faults(sc.faults)) if jam_faults(sc.faults) else ''
    profile = yaml.safe_dump([[float(t), float(v)] for t, v in sc.speed_profile]) if sc.speed_profile else ''
    common = {'time_mode': mode, 'use_sim_time': not realtime}
    over = {
        'recorder': {
            'bag_path': str(bag),
            'scenario': sc.name,
            'speed_kt': float(speed_kt),
            'use_sim_time': not realtime,
            'git_revision': git_revision,
        },
        'actuator': dict(
            common,
            period_s=period_s,
            duration_s=sc.duration_s,
            faults=faults_actuator,
        ),
        # The batch runner's default schedules: the thesis's own designs for its linear models.
        'controller': dict(
            common,
            period_s=period_s,
            duration_s=sc.duration_s,
            schedule=schedule or ('thesis' if plant == 'linear' else 'plant'),
            order_mode=order_mode,
            min_depth_m=ft_to_m(sc.min_depth_ft),
            max_depth_m=ft_to_m(sc.max_depth_ft),
            faults=faults_controller,
        ),
        'plant': dict(
            common,
            plant=plant,
            speed_kt=float(speed_kt),
            initial_heading_rad=sc.initial_heading_rad,
            initial_depth_m=ft_to_m(sc.initial_depth_ft),
            period_s=period_s,
            substeps=int(substeps),
            duration_s=sc.duration_s,
            current_north_mps=kt_to_mps(sc.current_north_kt),
            current_east_mps=kt_to_mps(sc.current_east_kt),
            noise_heading_rad=sc.noise_heading_rad,
            noise_depth_m=ft_to_m(sc.noise_depth_ft),
            seed=int(sc.seed),
            odom_decimation=10,
            speed_profile=profile,
            # Lockstep: the plant holds the clock at every kill and restart until the runner has acted.
            breakpoints_s='' if realtime else yaml.safe_dump(fault_breakpoints(sc, period_s)),
        ),
    }
    return {node: CONFIGS[node].overrides(**values) for node, values in over.items()}


def breakpoint_time(t_s: float, period_s: float) -> float:
    """The period a fault at ``t_s`` lands on (rounded up to a whole period), s."""
    return round(int(math.ceil(float(t_s) / period_s - 1e-9)) * period_s, 9)


def fault_actions(sc: Scenario, period_s: float) -> Dict[float, List[tuple]]:
    """Lockstep: ``{breakpoint s: [('kill' | 'restart', node), ...]}``, kills first: the plant holds
    the clock at each while the runner acts (a kill at ``t``, a restart at ``t + restart_after_s``)."""
    out: Dict[float, List[tuple]] = {}
    for f in sorted((f for f in sc.faults if f.kind == 'kill'), key=lambda f: f.t):
        out.setdefault(breakpoint_time(f.t, period_s), []).append(('kill', f.node))
        if f.restart_after_s is not None:
            out.setdefault(breakpoint_time(f.t + f.restart_after_s, period_s), []).append(('restart', f.node))
    for acts in out.values():
        acts.sort(key=lambda a: a[0] != 'kill')
    return out


def fault_breakpoints(sc: Scenario, period_s: float) -> List[float]:
    """The simulated times at which the plant holds the clock for the runner (:func:`fault_actions`)."""
    return sorted(t for t in fault_actions(sc, period_s) if t > 0.0)


#: Readers of each hand-shake writer in a full graph: (node, diagnostics key) -> count.  The
#: session activates the plant (which starts the lockstep chain) only once every one is matched,
#: so that no first message is lost and no copy is ever sent (identical bags run to run).
MATCHED_READERS = {
    ('plant', 'measurement_subscribers'): 3,  # controller, recorder, actuator (its tick without a controller)
    ('plant', 'state_subscribers'): 2,  # actuator, recorder
    ('plant', 'clock_subscribers'): 2,  # the runner, the recorder (lockstep only)
    ('actuator', 'actual_subscribers'): 3,  # plant, controller, recorder
    ('controller', 'command_subscribers'): 3,  # actuator, recorder, plant (its tick without an actuator)
}
#: Lockstep: who is told when a node is lost, and by which parameter (the runner sees the exit).
LOST_PARAMETERS = {
    'controller': (('actuator', 'controller_lost_s'),),
    'actuator': (('plant', 'actuator_lost_s'), ('controller', 'actuator_lost_s')),
    'recorder': (),
}


# --------------------------------------------------------------------------- the graph session
class GraphSession:
    """The SIL graph as processes in one ROS domain, driven through the lifecycle services.

    Start the node processes (:meth:`start`), move them through their transitions
    (:meth:`transition`: ``configure``, ``activate``, ... over ``/<node>/change_state``),
    bring a restarted node back without blocking (:meth:`bring_up`, advanced by
    :meth:`pump`), watch ``/clock`` and ``/diagnostics``, and stop everything
    (:meth:`close`: SIGINT, then SIGTERM, then SIGKILL of each process group, the recorder
    last).  A context manager; also closed by SIGINT and SIGTERM of the runner's process
    (see :func:`run`).

    Parameters
    ----------
    overrides : dict
        ``{node: {parameter: value}}`` written as a second parameter file per node.
    log_dir : Path
        Node logs and the generated parameter files.
    domain_id : int or None
        Force a ROS domain id (default: a free one, locked for the session).
    say : callable or None
        ``say(str)`` for progress lines.
    """

    def __init__(
        self, overrides: Dict[str, dict], log_dir: Path, domain_id: Optional[int] = None, say=None, start=(), t0=None
    ):
        self.over = overrides
        self.log_dir = Path(log_dir)
        self.pdir = params_dir()
        self.say = say or (lambda s: None)
        self.procs: Dict[str, _Proc] = {}
        self.restarts: Dict[str, int] = {}
        self.events: List[str] = []
        self.state = {'clock_ns': -1, 'rec_counts': {}, 'diag': {}}
        self._bringing_up: Dict[str, list] = {}
        self._param_clients: Dict[str, object] = {}
        #: Node -> system-clock time of its last SIGKILL, ns (the recorder's loss is checked against it).
        self.kill_wall_ns: Dict[str, int] = {}
        self.domain = _Domain(domain_id)
        env = dict(os.environ)
        env['ROS_DOMAIN_ID'] = str(self.domain.id)
        # A node that dies of a fatal signal (SIGSEGV, SIGABRT: e.g. a heap corruption caught by
        # malloc) writes the Python stack of each thread into its log, next to the C message.
        env.setdefault('PYTHONFAULTHANDLER', '1')
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = os.environ.get('SUB_SIL_DISCOVERY_RANGE', 'LOCALHOST')
        env.pop('ROS_LOCALHOST_ONLY', None)
        env.setdefault('HOME', tempfile.gettempdir())
        env['ROS_LOG_DIR'] = str(self.log_dir / 'ros_log')
        env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
        if 'FASTDDS_DEFAULT_PROFILES_FILE' not in env:
            profile = self.log_dir / 'fastdds_profile.xml'
            profile.write_text(FASTDDS_PROFILE)
            env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(profile)
        self.env = env
        #: (phase, wall s since ``t0``) in the order they ended (:meth:`mark`).
        self.t0 = time.monotonic() if t0 is None else t0
        self.phases: Dict[str, float] = {}
        # The node processes first: their interpreter start and imports overlap the runner's own
        # ROS context (``start``: nodes started before it opens).
        for name in start:
            self.start(name)
        self._open_ros()
        self.mark('runner ROS context')

    # ---- ROS side of the runner
    def _open_ros(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from diagnostic_msgs.msg import DiagnosticArray
        from lifecycle_msgs.srv import ChangeState
        from sub_interfaces.msg import DepthOrder as DepthOrderMsg, HeadingOrder as HeadingOrderMsg

        self._ChangeState = ChangeState
        self._Clock = Clock
        self.ctx = Context()
        keys = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTDDS_DEFAULT_PROFILES_FILE')
        saved = {k: os.environ.get(k) for k in keys}
        for k in keys:
            os.environ[k] = self.env[k]
        try:
            # (The participant of the context is made with its first node: the variables stay set till then.)
            rclpy.init(context=self.ctx, domain_id=self.domain.id)
            self.node = rclpy.create_node('sil_runner', context=self.ctx)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        # /clock arrives at hundreds of Hz: it lives on a second node that no executor serves and
        # is taken directly in pump(); an executor would rebuild its wait set for every message.
        self.clock_node = rclpy.create_node('sil_runner_clock', context=self.ctx)
        self.clock_sub = self.clock_node.create_subscription(
            Clock, graph.CLOCK.name, self._on_clock, graph.CLOCK.reader.profile()
        )
        self.node.create_subscription(
            DiagnosticArray, graph.DIAGNOSTICS.name, self._on_diag, graph.DIAGNOSTICS.reader.profile()
        )
        self.pub_h = self.node.create_publisher(
            HeadingOrderMsg, graph.HEADING_ORDER.name, graph.HEADING_ORDER.writer.profile()
        )
        self.pub_d = self.node.create_publisher(
            DepthOrderMsg, graph.DEPTH_ORDER.name, graph.DEPTH_ORDER.writer.profile()
        )
        self._clients = {name: self.node.create_client(ChangeState, f'/{name}/change_state') for name in NODES}

    def mark(self, phase: str) -> None:
        """Note the end of a start-up or shut-down phase (wall s since the session's ``t0``)."""
        self.phases[phase] = time.monotonic() - self.t0

    def _on_clock(self, m):
        self.state['clock_ns'] = max(self.state['clock_ns'], m.clock.sec * 1_000_000_000 + m.clock.nanosec)

    def _on_diag(self, m):
        for st in m.status:
            name = st.name.split(':', 1)[0]
            values = {kv.key: kv.value for kv in st.values}
            values['_level'] = int.from_bytes(st.level, 'little') if isinstance(st.level, bytes) else int(st.level)
            self.state['diag'][name] = values
            if name == 'recorder':
                self.state['rec_counts'] = {k[6:]: int(v) for k, v in values.items() if k.startswith('count ')}
            elif name == 'plant' and 'step' in values:
                self.state['plant_step'] = max(self.state.get('plant_step', -1), int(values['step']))

    def pump(self):
        """Take every /clock message directly, serve the rest for up to 20 ms, advance bring-ups."""
        while True:
            r = self.clock_sub.handle.take_message(self._Clock, False)
            if r is None:
                break
            self._on_clock(r[0])
        self.ex.spin_once(timeout_sec=0.02)
        for name in list(self._bringing_up):
            self._advance_bring_up(name)

    def spin_until(self, pred, timeout, what, watch=()):
        """Pump until ``pred()``; RunnerError (with the node logs) on a timeout or if a watched node died."""
        deadline = time.monotonic() + timeout
        while not pred():
            for name in watch:
                pr = self.procs.get(name)
                if pr is not None and not pr.alive():
                    raise RunnerError(
                        f'{name} exited with {pr.p.returncode} while waiting for {what}; '
                        f'log {pr.log_path}:\n{pr.tail()}'
                    )
            if time.monotonic() > deadline:
                tails = ''.join(f'\n--- {n} ({p.log_path}):\n{p.tail(1200)}' for n, p in self.procs.items())
                raise RunnerError(f'timed out after {timeout:g} s waiting for {what}{tails}')
            self.pump()

    # ---- processes
    def argv(self, node):
        f = self.log_dir / f'{node}_overrides.yaml'
        f.write_text(yaml.safe_dump({node: {'ros__parameters': self.over[node]}}, sort_keys=True))
        return [
            str(executable(NODES[node])),
            '--ros-args',
            '--params-file',
            str(self.pdir / f'{node}.yaml'),
            '--params-file',
            str(f),
        ]

    def start(self, node):
        """Start the process of ``node`` (unconfigured until :meth:`transition`)."""
        n = self.restarts.get(node, 0)
        self.restarts[node] = n + 1
        lp = self.log_dir / (f'{node}.log' if n == 0 else f'{node}.{n}.log')
        self.procs[node] = _Proc(node, self.argv(node), self.env, lp)
        self.say(f'started {node} (pid {self.procs[node].p.pid}), log {lp}')

    def alive(self, node) -> bool:
        pr = self.procs.get(node)
        return pr is not None and pr.alive()

    def kill(self, node):
        pr = self.procs[node]
        self.kill_wall_ns[node] = time.time_ns()  # the wall (system) clock of the kill, ns
        pr.signal(signal.SIGKILL)
        pr.wait(5.0)

    # ---- lifecycle
    def _request(self, node, label):
        req = self._ChangeState.Request()
        req.transition.label = label
        return self._clients[node].call_async(req)

    def _reason(self, node, label) -> str:
        """The node's own one-line reason for a failed transition (from its log)."""
        pr = self.procs.get(node)
        text = pr.tail(20000) if pr is not None else ''
        marker = f'{label} failed: '
        lines = [ln for ln in text.splitlines() if marker in ln]
        return lines[-1].split(marker, 1)[1].strip() if lines else f'{label} failed (log {pr.log_path if pr else "?"})'

    def _outcome(self, node, label, fut, sent_at):
        """True / False when ``node``'s ``label`` transition succeeded / failed, None while pending.

        The service response is the answer; when it has not come ``LOST_RESPONSE_S`` after the
        request, the node's own diagnostics decide: DDS can drop a service response (rmw_fastrtps
        "failed to send response (timeout)" when the client's reader was not matched in time, seen
        on a loaded 2-core machine), and the node then sits in its new state while the runner
        would wait for ever.  Its ``lifecycle_state`` on ``/diagnostics`` (1 s) shows the target
        state after a success, and ``unconfigured`` at ERROR after a failed configure.
        """
        if fut.done():
            return bool(fut.result().success)
        if time.monotonic() - sent_at < LOST_RESPONSE_S:
            return None
        d = self.state['diag'].get(node, {})
        if d.get('lifecycle_state') == TRANSITION_TARGET.get(label):
            self.mark(f'{label} {node}: response lost, state {d["lifecycle_state"]} seen on diagnostics')
            return True
        if label == 'configure' and d.get('lifecycle_state') == 'unconfigured' and d.get('_level', 0) >= 2:
            return False
        return None

    def transition(self, nodes, label, timeout):
        """Move every node of ``nodes`` through ``label`` (requests sent together, then awaited).

        Raises ConfigError with the node's reason when ``configure`` fails, RunnerError for
        any other failure or a timeout.
        """
        nodes = list(nodes)
        futures, outcome = {}, {}

        def requested():
            # Each node's request goes out as soon as its own service is ready (the nodes start
            # at different speeds: the recorder's configure overlaps the controller's start).
            for n in nodes:
                if n not in futures and self._clients[n].service_is_ready():
                    futures[n] = (self._request(n, label), time.monotonic())
                    self.mark(f'{label} {n} requested')
            return len(futures) == len(nodes)

        def answered():
            for n in nodes:
                if n not in outcome:
                    r = self._outcome(n, label, *futures[n])
                    if r is not None:
                        outcome[n] = r
            return len(outcome) == len(nodes)

        self.spin_until(requested, timeout, f'the lifecycle services of {nodes}', watch=nodes)
        self.spin_until(answered, timeout, f'{label} of {nodes}', watch=nodes)
        for n in nodes:
            if not outcome[n]:
                reason = self._reason(n, label)
                if label == 'configure':
                    raise ConfigError(f'{n}: {reason}')
                raise RunnerError(f'{n}: {reason}')
        self.say(f'{label}: {", ".join(nodes)}')

    def bring_up(self, node):
        """Start ``node`` again and configure and activate it, advanced by :meth:`pump`."""
        # The killed process's service endpoints stay matched until their lease ends, so the
        # client's service_is_ready() says nothing about the new process: wait for the new
        # process's own diagnostics ('unconfigured'; its services exist by then) instead.
        self.state['diag'].pop(node, None)
        self.start(node)
        self._bringing_up[node] = ['services', None]

    def _advance_bring_up(self, node):
        stage, fut = self._bringing_up[node]
        if stage == 'services':
            if self.state['diag'].get(node, {}).get('lifecycle_state') == 'unconfigured':
                self._bringing_up[node] = ['configure', (self._request(node, 'configure'), time.monotonic())]
            return
        ok = self._outcome(node, stage, *fut)
        if ok is None:
            return
        if not ok:
            del self._bringing_up[node]
            raise RunnerError(f'restarted {node}: {self._reason(node, stage)}')
        if stage == 'configure':
            self._bringing_up[node] = ['activate', (self._request(node, 'activate'), time.monotonic())]
        else:
            del self._bringing_up[node]
            self.events.append(f'{node} active again')
            self.say(self.events[-1])

    def matched(self, expected) -> bool:
        """True when every ``(node, key): count`` of ``expected`` is reached in the nodes' diagnostics."""
        diag = self.state['diag']
        return all(int(diag.get(n, {}).get(k, -1)) >= c for (n, k), c in expected.items())

    # ---- parameters (the runner's word to the nodes: a lost node, a breakpoint released)
    def set_parameters(self, node, values: dict, timeout: float = 60.0) -> None:
        """Set run-time parameters of ``node`` and wait for its answer (RunnerError if refused)."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        if node not in self._param_clients:
            self._param_clients[node] = self.node.create_client(SetParameters, f'/{node}/set_parameters')
        client = self._param_clients[node]
        self.spin_until(client.service_is_ready, timeout, f'the parameter service of {node}', watch=(node,))
        req = SetParameters.Request()
        for name, v in values.items():
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v))
            req.parameters.append(Parameter(name=name, value=pv))
        fut = client.call_async(req)
        self.spin_until(fut.done, timeout, f'{node} to set {values}', watch=(node,))
        bad = [r.reason for r in fut.result().results if not r.successful]
        if bad:
            raise RunnerError(f'{node} refused {values}: {"; ".join(bad)}')

    def held_at(self) -> float:
        """The breakpoint the plant holds the clock at, s (-1: none), from its diagnostics."""
        try:
            return float(self.state['diag'].get('plant', {}).get('held_s', -1.0))
        except ValueError:
            return -1.0

    # ---- orders
    def send_order(self, o, stamp_s):
        from rclpy.duration import Duration
        from sub_interfaces.msg import DepthOrder as DepthOrderMsg, HeadingOrder as HeadingOrderMsg

        if o.kind == 'heading':
            m = HeadingOrderMsg(heading=float(o.heading_rad), ramp=bool(o.ramp), rate=float(o.rate_rad_s))
            pub = self.pub_h
        else:
            m = DepthOrderMsg(depth=float(o.depth_ft) * FT, ramp=bool(o.ramp), rate=float(o.rate_ft_s) * FT)
            pub = self.pub_d
        set_stamp(m.header.stamp, max(0, int(round(stamp_s * 1e9))))
        m.header.frame_id = o.frame_id
        pub.publish(m)
        if not pub.wait_for_all_acked(Duration(seconds=30)):
            raise RunnerError(f'{o.kind} order not acknowledged by every subscriber within 30 s')
        self.events.append(f'order {o.kind} t={o.t:g}s sent')

    # ---- the end
    def close(self) -> Dict[str, Optional[int]]:
        """Stop every process (the recorder last), end the ROS context, release the domain; exit codes."""
        # The chain's nodes together, then the recorder (it closes the bag last).
        codes = _stop_together([self.procs[n] for n in ('plant', 'controller', 'actuator') if n in self.procs])
        self.mark('chain stopped')
        if 'recorder' in self.procs:
            codes.update(_stop_together([self.procs['recorder']]))
        self.mark('nodes stopped')
        try:
            self.ex.shutdown(timeout_sec=2.0)
            self.clock_node.destroy_node()
            self.node.destroy_node()
        finally:
            if self.ctx.ok():
                import rclpy

                rclpy.shutdown(context=self.ctx)
            self.domain.release()
            # Shared-memory segments outlive only a process that did not exit by itself (a kill, or
            # a stop that needed SIGKILL); after a clean run there is nothing to clean (0.25 s saved).
            if self.kill_wall_ns or any(c is None or c < 0 for c in codes.values()):
                _clean_shm()
        self.mark('closed')
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not hasattr(self, '_codes'):
            self._codes = self.close()
        return False


#: What a node killed at a breakpoint has sent that the recorder must hold first: its stream and
#: the count at a breakpoint of period index k_b (the plant holds before publishing period k_b:
#: the commands of periods 0..k_b-1, the actual deflections of 0..k_b).
_SENT_BEFORE_KILL = {'controller': (graph.COMMAND.name, 0), 'actuator': (graph.ACTUAL.name, 1)}


def _act_at_breakpoint(
    session: GraphSession, what: str, name: str, t_b: float, timeout: float, period_s: float
) -> None:
    """Lockstep, the plant holding the clock at ``t_b``: kill ``name`` (and tell its peers it is
    lost from ``t_b``) or bring it up again (and tell them it is back) before the release.

    Before a kill, the recorder must have written everything the node sent before ``t_b``: a
    reliable sample the recorder has not received yet dies with its writer (seen under load:
    the controller's last command before the kill missing from the bag)."""
    if what == 'kill':
        sent = _SENT_BEFORE_KILL.get(name)
        if sent is not None and session.alive('recorder'):
            topic, extra = sent
            n = int(round(t_b / period_s)) + extra
            try:
                session.spin_until(
                    lambda: session.state['rec_counts'].get(topic, 0) >= n,
                    timeout,
                    f'the recorder to write the {n} messages on {topic} sent before t = {t_b:g} s',
                    watch=('recorder',),
                )
            except RunnerError as exc:
                session.events.append(f'warning: {exc}')
        session.kill(name)
        session.events.append(f'kill {name} at t={t_b:.2f}s')
        session.say(session.events[-1])
        for peer, param in LOST_PARAMETERS.get(name, ()):
            if session.alive(peer):
                session.set_parameters(peer, {param: t_b})
        return
    session.bring_up(name)
    session.events.append(f'restart {name} at t={t_b:.2f}s')
    session.say(session.events[-1])
    session.spin_until(lambda: name not in session._bringing_up, timeout, f'{name} to be active again', watch=(name,))
    # Its writers matched by every reader (fresh counts of the new process), so nothing it sends is lost.
    want = {
        'controller': {('controller', 'command_subscribers'): MATCHED_READERS[('controller', 'command_subscribers')]},
        'actuator': {('actuator', 'actual_subscribers'): MATCHED_READERS[('actuator', 'actual_subscribers')]},
    }
    if name in want:
        session.spin_until(
            lambda: session.matched(want[name]), timeout, f'the readers of the restarted {name}', watch=(name,)
        )
    for peer, param in LOST_PARAMETERS.get(name, ()):
        if session.alive(peer):
            session.set_parameters(peer, {param: -1.0})


def _raise_stop(signum, frame):
    raise GraphStopped(signum)


# --------------------------------------------------------------------------- the run
def run(
    scenario,
    speed_kt=None,
    plant='nonlinear',
    realtime=False,
    bag_dir=None,
    run_name=None,
    period_s=0.1,
    substeps=1,
    domain_id=None,
    timeout_s=None,
    startup_timeout_s=180.0,
    overrides=None,
    log=None,
    schedule=None,
    order_mode='shaped',
    foxglove_port=None,
    parameter_changes=(),
) -> RunResult:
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
        Default ``<repo>/bags``; the bag is the directory ``<bag_dir>/<run_name>``
        (``metadata.yaml`` and ``<run_name>_0.mcap``, as ``ros2 bag record`` writes it).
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
    schedule : str or None
        The controller's gain schedule (:data:`sub_autopilot.schedule.SCHEDULES` name or path);
        default ``thesis`` for the linear plant (the thesis's own models), ``plant`` otherwise.
    order_mode : {"shaped", "thesis"}
        The controller's order handling.
    foxglove_port : int or None
        Stream every recorded topic live over Foxglove's WebSocket protocol on this port (the
        recorder serves it; 0: any free port, reported on /diagnostics); None: off.
    parameter_changes : sequence of (t_s, node, name, value)
        Run-time parameters set through the node's ``set_parameters`` service once the
        simulated time reaches ``t_s`` (recorded on ``/parameter_events``; replay applies them).

    Returns
    -------
    RunResult

    Raises
    ------
    ScenarioError
        The scenario asks for a fault the graph cannot inject (use the batch runner).
    ConfigError
        A node refused its parameters (its ``configure`` failed; the message is its reason).
    RunnerError
        A node died, a wait timed out, or the run was stopped by SIGINT/SIGTERM (the message
        carries the node's log tail).
    """
    t_start = time.monotonic()
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    spd = float(sc.speed_kt if speed_kt is None else speed_kt)
    if not (5.0 <= spd <= 30.0):
        raise ValueError(f'speed_kt must be in [5, 30] kt, got {speed_kt!r}')
    if plant not in ('nonlinear', 'linear'):
        raise ValueError(f"plant must be 'nonlinear' or 'linear', got {plant!r}")
    unsupported = [f for f in sc.faults if (f.kind, f.node if f.kind == 'kill' else '*') not in GRAPH_FAULTS]
    if unsupported:
        raise ScenarioError(
            f'{sc.source or sc.name}: the graph runner cannot inject '
            f'{[(f.kind, f.node or f.topic) for f in unsupported]} yet; '
            'use the batch runner (sub_autopilot.sil.batch)'
        )
    if sc.speed_profile and plant != 'nonlinear':
        raise ScenarioError(f'{sc.source or sc.name}: speed_profile needs the nonlinear plant (plant={plant!r})')
    say = log or (lambda s: None)
    mode = 'realtime' if realtime else 'lockstep'
    from ..autopilot import ORDER_MODES
    from ..schedule import SCHEDULES, resolve_schedule

    if order_mode not in ORDER_MODES:
        raise ValueError(f'order_mode must be one of {ORDER_MODES}, got {order_mode!r}')
    if schedule is not None and str(schedule) not in SCHEDULES:
        schedule = str(Path(resolve_schedule(schedule)).resolve())  # ValueError when missing
    period_ns = period_ns_of(period_s)
    n_steps = int(round(sc.duration_s / period_s))
    if abs(n_steps * period_s - sc.duration_s) > 1e-9:
        raise ValueError(f'scenario duration {sc.duration_s} s is not a whole number of periods {period_s} s')
    bag_dir = Path(bag_dir) if bag_dir is not None else REPO / 'bags'
    bag_dir.mkdir(parents=True, exist_ok=True)
    if run_name is None:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%S%f')[:-3]
        run_name = f'{sc.name}_{spd:g}kt_{plant}_{mode}_{stamp}'
    bag = bag_dir / run_name
    log_dir = bag_dir / f'{run_name}.logs'
    log_dir.mkdir(parents=True, exist_ok=True)

    over = node_overrides(
        sc, spd, plant, realtime, period_s, substeps, bag, _git_revision(), schedule=schedule, order_mode=order_mode
    )
    from ..nodes.config import CONFIGS

    for node, extra in (overrides or {}).items():
        if node not in CONFIGS:
            raise ConfigError(f'overrides: unknown node {node!r} (known: {", ".join(CONFIGS)})')
        over.setdefault(node, {}).update(CONFIGS[node].overrides(**extra))
    if foxglove_port is not None:
        over['recorder'].update(CONFIGS['recorder'].overrides(foxglove_port=int(foxglove_port)))
    changes = sorted((float(c[0]), str(c[1]), str(c[2]), c[3]) for c in parameter_changes)
    for _, node, name, value in changes:
        if node not in CONFIGS or name not in CONFIGS[node].specs() or not CONFIGS[node].specs()[name][1].runtime:
            raise ConfigError(f'parameter_changes: {node}.{name} is not a run-time parameter')
        CONFIGS[node].overrides(**{name: value})  # the value is checked before anything starts
    check_parameter_files([n for n in over if n != 'recorder'])
    # The runner's own settings; the nodes' parameters are asked from the running nodes at
    # activation (_record_running_parameters), so that a bag alone rebuilds the run.
    run_params = {}
    run_params['runner'] = {
        'scenario': sc.name,
        'speed_kt': spd,
        'plant': plant,
        'time_mode': mode,
        'period_s': period_s,
        'substeps': int(substeps),
        'schedule': over['controller']['schedule'],
        'order_mode': over['controller']['order_mode'],
    }
    over['recorder']['run_parameters'] = yaml.safe_dump(run_params, sort_keys=True)

    reported: Dict[str, dict] = {}
    # SIGINT / SIGTERM of this process stop the whole graph (close() in the finally below).
    old_handlers = {}
    import threading

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old_handlers[sig] = signal.signal(sig, _raise_stop)
    live = ('recorder', 'actuator', 'controller', 'plant')
    session = GraphSession(over, log_dir, domain_id, say, start=live, t0=t_start)
    events = session.events
    state = session.state
    ended_ok = False
    t_run0 = t_run1 = None
    codes: Dict[str, Optional[int]] = {}
    try:
        # Every node configures at once (the recorder's bag, the plant's trim and the controller's
        # compensator overlap); a failure is reported for the first node in this order.  Nothing
        # is published before the recorder is active: the orders wait for its subscriptions below,
        # the plant starts the run last.
        session.transition(list(live), 'configure', startup_timeout_s)
        session.mark('configured')
        session.transition(['recorder'], 'activate', startup_timeout_s)
        own = (graph.CLOCK.name, graph.DIAGNOSTICS.name)  # the runner subscribes to these itself
        node = session.node
        topics_recorded = [t for t in TOPICS_RECORDED if t != graph.CLOCK.name or not realtime]
        session.spin_until(
            lambda: all(node.count_subscribers(t) >= (2 if t in own else 1) for t in topics_recorded),
            startup_timeout_s,
            'the recorder to subscribe to every topic',
            watch=live,
        )
        session.spin_until(
            lambda: session.pub_h.get_subscription_count() >= 2 and session.pub_d.get_subscription_count() >= 2,
            startup_timeout_s,
            'the controller and the recorder to subscribe to the orders',
            watch=live,
        )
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
                session.send_order(o, t_o)
            pending = raw
        session.mark('orders sent')
        session.transition(['actuator', 'controller'], 'activate', startup_timeout_s)
        expected = {k: v for k, v in MATCHED_READERS.items() if not (realtime and k[1] == 'clock_subscribers')}
        if realtime:  # no lockstep ticks of a lost peer (the actuator's measurement, the plant's command)
            expected.update({('plant', 'measurement_subscribers'): 2, ('controller', 'command_subscribers'): 2})
        session.spin_until(
            lambda: session.matched(expected),
            startup_timeout_s,
            'every reader of the hand-shake topics to be matched',
            watch=live,
        )
        session.mark('readers matched')
        reported = _record_running_parameters(session, run_params['runner'], startup_timeout_s)
        session.mark('parameters recorded')
        session.transition(['plant'], 'activate', startup_timeout_s)
        kills = sorted((f for f in sc.faults if f.kind == 'kill'), key=lambda f: f.t)
        restart_at = []
        # Lockstep: each kill and restart happens while the plant holds the clock at its breakpoint.
        breakpoints = [] if realtime else fault_breakpoints(sc, period_s)
        at_breakpoint = fault_actions(sc, period_s)
        if not realtime:
            kills = []
        end_ns = n_steps * period_ns

        def sim_s():
            if realtime:
                return time.monotonic() - t_run0 if t_run0 is not None else -1.0
            t_clock = state['clock_ns'] * 1e-9 if state['clock_ns'] >= 0 else -1.0
            return max(t_clock, state.get('plant_step', -1) * period_s)

        # (The plant's diagnostics count too: a short lockstep run can be over before the
        # runner's /clock reader has matched the plant's writer.)
        session.spin_until(
            lambda: (
                state['clock_ns'] >= 0
                or state.get('plant_step', -1) >= 0
                or (realtime and node.count_publishers(graph.MEASUREMENT.name) > 0)
            ),
            startup_timeout_s,
            'the plant to start the run',
            watch=live,
        )
        t_run0 = time.monotonic()
        session.mark('first period')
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
                session.send_order(o, 0.0 if realtime else t_o)
            if breakpoints and abs(session.held_at() - breakpoints[0]) < 1e-6:
                t_b = breakpoints.pop(0)
                for what, name in at_breakpoint[t_b]:
                    _act_at_breakpoint(session, what, name, t_b, startup_timeout_s, period_s)
                session.set_parameters('plant', {'release_through_s': t_b})
            while changes and now_sim >= changes[0][0] - 1e-9:
                t_c, node_c, name_c, value_c = changes.pop(0)
                set_parameter(session, node_c, name_c, value_c, startup_timeout_s)
                events.append(f'set {node_c}.{name_c} = {value_c!r} at t={sim_s():.2f}s (requested for t={t_c:g}s)')
                say(events[-1])
            while kills and now_sim >= kills[0].t - 1e-9:
                f = kills.pop(0)
                session.kill(f.node)
                events.append(f'kill {f.node} at t={now_sim:.2f}s')
                say(events[-1])
                if f.restart_after_s is not None:
                    restart_at.append((f.t + f.restart_after_s, f.node))
            for item in list(restart_at):
                if now_sim >= item[0] - 1e-9:
                    restart_at.remove(item)
                    session.bring_up(item[1])
                    events.append(f'restart {item[1]} at t={now_sim:.2f}s')
                    say(events[-1])
            for name in live:
                killed = any(e.startswith(f'kill {name}') for e in events)
                if not session.alive(name) and not killed:
                    pr = session.procs[name]
                    raise RunnerError(
                        f'{name} exited with {pr.p.returncode} during the run; log {pr.log_path}:\n{pr.tail()}'
                    )
            if time.monotonic() > deadline:
                raise RunnerError(
                    f'run not complete after {limit:g} s of wall time (simulated time '
                    f'{now_sim:.2f} of {sc.duration_s:g} s)'
                    + ''.join(f'\n--- {n}:\n{p.tail(800)}' for n, p in session.procs.items())
                )
            session.pump()
        t_run1 = time.monotonic()
        session.mark('last period')
        say(f'run complete: {sc.duration_s:g} s simulated in {t_run1 - t_run0:.2f} s of wall time')
        # Let the recorder take what is still queued: wait until it has counted the last period
        # of every lockstep stream (under load it drains its topics unevenly: stopping it once
        # the measurements were in once cut 517 of 601 commands from a bag).
        if session.alive('recorder'):
            want = n_steps + 1 if not realtime else 1
            killed = {f.node for f in sc.faults if f.kind == 'kill'}
            streams = [graph.MEASUREMENT.name, graph.STATE.name]  # the plant's, never killed here
            streams += [graph.ACTUAL.name] if 'actuator' not in killed else []
            streams += [graph.COMMAND.name] if 'controller' not in killed else []
            try:
                session.spin_until(
                    lambda: all(state['rec_counts'].get(t, 0) >= want for t in streams),
                    120.0,
                    'the recorder to write the last period',
                    watch=('recorder',),
                )
            except RunnerError as exc:
                events.append(f'warning: {exc}')
        session.mark('recorder drained')
        ended_ok = True
    finally:
        try:
            codes = session.close()
        finally:
            for sig, h in old_handlers.items():
                signal.signal(sig, h)
            if bag.exists():  # also when the run failed: what was recorded stays readable by any tool
                _repair(bag, log_dir, codes.get('recorder'), events, say)
    if ended_ok and not bag.exists():
        rec = session.procs['recorder']
        raise RunnerError(f'the recorder left no bag at {bag}; log {rec.log_path}:\n{rec.tail()}')
    wall = (t_run1 - t_run0) if (t_run0 is not None and t_run1 is not None) else math.nan
    return RunResult(
        bag=bag,
        scenario=sc.name,
        speed_kt=spd,
        plant=plant,
        time_mode=mode,
        sim_s=sc.duration_s,
        wall_s=wall,
        total_wall_s=time.monotonic() - t_start,
        x_real_time=sc.duration_s / wall if wall and wall > 0 else math.nan,
        domain_id=session.domain.id,
        log_dir=log_dir,
        returncodes=codes,
        events=events,
        kill_wall_ns=dict(session.kill_wall_ns),
        parameters=reported,
        phases=dict(session.phases),
    )
