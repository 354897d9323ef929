"""The graph session stops the chain's nodes together (issue 14): SIGINT reaches every one of them
before any has to exit.  Real processes, no ROS: each one, on SIGINT, notes it and then waits for
the others' notes before exiting 0; stopped one after the other, the first would wait in vain and
be escalated to SIGTERM (exit code != 0)."""

from __future__ import annotations

import sys
import textwrap

from sub_autopilot.sil import runner

CHILD = textwrap.dedent(
    """
    import pathlib, signal, sys, time
    d, me, n = pathlib.Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    got = []
    signal.signal(signal.SIGINT, lambda *a: got.append(1))
    (d / f'{me}.ready').touch()
    while not got:
        time.sleep(0.01)
    (d / f'{me}.sigint').touch()
    deadline = time.monotonic() + 60.0
    while len(list(d.glob('*.sigint'))) < n:
        if time.monotonic() > deadline:
            sys.exit(5)
        time.sleep(0.01)
    sys.exit(0)
    """
)


def test_the_chain_nodes_get_sigint_together_and_exit_cleanly(tmp_path):
    names = ('plant', 'controller', 'actuator')
    procs = [
        runner._Proc(n, [sys.executable, '-c', CHILD, str(tmp_path), n, str(len(names))], None, tmp_path / f'{n}.log')
        for n in names
    ]
    import time

    deadline = time.monotonic() + 60.0
    while len(list(tmp_path.glob('*.ready'))) < len(names):  # each one has its handler installed
        assert time.monotonic() < deadline, 'the child processes did not start'
        time.sleep(0.01)
    codes = runner._stop_together(procs, grace_s=30.0)
    assert codes == {n: 0 for n in names}, codes
