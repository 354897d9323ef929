"""The fault core shared by the batch runner and the graph's nodes (sub_autopilot.sil.faults)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sub_autopilot.actuator import ActuatorModel
from sub_autopilot.autopilot import Measurement
from sub_autopilot.sil.faults import FaultInjector, faults_from_yaml, faults_to_yaml
from sub_autopilot.sil.scenarios import scenario_from_dict

FAULTS = [
    {'t_s': 1, 'kind': 'drop', 'topic': 'measurement', 'duration_s': 1},
    {'t_s': 2, 'kind': 'bias', 'topic': 'measurement', 'field': 'heading', 'value': 2.0},
    {'t_s': 3, 'kind': 'nan', 'topic': 'surfaces/command', 'field': 'rudder'},
    {'t_s': 4, 'kind': 'jam', 'surface': 'sternplane', 'angle_deg': 10.0, 'duration_s': 1},
    {'t_s': 5, 'kind': 'kill', 'node': 'controller', 'restart_after_s': 1},
    {'t_s': 6, 'kind': 'order', 'order': {'heading_deg': float('nan')}},
]


def _faults():
    return scenario_from_dict({'name': 'f', 'duration_s': 10, 'speed_kt': 20, 'faults': FAULTS}).faults


def test_yaml_round_trip_keeps_topic_faults_and_jams_only():
    faults = _faults()
    back = faults_from_yaml(faults_to_yaml(faults))
    assert back == [f for f in faults if f.kind not in ('kill', 'order')]
    assert faults_from_yaml('') == [] and faults_from_yaml('  ') == []
    with pytest.raises(ValueError, match='kind'):
        faults_from_yaml('[{t: 1, kind: kill}]')
    with pytest.raises(ValueError, match='list'):
        faults_from_yaml('{t: 1}')


def test_views_follow_the_batch_semantics():
    inj = FaultInjector(_faults(), 0.1, initial_actual=np.zeros(3), initial_command=np.zeros(3))
    y0 = Measurement(t=0.9, heading_rad=0.1, depth_ft=100.0, speed_kt=20.0)
    y1 = Measurement(t=1.0, heading_rad=0.2, depth_ft=101.0, speed_kt=20.0)
    assert inj.controller_view(0.9, y0, np.zeros(3))[0] is y0
    assert inj.controller_view(1.0, y1, np.zeros(3))[0] is y0  # dropped: the last one, old stamp
    y2 = Measurement(t=2.0, heading_rad=0.3, depth_ft=102.0, speed_kt=20.0)
    seen = inj.controller_view(2.0, y2, np.zeros(3))[0]  # bias +2 deg, one period
    assert seen.heading_rad == pytest.approx(0.3 + math.radians(2.0)) and seen.t == 2.0
    assert inj.controller_view(2.1, y2, np.zeros(3))[0] is y2
    u = np.array([0.1, 0.0, 0.2])
    got = inj.command_view(3.0, u)
    assert got[0] == 0.1 and math.isnan(got[2])
    assert inj.command_view(3.1, u) is u


def test_jams_apply_release_and_persist_into_a_new_actuator():
    inj = FaultInjector(_faults(), 0.1)
    act = ActuatorModel()
    assert inj.apply_jams(3.9, act) == [] and act.jams[0] is None
    assert inj.apply_jams(4.0, act) and act.jams[0] == pytest.approx(math.radians(10.0))
    fresh = ActuatorModel()  # a restarted actuator
    inj.apply_jams(4.5, fresh)
    assert fresh.jams[0] == pytest.approx(math.radians(10.0))
    inj.apply_jams(5.0, fresh)
    assert fresh.jams[0] is None
