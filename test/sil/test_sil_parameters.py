"""The run's parameters come from the running nodes, and a change made during the run is replayed.

One short lockstep run through the real graph (:func:`sub_autopilot.sil.runner.run`): the runner
asks every node for its parameters through its parameter services at activation and the recorder
writes them into the bag directory's run description; at t = 2 s the controller's ``safe_state``
is set to ``hold`` through its real ``set_parameters`` service, and at t = 5 s its ``max_depth_m``
is lowered below the depth order in force (130 ft), which the controller replaces by a hold of
the present depth; a measurement drop from 20 s then puts the controller in safe hold, where the
``safe_state`` setting decides the commands.  The replay of the bag applies the changes recorded
on ``/parameter_events`` at their times and reproduces the run; without them it does not.
"""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.analysis.replay import parameter_changes, replay_run  # noqa: E402
from sub_autopilot.sil import runner  # noqa: E402
from sub_autopilot.sil.scenarios import scenario_from_dict  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]

SCENARIO = {
    'name': 'param_change',
    'duration_s': 40,
    'speed_kt': 20,
    'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
    'orders': [{'t_s': 0, 'heading_deg': 10.0}, {'t_s': 0, 'depth_ft': 130.0}],
    'faults': [{'t_s': 20, 'kind': 'drop', 'topic': 'measurement', 'duration_s': 20}],
}


#: The lowered envelope: 120 ft, shallower than the 130 ft order in force.
MAX_M = 120 * 0.3048


@pytest.fixture(scope='module')
def changed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('param_change')
    res = runner.run(
        scenario_from_dict(SCENARIO),
        bag_dir=out,
        run_name='param_change',
        parameter_changes=[(2.0, 'controller', 'safe_state', 'hold'), (5.0, 'controller', 'max_depth_m', MAX_M)],
    )
    return res, read_bag(res.bag)


@pytest.mark.timeout(600)
def test_the_bag_is_a_directory_with_the_parameters_the_nodes_reported(changed_run):
    res, run = changed_run
    assert res.bag.is_dir() and (res.bag / 'metadata.yaml').is_file() and (res.bag / 'param_change_0.mcap').is_file()
    # What the nodes reported through their parameter services at activation (before the change).
    assert res.parameters['controller']['safe_state'] == 'neutral'
    assert res.parameters['controller']['use_sim_time'] is True  # rclpy's own, not in any YAML file
    recorded = run.meta['parameters']
    for node in ('controller', 'actuator', 'plant'):
        assert recorded[node] == res.parameters[node], node
    assert recorded['runner']['scenario'] == 'param_change'


@pytest.mark.timeout(600)
def test_a_change_during_the_run_is_recorded_and_replayed_at_its_time(changed_run):
    res, run = changed_run
    changes = parameter_changes(res.bag)
    assert [(n, v) for _, n, v in changes] == [('safe_state', 'hold'), ('max_depth_m', MAX_M)]
    t_change, t_env = changes[0][0], changes[1][0]
    assert t_change >= 2.0 - 1e-9 and t_env >= 5.0 - 1e-9
    # The order in force went outside the envelope: the controller holds the present depth,
    # an order it accepted (so the bag has it), and never goes below 120 ft.
    holds = [o for o in run.orders if o.kind == 'depth' and o.t >= t_env - 1e-9]
    assert len(holds) == 1 and holds[0].value < MAX_M, run.orders
    assert max(run.depth) < MAX_M
    assert run.meta['status_modes_s'].get('safe_hold', 0.0) > 5.0, run.meta['status_modes_s']
    res_replay = replay_run(run)
    assert res_replay.max_diff_deg <= 1e-6, (res_replay.max_diff_deg, res_replay.t_max_diff_s, res_replay.warnings)
    assert res_replay.parameters['changes'] == [
        {'t_s': t_change, 'name': 'safe_state', 'value': 'hold'},
        {'t_s': t_env, 'name': 'max_depth_m', 'value': MAX_M},
    ]
    assert not [w for w in res_replay.warnings if 'does not reproduce that change' in w], res_replay.warnings
    if t_change < 20.0:  # the change came before the safe hold (it always does unless the box stalls)
        ignored = replay_run(run, changes=[])
        assert ignored.max_diff_deg > 0.1 and ignored.t_max_diff_s > 20.0, (ignored.max_diff_deg, ignored.t_max_diff_s)
