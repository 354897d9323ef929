"""The runner's answer to a lifecycle request whose service response DDS dropped.

Seen on a loaded 2-core machine: the plant logged rmw_fastrtps's "failed to send response
(timeout)" for its ``configure`` and the run waited 180 s for an answer that never came, with
the node already ``inactive``.  GraphSession._outcome lets the node's diagnostics stand in for
the response after LOST_RESPONSE_S.
"""

import time
from types import SimpleNamespace

import pytest

from sub_autopilot.sil import runner


class _Future:
    def __init__(self, success=None):
        self._r = None if success is None else SimpleNamespace(success=success)

    def done(self):
        return self._r is not None

    def result(self):
        return self._r


def _session(diag):
    s = object.__new__(runner.GraphSession)
    s.state = {'diag': diag}
    s.marks = []
    s.mark = s.marks.append
    return s


def test_the_response_decides_when_it_comes():
    s = _session({'plant': {'lifecycle_state': 'unconfigured', '_level': 0}})
    assert s._outcome('plant', 'configure', _Future(True), time.monotonic()) is True
    assert s._outcome('plant', 'configure', _Future(False), time.monotonic()) is False


@pytest.mark.parametrize('label, state', sorted(runner.TRANSITION_TARGET.items()))
def test_a_lost_response_is_answered_by_the_state_on_diagnostics(label, state):
    s = _session({'plant': {'lifecycle_state': state, '_level': 0}})
    fresh, old = time.monotonic(), time.monotonic() - runner.LOST_RESPONSE_S - 1.0
    assert s._outcome('plant', label, _Future(), fresh) is None  # too early to judge
    assert s._outcome('plant', label, _Future(), old) is True
    assert s.marks and 'response lost' in s.marks[-1]


def test_a_lost_response_of_a_failed_configure_is_a_failure_and_a_pending_one_waits():
    old = time.monotonic() - runner.LOST_RESPONSE_S - 1.0
    failed = _session({'plant': {'lifecycle_state': 'unconfigured', '_level': 2}})
    assert failed._outcome('plant', 'configure', _Future(), old) is False
    pending = _session({'plant': {'lifecycle_state': 'unconfigured', '_level': 0}})
    assert pending._outcome('plant', 'configure', _Future(), old) is None
    unknown = _session({})
    assert unknown._outcome('plant', 'activate', _Future(), old) is None
