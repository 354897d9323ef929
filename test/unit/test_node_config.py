"""The node config dataclasses (sub_autopilot/nodes/config.py): one definition per parameter."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from sub_autopilot.errors import ConfigError
from sub_autopilot.nodes.config import CONFIGS, ControllerConfig, PlantConfig, markdown_table

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('node', sorted(CONFIGS))
def test_the_shipped_parameter_file_holds_valid_values_of_known_parameters(node):
    data = yaml.safe_load((REPO / 'config' / 'params' / f'{node}.yaml').read_text())[node]['ros__parameters']
    cls = CONFIGS[node]
    for name, value in data.items():
        if name == 'use_sim_time':
            continue
        assert cls.check(name, value) is None, (name, value, cls.check(name, value))


def test_checks_name_type_range_and_choices_with_a_reason():
    assert 'unknown parameter' in ControllerConfig.check('max_dept_m', 1.0)
    assert 'must be a double' in ControllerConfig.check('max_depth_m', 'deep')
    assert '[0, 3000]' in ControllerConfig.check('max_depth_m', -5.0)
    assert 'finite' in ControllerConfig.check('max_depth_m', float('nan'))
    assert "'neutral', 'hold'" in ControllerConfig.check('safe_state', 'banana')
    assert ControllerConfig.check('max_depth_m', 100) is None  # an integer for a double
    assert 'must be a integer' in PlantConfig.check('substeps', 1.5)
    with pytest.raises(ConfigError, match='plant: speed_kt must be in'):
        PlantConfig.overrides(speed_kt=40.0)


def test_structural_parameters_are_read_only_and_run_time_ones_are_few():
    runtime = {n: sorted(k for k, (_, s) in cls.specs().items() if s.runtime) for n, cls in CONFIGS.items()}
    assert runtime == {
        'plant': ['actuator_lost_s', 'lockstep_resend_s', 'release_through_s'],
        'controller': [
            'actual_timeout_s',
            'actuator_lost_s',
            'lockstep_resend_s',
            'max_depth_m',
            'measurement_timeout_s',
            'min_depth_m',
            'safe_state',
        ],
        'actuator': ['command_timeout_s', 'controller_lost_s', 'lockstep_resend_s', 'safe_state'],
        'recorder': ['max_bag_size_mb', 'run_parameters'],
    }


def test_every_parameter_has_a_description_and_the_docs_table_lists_it():
    for cls in CONFIGS.values():
        table = markdown_table(cls)
        for name, (_, spec) in cls.specs().items():
            assert spec.description and f'`{name}`' in table
