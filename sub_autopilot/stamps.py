"""Stamps of the lockstep graph as integer nanoseconds, and the join of two streams by stamp.

Lockstep times are ``k * period_ns`` exactly; :func:`stamp_time_s` turns a stamp back into
the ``k * Ts`` float the batch runner uses.  :class:`StampJoin` pairs the controller's two
inputs (measurement ``y_k`` and actual deflection ``delta_k``) by equal stamp, oldest first,
so the controller's output depends on the data only, never on arrival order.  Pure Python:
no ROS import (the message helpers only touch ``sec`` / ``nanosec`` attributes).
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional, Tuple

__all__ = ['stamp_ns', 'set_stamp', 'period_ns_of', 'stamp_time_s', 'StampJoin']


def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int) -> None:
    """Write integer nanoseconds ``ns`` (>= 0) into a ``builtin_interfaces/Time``."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def period_ns_of(period_s: float) -> int:
    """The period in integer nanoseconds (ValueError unless finite, in (0, 10] s and a whole number of ns)."""
    p = float(period_s)
    if not (math.isfinite(p) and 0.0 < p <= 10.0):
        raise ValueError(f'period_s must be in (0, 10] s, got {period_s!r}')
    ns = int(round(p * 1e9))
    if abs(ns * 1e-9 - p) > 1e-12:
        raise ValueError(f'period_s must be a whole number of nanoseconds, got {period_s!r}')
    return ns


def stamp_time_s(ns: int, period_ns: int, period_s: float) -> float:
    """Seconds of a stamp: ``k * period_s`` when the stamp is the k-th period exactly (as the
    batch runner computes ``t_k``), else ``ns * 1e-9``."""
    k, rem = divmod(int(ns), int(period_ns))
    return k * period_s if rem == 0 else ns * 1e-9


class StampJoin:
    """Pairs of two streams ``a`` and ``b`` with equal stamps, oldest first.

    A value whose stamp is at or before the last pair taken is ignored (a copy re-sent while
    the chain was stalled); entries older than a pair taken are dropped with it (their
    partner can no longer come).
    """

    def __init__(self):
        self._a: Dict[int, Any] = {}
        self._b: Dict[int, Any] = {}
        #: Stamp of the last pair taken, ns (-1: none yet).
        self.last_ns = -1

    def put_a(self, ns: int, value) -> bool:
        """Add ``value`` of stream ``a`` at stamp ``ns``; False if it is a late copy (ignored)."""
        return self._put(self._a, ns, value)

    def put_b(self, ns: int, value) -> bool:
        """Add ``value`` of stream ``b`` at stamp ``ns``; False if it is a late copy (ignored)."""
        return self._put(self._b, ns, value)

    def _put(self, d, ns, value) -> bool:
        ns = int(ns)
        if ns <= self.last_ns:
            return False
        d[ns] = value
        return True

    def pop(self) -> Optional[Tuple[int, Any, Any]]:
        """The oldest pair ``(ns, a, b)`` with both values present (removed), or None."""
        common = self._a.keys() & self._b.keys()
        if not common:
            return None
        ns = min(common)
        a, b = self._a.pop(ns), self._b.pop(ns)
        self.last_ns = ns
        for d in (self._a, self._b):
            for old in [s for s in d if s <= ns]:
                del d[old]
        return ns, a, b

    def __len__(self) -> int:
        """Values waiting for their partner."""
        return len(self._a) + len(self._b)
