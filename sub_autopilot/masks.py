"""``any`` and ``all`` of the small masks of the array-valued cores, fast for one vehicle.

A numpy reduction costs a few microseconds whatever the size (measured: ``mask.any()`` 3.9 us
on a 1-element array, ``mask.item()`` 0.15 us, on the 2-core machine of bench/README.md); the
autopilot asks about 30 of these questions per period, for one vehicle as for N.  The answer
is the same (``bool(mask.any())``); only the cost of asking it about one element differs.
"""

from __future__ import annotations

__all__ = ["any_", "all_"]


def any_(mask) -> bool:
    """``bool(mask.any())`` of an ndarray."""
    return bool(mask.item()) if mask.size == 1 else bool(mask.any())


def all_(mask) -> bool:
    """``bool(mask.all())`` of an ndarray."""
    return bool(mask.item()) if mask.size == 1 else bool(mask.all())
