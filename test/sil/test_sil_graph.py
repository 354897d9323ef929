"""End to end through the ROS 2 node graph: plant, controller, actuator and recorder as separate
processes over DDS (started by :func:`sub_autopilot.sil.runner.run` from the installed
executables), the bag read back with mcap / mcap-ros2-support and the analysis module.

Thesis figures checked (Milliken 1984, 20 kt, nonlinear plant): the simultaneous
10 deg / 30 ft steps settle within the 200 s of Table 3.2 with both errors under 3 % at
300 s and the largest rudder / sternplane within 25 % of 4.5 / 16.2 deg; the 30 deg
ramp turn keeps depth within 15 ft; the 50 ft ramp dive keeps heading within 3 deg.
Lockstep determinism: two runs record identical message data (``/diagnostics`` aside,
it is wall-clock); and the graph reproduces the batch runner's step semantics.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

from mcap.reader import make_reader  # noqa: E402

from sub_autopilot import bagio  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from sub_autopilot import graph  # noqa: E402
from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.analysis.metrics import run_metrics  # noqa: E402
from sub_autopilot.sil import batch, runner  # noqa: E402
from sub_autopilot.sil.scenarios import load_scenario, scenario_from_dict  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]

EXPECTED_TYPES = {t: name for t, name in graph.topic_types().items() if t != graph.TF.name}

# A short scenario for the determinism and batch-equivalence checks: steps at t = 0 and a
# later ramp order (published ahead of its stamp by the runner), on the linear 20 kt plant.
SHORT = {
    'name': 'short_graph_check',
    'duration_s': 60,
    'speed_kt': 20,
    'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
    'orders': [
        {'t_s': 0, 'heading_deg': 10.0},
        {'t_s': 0, 'depth_ft': 120.0},
        {'t_s': 20, 'heading_deg': -5.0, 'rate_deg_s': 0.5},
    ],
}


def _messages(bag):
    """topic -> list of (schema name, raw CDR bytes, decoded message), in log order."""
    out = defaultdict(list)
    for path in bagio.bag_files(bag)[1]:  # every file of the bag directory, in order
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                out[channel.topic].append((schema.name, bytes(message.data), decoded))
    return out


#: Simulated seconds of the graph's `step` runs.
STEP_S = 300
#: The thesis scenarios as flown here: `step` to 300 s of its 500 (both settle by 107 s; at
#: 300 s the end errors are 1.04 % / 0.68 % at most, against 3 %: batch runs of the same cells).
SCENARIOS = {
    'step': dataclasses.replace(load_scenario('step'), duration_s=STEP_S),
    'turn': load_scenario('turn'),
    'dive': load_scenario('dive'),
}


@pytest.fixture(scope='module')
def graph_runs(tmp_path_factory):
    """The three thesis scenarios at 20 kt through the graph with the nonlinear plant (default
    gains and orders), and the step once more in the thesis's own setting (its gains, its orders)."""
    bags = tmp_path_factory.mktemp('sil_bags')
    res = {}
    for name in ('step', 'turn', 'dive'):
        r = runner.run(SCENARIOS[name], speed_kt=20.0, plant='nonlinear', bag_dir=bags, run_name=f'{name}_20kt')
        res[name] = (r, run_metrics(read_bag(r.bag)))
    r = runner.run(
        SCENARIOS['step'],
        speed_kt=20.0,
        plant='nonlinear',
        bag_dir=bags,
        run_name='step_20kt_thesis',
        schedule='thesis',
        order_mode='thesis',
    )
    res['step_thesis'] = (r, run_metrics(read_bag(r.bag)))
    return res


@pytest.mark.timeout(1800)
def test_step_20kt_nonlinear_meets_the_thesis(graph_runs):
    # Default gains (integral action) and shaped orders: Table 3.2 and 3 % with a few degrees of
    # surface; the thesis's setting (its 5/10/20 kt gains, steps, clipped errors) still gives
    # its deflections (section 4.7.4: 4.5 deg rudder, 16.2 deg sternplane).
    for key in ('step', 'step_thesis'):
        r, m = graph_runs[key]
        assert r.returncodes == {'plant': 0, 'controller': 0, 'actuator': 0, 'recorder': 0}, r.returncodes
        assert m['heading_settle_s'] is not None and m['heading_settle_s'] <= 200.0, (key, m['heading_settle_s'])
        assert m['depth_settle_s'] is not None and m['depth_settle_s'] <= 200.0, (key, m['depth_settle_s'])
        assert abs(m['heading_error_pct_end']) < 3.0, (key, m['heading_error_pct_end'])
        assert abs(m['depth_error_pct_end']) < 3.0, (key, m['depth_error_pct_end'])
    _, m = graph_runs['step']
    assert m['max_rudder_deg'] < 5.0 and m['max_sternplane_deg'] < 5.0, m
    _, m = graph_runs['step_thesis']
    assert 0.75 * 4.5 <= m['max_rudder_deg'] <= 1.25 * 4.5, m['max_rudder_deg']
    assert 0.75 * 16.2 <= m['max_sternplane_deg'] <= 1.25 * 16.2, m['max_sternplane_deg']


@pytest.mark.timeout(1800)
def test_turn_keeps_depth_and_dive_keeps_heading(graph_runs):
    _, mt = graph_runs['turn']
    _, md = graph_runs['dive']
    assert mt['max_depth_excursion_ft'] is not None and mt['max_depth_excursion_ft'] <= 15.0, mt
    assert md['max_heading_deviation_deg'] is not None and md['max_heading_deviation_deg'] <= 3.0, md
    # And the ordered changes were made (a run that did nothing would also keep them).
    assert mt['heading_error_pct_end'] is not None and abs(mt['heading_error_pct_end']) < 10.0
    assert md['depth_error_pct_end'] is not None and abs(md['depth_error_pct_end']) < 10.0


