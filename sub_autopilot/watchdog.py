"""Watchdogs of the graph's nodes: when an input counts as lost, and where the surfaces go then.

Plain Python (no ROS import, no clock of its own): the nodes pass the times in, so the same
decision serves wall time (realtime mode) and simulated time (lockstep mode), and the tests
drive it with numbers.

* :class:`Watchdog` -- the age of the last input against a timeout.  Realtime: the actuator
  watches the controller's commands (``command_timeout_s``), the controller the actual
  deflections (``actual_timeout_s``).
* :class:`LossSchedule` -- lockstep: a node is lost *from a simulated time* (told by the
  runner, which sees the process exit, or by DDS liveliness), so the decision for period
  ``k`` depends on ``k`` alone, never on when the loss was noticed.
* :func:`safe_command` -- the actuator's command once it has lost the controller
  (:data:`SAFE_STATES`): ``trim`` (the trim deflections the controller sent with its last
  command; the present deflections if it never sent any), ``neutral`` (0 rad) or ``hold``
  (the present deflections).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

__all__ = ['SAFE_STATES', 'Watchdog', 'LossSchedule', 'safe_command', 'EPS_S']

#: The safe states of the actuator (parameter ``safe_state``).
SAFE_STATES = ('trim', 'neutral', 'hold')
#: Tolerance on times compared with period multiples, s.
EPS_S = 1e-9


class Watchdog:
    """Is an input lost?  Lost when its last arrival is more than ``timeout_s`` old.

    Parameters
    ----------
    timeout_s : float
        > 0 and finite (ValueError otherwise).
    start_s : float or None
        Time the watch starts (e.g. activation): an input that never arrives is lost
        ``timeout_s`` after it.  None: nothing is lost before the first input.
    """

    def __init__(self, timeout_s: float, start_s: Optional[float] = None):
        self.timeout_s = self.check_timeout(timeout_s)
        self.last_s = None if start_s is None else float(start_s)
        self.fed = False

    @staticmethod
    def check_timeout(timeout_s) -> float:
        t = float(timeout_s)
        if not (math.isfinite(t) and t > 0.0):
            raise ValueError(f'a watchdog timeout must be finite and > 0 s, got {timeout_s!r}')
        return t

    def feed(self, now_s: float) -> None:
        """An input arrived at ``now_s``."""
        self.last_s = float(now_s)
        self.fed = True

    def age_s(self, now_s: float) -> float:
        """Time since the last input (or the start), s; inf if neither."""
        return math.inf if self.last_s is None else float(now_s) - self.last_s

    def lost(self, now_s: float) -> bool:
        """True when the input is older than the timeout (never before the start or first input)."""
        return self.last_s is not None and self.age_s(now_s) > self.timeout_s


@dataclass
class LossSchedule:
    """Lockstep: which periods a lost peer no longer serves.

    ``lost_from_s`` < 0: the peer is present; else it is lost for every period stamped at or
    after ``lost_from_s`` (the runner gives the simulated time of the kill; a node noticing
    the loss itself gives the period it is waiting for).
    """

    lost_from_s: float = -1.0

    @property
    def present(self) -> bool:
        return self.lost_from_s < 0.0

    def lost_at(self, t_s: float) -> bool:
        """True when the period stamped ``t_s`` is served without the peer."""
        return self.lost_from_s >= 0.0 and float(t_s) >= self.lost_from_s - EPS_S

    def lose(self, t_s: float) -> bool:
        """Mark the peer lost from ``t_s`` unless it is lost already (from an earlier time); True if changed."""
        if self.lost_from_s >= 0.0 and self.lost_from_s <= t_s + EPS_S:
            return False
        self.lost_from_s = max(0.0, float(t_s))
        return True


def _finite3(v) -> Optional[Tuple[float, float, float]]:
    if v is None:
        return None
    try:
        a, b, c = (float(x) for x in v)
    except (TypeError, ValueError):
        return None
    return (a, b, c) if all(math.isfinite(x) for x in (a, b, c)) else None


def safe_command(mode: str, trim_rad: Optional[Sequence[float]], actual_rad: Sequence[float]):
    """The actuator's command in the safe state: ``(command (3,), what)``.

    Parameters
    ----------
    mode : one of :data:`SAFE_STATES`
    trim_rad : (3,) or None
        The trim deflections the controller sent with its last command (NaN or None: not given).
    actual_rad : (3,)
        The present deflections.

    ``what`` says which state is commanded (``'trim'``, ``'neutral'``, ``'hold'``, or
    ``'hold (no trim received)'`` when ``trim`` was asked for but never given).
    """
    if mode not in SAFE_STATES:
        raise ValueError(f'safe_state must be one of {SAFE_STATES}, got {mode!r}')
    held = _finite3(actual_rad)
    if held is None:
        raise ValueError(f'the present deflections must be 3 finite values, rad, got {actual_rad!r}')
    if mode == 'neutral':
        return (0.0, 0.0, 0.0), 'neutral'
    if mode == 'trim':
        trim = _finite3(trim_rad)
        if trim is not None:
            return trim, 'trim'
        return held, 'hold (no trim received)'
    return held, 'hold'
