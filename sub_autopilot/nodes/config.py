"""One configuration dataclass per node: the single definition of its parameters (SI units).

Each field of :class:`PlantConfig`, :class:`ControllerConfig`, :class:`ActuatorConfig` and
:class:`RecorderConfig` is one ROS parameter: its name, default, type (from the default),
description, range or allowed values, and whether it may change at run time.  The node
declares its parameters from it (``ParameterDescriptor`` with the description, a
``FloatingPointRange`` / ``IntegerRange`` and ``read_only``), validates a run-time change
with :meth:`NodeConfig.check`, and the runner builds (and checks) its overrides with
:meth:`NodeConfig.overrides`.  ``docs/ros.md`` lists them (:func:`markdown_table`).

Structural parameters (everything that shapes the core or the graph) are read-only: set
them in a parameter file or on the command line, then ``configure``.  Run-time parameters
(``runtime=True``: the depth envelope, the safe state, timeouts, the bag-size cap) are
validated when set and take effect at once.

Parameter files (``--params-file``, ``config/params/<node>.yaml``) are checked here too:
:func:`params_file_entries` reads one (a missing or unreadable file, invalid YAML, or a layout
rcl cannot parse is a one-line :class:`~sub_autopilot.errors.ConfigError`);
:func:`check_params_file` also checks every name and value of a node against its dataclass
(the runner, before any process starts); :func:`split_params_files` takes the unreadable
files out of a node's command line so that the node starts and fails ``configure`` with the
file's reason instead of dying in ``rclpy.init`` with a traceback.

No ROS import: the runner and the docs use these classes without rclpy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Tuple

from ..actuator import DEFAULT_LAG_RAD_S, DEFAULT_RATE_LIMIT_RAD_S, DEFAULT_TRAVEL_RAD
from ..graph import BODY_FRAME, MAP_FRAME, TIME_MODES, TOPICS
from ..watchdog import SAFE_STATES

__all__ = [
    'Spec',
    'NodeConfig',
    'PlantConfig',
    'ControllerConfig',
    'ActuatorConfig',
    'RecorderConfig',
    'CONFIGS',
    'ROS_OWN_PARAMETERS',
    'markdown_table',
    'params_file_entries',
    'node_parameters',
    'check_params_file',
    'check_node_parameters',
    'split_params_files',
]

#: Parameters every rclpy node declares itself (never in a config dataclass).
ROS_OWN_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


@dataclass(frozen=True)
class Spec:
    """What a parameter is: ``description``; ``lo``/``hi`` (inclusive range of a number, or of
    each element of a number list); ``choices`` (allowed strings); ``runtime`` (may be set
    while the node runs; else read-only)."""

    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Tuple[str, ...] = ()
    runtime: bool = False


def par(default, description, lo=None, hi=None, choices=(), runtime=False):
    """A config field with its :class:`Spec` (lists get a copy of ``default`` per instance)."""
    meta = {'spec': Spec(description, lo, hi, tuple(choices), runtime)}
    if isinstance(default, list):
        return field(default_factory=lambda d=tuple(default): list(d), metadata=meta)
    return field(default=default, metadata=meta)


def _type_name(v) -> str:
    if isinstance(v, bool):
        return 'bool'
    if isinstance(v, int):
        return 'integer'
    if isinstance(v, float):
        return 'double'
    if isinstance(v, str):
        return 'string'
    if isinstance(v, (list, tuple)):
        return 'string array' if v and isinstance(v[0], str) else 'double array'
    return type(v).__name__


class NodeConfig:
    """Behaviour shared by the config dataclasses (see the module docstring)."""

    #: The node's name (its section in config/params/<node>.yaml).
    NODE = ''

    @classmethod
    def specs(cls) -> Dict[str, Tuple[Any, Spec]]:
        """``{name: (default, Spec)}`` of every parameter, in declaration order."""
        out = {}
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default is dataclasses.MISSING else f.default
            out[f.name] = (default, f.metadata['spec'])
        return out

    @classmethod
    def check(cls, name: str, value) -> Optional[str]:
        """None if ``value`` is valid for parameter ``name``, else the reason (one line)."""
        specs = cls.specs()
        if name not in specs:
            return f'unknown parameter {name!r} of {cls.NODE} (known: {", ".join(specs)})'
        default, spec = specs[name]
        want, got = _type_name(default), _type_name(value)
        if want == 'double' and got == 'integer':
            value, got = float(value), 'double'
        if want == 'double array' and isinstance(value, (list, tuple)) and not value:
            got = want
        if want != got:
            return f'{name} must be a {want}, got {value!r} ({got})'
        numbers = value if want == 'double array' else [value] if want in ('double', 'integer') else []
        for v in numbers:
            if not math.isfinite(float(v)):
                return f'{name} must be finite, got {value!r}'
            if (spec.lo is not None and v < spec.lo) or (spec.hi is not None and v > spec.hi):
                return f'{name} must be in [{spec.lo:g}, {spec.hi:g}], got {value!r}'
        if spec.choices and value not in spec.choices:
            return f'{name} must be one of {list(spec.choices)}, got {value!r}'
        return None

    @classmethod
    def overrides(cls, **values) -> Dict[str, Any]:
        """``values`` checked against this config (ConfigError naming the first bad one), as a
        ``ros__parameters`` dict (doubles as floats)."""
        out = {}
        for name, value in values.items():
            if name in ROS_OWN_PARAMETERS:
                out[name] = value
                continue
            reason = cls.check(name, value)
            if reason:
                from ..errors import ConfigError

                raise ConfigError(f'{cls.NODE}: {reason}')
            default = cls.specs()[name][0]
            out[name] = float(value) if isinstance(default, float) else value
        return out


_TIME_MODE = (
    'structural: lockstep (simulated time driven by the hand-shake chain; /clock) or realtime (wall-clock timers)'
)
_RESEND = (
    'lockstep: wall seconds of stall before the last message is sent again to a reader '
    'that matched after it was sent (a restarted node); after 5 times this, it is sent '
    'again in any case (a sample lost in discovery), each further copy waiting twice as long'
)


@dataclass
class PlantConfig(NodeConfig):
    """The simulated vehicle (``plant_node``)."""

    NODE = 'plant'
    time_mode: str = par('lockstep', _TIME_MODE, choices=TIME_MODES)
    plant: str = par(
        'nonlinear',
        'nonlinear (Appendix A vehicle) or linear (the thesis model at speed_kt: 5, 10 or 20 kt)',
        choices=('nonlinear', 'linear'),
    )
    vortex: bool = par(False, 'fairwater vortex memory states in the nonlinear vehicle')
    speed_kt: float = par(
        20.0, 'initial speed: straight, level trim at this speed, kt (the schedule variable)', 5.0, 30.0
    )
    initial_heading_rad: float = par(0.0, 'initial heading, rad (NED, clockwise from north)', -2 * math.pi, 2 * math.pi)
    initial_depth_m: float = par(30.48, 'initial depth, m (positive down; 30.48 m = 100 ft)', 0.0, 3000.0)
    period_s: float = par(0.1, 'control period Ts: one lockstep step, s', 1e-3, 10.0)
    substeps: int = par(1, 'RK4 substeps per period', 1, 1000)
    duration_s: float = par(0.0, 'stop stepping after this simulated time, s (0: run until stopped)', 0.0, 1e7)
    current_north_mps: float = par(0.0, 'water current, north component, m/s', -10.0, 10.0)
    current_east_mps: float = par(0.0, 'water current, east component, m/s', -10.0, 10.0)
    current_drift_period_s: float = par(0.0, 'period of the current reversal, s (0: steady)', 0.0, 1e7)
    noise_heading_rad: float = par(0.0, 'heading measurement noise, standard deviation, rad', 0.0, 1.0)
    noise_depth_m: float = par(0.0, 'depth measurement noise, standard deviation, m', 0.0, 100.0)
    seed: int = par(0, 'seed of the measurement noise', 0, 2**31 - 1)
    frame_id: str = par(MAP_FRAME, 'world frame of the state, odometry and /tf (REP-103 NED)')
    child_frame_id: str = par(BODY_FRAME, 'body frame (forward-starboard-down)')
    odom_decimation: int = par(1, 'publish /sub/odom and /tf every N periods', 1, 100000)
    lockstep_resend_s: float = par(1.0, _RESEND, 0.01, 3600.0, runtime=True)
    speed_profile: str = par(
        '', 'shaft-speed command profile, YAML [[t_s, speed_kt], ...] (nonlinear plant; "": constant speed)'
    )
    breakpoints_s: str = par(
        '',
        'lockstep: simulated times, YAML list, at which the plant holds the clock (before publishing '
        'that period) until release_through_s reaches them (the runner injects a fault there); "": none',
    )
    release_through_s: float = par(
        -1.0, 'lockstep: breakpoints at or before this simulated time are released, s', -1.0, 1e7, runtime=True
    )
    actuator_lost_s: float = par(
        -1.0,
        'lockstep: the actuator is lost from this simulated time: the plant keeps the last deflections '
        'and steps on the controller\'s command; -1: present',
        -1.0,
        1e7,
        runtime=True,
    )


@dataclass
class ControllerConfig(NodeConfig):
    """The gain-scheduled discrete MBC autopilot (``controller_node``)."""

    NODE = 'controller'
    time_mode: str = par('lockstep', _TIME_MODE, choices=TIME_MODES)
    period_s: float = par(0.1, 'controller period Ts, s', 1e-3, 1.0)
    schedule: str = par(
        'plant',
        'gain schedule: plant (designs at the plant\'s own linearization, with '
        'integral action and turn feedforward), thesis (the thesis\'s 5/10/20 kt designs), '
        'plant-noint (first release, no integral action), or a schedule file / design record '
        '(as given, else in config/designs)',
    )
    order_mode: str = par(
        'shaped',
        'order handling: shaped (rate- and acceleration-limited references, '
        'config/shaping.yaml) or thesis (steps jump, errors clipped to the error_limit_* '
        'parameters: the thesis\'s figures)',
        choices=('shaped', 'thesis'),
    )
    error_limit_speed_kt: float = par(
        15.0, 'order_mode thesis: speed from which the high error limits apply, kt', 0.0, 40.0
    )
    error_limit_heading_high_rad: float = par(
        math.radians(10.0), 'heading error limit at and above error_limit_speed_kt, rad (thesis: 10 deg)', 1e-6, math.pi
    )
    error_limit_depth_high_m: float = par(
        3.048, 'depth error limit at and above error_limit_speed_kt, m (thesis: 10 ft)', 1e-6, 1000.0
    )
    error_limit_heading_low_rad: float = par(
        math.radians(5.0), 'heading error limit below error_limit_speed_kt, rad (thesis: 5 deg)', 1e-6, math.pi
    )
    error_limit_depth_low_m: float = par(
        1.2192, 'depth error limit below error_limit_speed_kt, m (thesis: 4 ft)', 1e-6, 1000.0
    )
    measurement_timeout_s: float = par(
        2.0, 'a measurement older than this puts the controller in safe hold, s', 1e-3, 60.0, runtime=True
    )
    safe_state: str = par(
        'neutral',
        'surfaces in safe hold: neutral (trim) or hold (the last tracking command)',
        choices=('neutral', 'hold'),
        runtime=True,
    )
    estimator_input: str = par(
        'actual',
        "the estimator's lag input: actual (measured deflections, anti-windup) "
        'or commanded (the naive variant, comparison only)',
        choices=('actual', 'commanded'),
    )
    min_depth_m: float = par(0.0, 'shallowest depth that may be ordered, m', 0.0, 3000.0, runtime=True)
    max_depth_m: float = par(
        304.8,
        'deepest depth that may be ordered, m (lowering it below the order in '
        'force rejects that order and holds the present depth)',
        0.0,
        3000.0,
        runtime=True,
    )
    frame_id: str = par(BODY_FRAME, 'frame of the surface commands')
    lockstep_resend_s: float = par(1.0, _RESEND, 0.01, 3600.0, runtime=True)
    duration_s: float = par(0.0, 'lockstep end of the run, simulated s (0: none); no re-sends after it', 0.0, 1e7)
    actual_timeout_s: float = par(
        1.0,
        'realtime: no actual deflection for this long reports the actuator lost (the estimator then '
        'uses its actuator model), s',
        0.01,
        60.0,
        runtime=True,
    )
    actuator_lost_s: float = par(
        -1.0,
        'lockstep: the actuator is lost from this simulated time (the runner sets it): steps on the '
        'measurement alone, reported as actuator lost; -1: present',
        -1.0,
        1e7,
        runtime=True,
    )
    faults: str = par('', 'injected topic faults (SIL scenarios; the runner sets them): YAML list in core units')


@dataclass
class ActuatorConfig(NodeConfig):
    """Lag, rate and travel limits of the surfaces (``actuator_node``)."""

    NODE = 'actuator'
    time_mode: str = par('lockstep', _TIME_MODE, choices=TIME_MODES)
    period_s: float = par(0.1, 'actuator step, s (the controller period)', 1e-3, 10.0)
    lag_rad_s: float = par(DEFAULT_LAG_RAD_S, 'first-order lag of the surfaces, rad/s (the design lag)', 1e-6, 1000.0)
    rate_limit_rad_s: float = par(DEFAULT_RATE_LIMIT_RAD_S, 'surface rate limit, rad/s (12 deg/s)', 1e-6, 100.0)
    travel_rad: list = par(
        [float(v) for v in DEFAULT_TRAVEL_RAD],
        'travel limits (sternplane, fairwater, rudder), rad (40, 20, 40 deg)',
        1e-6,
        math.pi,
    )
    servo: bool = par(False, 'add the Table 4.1 second-order servos in series')
    frame_id: str = par(BODY_FRAME, 'frame of the actual deflections')
    lockstep_resend_s: float = par(1.0, _RESEND, 0.01, 3600.0, runtime=True)
    command_timeout_s: float = par(
        1.0,
        'realtime: no command for this long (10 controller periods) drives the surfaces to the '
        'safe state (/diagnostics ERROR), s',
        0.01,
        60.0,
        runtime=True,
    )
    safe_state: str = par(
        'trim',
        'surfaces once the controller is lost: trim (the trim deflections the controller sent '
        'with its last command), neutral (0 rad) or hold (where they are)',
        choices=SAFE_STATES,
        runtime=True,
    )
    controller_lost_s: float = par(
        -1.0,
        'lockstep: the controller is lost from this simulated time (the runner sets it when the '
        'process exits): every period from it is stepped with the safe state; -1: present',
        -1.0,
        1e7,
        runtime=True,
    )
    duration_s: float = par(0.0, 'lockstep end of the run, simulated s (0: none); no re-sends after it', 0.0, 1e7)
    faults: str = par('', 'injected surface jams (SIL scenarios; the runner sets them): YAML list in core units')


@dataclass
class RecorderConfig(NodeConfig):
    """Every topic of a run into one MCAP bag (``recorder_node``)."""

    NODE = 'recorder'
    bag_path: str = par(
        '',
        'output: a bag directory (metadata.yaml + <name>_0.mcap), or a file if it ends in .mcap; '
        '"": the bag directory <bag_dir>/<run_name>',
    )
    bag_dir: str = par('bags', 'where the bag goes when bag_path is ""')
    run_name: str = par('', 'bag name; "": run_<UTC date-time>')
    topics: list = par(list(TOPICS), 'topics to record (default: every topic of the graph)')
    depth: int = par(10000, 'history of each subscription (reliable keep_last)', 1, 1000000)
    flush_interval_s: float = par(
        0.5, 'at most this much wall time of data is unwritten (what a SIGKILL loses), s', 0.01, 60.0
    )
    min_free_mb: float = par(64.0, 'refuse to configure with less free space on the bag file system, MB', 0.0, 1e12)
    heap_trim_interval_s: float = par(
        10.0,
        'every this much wall time, free native heap pages go back to the system (glibc malloc_trim; '
        'a 10 h recording levels off 1.2 MB lower); 0: never',
        0.0,
        3600.0,
    )
    max_bag_size_mb: float = par(
        0.0, 'stop writing (WARN on /diagnostics) once the bag holds this many MB; 0: no cap', 0.0, 1e7, runtime=True
    )
    scenario: str = par('', 'run metadata: scenario name')
    speed_kt: float = par(0.0, 'run metadata: speed, kt (0: not given)', 0.0, 40.0)
    run_parameters: str = par(
        '',
        'run metadata: the parameters of every node (YAML {node: {name: value}}; the runner sets it '
        'from the running nodes at activation, and /sub/run_info is published and recorded again)',
        runtime=True,
    )
    git_revision: str = par('', 'run metadata: source revision ("": taken from the source tree)')
    foxglove_port: int = par(
        -1,
        'live view: stream every recorded topic over the Foxglove WebSocket protocol on this TCP port '
        '(0: any free port, reported on /diagnostics; -1: off)',
        -1,
        65535,
    )
    foxglove_host: str = par('127.0.0.1', 'live view: interface the Foxglove WebSocket server listens on')


#: Node name -> its config dataclass.
CONFIGS = {c.NODE: c for c in (PlantConfig, ControllerConfig, ActuatorConfig, RecorderConfig)}


def markdown_table(cls) -> str:
    """The parameters of ``cls`` as a Markdown table (name, default, range or values, run time, description)."""
    rows = ['| parameter | default | range / values | set at run time | description |', '|---|---|---|---|---|']
    for name, (default, spec) in cls.specs().items():
        rng = ('' if spec.lo is None else f'[{spec.lo:g}, {spec.hi:g}]') or ', '.join(spec.choices)
        rows.append(f'| `{name}` | `{default!r}` | {rng} | {"yes" if spec.runtime else "no"} | {spec.description} |')
    return '\n'.join(rows)


# --------------------------------------------------------------------------- parameter files
#: Node-name keys of a parameter file that apply to every node (rcl's wildcards).
_WILDCARDS = ('/**', '**')
#: Names a node accepts besides its config fields (rclpy's own, the shell's, QoS overrides).
_SHELL_PARAMETERS = ROS_OWN_PARAMETERS | {'autostart'}


def _flatten(prefix: str, d: dict, out: dict, where: str) -> None:
    for k, v in d.items():
        name = f'{prefix}{k}'
        if isinstance(v, dict):
            _flatten(f'{name}.', v, out, where)
            continue
        if isinstance(v, list):
            kinds = {type(x) for x in v}
            if any(isinstance(x, (list, dict)) for x in v) or len(kinds) > 1:
                from ..errors import ConfigError

                raise ConfigError(f'{where}: parameter {name} must be a list of one scalar type (rcl), got {v!r}')
        out[name] = v


def params_file_entries(path) -> Dict[str, Dict[str, Any]]:
    """``{node key: {parameter: value}}`` of a ROS 2 parameter file (nested names joined by ``.``).

    The node keys are as written (``controller``, ``/controller``, ``/**``, ``/ns/node``).
    ConfigError, one line naming the file: missing, unreadable, not valid YAML, not the
    ``<node>: {ros__parameters: {...}}`` layout, or a list of mixed types (which rcl refuses).
    An empty file has no entries.
    """
    import os

    from sub_sim.config_data import read_yaml

    from ..errors import ConfigError

    where = f'parameter file {os.fspath(path)}'
    doc = read_yaml(path, 'parameter file', ConfigError)
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(f'{where}: expected <node>: {{ros__parameters: {{...}}}}, got a {type(doc).__name__}')
    out: Dict[str, Dict[str, Any]] = {}

    def walk(prefix: str, d: dict) -> None:
        for key, val in d.items():
            name = f'{prefix}/{key}' if prefix else str(key)
            if not isinstance(val, dict):
                raise ConfigError(
                    f'{where}: {name!r} holds {val!r}; parameters go under <node>: {{ros__parameters: {{...}}}}'
                )
            if 'ros__parameters' in val:
                params = val['ros__parameters']
                if params is None:
                    params = {}
                if not isinstance(params, dict):
                    raise ConfigError(f'{where}: {name}.ros__parameters must be a mapping, got {params!r}')
                others = sorted(str(k) for k in val if k != 'ros__parameters')
                if others:
                    raise ConfigError(f'{where}: {name} has {others} beside ros__parameters')
                flat: Dict[str, Any] = {}
                _flatten('', params, flat, f'{where}: {name}')
                out.setdefault(name, {}).update(flat)
            else:
                walk(name, val)

    walk('', doc)
    return out


def node_parameters(entries: Dict[str, Dict[str, Any]], node: str) -> Dict[str, Any]:
    """The parameters of ``entries`` (:func:`params_file_entries`) that apply to node ``node``:
    the wildcard entries first, then the node's own (``node`` or ``/node``)."""
    out: Dict[str, Any] = {}
    for key in _WILDCARDS:
        out.update(entries.get(key, {}))
    for key in (node, f'/{node}'):
        out.update(entries.get(key, {}))
    return out


def check_node_parameters(node: str, params: Dict[str, Any], where: str = '') -> None:
    """ConfigError (one line, ``where`` first) unless every name of ``params`` is a parameter of
    ``node`` (or rclpy's, the shell's, a QoS override) and every value fits its definition."""
    from ..errors import ConfigError

    cls = CONFIGS[node]
    specs = cls.specs()
    pre = f'{where}: ' if where else ''
    unknown = sorted(
        n for n in params if n not in specs and n not in _SHELL_PARAMETERS and not n.startswith('qos_overrides.')
    )
    if unknown:
        raise ConfigError(f'{pre}unknown parameter(s) {unknown} for {node} (known: {", ".join(specs)})')
    for name, value in params.items():
        reason = cls.check(name, value) if name in specs else None
        if name == 'autostart' and not isinstance(value, bool):
            reason = f'autostart must be a bool, got {value!r}'
        if reason:
            raise ConfigError(f'{pre}{node}: {reason}')


def check_params_file(path, node: str) -> Dict[str, Any]:
    """The parameters of ``node`` in the file ``path``, each checked against the node's config
    dataclass: ConfigError (one line, naming the file) for anything :func:`params_file_entries`
    refuses, an unknown parameter or a value of the wrong type or out of range."""
    import os

    params = node_parameters(params_file_entries(path), node)
    check_node_parameters(node, params, f'parameter file {os.fspath(path)}')
    return params


def split_params_files(argv, node: str = ''):
    """``(argv without the unreadable --params-file arguments, [reason, ...])``.

    A node's command line with a parameter file that rcl cannot parse would end in
    ``rclpy.init`` with a traceback; without it the node starts, and its ``configure`` fails
    with these reasons (:func:`params_file_entries`: missing, unreadable, invalid YAML or layout).
    Only the ``--ros-args`` part is looked at.
    """
    argv = list(argv)
    out, errors = [], []
    in_ros = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(argv):
            try:
                params_file_entries(argv[i + 1])
            except ValueError as exc:
                errors.append(str(exc))
                i += 2
                continue
        out.append(a)
        i += 1
    return out, errors