@pytest.mark.timeout(1800)
def test_bag_has_every_topic_with_its_schema(graph_runs):
    r, _ = graph_runs['step']
    msgs = _messages(r.bag)
    n_periods = int(round(r.sim_s / 0.1)) + 1
    for topic, type_name in EXPECTED_TYPES.items():
        assert msgs.get(topic), f'{topic} missing from {r.bag} (has {sorted(msgs)})'
        assert {s for s, _, _ in msgs[topic]} == {type_name}, topic
    # One measurement, state and actual deflection per period (plus the actuator's final one).
    assert len(msgs['/sub/measurement']) == n_periods
    assert len(msgs['/sub/state']) == n_periods
    assert len(msgs['/sub/surfaces/command']) == n_periods
    assert len(msgs['/sub/surfaces/actual']) == n_periods + 1
    # Stamps are the lockstep times k * Ts, in SI units, frames of REP-103/REP-156.
    first, last = msgs['/sub/measurement'][0][2], msgs['/sub/measurement'][-1][2]
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (0, 0)
    assert (last.header.stamp.sec, last.header.stamp.nanosec) == (STEP_S, 0)
    assert first.header.frame_id == 'map_ned'
    assert first.depth == pytest.approx(100.0 * 0.3048)
    assert last.depth == pytest.approx(130.0 * 0.3048, abs=0.03 * 30 * 0.3048)
    odom = msgs['/sub/odom'][-1][2]
    assert (odom.header.frame_id, odom.child_frame_id) == ('map_ned', 'base_link_fsd')
    assert odom.pose.pose.position.z == pytest.approx(msgs['/sub/state'][-1][2].depth)
    yaw = 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w)
    assert math.degrees(yaw) == pytest.approx(10.0, abs=0.3)
    # Every node published diagnostics.
    names = {st.name.split(':')[0] for _, _, d in msgs['/diagnostics'] for st in d.status}
    assert {'plant', 'controller', 'actuator', 'recorder'} <= names, names
    statuses = [d for _, _, d in msgs['/sub/controller/status']]
    assert statuses[-1].mode == 'tracking'
    assert statuses[-1].scheduled_speed == pytest.approx(20 * 1852 / 3600, rel=0.05)


def _order_fields(m):
    """An accepted order without its wall-clock identity (the ``accepted`` time, and the DDS
    source timestamp in a topic order's ``source_id``)."""
    return (
        m.header.stamp.sec,
        m.header.stamp.nanosec,
        m.source,
        m.set_heading,
        m.heading,
        m.heading_ramp,
        m.heading_rate,
        m.set_depth,
        m.depth,
        m.depth_ramp,
        m.depth_rate,
    )


def _short_run(tmp_path, name):
    sc = scenario_from_dict(SHORT, origin='test', name=SHORT['name'])
    return runner.run(sc, plant='linear', bag_dir=tmp_path, run_name=name)


@pytest.mark.timeout(900)
def test_two_lockstep_runs_record_identical_data_and_match_the_batch_runner(tmp_path):
    a = _short_run(tmp_path, 'det_a')
    b = _short_run(tmp_path, 'det_b')
    ma, mb = _messages(a.bag), _messages(b.bag)
    assert set(ma) == set(mb)
    for topic in ma:
        if topic == '/diagnostics':  # wall-clock rates and ages: not simulation data
            continue
        if topic == '/sub/orders/accepted':
            # Each accepted order, once: the recorder's keeper re-publishes the history (at least
            # once, as often as discovery makes it), and when and from which DDS sample it was
            # accepted is wall-clock identity.
            da, db = (sorted(set(_order_fields(m) for _, _, m in mm[topic])) for mm in (ma, mb))
        elif topic == '/parameter_events':
            # rclpy serializes the parameter events itself and leaves the CDR alignment padding
            # uninitialised (seen under load: the same fields, one other padding byte): compare the fields.
            da, db = ([repr(m) for _, _, m in mm[topic]] for mm in (ma, mb))
        else:
            da = [d for _, d, _ in ma[topic]]
            db = [d for _, d, _ in mb[topic]]
        assert len(da) == len(db), f'{topic}: {len(da)} vs {len(db)} messages'
        diff = [i for i, (x, y) in enumerate(zip(da, db)) if x != y]
        assert not diff, f'{topic}: {len(diff)} messages differ, first at index {diff[0]}'
    # The graph reproduces the step semantics of sub_autopilot.sil.lockstep (batch runner):
    # same samples, to the rounding of the ft <-> m conversions at the node boundary.
    g = read_bag(a.bag)
    sc = scenario_from_dict(SHORT, origin='test', name=SHORT['name'])
    ref = batch.run(sc, plant='linear')
    n = len(ref.t)
    assert len(g.t) == n
    np.testing.assert_allclose(g.t, ref.t, atol=1e-9)
    np.testing.assert_allclose(g.heading, ref.heading, atol=1e-9)
    np.testing.assert_allclose(g.depth, ref.depth, atol=1e-9)
    np.testing.assert_allclose(g.surfaces, ref.surfaces, atol=1e-9)
    # The later ramp order (published before the run, stamped 20 s) turned the boat back to port.
    i20 = int(round(20.0 / 0.1))
    h = np.degrees(g.heading)
    assert h[i20] > 1.0 and h[-1] < h.max() - 1.0 and np.degrees(g.heading_reference[-1]) < 0.0, (
        h[i20],
        h.max(),
        h[-1],
        np.degrees(g.heading_reference[-1]),
    )
