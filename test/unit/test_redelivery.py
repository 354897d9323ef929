"""When a stalled lockstep node sends its last message again (sub_autopilot.nodes.lockstep.Redelivery).

Wall time is a fake clock here, so nothing races: the stall lengths are exact.
"""

from types import SimpleNamespace

import pytest

from sub_autopilot.nodes import lockstep


class _Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


class _Node:
    """The graph query the redelivery makes: the subscriptions of a topic, by endpoint GID."""

    def __init__(self):
        self.gids = {b'a', b'b'}

    def get_subscriptions_info_by_topic(self, topic):
        return [SimpleNamespace(endpoint_gid=g) for g in sorted(self.gids)]


class _Publisher:
    def __init__(self, matched):
        self.matched = matched

    def get_subscription_count(self):
        return self.matched


@pytest.fixture
def rig(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(lockstep.time, 'monotonic', clock)
    node, pub = _Node(), _Publisher(2)
    r = lockstep.Redelivery(node, ('/sub/measurement',), stall_s=1.0, check_every_s=0.2, publisher=pub)
    r.sent()
    return SimpleNamespace(clock=clock, node=node, pub=pub, r=r, t_send=clock.t)


def _due_times(rig, until_s, step_s=0.1):
    """Wall offsets from the last regular send at which ``due()`` said yes, polling every ``step_s``
    until ``until_s`` after that send."""
    t0, out = rig.t_send, []
    while rig.clock.t - t0 < until_s - 1e-9:
        rig.clock.t = round(rig.clock.t + step_s, 6)
        if rig.r.due():
            out.append(round(rig.clock.t - t0, 6))
    return out


def _at(*offsets_s):
    """Expected offsets: each copy comes within one graph-query interval (0.2 s) after its due time."""
    return [pytest.approx(t + 0.1, abs=0.15) for t in offsets_s]


def test_a_slow_peer_gets_no_copy_before_five_stall_intervals(rig):
    assert _due_times(rig, 4.9) == []
    assert rig.r.count == 0 and rig.r.blind == 0


def test_a_new_subscriber_gets_the_message_after_one_stall_interval(rig):
    rig.clock.t += 0.5
    rig.node.gids.add(b'restarted')
    assert _due_times(rig, 2.0) == _at(1.0)
    assert rig.r.count == 1 and rig.r.blind == 0


def test_a_reader_matched_after_the_send_gets_the_message(rig):
    rig.pub.matched = 3  # matched at the DDS level, its endpoint already known
    assert _due_times(rig, 2.0) == _at(1.0)
    assert rig.r.blind == 0


def test_a_lost_sample_is_sent_again_with_a_doubling_back_off(rig):
    """Every reader matched, nothing new: the copy comes after 5 s, then 10 s and 20 s after it."""
    t = _due_times(rig, 36.0)
    assert len(t) == 3
    gaps = [t[0], t[1] - t[0], t[2] - t[1]]
    assert gaps == [pytest.approx(g + 0.1, abs=0.15) for g in (5.0, 10.0, 20.0)]
    assert rig.r.blind == 3 and rig.r.count == 3


def test_a_regular_send_resets_the_back_off(rig):
    assert len(_due_times(rig, 16.0)) == 2
    rig.r.sent()
    rig.t_send = rig.clock.t
    assert _due_times(rig, 6.0) == _at(5.0)


def test_the_blind_interval_follows_the_stall_parameter(rig):
    rig.r.stall_s = 0.2  # lockstep_resend_s set at run time
    assert _due_times(rig, 1.5) == _at(1.0)
