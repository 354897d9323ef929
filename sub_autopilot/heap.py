"""The process's native heap: hand freed pages back to the operating system.

A long recording's resident memory rises faster than what it holds: glibc's allocator keeps the
pages of freed blocks (in the main heap and in the arenas of the DDS threads), and a steady
stream of short-lived buffers (each period's messages, each chunk compressed and written) leaves
free pages scattered between live blocks, which ``free`` does not return.
``malloc_trim(0)`` returns them (glibc >= 2.8 releases every whole free page of every arena, not
only the top of the heap).  Measured in bench/README.md ("The recorder's memory in a graph run").

No ROS import; where the C library has no ``malloc_trim`` (musl, macOS) :func:`trim` does
nothing and returns ``None``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from typing import Optional

__all__ = ['available', 'trim']


@functools.lru_cache(maxsize=None)
def _malloc_trim():
    """The C library's ``malloc_trim`` (looked up once), or None where it has none."""
    try:
        fn = ctypes.CDLL(ctypes.util.find_library('c') or None).malloc_trim
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
    return fn


def available() -> bool:
    """True where the C library has ``malloc_trim`` (glibc)."""
    return _malloc_trim() is not None


def trim() -> Optional[bool]:
    """``malloc_trim(0)``: True if memory went back to the system, False if none could,
    ``None`` where the C library has no ``malloc_trim``."""
    fn = _malloc_trim()
    if fn is None:
        return None
    return bool(fn(0))
