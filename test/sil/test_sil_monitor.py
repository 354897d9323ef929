"""Sensors that lie, through the real node graph (issue 11 item 3).

The faults are applied by the controller node's fault injector (the core the batch runner
uses); the monitor gates or detects them in the controller's core.  The +1000 ft jump: the
graph run equals the batch run sample for sample and the status names the fault on every
gated sample.  Every shipped sensor-fault scenario (``config/scenarios/``): the graph flies
the batch run's modes, sample for sample, and its status names the fault the monitor reports.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from sub_autopilot import bagio  # noqa: E402
from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.sil import batch, runner  # noqa: E402
from sub_autopilot.sil.scenarios import load_scenario, scenario_from_dict  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]
FT = 0.3048

SCENARIO = {
    'name': 'mon_depth_jump',
    'duration_s': 30,
    'speed_kt': 20,
    'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
    'orders': [{'t_s': 0, 'heading_deg': 10.0}, {'t_s': 0, 'depth_ft': 130.0}],
    'faults': [
        {'t_s': 10, 'kind': 'bias', 'topic': 'measurement', 'field': 'depth', 'value': 1000.0, 'duration_s': 10}
    ],
}


def _t(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _status(bag):
    """``{t: ControllerStatus}`` of every file of the bag directory."""
    status = {}
    for path in bagio.bag_files(bag)[1]:
        with open(path, 'rb') as f:
            for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                if ch.topic == '/sub/controller/status':
                    status[round(_t(m), 6)] = m
    return status


@pytest.mark.timeout(600)
def test_depth_jump_is_gated_in_the_graph_as_in_the_batch_run(tmp_path):
    sc = scenario_from_dict(SCENARIO, origin='test', name=SCENARIO['name'])
    res = runner.run(sc, plant='linear', bag_dir=tmp_path, run_name=sc.name)
    ref = batch.run(sc, plant='linear')
    run = read_bag(res.bag)
    np.testing.assert_allclose(run.depth, ref.depth, atol=1e-9)
    status = _status(res.bag)
    modes = [status[k].mode for k in sorted(status)]
    assert modes == ref.meta['mode']
    for k in sorted(status):
        s = status[k]
        if 10.0 - 1e-6 <= k < 20.0 - 1e-6:  # every jumped sample gated, in safe hold
            assert s.mode == 'safe_hold' and list(s.monitor_faults) == ['depth_jump'], (k, s.mode, s.faults)
        elif k >= 20.0 - 1e-6:
            assert s.mode == 'tracking' and not s.monitor_faults, (k, s.mode)
    # Before the gates the boat went 66 ft off its ordered depth (issue 11); now a few feet.
    assert np.max(run.depth) / FT < 140.0


#: Each shipped sensor-fault scenario and the monitor fault its status must name (docs/safety.md,
#: "Sensors that lie").
SHIPPED = {
    'depth_above_surface': 'depth_range',
    'negative_speed': 'speed',
    'stamps_backwards': 'stamp_backwards',
    'depth_bias_3ft': 'innovation_step',
    'stuck_measurement': 'stuck',
    'frozen_feedback': 'frozen_feedback',
    'envelope_recovery': 'envelope',
    'depth_drift': 'innovation_drift',
}


@pytest.mark.timeout(600)
@pytest.mark.parametrize('name', sorted(SHIPPED))
def test_each_shipped_sensor_fault_scenario_is_flown_in_the_graph_as_in_the_batch_run(tmp_path, name):
    sc = load_scenario(name)
    # Flown until 25 s after its fault begins: every detection lies inside (batch runs: at most
    # 8 s after the fault, the envelope recovery's 19.1 s; docs/safety.md), and the comparison
    # needs no more (a short suite).
    sc = dataclasses.replace(sc, duration_s=min(sc.duration_s, min(f.t for f in sc.faults) + 25.0))
    res = runner.run(sc, plant='linear', bag_dir=tmp_path, run_name=name)
    ref = batch.run(sc, plant='linear')
    run = read_bag(res.bag)
    np.testing.assert_allclose(run.depth, ref.depth, atol=1e-6)
    status = _status(res.bag)
    assert [status[k].mode for k in sorted(status)] == ref.meta['mode']
    named = {f for k in status for f in status[k].monitor_faults}
    assert SHIPPED[name] in named, (name, named)
