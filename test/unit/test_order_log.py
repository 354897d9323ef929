"""The accepted-order log (sub_autopilot.order_log): resuming the orders in force, the log rate
limit with an injected clock, and the re-check of waiting orders against a new envelope."""

from __future__ import annotations

import math

import pytest

from sub_autopilot.order_log import AcceptedRecord, LogLimiter, ResumeBook
from sub_autopilot.orders import DepthOrder, Envelope, HeadingOrder, ReferenceGenerator, recheck_orders

H, D, A = '/sub/orders/heading', '/sub/orders/depth', '/sub/order'


def rec(kind, value, t, ns, source=H, sid=None):
    return AcceptedRecord(kind, value, False, 0.0, t, ns, source, sid or f'{source}-{ns}')


# ------------------------------------------------------------------------------- ResumeBook


def test_a_restarted_controller_resumes_the_action_not_the_older_topic_order_whatever_the_arrival_order():
    topic = rec('heading', 0.1, 10.0, 1000, H, '0@1000')
    goal = rec('heading', 0.5, 50.0, 5000, A, 'goal-1')
    for first, second in ((topic, goal), (goal, topic)):
        book = ResumeBook(100, (H, D))
        submitted = book.offer(first, 100.0) + book.offer(second, 100.0)
        # The order in force at the end is the goal (the largest (t, accepted) due).
        assert submitted[-1] == goal
        assert book.in_force('heading', 100.0) == goal
        assert book.known(topic.identity) and book.known(goal.identity)


def test_a_topic_order_accepted_again_after_a_restart_is_demoted_to_its_first_acceptance():
    # The restarted controller got the old latched topic order before the history and accepted
    # it anew; the history then shows it was accepted first at t = 10, before the goal.
    book = ResumeBook(100, (H, D))
    again = rec('heading', 0.1, 100.0, 9000, H, '0@1000')
    book.accepted(again)
    assert book.offer(rec('heading', 0.1, 10.0, 1000, H, '0@1000'), 100.0) == []
    goal = rec('heading', 0.5, 50.0, 5000, A, 'goal-1')
    assert book.offer(goal, 100.0) == [goal]


def test_an_older_order_arriving_late_is_not_applied_and_a_copy_changes_nothing():
    book = ResumeBook(100)
    new = rec('depth', 40.0, 50.0, 5000, D)
    book.accepted(new)
    assert book.offer(rec('depth', 30.0, 10.0, 1000, D), 100.0) == []
    assert book.offer(new, 100.0) == []  # our own copy
    assert book.in_force('depth', 100.0) == new


def test_a_future_order_is_submitted_once_and_applies_itself_at_its_time():
    book = ResumeBook(100)
    now = rec('depth', 30.0, 10.0, 1000, D)
    future = rec('depth', 60.0, 200.0, 2000, D)
    book.accepted(now)
    assert book.offer(future, 100.0) == [future]
    assert book.offer(future, 100.0) == []
    # At 250 s the future order is due and in force: the generator applied it; nothing to submit.
    assert book.offer(rec('depth', 30.0, 10.0, 1000, D), 250.0) == []
    assert book.in_force('depth', 250.0) == future


def test_resolve_at_the_first_step_gives_each_axis_its_order_in_force_and_the_waiting_ones():
    book = ResumeBook(100)
    h = rec('heading', 0.3, 5.0, 100, A, 'g')
    d_old, d_new = rec('depth', 30.0, 1.0, 50, D), rec('depth', 40.0, 20.0, 300, D)
    d_future = rec('depth', 50.0, 500.0, 400, D)
    for r in (d_future, d_new, h, d_old):
        book.note(r)
    out = book.resolve(100.0)
    assert set(out) == {h, d_new, d_future}
    assert book.resolve(100.0) == []


@pytest.mark.parametrize('n_heading', [1, 99, 100, 1000])
def test_the_latched_window_always_holds_the_orders_in_force_however_many_orders_of_one_axis_follow(n_heading):
    # A latched writer of depth 1 would lose the depth order as soon as a heading order follows;
    # with the refresh, the last `depth` messages always hold the depth order in force.
    depth = 100
    book = ResumeBook(depth, (H, D))
    window = []

    def publish(*recs):
        window.append(recs)
        del window[:-depth]
        book.published(*recs)
        for r in book.refresh(1e9):
            window.append((r,))
            del window[:-depth]
            book.published(r)

    d = rec('depth', 40.0, 0.0, 1, D)
    book.accepted(d)
    publish(d)
    for i in range(n_heading):
        h = rec('heading', 0.001 * i, float(i + 1), 10 + i, H)
        book.accepted(h)
        publish(h)
    kept = {r.identity for recs in window for r in recs}
    assert d.identity in kept and book.in_force('heading', 1e9).identity in kept


