"""Topic faults, surface jams and the shaft-speed profile through the real node graph.

Each scenario is played by :func:`sub_autopilot.sil.runner.run` (plant, controller, actuator
and recorder as separate processes over DDS, lockstep); the faults reach the nodes as their
``faults`` parameter and are applied by the same core as the batch runner
(:mod:`sub_autopilot.sil.faults`).  Every test checks the safe behaviour of docs/safety.md in
the recorded bag, that the bag is complete (one message per period on every lockstep topic,
stamps ``k * Ts``, nothing lost or duplicated), and that the graph run equals the batch run
of the same scenario sample for sample.

Four short runs (60-90 s simulated, about 25 s of wall time each) are shared by the tests.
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

from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.sil import batch, runner  # noqa: E402
from sub_autopilot.sil.scenarios import ScenarioError, load_scenario, scenario_from_dict  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]
TS = 0.1
RATE_LIMIT = math.radians(12.0)
FT = 0.3048
ORDERS = [{'t_s': 0, 'heading_deg': 10.0}, {'t_s': 0, 'depth_ft': 130.0}]

SCENARIOS = {
    # Measurement faults, one after the other during the 10 deg / 30 ft step response.
    'measurement': {
        'name': 'fi_measurement',
        'duration_s': 90,
        'speed_kt': 20,
        'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
        'orders': ORDERS,
        'faults': [
            {'t_s': 15, 'kind': 'drop', 'topic': 'measurement', 'duration_s': 6},
            {'t_s': 30, 'kind': 'freeze', 'topic': 'measurement', 'duration_s': 6},
            {'t_s': 45, 'kind': 'nan', 'topic': 'measurement', 'field': 'depth', 'duration_s': 3},
            {'t_s': 55, 'kind': 'stuck', 'topic': 'measurement', 'duration_s': 5},
            {'t_s': 65, 'kind': 'bias', 'topic': 'measurement', 'field': 'depth', 'value': -5.0, 'duration_s': 25},
        ],
    },
    # Command and actual-deflection faults.
    'surfaces': {
        'name': 'fi_surfaces',
        'duration_s': 60,
        'speed_kt': 20,
        'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
        'orders': ORDERS,
        'faults': [
            {'t_s': 10, 'kind': 'nan', 'topic': 'surfaces/command', 'field': 'all', 'duration_s': 3},
            {'t_s': 20, 'kind': 'nan', 'topic': 'surfaces/actual', 'field': 'all', 'duration_s': 5},
            {'t_s': 30, 'kind': 'drop', 'topic': 'surfaces/command', 'duration_s': 2},
            {'t_s': 40, 'kind': 'freeze', 'topic': 'surfaces/actual', 'duration_s': 3},
        ],
    },
    # The casualty of thesis section 2.3.4: sternplane jammed at 10 deg dive, 20 kt, in a turn.
    'jam': {
        'name': 'fi_jam',
        'duration_s': 60,
        'speed_kt': 20,
        'initial': {'heading_deg': 0.0, 'depth_ft': 300.0},
        'orders': [{'t_s': 0, 'heading_deg': 10.0}, {'t_s': 0, 'depth_ft': 300.0}],
        'faults': [{'t_s': 20, 'kind': 'jam', 'surface': 'sternplane', 'angle_deg': 10.0}],
    },
    # Shaft-speed command ramp during a held order (nonlinear plant: the speed is a state).
    'speed': {
        'name': 'fi_speed_ramp',
        'duration_s': 60,
        'speed_kt': 10,
        'initial': {'heading_deg': 0.0, 'depth_ft': 100.0},
        'orders': [{'t_s': 0, 'heading_deg': 0.0}, {'t_s': 0, 'depth_ft': 100.0}],
        'speed_profile': [{'t_s': 0, 'speed_kt': 10}, {'t_s': 5, 'speed_kt': 10}, {'t_s': 45, 'speed_kt': 16}],
    },
}
PLANT = {'measurement': 'linear', 'surfaces': 'linear', 'jam': 'linear', 'speed': 'nonlinear'}


def _sc(key):
    d = SCENARIOS[key]
    return scenario_from_dict(d, origin='test', name=d['name'])


def _t(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _decoded(bag):
    """topic -> [(raw CDR bytes, decoded message)] in log order."""
    out = defaultdict(list)
    for path in bagio.bag_files(bag)[1]:  # every file of the bag directory, in order
        with open(path, 'rb') as f:
            for _, channel, message, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                out[channel.topic].append((bytes(message.data), d))
    return out


class _Graph:
    def __init__(self, key, tmp):
        self.sc = _sc(key)
        self.result = runner.run(self.sc, plant=PLANT[key], bag_dir=tmp, run_name=self.sc.name)
        self.raw = _decoded(self.result.bag)
        # Decoded messages without the stall re-sends (same bytes as the message before).
        self.msgs = {t: [d for i, (b, d) in enumerate(v) if i == 0 or b != v[i - 1][0]] for t, v in self.raw.items()}
        self.run = read_bag(self.result.bag)
        self.ref = batch.run(self.sc, plant=PLANT[key])

    def at(self, topic, t):
        """The message of ``topic`` stamped ``t``."""
        hits = [m for m in self.msgs[topic] if abs(_t(m) - t) < 1e-6]
        assert len(hits) == 1, (topic, t, len(hits))
        return hits[0]

    def modes(self):
        return [(round(_t(s), 6), s.mode) for s in self.msgs['/sub/controller/status']]


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('fault_bags')
    cache = {}

    def get(key):
        if key not in cache:
            cache[key] = _Graph(key, tmp)
        return cache[key]

    return get


def _stamp_ns(m):
    s = m.clock if hasattr(m, 'clock') else m.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def _assert_bag_complete(g):
    """Every period k * Ts on every lockstep topic, in order, none lost.

    The only extra messages allowed are the nodes' stall re-sends (``lockstep_resend_s``: the
    previous message again, same stamp, byte-identical content), which a loaded machine can
    trigger at start-up; they are counted in ``g.resends``.
    """
    n = int(round(g.sc.duration_s / TS)) + 1
    assert g.result.returncodes == {'plant': 0, 'controller': 0, 'actuator': 0, 'recorder': 0}, g.result.returncodes
    want = {
        '/sub/measurement': n,
        '/sub/state': n,
        '/sub/surfaces/command': n,
        '/sub/controller/status': n,
        '/sub/surfaces/actual': n + 1,
        '/clock': n,
    }
    period_ns = int(round(TS * 1e9))
    g.resends = {}
    for topic, count in want.items():
        msgs = g.raw[topic]
        stamps = [_stamp_ns(d) for _, d in msgs]
        assert sorted(set(stamps)) == [k * period_ns for k in range(count)], (topic, len(set(stamps)), count)
        assert stamps == sorted(stamps), f'{topic}: stamps out of order'
        dups = [i for i in range(1, len(msgs)) if stamps[i] == stamps[i - 1]]
        for i in dups:
            assert msgs[i][0] == msgs[i - 1][0], f'{topic}: two different messages stamped {stamps[i]} ns'
        g.resends[topic] = len(dups)
    assert g.run.meta.get('truncated') is not True


def _assert_matches_batch(g):
    """The graph run is the batch run of the same scenario (same fault core, same step semantics)."""
    r, ref = g.run, g.ref
    assert len(r.t) == len(ref.t)
    np.testing.assert_allclose(r.t, ref.t, atol=1e-9)
    np.testing.assert_allclose(r.heading, ref.heading, atol=1e-9)
    np.testing.assert_allclose(r.depth, ref.depth, atol=1e-9)
    np.testing.assert_allclose(r.surfaces, ref.surfaces, atol=1e-9)
    cmd = np.array([[m.sternplane, m.fairwater, m.rudder] for m in g.msgs['/sub/surfaces/command']])
    np.testing.assert_allclose(cmd, ref.commands, atol=1e-9)  # NaN where the batch run has NaN
    assert [m for _, m in g.modes()] == ref.meta['mode']


def _assert_surfaces_never_jump(g, jam=None):
    """Finite deflections within the rate limit (``jam``: (surface, t) of an injected jam, the one jump)."""
    act = g.msgs['/sub/surfaces/actual']
    for a, b in zip(act, act[1:]):
        for f in ('sternplane', 'fairwater', 'rudder'):
            assert math.isfinite(getattr(b, f)), (f, _t(b))
            if jam is not None and f == jam[0] and abs(_t(a) - jam[1]) < 1e-6:
                continue
            assert abs(getattr(b, f) - getattr(a, f)) <= RATE_LIMIT * TS + 1e-9, (f, _t(a))


def _modes_between(g, t0, t1):
    return {m for t, m in g.modes() if t0 - 1e-6 <= t <= t1 + 1e-6}


@pytest.mark.timeout(600)
def test_measurement_faults_safe_hold_at_trim_and_bumpless_resume(graph):
    g = graph('measurement')
    _assert_bag_complete(g)
    _assert_matches_batch(g)
    _assert_surfaces_never_jump(g)
    # Dropped 15-21 s: the controller keeps the last sample until it is 2 s old, then safe_hold ...
    assert _modes_between(g, 0.0, 16.8) == {'tracking'}
    assert _modes_between(g, 16.9, 20.9) == {'safe_hold'}
    stale = g.at('/sub/controller/status', 18.0)
    assert any('stale' in f for f in stale.faults), stale.faults
    # ... with the surfaces commanded to trim (zero deviation on the linear plant) and going there.
    for t in np.arange(17.0, 20.95, 0.1):
        c = g.at('/sub/surfaces/command', round(t, 1))
        assert (c.sternplane, c.fairwater, c.rudder) == (0.0, 0.0, 0.0), (t, c)
    a_end = g.at('/sub/surfaces/actual', 21.0)
    a_start = g.at('/sub/surfaces/actual', 16.9)
    assert abs(a_end.sternplane) < abs(a_start.sternplane) and abs(a_end.rudder) < abs(a_start.rudder)
    # Fresh data at 21 s: tracking again, the first command equals the present deflection (bumpless).
    assert _modes_between(g, 21.0, 29.9) == {'tracking'}
    first, now = g.at('/sub/surfaces/command', 21.0), g.at('/sub/surfaces/actual', 21.0)
    assert abs(first.sternplane - now.sternplane) <= 1e-6 and abs(first.rudder - now.rudder) <= 1e-6, (first, now)
    # Frozen (old stamp republished) 30-36 s: stale after 2 s, as a drop.
    assert _modes_between(g, 30.0, 31.9) == {'tracking'}
    assert _modes_between(g, 32.0, 35.9) == {'safe_hold'}
    # NaN depth 45-48 s: safe_hold at once, tracking again at 48 s.
    assert _modes_between(g, 44.9, 44.9) == {'tracking'}
    assert _modes_between(g, 45.0, 47.9) == {'safe_hold'}
    assert any('depth' in f.lower() for f in g.at('/sub/controller/status', 45.0).faults)
    assert _modes_between(g, 48.0, 56.2) == {'tracking'}
    # Stuck values with fresh stamps 55-60 s while the references still move (the step response):
    # found by the monitor after 1.3 s (bit-identical values, references moving), safe hold until
    # the values move again.
    assert _modes_between(g, 56.3, 59.9) == {'safe_hold'}
    assert list(g.at('/sub/controller/status', 57.0).monitor_faults) == ['stuck']
    # Bias -5 ft from 65 s: it begins inside the step test's settling time after the estimator's
    # re-initialization at 60 s (docs/safety.md), so it is not seen: tracking, no fault, and the
    # boat follows the biased depth (-5 ft reading: it goes 5 ft deeper than ordered).  The
    # same step on a settled estimator is found in 0.7 s (test/unit/test_monitor.py).
    assert _modes_between(g, 60.0, 90.0) == {'tracking'}
    assert all(not s.faults for s in g.msgs['/sub/controller/status'] if 60.0 <= _t(s) <= 90.0)
    unbiased = batch.run(dataclasses.replace(g.sc, faults=g.sc.faults[:4]), plant='linear')
    assert (g.run.depth[-1] - unbiased.depth[-1]) / FT > 4.0  # 4.2 ft of the 5 ft after 25 s


@pytest.mark.timeout(600)
def test_nan_command_never_reaches_the_surfaces_and_actual_faults_use_the_model(graph):
    g = graph('surfaces')
    _assert_bag_complete(g)
    _assert_matches_batch(g)
    _assert_surfaces_never_jump(g)
    cmds = g.msgs['/sub/surfaces/command']
    nan_t = [_t(c) for c in cmds if not all(math.isfinite(v) for v in (c.sternplane, c.fairwater, c.rudder))]
    # The NaN command went out on the topic for 3 s (30 periods) ...
    assert len(nan_t) == 30 and min(nan_t) == pytest.approx(10.0) and max(nan_t) == pytest.approx(12.9)
    # ... and never reached /sub/surfaces/actual: every deflection finite, held exactly meanwhile.
    held = g.at('/sub/surfaces/actual', 10.0)
    for t in np.arange(10.1, 13.05, 0.1):
        a = g.at('/sub/surfaces/actual', round(t, 1))
        assert (a.sternplane, a.fairwater, a.rudder) == (held.sternplane, held.fairwater, held.rudder), t
    # The actuator counted and reported the 90 rejected components.
    diag = [
        kv
        for d in g.msgs['/diagnostics']
        for st in d.status
        if st.name.startswith('actuator')
        for kv in st.values
        if kv.key == 'rejected_commands'
    ]
    assert diag and int(diag[-1].value) == 90, [kv.value for kv in diag[-3:]]
    # NaN actual feedback 20-25 s: reported, tracking goes on with the actuator model.
    st = g.at('/sub/controller/status', 22.0)
    assert st.mode == 'tracking' and any('actual deflections' in f for f in st.faults), st.faults
    assert not g.at('/sub/controller/status', 25.0).faults
    # Dropped command 30-32 s: the actuator keeps the last command it had.
    c29, c30 = g.at('/sub/surfaces/command', 29.9), g.at('/sub/surfaces/command', 31.9)
    assert (c30.sternplane, c30.rudder) == (c29.sternplane, c29.rudder)
    assert _modes_between(g, 0.0, 60.0) == {'tracking'}
    # And the step response still completed.
    assert math.degrees(g.run.heading[-1]) == pytest.approx(10.0, abs=1.0)


@pytest.mark.timeout(600)
def test_jammed_sternplane_stays_at_the_jam_angle_and_is_reported(graph):
    g = graph('jam')
    _assert_bag_complete(g)
    _assert_matches_batch(g)
    _assert_surfaces_never_jump(g, jam=('sternplane', 20.0))  # the jam itself is the casualty's jump
    act = g.msgs['/sub/surfaces/actual']
    before = [a.sternplane for a in act if _t(a) <= 20.0]
    after = [a.sternplane for a in act if _t(a) >= 20.1]
    assert max(abs(v) for v in before) < math.radians(1.0)
    assert after and all(v == pytest.approx(math.radians(10.0), abs=1e-12) for v in after)
    # Reported by the controller within about 2 s, and by the actuator's diagnostics.
    reported = [
        _t(s) for s in g.msgs['/sub/controller/status'] if any('sternplane not following' in f for f in s.faults)
    ]
    assert reported and 20.0 < reported[0] <= 22.5, reported[:3]
    jammed = [
        kv.value
        for d in g.msgs['/diagnostics']
        for st in d.status
        if st.name.startswith('actuator')
        for kv in st.values
        if kv.key == 'jammed'
    ]
    assert jammed and 'True' in jammed[-1], jammed[-1:]
    # Heading control carries on with the rudder; depth is lost (the jam dives the boat).
    assert math.degrees(g.run.heading[-1]) == pytest.approx(10.0, abs=1.0)
    assert g.run.depth[-1] / FT > 300.0 + 100.0


@pytest.mark.timeout(600)
def test_speed_profile_is_applied_by_the_plant_node_as_by_the_batch_runner(graph):
    g = graph('speed')
    _assert_bag_complete(g)
    _assert_matches_batch(g)
    spd_kt = g.run.speed * 3600.0 / 1852.0
    assert spd_kt[0] == pytest.approx(10.0, abs=0.05)
    assert spd_kt[-1] > 12.0 and np.all(np.diff(spd_kt[60:]) > 0)  # accelerating towards 16 kt
    sched = g.at('/sub/controller/status', 60.0).scheduled_speed * 3600.0 / 1852.0
    assert sched == pytest.approx(spd_kt[-1], abs=0.1)
    # The held order stays held through the acceleration.
    assert np.max(np.abs(g.run.depth / FT - 100.0)) < 3.0
    assert np.max(np.abs(np.degrees(g.run.heading))) < 1.0


def test_runner_records_the_full_effective_parameters(graph):
    g = graph('jam')
    params = g.run.meta['parameters']
    ctl = params['controller']
    # Shipped config/params/controller.yaml values that the runner does not override ...
    for key in (
        'measurement_timeout_s',
        'safe_state',
        'estimator_input',
        'error_limit_speed_kt',
        'error_limit_heading_high_rad',
        'error_limit_depth_low_m',
    ):
        assert key in ctl, (key, sorted(ctl))
    # ... and the overrides on top, faults included.
    assert ctl['schedule'] == 'thesis' and ctl['order_mode'] == 'shaped'
    assert params['runner']['schedule'] == 'thesis' and params['runner']['order_mode'] == 'shaped'
    assert 'jam' not in ctl['faults'] and 'jam' in params['actuator']['faults']
    assert 'lag_rad_s' in params['actuator'] and 'substeps' in params['plant']


@pytest.mark.timeout(600)
@pytest.mark.parametrize('key', ['measurement', 'surfaces'])
def test_replay_from_the_bag_alone_reproduces_a_fault_run(graph, key):
    """The bag's metadata (full controller parameters, its faults included) rebuilds the run."""
    from sub_autopilot.analysis.replay import replay_run

    g = graph(key)
    res = replay_run(g.run)
    assert res.max_diff_deg <= 1e-6, (res.max_diff_deg, res.t_max_diff_s, res.warnings)
    assert 'faults' in res.parameters


def test_runner_still_refuses_a_fault_the_graph_cannot_inject():
    with pytest.raises(ScenarioError, match='cannot inject'):
        runner.run(
            scenario_from_dict(
                {'name': 'x', 'duration_s': 10, 'speed_kt': 20, 'faults': [{'t_s': 1, 'kind': 'kill', 'node': 'plant'}]}
            ),
            plant='linear',
        )
    with pytest.raises(ScenarioError, match='nonlinear'):
        runner.run(load_scenario('speed_ramp'), plant='linear')
