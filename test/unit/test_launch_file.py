"""launch/sil.launch.py, run against recording stand-ins of launch / launch_ros (not installable here).

The stand-ins record what the file builds: the declared arguments with their defaults, the
LifecycleNodes, and the event-handler chain that brings them up (each configured once the
previous one is active, activated once configured, the plant last).
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


class _Rec:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_modules(monkeypatch, share):
    made = {}

    def mod(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, m)
        made[name] = m
        return m

    classes = {
        n: type(n, (_Rec,), {})
        for n in (
            'LaunchDescription',
            'DeclareLaunchArgument',
            'EmitEvent',
            'OpaqueFunction',
            'RegisterEventHandler',
            'LaunchConfiguration',
            'LifecycleNode',
            'OnStateTransition',
            'ChangeState',
            'LogInfo',
            'Shutdown',
        )
    }
    mod('launch', LaunchDescription=classes['LaunchDescription'])
    mod(
        'launch.actions',
        **{
            k: classes[k]
            for k in (
                'DeclareLaunchArgument',
                'EmitEvent',
                'LogInfo',
                'OpaqueFunction',
                'RegisterEventHandler',
                'Shutdown',
            )
        },
    )
    mod('launch.events', matches_action=lambda action: ('matches', action))
    mod('launch.substitutions', LaunchConfiguration=classes['LaunchConfiguration'])
    mod('launch_ros')
    mod('launch_ros.actions', LifecycleNode=classes['LifecycleNode'])
    mod('launch_ros.event_handlers', OnStateTransition=classes['OnStateTransition'])
    mod('launch_ros.events')
    mod('launch_ros.events.lifecycle', ChangeState=classes['ChangeState'])
    mod('ament_index_python')
    mod('ament_index_python.packages', get_package_share_directory=lambda pkg: str(share))
    mod('lifecycle_msgs')
    mod('lifecycle_msgs.msg', Transition=types.SimpleNamespace(TRANSITION_CONFIGURE=1, TRANSITION_ACTIVATE=3))
    return classes


def _load(monkeypatch, tmp_path):
    # The package share directory: the shipped parameter files, as colcon installs them.
    if not (tmp_path / 'config' / 'params').is_dir():
        shutil.copytree(REPO / 'config' / 'params', tmp_path / 'config' / 'params')
    classes = _stub_modules(monkeypatch, tmp_path)
    spec = importlib.util.spec_from_file_location('sil_launch_under_test', REPO / 'launch' / 'sil.launch.py')
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m, classes


def _build(monkeypatch, tmp_path, **args):
    m, classes = _load(monkeypatch, tmp_path)
    ld = m.generate_launch_description()
    declared = {
        a.args[0]: a.kwargs['default_value'] for a in ld.args[0] if isinstance(a, classes['DeclareLaunchArgument'])
    }
    values = dict(declared, **args)
    classes['LaunchConfiguration'].perform = lambda self, context: values[self.args[0]]
    opaque = [a for a in ld.args[0] if isinstance(a, classes['OpaqueFunction'])][0]
    return declared, opaque.kwargs['function'](None), classes


def test_the_default_is_real_time_with_lockstep_and_duration_as_arguments(monkeypatch, tmp_path):
    declared, actions, classes = _build(monkeypatch, tmp_path)
    assert declared['time_mode'] == 'realtime'
    assert {'duration_s', 'max_bag_size_mb', 'record', 'plant', 'speed_kt'} <= set(declared)
    nodes = [a for a in actions if isinstance(a, classes['LifecycleNode'])]
    params = {n.kwargs['name']: n.kwargs['parameters'][1] for n in nodes}
    assert params['plant']['time_mode'] == 'realtime' and params['plant']['use_sim_time'] is False
    assert float(params['recorder']['max_bag_size_mb']) > 0  # a bounded bag by default
    _, actions, classes = _build(monkeypatch, tmp_path, time_mode='lockstep', duration_s='300.0')
    params = {n.kwargs['name']: n.kwargs['parameters'][1] for n in actions if isinstance(n, classes['LifecycleNode'])}
    assert all(p['duration_s'] == 300.0 for k, p in params.items() if k != 'recorder')
    assert params['controller']['use_sim_time'] is True


@pytest.mark.parametrize('record', ['true', 'false'])
def test_managed_nodes_are_brought_up_one_after_the_other_plant_last(monkeypatch, tmp_path, record):
    _, actions, classes = _build(monkeypatch, tmp_path, record=record)
    nodes = [a for a in actions if isinstance(a, classes['LifecycleNode'])]
    names = [n.kwargs['name'] for n in nodes]
    assert names == (['recorder'] if record == 'true' else []) + ['actuator', 'controller', 'plant']
    assert [n.kwargs['executable'] for n in nodes] == [f'{x}_node' for x in names]
    by_id = {id(n): n.kwargs['name'] for n in nodes}

    def target(emit):
        return by_id[id(emit.kwargs['event'].kwargs['lifecycle_node_matcher'][1])]

    def transition(emit):
        return emit.kwargs['event'].kwargs['transition_id']

    chain = {}
    for h in (a for a in actions if isinstance(a, classes['RegisterEventHandler'])):
        ev = h.args[0].kwargs
        if ev['goal_state'] == 'unconfigured':  # configure failed: test_a_failed_configure_...
            continue
        (emit,) = ev['entities']
        chain[(by_id[id(ev['target_lifecycle_node'])], ev['goal_state'])] = (target(emit), transition(emit))
    first = [a for a in actions if isinstance(a, classes['EmitEvent'])]
    assert [(target(e), transition(e)) for e in first] == [(names[0], 1)]  # configure the first at once
    for a, b in zip(names, names[1:]):
        assert chain[(a, 'inactive')] == (a, 3)  # configured -> activate
        assert chain[(a, 'active')] == (b, 1)  # active -> configure the next
    assert chain[('plant', 'inactive')] == ('plant', 3) and ('plant', 'active') not in chain


def test_a_failed_configure_logs_one_line_and_shuts_the_graph_down(monkeypatch, tmp_path):
    _, actions, classes = _build(monkeypatch, tmp_path)
    nodes = [a for a in actions if isinstance(a, classes['LifecycleNode'])]
    failed = {}
    for h in (a for a in actions if isinstance(a, classes['RegisterEventHandler'])):
        ev = h.args[0].kwargs
        if (ev['start_state'], ev['goal_state']) == ('configuring', 'unconfigured'):
            failed[id(ev['target_lifecycle_node'])] = ev['entities']
    assert set(failed) == {id(n) for n in nodes}
    for n in nodes:
        log, stop = failed[id(n)]
        assert isinstance(log, classes['LogInfo']) and n.kwargs['name'] in log.kwargs['msg']
        assert isinstance(stop, classes['Shutdown']) and 'configure' in stop.kwargs['reason']


@pytest.mark.parametrize(
    'text, words',
    [
        ('controller:\n  ros__parameters:\n    measurment_timeout_s: 2.0\n', 'measurment_timeout_s'),
        ('controller:\n  ros__parameters:\n    measurement_timeout_s: fast\n', 'measurement_timeout_s'),
        ('controller: [unclosed\n', 'not valid YAML'),
        (None, 'no such file'),
    ],
)
def test_a_bad_parameter_file_stops_the_launch_with_one_line_and_exit_2(monkeypatch, tmp_path, capsys, text, words):
    m, classes = _load(monkeypatch, tmp_path)
    bad = tmp_path / 'config' / 'params' / 'controller.yaml'
    if text is None:
        bad.unlink()
    else:
        bad.write_text(text)
    ld = m.generate_launch_description()
    declared = {
        a.args[0]: a.kwargs['default_value'] for a in ld.args[0] if isinstance(a, classes['DeclareLaunchArgument'])
    }
    classes['LaunchConfiguration'].perform = lambda self, context: declared[self.args[0]]
    opaque = [a for a in ld.args[0] if isinstance(a, classes['OpaqueFunction'])][0]
    with pytest.raises(SystemExit) as exc:
        opaque.kwargs['function'](None)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('sil.launch.py: ') and words in err[0], err
