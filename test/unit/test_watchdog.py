"""The watchdog core (sub_autopilot.watchdog): when an input is lost and what the surfaces do then."""

from __future__ import annotations

import math

import pytest

from sub_autopilot.watchdog import SAFE_STATES, LossSchedule, Watchdog, safe_command


def test_an_input_is_lost_only_when_older_than_the_timeout():
    w = Watchdog(1.0)
    assert not w.lost(1e9)  # nothing is lost before the watch starts
    w.feed(10.0)
    assert not w.lost(10.0) and not w.lost(11.0)  # exactly the timeout: not yet
    assert w.lost(11.0 + 1e-9)
    assert w.age_s(12.5) == pytest.approx(2.5)
    w.feed(12.5)
    assert not w.lost(13.0)


def test_a_watch_with_a_start_loses_an_input_that_never_came():
    w = Watchdog(0.5, start_s=100.0)
    assert not w.lost(100.5) and w.lost(100.6) and not w.fed


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf])
def test_a_bad_timeout_is_refused_with_its_value(bad):
    with pytest.raises(ValueError, match='timeout'):
        Watchdog(bad)


def test_loss_schedule_decides_by_the_period_alone():
    s = LossSchedule()
    assert s.present and not s.lost_at(0.0) and not s.lost_at(1e6)
    assert s.lose(40.0)
    assert not s.lost_at(39.9) and s.lost_at(40.0) and s.lost_at(40.0 - 1e-12) and s.lost_at(300.0)
    # Noticed again later (e.g. DDS liveliness after the runner's word): the first time stays.
    assert not s.lose(41.3) and s.lost_from_s == 40.0
    # Noticed earlier than recorded: the earlier time counts.
    assert s.lose(39.0) and s.lost_from_s == 39.0


def test_safe_command_trim_neutral_and_hold():
    trim = (0.01, 0.0, -0.002)
    actual = (0.3, 0.1, -0.2)
    assert safe_command('trim', trim, actual) == (trim, 'trim')
    assert safe_command('neutral', trim, actual) == ((0.0, 0.0, 0.0), 'neutral')
    assert safe_command('hold', trim, actual) == (actual, 'hold')
    # The trim not given (NaN from a publisher that does not send it, or no command yet): hold.
    assert safe_command('trim', (math.nan,) * 3, actual) == (actual, 'hold (no trim received)')
    assert safe_command('trim', None, actual) == (actual, 'hold (no trim received)')
    assert set(SAFE_STATES) == {'trim', 'neutral', 'hold'}


def test_safe_command_refuses_an_unknown_state_or_bad_deflections():
    with pytest.raises(ValueError, match='safe_state must be one of'):
        safe_command('banana', None, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='present deflections'):
        safe_command('hold', None, (0.0, math.nan, 0.0))