def test_a_depth_one_window_would_lose_the_other_axis():
    # Why the depth: the same alternation through a keep_last 1 history keeps one order only.
    window = [rec('depth', 40.0, 0.0, 1, D)]
    window = [rec('heading', 0.2, 1.0, 2, H)]  # the next message replaces it
    assert not any(r.kind == 'depth' for r in window)
    assert ResumeBook(2).depth == 2
    with pytest.raises(ValueError):
        ResumeBook(1)


# ------------------------------------------------------------------------------- LogLimiter


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_a_flood_gives_one_line_per_second_per_kind_with_its_count():
    clk = FakeClock()
    lim = LogLimiter(1.0, clk)
    lines = []
    for i in range(1000):  # 100 Hz for 10 s, two kinds interleaved
        clk.t = i * 0.01
        kind = 'rejected heading orders' if i % 2 else 'rejected depth orders'
        lines += lim.event(kind, kind, f'order {i} rejected')
    clk.t = 10.0
    lines += lim.flush(force=True)  # the end: what is held back
    assert 18 <= len(lines) <= 22, lines  # 2 kinds x 10 s, one line per second each
    summaries = [x for x in lines if 'more rejected heading orders in the last' in x]
    assert summaries and all('; the last: order' in x for x in summaries)
    counted = sum(int(x.split(' more ')[0]) for x in lines if ' more ' in x)
    assert counted + sum(1 for x in lines if ' more ' not in x) == 1000  # every event accounted for


def test_a_single_event_is_logged_at_once_and_a_quiet_kind_logs_nothing_more():
    clk = FakeClock()
    lim = LogLimiter(1.0, clk)
    assert lim.event('a', 'accepted heading orders', 'one') == ['one']
    clk.t = 0.5
    assert lim.event('b', 'accepted depth orders', 'other kind') == ['other kind']
    assert lim.event('a', 'accepted heading orders', 'two') == [] and lim.held('a') == 1
    clk.t = 1.2
    assert lim.flush() == ['1 more accepted heading orders in the last 1.2 s; the last: two']
    clk.t = 5.0
    assert lim.flush() == []
    assert lim.event('a', 'accepted heading orders', 'three') == ['three']
    with pytest.raises(ValueError):
        LogLimiter(0.0)
    with pytest.raises(ValueError):
        LogLimiter(math.nan)


# ------------------------------------------------------------------------------- envelope


def test_lowering_max_depth_rejects_the_waiting_orders_now_outside_with_their_reason():
    env = Envelope(max_depth_ft=1000.0)
    g = ReferenceGenerator(0.0, 100.0, t=0.0, envelope=env)
    assert g.submit(DepthOrder(depth_ft=600.0, t=100.0), 0.0).accepted
    assert g.submit(DepthOrder(depth_ft=200.0, t=150.0), 0.0).accepted
    assert g.submit(HeadingOrder(heading_rad=0.5, t=120.0), 0.0).accepted
    assert g.pending == 3
    dropped = g.set_envelope(Envelope(max_depth_ft=300.0))
    assert [r.order.depth_ft for r in dropped] == [600.0]
    assert not dropped[0].accepted and 'outside the operating envelope' in dropped[0].reason
    assert 't = 100.0 s' in dropped[0].reason
    assert g.pending == 2
    g.advance(200.0)
    assert g.depth() == 200.0  # the 600 ft order never took effect
    with pytest.raises(ValueError):
        g.set_envelope('deep')


def test_recheck_orders_keeps_the_valid_ones_in_order():
    orders = [DepthOrder(depth_ft=50.0), DepthOrder(depth_ft=900.0), HeadingOrder(heading_rad=1.0)]
    kept, rejected = recheck_orders(orders, Envelope(max_depth_ft=100.0))
    assert kept == [orders[0], orders[2]] and [r.order for r in rejected] == [orders[1]]
