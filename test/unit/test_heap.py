"""sub_autopilot.heap: free native heap pages handed back to the system (glibc malloc_trim)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sub_autopilot import heap

pytestmark = pytest.mark.skipif(not heap.available(), reason='the C library has no malloc_trim (not glibc)')

#: A heap left as a long recording leaves it: many blocks freed between a few live ones
#: (the pages stay resident: free() returns only the top of the heap), then trimmed.
FRAGMENT = r"""
import sys
from sub_autopilot import heap

def rss_kb():
    with open('/proc/self/status') as f:
        return next(int(line.split()[1]) for line in f if line.startswith('VmRSS:'))

blocks = [bytearray(2000) for _ in range(40000)]   # 80 MB of malloc'd 2 kB blocks (above obmalloc's 512 B)
keep = blocks[::64]                                  # one live block in 64 holds every page run
del blocks
before = rss_kb()
released = heap.trim() if sys.argv[1] == 'trim' else None
after = rss_kb()
print(before, after, released, len(keep))
"""


def _run(mode):
    out = subprocess.run([sys.executable, '-c', FRAGMENT, mode], capture_output=True, text=True, check=True)
    before, after, released, _ = out.stdout.split()
    return int(before), int(after), released


def test_trim_hands_the_free_pages_of_a_fragmented_heap_back():
    before, after, released = _run('trim')
    assert released == 'True'
    # About 78 of the 80 MB are free but resident before the trim; most go back.
    assert before - after > 40_000, (before, after)


def test_without_a_trim_the_free_pages_stay_resident():
    # The control: the same heap without trim keeps its pages (what the recorder's RSS did).
    before, after, released = _run('none')
    assert released == 'None' and abs(before - after) < 2_000, (before, after)
