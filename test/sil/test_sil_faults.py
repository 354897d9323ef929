"""Fault injection through the real node graph (separate processes over DDS): node kills and
restarts, invalid orders, the recorder killed mid-run.  Each test runs a shipped scenario of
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

from mcap.reader import make_reader  # noqa: E402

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


@pytest.mark.timeout(900)
def test_controller_killed_and_restarted_mid_turn_picks_up_the_order(tmp_path):
    r = runner.run('controller_restart', plant='linear', bag_dir=tmp_path, run_name='ctl_restart')
    assert any(e.startswith('kill controller') for e in r.events), r.events
    assert any(e.startswith('restart controller') for e in r.events), r.events
    act = _decoded(r.bag, '/sub/surfaces/actual')
    status = _decoded(r.bag, '/sub/controller/status')
    cmd = _decoded(r.bag, '/sub/surfaces/command')
    # The physical surfaces never jump: at most the rate limit per period, whatever happened.
    for a, b in zip(act, act[1:]):
        dt = _t(b) - _t(a)
        if dt <= 0:
            continue
        for f in ('sternplane', 'fairwater', 'rudder'):
            assert abs(getattr(b, f) - getattr(a, f)) <= RATE_LIMIT * dt + 1e-9, (f, _t(a))
    # A gap in the controller's output while it was dead ...
    ts = np.array([_t(c) for c in cmd])
    gaps = np.diff(ts)
    k = int(np.argmax(gaps))
    t_dead, t_back = ts[k], ts[k + 1]
    # (The runner kills at the first /clock >= 40 s it sees: in lockstep, simulated time runs
    # tens of times faster than wall time, so the kill lands later: a few seconds on an idle
    # machine, up to about a minute of simulated time on a loaded one (a 1 s stall of the
    # runner is 50 s simulated).  Still mid-run, with 150 s left to finish the turn.)
    assert 40.0 - 0.2 <= t_dead <= 150.0 and gaps[k] >= 2.0 - 1e-6, (t_dead, gaps[k])
    # ... after which the new controller's first command equals the present deflection
    # (bumpless re-initialization from the measured surfaces): no jump is commanded.
    first = cmd[k + 1]
    a_now = next(a for a in act if abs(_t(a) - t_back) < 1e-6)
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


@pytest.mark.timeout(900)
def test_invalid_orders_are_rejected_and_the_previous_ones_stay(tmp_path):
    r = runner.run('nan_order', plant='linear', bag_dir=tmp_path, run_name='nan_order')
    status = _decoded(r.bag, '/sub/controller/status')
    # Each rejection stays in the status until the next accepted order: count the changes.
    texts = [next((f for f in s.faults if 'rejected' in f), '') for s in status]
    rejected = [b for a, b in zip([''] + texts, texts) if b and b != a]
    assert len(rejected) == 5, rejected
    assert not any(' ft' in f or ' deg' in f for f in rejected), rejected  # SI on an SI interface
    assert all(s.mode == 'tracking' for s in status[1:])
    last = status[-1]
    assert last.heading_reference == pytest.approx(math.radians(10.0))
    assert last.depth_reference == pytest.approx(130.0 * 0.3048)
    run = read_bag(r.bag)
    assert math.degrees(run.heading[-1]) == pytest.approx(10.0, abs=0.5)
    assert run.depth[-1] / 0.3048 == pytest.approx(130.0, abs=1.5)


@pytest.mark.timeout(900)
def test_recorder_killed_leaves_a_readable_bag(tmp_path):
    r = runner.run('recorder_kill', plant='linear', bag_dir=tmp_path, run_name='rec_kill')
    assert r.returncodes['recorder'] not in (0, None)
    assert r.returncodes['plant'] == 0 and r.returncodes['controller'] == 0
    run = read_bag(r.bag)
    assert run.meta.get('truncated') is True
    # The runner kills when it sees /clock reach 100 s; under load that lands later (its
    # reaction time times the real-time factor), so the reference is the kill it reports.
    kill = next(e for e in r.events if e.startswith('kill recorder at t='))
    t_kill = float(kill.split('t=')[1].rstrip('s'))
    assert t_kill >= 100.0 - 1e-6, kill
    # Readable up to the kill, minus what the recorder had not flushed: at most one second of
    # wall time (flush_interval_s is 0.5 s), i.e. x_real_time * 1 s simulated.
    lost_bound = 1.0 * r.x_real_time + 1.0
    assert run.t[-1] >= t_kill - lost_bound, (run.t[-1], t_kill, r.x_real_time)
    assert run.t[-1] <= t_kill + lost_bound, (run.t[-1], t_kill)  # the runner lags the plant a little


def test_runner_refuses_faults_the_graph_cannot_inject():
    # Topic faults and jams are injected now (test_sil_fault_injection.py); killing the plant,
    # which owns simulated time, is not.
    sc = load_scenario('nan_measurement')
    sc = dataclasses.replace(sc, faults=sc.faults + (Fault(t=10.0, kind='kill', node='plant'),))
    with pytest.raises(ScenarioError, match='cannot inject'):
        runner.run(sc, plant='linear')
