"""Fault injection through the real node graph (separate processes over DDS): node kills and
restarts, the recorder killed mid-run (invalid orders: test_sil_verdicts.py, on its run).  Each test runs a shipped scenario of
config/scenarios with :func:`sub_autopilot.sil.runner.run` and checks the safe behaviour in
the bag it recorded.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

from mcap.exceptions import McapError  # noqa: E402
from mcap.reader import NonSeekingReader, make_reader  # noqa: E402

from sub_autopilot import bagio  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.sil import runner  # noqa: E402
from sub_autopilot.sil.scenarios import Fault, ScenarioError, load_scenario  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]
RATE_LIMIT = math.radians(12.0)


def _decoded(bag, topic):
    out = []
    for path in bagio.bag_files(bag)[1]:  # every file of the bag directory, in order
        with open(path, 'rb') as f:
            for _, channel, _, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=[topic]
            ):
                out.append(d)
    return out


def _t(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _stamps(msgs):
    return [round(_t(m), 6) for m in msgs]


def _diag_values(bag, node):
    out = []
    for d in _decoded(bag, '/diagnostics'):
        for st in d.status:
            if st.name.startswith(node):
                out.append((st.level, st.message, {kv.key: kv.value for kv in st.values}))
    return out


@pytest.mark.timeout(900)
def test_controller_killed_and_restarted_mid_turn_picks_up_the_order(tmp_path):
    r = runner.run('controller_restart', plant='linear', bag_dir=tmp_path, run_name='ctl_restart')
    # Lockstep: the plant held the clock at both breakpoints: the kill and the restart land exactly.
    assert 'kill controller at t=40.00s' in r.events and 'restart controller at t=42.00s' in r.events, r.events
    # The recorder held every command sent before the kill when it landed (no wait ran out).
    assert not [e for e in r.events if e.startswith('warning')], r.events
    act = _decoded(r.bag, '/sub/surfaces/actual')
    status = _decoded(r.bag, '/sub/controller/status')
    cmd = _decoded(r.bag, '/sub/surfaces/command')
    # Every period of the actual deflections (the actuator stepped the safe state meanwhile) ...
    assert sorted(set(_stamps(act))) == [round(k * 0.1, 6) for k in range(3002)]  # to t_n+1
    # The physical surfaces never jump: at most the rate limit per period, whatever happened.
    for a, b in zip(act, act[1:]):
        dt = _t(b) - _t(a)
        if dt <= 0:
            continue
        for f in ('sternplane', 'fairwater', 'rudder'):
            assert abs(getattr(b, f) - getattr(a, f)) <= RATE_LIMIT * dt + 1e-9, (f, _t(a))
    # ... and the controller's output has exactly the gap [40, 42) s: no wall-clock timeout advanced it.
    ts = sorted(set(_stamps(cmd)))
    assert ts == [round(k * 0.1, 6) for k in range(3001) if not 400 <= k < 420], [t for t in ts if 39.0 < t < 43.0]
    t_back = 42.0
    # While it was dead, the surfaces went towards the trim it sent with its commands (0 rad on the
    # linear plant's deviation model): the rudder's deflection shrinks from 40 s to 42 s.
    a40 = next(a for a in act if abs(_t(a) - 40.0) < 1e-6)
    a42 = next(a for a in act if abs(_t(a) - 42.0) < 1e-6)
    assert abs(a42.rudder) < abs(a40.rudder), (a40.rudder, a42.rudder)
    assert all(math.isfinite(c.safe_rudder) for c in cmd), 'the controller sends its trim with every command'
    # After it, the new controller's first command equals the present deflection
    # (bumpless re-initialization from the measured surfaces): no jump is commanded.
    first = next(c for c in cmd if abs(_t(c) - t_back) < 1e-6)
    a_now = a42
    bound = math.radians(0.5)
    assert abs(first.rudder - a_now.rudder) <= bound and abs(first.sternplane - a_now.sternplane) <= bound, (
        first,
        a_now,
    )
    # It received the current (transient-local) orders again and finished the 30 deg turn.
    after = [s for s in status if _t(s) >= t_back and s.mode == 'tracking']
    assert after, 'the restarted controller never tracked'
    run = read_bag(r.bag)
    assert math.degrees(run.heading[-1]) == pytest.approx(30.0, abs=3.0)
    assert after[-1].heading_reference == pytest.approx(math.radians(30.0), abs=1e-9)


@pytest.fixture(scope='module')
def controller_kill_runs(tmp_path_factory):
    """The controller killed for good, run twice (lockstep; 60 s simulated each)."""
    tmp = tmp_path_factory.mktemp('ctl_kill')
    return [runner.run('controller_kill', plant='linear', bag_dir=tmp, run_name=f'ctl_kill_{i}') for i in (1, 2)]


@pytest.mark.timeout(900)
def test_controller_killed_for_good_the_run_completes_with_the_safe_state(controller_kill_runs):
    r = controller_kill_runs[0]
    assert r.returncodes['plant'] == 0 and r.returncodes['actuator'] == 0 and r.returncodes['recorder'] == 0
    assert 'kill controller at t=20.00s' in r.events, r.events
    cmd = _decoded(r.bag, '/sub/surfaces/command')
    act = _decoded(r.bag, '/sub/surfaces/actual')
    assert sorted(set(_stamps(cmd))) == [round(k * 0.1, 6) for k in range(200)]  # nothing from 20 s
    assert sorted(set(_stamps(act))) == [round(k * 0.1, 6) for k in range(602)]  # the run completed
    trim = (cmd[-1].safe_sternplane, cmd[-1].safe_fairwater, cmd[-1].safe_rudder)
    # From 20 s the actuator commands the trim of the last command: the surfaces go there at the
    # rate limit and stay (within 0.01 deg after 40 s of lag at 0.1 rad/s... the lag is slow: check
    # the distance shrinks monotonically and never overshoots).
    after = [a for a in act if _t(a) >= 20.0 - 1e-6]
    dist = [max(abs(a.sternplane - trim[0]), abs(a.fairwater - trim[1]), abs(a.rudder - trim[2])) for a in after]
    assert dist[-1] < dist[0] and all(b <= a + 1e-12 for a, b in zip(dist, dist[1:])), dist[:5]
    for a, b in zip(after, after[1:]):
        for f in ('sternplane', 'fairwater', 'rudder'):
            assert abs(getattr(b, f) - getattr(a, f)) <= RATE_LIMIT * 0.1 + 1e-9
    # Reported on /diagnostics as ERROR, naming the safe state.
    diag = _diag_values(r.bag, 'actuator')
    errors = [m for level, m, _ in diag if level in (2, b'\x02')]
    assert errors and 'controller lost from t = 20 s' in errors[-1] and 'trim' in errors[-1], diag[-2:]


@pytest.mark.timeout(900)
def test_the_same_kill_scenario_twice_gives_identical_vehicle_states(controller_kill_runs):
    a, b = (_decoded(r.bag, '/sub/state') for r in controller_kill_runs)
    assert len(a) == len(b) == 601
    fields = ('u', 'v', 'w', 'p', 'q', 'r', 'roll', 'pitch', 'heading_unwrapped', 'depth', 'north', 'east')
    for x, y in zip(a, b):
        assert _t(x) == _t(y)
        assert [getattr(x, f) for f in fields] == [getattr(y, f) for f in fields], _t(x)
        assert (x.surfaces.sternplane, x.surfaces.rudder) == (y.surfaces.sternplane, y.surfaces.rudder)


@pytest.mark.timeout(900)
def test_actuator_killed_for_good_the_plant_keeps_the_deflections_and_the_actuator_is_reported_lost(tmp_path):
    r = runner.run('actuator_kill', plant='linear', bag_dir=tmp_path, run_name='act_kill')
    assert r.returncodes['plant'] == 0 and r.returncodes['controller'] == 0, r.returncodes
    assert 'kill actuator at t=20.00s' in r.events, r.events
    assert not [e for e in r.events if e.startswith('warning')], r.events  # its output was recorded first
    assert len(_decoded(r.bag, '/sub/surfaces/actual')) == 201  # t = 0 .. 20 s: every one it sent
    state = _decoded(r.bag, '/sub/state')
    status = _decoded(r.bag, '/sub/controller/status')
    assert len(state) == 601 and len(status) == 601  # the run completed
    held = [(s.surfaces.sternplane, s.surfaces.fairwater, s.surfaces.rudder) for s in state if _t(s) >= 20.0 - 1e-6]
    assert len(set(held)) == 1, held[:3]  # the last deflections stay
    lost = [s for s in status if _t(s) >= 20.0 - 1e-6]
    assert all(any('actuator lost from t = 20 s' in f for f in s.faults) for s in lost), lost[0].faults
    assert not any('not following' in f for s in status for f in s.faults)  # not a "jam"
    assert not any('actuator lost' in f for s in status if _t(s) < 20.0 - 1e-6 for f in s.faults)


#: What a SIGKILL of the recorder may lose: flush_interval_s (config/params/recorder.yaml) plus one
#: period of its flush timer (0.25 s, nodes/recorder.py), of wall time before the kill.
FLUSH_INTERVAL_S = 0.5
FLUSH_TIMER_S = 0.25


@pytest.mark.timeout(900)
def test_recorder_killed_loses_at_most_its_flush_interval(tmp_path):
    """The recorder's promise, end to end, against its own bound (wall time, as flush_interval_s is).

    The kill lands at t = 100 s while the plant holds the clock, so the graph sent every message
    of the periods before 100 s, and nothing after, before the kill.  Their send times are in
    the bag (publish_time: the writer's source timestamp, system clock) and the runner records
    the system clock of the SIGKILL: every message sent more than the bound before the kill
    must be in the bag, and everything the bag holds must be readable.
    """
    r = runner.run('recorder_kill', plant='linear', bag_dir=tmp_path, run_name='rec_kill')
    assert r.returncodes['recorder'] not in (0, None)
    assert r.returncodes['plant'] == 0 and r.returncodes['controller'] == 0 and r.returncodes['actuator'] == 0
    assert 'kill recorder at t=100.00s' in r.events, r.events
    kill_ns = r.kill_wall_ns['recorder']
    # The runner rewrote the unclosed bag complete and kept the killed recorder's files as they were.
    unclosed = r.log_dir / 'unclosed' / r.bag.name
    assert any('left' in e and 'unclosed' in e for e in r.events), r.events
    assert bagio.bag_is_complete(r.bag) and not bagio.bag_is_complete(unclosed)
    run = read_bag(unclosed)
    assert run.meta.get('truncated') is True
    repaired = read_bag(r.bag)
    assert not repaired.meta.get('truncated')
    np.testing.assert_array_equal(repaired.t, run.t)
    np.testing.assert_array_equal(repaired.depth, run.depth)
    bound_ns = int((FLUSH_INTERVAL_S + FLUSH_TIMER_S) * 1e9)
    lost = {}
    sent = {}
    for path in bagio.bag_files(unclosed)[1]:  # every file the killed recorder left, in order
        with open(path, 'rb') as f:
            # The non-seeking reader reads a killed recorder's file up to its last whole chunk (bagio).
            reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
            try:
                for _, channel, message, d in reader.iter_decoded_messages(log_time_order=False):
                    if channel.topic in ('/sub/measurement', '/sub/state'):
                        ns = d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec
                        sent.setdefault(channel.topic, {})[ns] = message.publish_time
            except McapError:
                pass  # the cut end of the file
    for topic, by_stamp in sent.items():
        # The messages the graph published before the kill: every period before 100 s.
        stamps = sorted(by_stamp)
        want = [k * 100_000_000 for k in range(1000)]
        missing = [k for k in want if k not in by_stamp]
        have = [k for k in stamps if k < 1000 * 100_000_000]
        if missing:
            # Send times grow with the period: a missing message was sent no earlier than the last
            # one recorded before it.
            first = missing[0]
            before = [by_stamp[k] for k in have if k < first]
            t_sent = max(before) if before else 0
            assert kill_ns - t_sent <= bound_ns, (
                f'{topic}: period {first * 1e-9:g} s missing, sent {(kill_ns - t_sent) / 1e9:.3f} s before the '
                f'kill > bound {bound_ns / 1e9:g} s'
            )
            assert all(k >= first for k in missing)  # only a tail is lost, never a hole
        lost[topic] = (len(missing), (kill_ns - by_stamp[have[-1]]) / 1e9 if have else None)
    print(f'recorder SIGKILL at t = 100 s: lost (messages, wall s from the last recorded to the kill) {lost}')
    assert set(sent) == {'/sub/measurement', '/sub/state'}


def test_runner_refuses_faults_the_graph_cannot_inject():
    # Topic faults and jams are injected now (test_sil_fault_injection.py); killing the plant,
    # which owns simulated time, is not.
    sc = load_scenario('nan_measurement')
    sc = dataclasses.replace(sc, faults=sc.faults + (Fault(t=10.0, kind='kill', node='plant'),))
    with pytest.raises(ScenarioError, match='cannot inject'):
        runner.run(sc, plant='linear')
