"""A node told to stop is gone within a bounded wall time, even if its clean stop hangs.

A node stops cleanly on SIGINT or SIGTERM (rclpy shuts its context down, the node is
deactivated and cleaned up, the recorder closes its bag).  When the runner that started it
dies, even by SIGKILL, the kernel sends it SIGTERM (the parent-death signal the runner sets).
Nobody is left then to escalate to SIGKILL if that clean stop hangs (in DDS, in a destructor at
exit, anywhere), so the node bounds it itself:

* :meth:`EndGuard.install` (main thread, before ``rclpy.init``) routes SIGINT and SIGTERM
  through Python's C-level handler, which writes the signal number to a pipe
  (:func:`signal.set_wakeup_fd`); rclpy's handlers, installed next, call that one after their
  own.  A daemon thread waiting on the pipe arms the guard the moment a stop signal arrives,
  also while the main thread is blocked in C and runs no Python.
* :meth:`EndGuard.arm` (also called when the node's spin loop returns, whatever the reason):
  after ``timeout_s`` the Python stacks of every thread are written to stderr (the node's log)
  and the process exits with :data:`EXIT_END_TIMEOUT` (:func:`faulthandler.dump_traceback_later`,
  a C watchdog thread that needs no GIL); :func:`signal.alarm` ends the process
  ``ALARM_MARGIN_S`` later by SIGALRM should even that be past (faulthandler is shut down
  during interpreter finalization, before C++ static destructors run).

Not covered: a main thread that never releases the GIL (a C loop that holds it) keeps the
watcher, a Python thread, from arming the guard.

Before ``rclpy.init`` a signal keeps its effect: SIGTERM ends the process at once (exit
``128 + SIGTERM``), SIGINT raises KeyboardInterrupt, or does nothing if it was ignored at start.
No ROS import: plain process plumbing.
"""

from __future__ import annotations

import faulthandler
import math
import os
import signal
import sys
import threading
from typing import Optional

__all__ = ['EndGuard', 'END_TIMEOUT_S', 'EXIT_END_TIMEOUT', 'ALARM_MARGIN_S']

#: Wall time from a stop signal (or the end of the spin loop) to the end of the process, s.
#: The clean stop of every node takes well under a second (all four gone 0.4-0.6 s after the
#: runner's SIGKILL in 33 of 33 runs on the 2-core machine, beside load);
#: the runner's own escalation (SIGINT, SIGTERM, SIGKILL) stays the first resort.
END_TIMEOUT_S = 20.0
#: Exit code of a node whose clean stop outlasted :data:`END_TIMEOUT_S` (faulthandler's ``_exit(1)``).
EXIT_END_TIMEOUT = 1
#: The SIGALRM backstop comes this much after the faulthandler deadline, s.
ALARM_MARGIN_S = 5

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class EndGuard:
    """Bound a process's clean stop to ``timeout_s`` of wall time (see the module's text)."""

    def __init__(self, timeout_s: Optional[float] = None, stream=None):
        timeout_s = END_TIMEOUT_S if timeout_s is None else timeout_s  # read at call time
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f'timeout_s must be a positive number of seconds, not {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self.stream = stream if stream is not None else sys.stderr
        self.armed_by: Optional[str] = None  # what armed it: a signal's name, or 'end'
        self._lock = threading.Lock()
        self._ros_up = False

    # ----------------------------------------------------------------- set-up
    def install(self) -> 'EndGuard':
        """Watch SIGINT and SIGTERM (main thread only, before ``rclpy.init``)."""
        r, w = os.pipe()
        os.set_blocking(w, False)
        for sig in STOP_SIGNALS:
            # SIGINT keeps Python's KeyboardInterrupt handler; a signal at its default action or
            # ignored gets a Python-level one, so that it, too, reaches the pipe once rclpy
            # (which takes both signals at init, ignored or not) passes it on.
            was = signal.getsignal(sig)
            if was in (signal.SIG_DFL, signal.SIG_IGN, None):
                signal.signal(sig, self._on_signal_ignored if was == signal.SIG_IGN else self._on_signal_default)
        signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(r,), name='end-guard', daemon=True).start()
        return self

    def ros_started(self) -> None:
        """Call after ``rclpy.init``: from now on SIGINT and SIGTERM are rclpy's (the clean stop)."""
        self._ros_up = True

    def _on_signal_default(self, signum, frame):  # Python level, main thread
        if not self._ros_up:  # before rclpy took the signal: end at once, as by default
            raise SystemExit(128 + signum)

    def _on_signal_ignored(self, signum, frame):  # before rclpy: still ignored
        pass

    def _watch(self, fd: int) -> None:
        while True:
            try:
                data = os.read(fd, 64)
            except OSError:
                return
            if not data:
                return
            for b in data:
                if b in STOP_SIGNALS:
                    self.arm(signal.Signals(b).name)
                    return

    # ----------------------------------------------------------------- the deadline
    def arm(self, why: str = 'end') -> bool:
        """Start the deadline (once; later calls do nothing); True if this call armed it."""
        with self._lock:
            if self.armed_by is not None:
                return False
            self.armed_by = why
        faulthandler.dump_traceback_later(self.timeout_s, exit=True, file=self.stream)
        signal.alarm(int(math.ceil(self.timeout_s)) + ALARM_MARGIN_S)
        return True
