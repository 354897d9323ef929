"""The accepted orders as a log: resuming the orders in force, and a rate-limited log of orders.

Plain Python (no ROS), core units (rad, ft, s); the controller node converts at its edge.

Accepted orders (``/sub/orders/accepted``, ``sub_interfaces/msg/AcceptedOrder``)
    Every order the controller accepts, from any source, is one :class:`AcceptedRecord` per
    axis: what it orders, when it takes effect (``t``), when it was accepted (``accepted_ns``,
    wall clock) and where it came from (``source``, ``source_id``: the topic and the order's
    stamp and DDS source timestamp, or the action and the goal id).  ``identity`` =
    ``(source, source_id, kind)`` names one order, however often it is delivered.

:class:`ResumeBook`: which order is in force, whatever the arrival order
    The reference generator puts in force, on each axis, the order with the largest
    ``(t, accepted)`` among those due (``key``), and keeps the future-stamped ones waiting.
    A restarted controller receives the accepted history (latched) and the latched topic
    orders in any order.  The book keeps every identity it has seen with its smallest key (a
    topic order accepted again after a restart is the same order, accepted first before it)
    and :meth:`ResumeBook.offer` says which record to submit so that the order in force is
    the one with the largest key: an older order arriving late is not applied, a topic order
    already in the history is not applied again.  :meth:`ResumeBook.refresh` lists the records
    in force that a latched writer of depth ``depth`` would soon drop (so they are published
    again and every late reader gets them).

:class:`LogLimiter`: at most one line per second per kind
    The first event of a kind is logged at once; the next ones within ``interval_s`` are
    counted and summed up in one line (``"57 more rejected heading orders in the last 1.0 s; the
    last: ..."``)
    when the interval is over (:meth:`LogLimiter.event` or :meth:`LogLimiter.flush`).  The
    clock is injected (tests need no wall-clock race).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

__all__ = ['AcceptedRecord', 'ResumeBook', 'LogLimiter', 'SOURCE_CONTROLLER']

#: ``source`` of the orders the controller gives itself (an envelope hold, a cancel's rest point).
SOURCE_CONTROLLER = 'controller'


@dataclass(frozen=True)
class AcceptedRecord:
    """One accepted order on one axis (core units).

    Parameters
    ----------
    kind : str
        ``'heading'`` or ``'depth'``.
    value : float
        rad or ft.
    ramp : bool
    rate : float
        rad/s or ft/s.
    t : float
        Time it takes effect, s (the controller's time base).
    accepted_ns : int
        Wall time it was accepted, ns.
    source, source_id : str
        Where it came from (see the module text).
    """

    kind: str
    value: float
    ramp: bool
    rate: float
    t: float
    accepted_ns: int
    source: str
    source_id: str

    @property
    def key(self) -> Tuple[float, int]:
        """Order of precedence: effective time, then acceptance."""
        return (float(self.t), int(self.accepted_ns))

    @property
    def identity(self) -> Tuple[str, str, str]:
        return (self.source, self.source_id, self.kind)


class ResumeBook:
    """The accepted orders a controller knows, and which of them are in force (module text).

    Parameters
    ----------
    depth : int
        History depth of the latched writer (:data:`sub_autopilot.graph.ACCEPTED_DEPTH`).
    latched_sources : tuple of str
        Sources whose last message a late reader gets again (the latched order topics): the
        last record of each is kept in the window too, so a restarted controller knows it was
        accepted before.
    """

    def __init__(self, depth: int = 100, latched_sources=()):
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 2:
            raise ValueError(f'ResumeBook depth must be an integer >= 2, got {depth!r}')
        self.depth = depth
        self.latched_sources = tuple(latched_sources)
        self._records: Dict[tuple, AcceptedRecord] = {}  # identity -> record with the smallest key
        self._applied: Dict[str, Optional[tuple]] = {'heading': None, 'depth': None}  # identity in force
        self._submitted_waiting = set()  # identities submitted before their time (the generator applies them)
        self._published: Dict[tuple, int] = {}  # identity -> index of its last publication
        self.n_published = 0

    def __len__(self):
        return len(self._records)

    def known(self, identity) -> bool:
        """True when an order of this identity was accepted (by this controller or before a restart)."""
        return tuple(identity) in self._records

    def _keep(self, rec: AcceptedRecord) -> bool:
        """Remember ``rec`` (smallest key per identity); True when it is new."""
        old = self._records.get(rec.identity)
        if old is None or rec.key < old.key:
            self._records[rec.identity] = rec
        return old is None

    def in_force(self, kind: str, t_now: float) -> Optional[AcceptedRecord]:
        """The record in force on ``kind`` at ``t_now``: the largest key among those due."""
        due = [r for r in self._records.values() if r.kind == kind and r.t <= t_now]
        return max(due, key=lambda r: r.key) if due else None

    def waiting(self, kind: str, t_now: float) -> List[AcceptedRecord]:
        """Records of ``kind`` that take effect after ``t_now``, by key."""
        return sorted((r for r in self._records.values() if r.kind == kind and r.t > t_now), key=lambda r: r.key)

    def accepted(self, rec: AcceptedRecord) -> None:
        """This controller accepted ``rec`` (and submitted it): it is in force from its time."""
        self._keep(rec)
        self._applied[rec.kind] = rec.identity

    def accepted_waiting(self, rec: AcceptedRecord) -> None:
        """This controller accepted ``rec`` to take effect later: the generator applies it at its time."""
        self._keep(rec)
        self._submitted_waiting.add(rec.identity)

    def offer(self, rec: AcceptedRecord, t_now: float) -> List[AcceptedRecord]:
        """A record from the accepted history; returns the records to submit now (possibly none).

        A record due by ``t_now`` is submitted only when it makes a different order the one in
        force (the largest key); a future one is submitted the first time it is seen (it waits).
        """
        new = self._keep(rec)
        if rec.t > t_now:
            if not new:
                return []
            self._submitted_waiting.add(rec.identity)
            return [self._records[rec.identity]]
        best = self.in_force(rec.kind, t_now)
        if best is None or best.identity == self._applied[rec.kind]:
            return []
        self._applied[rec.kind] = best.identity
        # One submitted while it was waiting is in force already (the generator applied it).
        return [] if best.identity in self._submitted_waiting else [best]

    def resolve(self, t_now: float) -> List[AcceptedRecord]:
        """At the first step (``t_now``): the records to submit so that each axis has the order
        in force and the waiting ones of everything known (history and this controller's own)."""
        out = []
        for kind in ('heading', 'depth'):
            best = self.in_force(kind, t_now)
            if best is not None and best.identity != self._applied[kind]:
                self._applied[kind] = best.identity
                out.append(best)
            for r in self.waiting(kind, t_now):
                if r.identity not in self._submitted_waiting:
                    self._submitted_waiting.add(r.identity)
                    out.append(r)
        return out

    def note(self, rec: AcceptedRecord) -> None:
        """Remember a record from the history without submitting it (before the first step)."""
        self._keep(rec)

    def published(self, *recs: AcceptedRecord) -> None:
        """``recs`` (the axes of one message) were published once more on the latched topic."""
        for rec in recs:
            self._published[rec.identity] = self.n_published
        self.n_published += 1

    def refresh(self, t_now: float) -> List[AcceptedRecord]:
        """Records in force (and waiting) that the latched writer would drop within the next few
        messages: publish them again (then call :meth:`published` for each)."""
        keep = []
        for kind in ('heading', 'depth'):
            r = self.in_force(kind, t_now)
            keep += ([r] if r is not None else []) + self.waiting(kind, t_now)
        for src in self.latched_sources:
            last = [r for r in self._records.values() if r.source == src]
            if last:
                keep.append(max(last, key=lambda r: r.key))
        keep = list({r.identity: r for r in keep}.values())
        margin = len(keep) + 1  # room to re-publish all of them before the oldest falls out
        out = []
        for r in keep:
            last = self._published.get(r.identity)
            if last is not None and self.n_published - last >= self.depth - margin:
                out.append(r)
        return out


class LogLimiter:
    """At most one log line per ``interval_s`` per kind, with a count (module text).

    Parameters
    ----------
    interval_s : float
        Seconds between two lines of one kind (> 0).
    clock : callable
        Returns the present time, s (default ``time.monotonic``; tests inject their own).
    """

    def __init__(self, interval_s: float = 1.0, clock: Callable[[], float] = time.monotonic):
        if not (isinstance(interval_s, (int, float)) and math.isfinite(interval_s) and interval_s > 0):
            raise ValueError(f'LogLimiter interval_s must be a finite number > 0, got {interval_s!r}')
        self.interval_s = float(interval_s)
        self.clock = clock
        self._kinds: Dict[str, list] = {}  # kind -> [t of the last line, count held back, label, last text]

    def event(self, kind: str, label: str, text: str) -> List[str]:
        """One event of ``kind`` (``label``: what is counted, e.g. ``'rejected heading orders'``);
        returns the lines to log now (none while the kind is held back)."""
        now = self.clock()
        out = self.flush(now)
        st = self._kinds.get(kind)
        if st is None or now - st[0] >= self.interval_s:
            self._kinds[kind] = [now, 0, label, text]
            out.append(text)
        else:
            st[1] += 1
            st[2], st[3] = label, text
        return out

    def _summary(self, st, now):
        line = f'{st[1]} more {st[2]} in the last {now - st[0]:.1f} s; the last: {st[3]}'
        st[0], st[1] = now, 0
        return line

    def flush(self, now: Optional[float] = None, force: bool = False) -> List[str]:
        """The summaries of the kinds whose interval is over (call it now and then); ``force``:
        of every kind with events held back (at the end)."""
        now = self.clock() if now is None else now
        out = []
        for st in self._kinds.values():
            if st[1] and (force or now - st[0] >= self.interval_s):
                out.append(self._summary(st, now))
        return out

    def held(self, kind: str) -> int:
        """Events of ``kind`` counted but not logged yet."""
        st = self._kinds.get(kind)
        return st[1] if st else 0
