"""A node process told to stop ends within its deadline even when its clean stop hangs
(:mod:`sub_autopilot.nodes.end_guard`): nothing outlives a killed runner.

Each case runs a small program in a subprocess that does what ``run_main`` does (the guard
installed, then ``rclpy.init``) and then hangs the way a stuck shutdown would: its main thread
blocked in C (a mutex it already holds), so no Python signal handler can run there.  The
deadline is 1 s; the waits for the exit are 60 s, so load cannot decide a case.  The control
without the guard shows the hang is real (the same program is still running 4 s after SIGTERM).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PARAMS = Path(__file__).resolve().parents[2] / 'config' / 'params'

PROGRAM = textwrap.dedent(
    """
    import ctypes, faulthandler, os, signal, sys, time
    from sub_autopilot.nodes.end_guard import EndGuard

    mode = sys.argv[1]
    # SIGINT as from an interactive shell, whatever this test inherited (a pytest worker started
    # in the background of a non-interactive shell has it ignored), or ignored on purpose
    signal.signal(signal.SIGINT, signal.SIG_IGN if mode == 'node_sigint_ignored' else signal.default_int_handler)


    def hang_in_c():
        # lock a default pthread mutex twice: the second lock never returns, not even for a
        # signal, so no Python signal handler (KeyboardInterrupt included) runs in this thread
        libc = ctypes.CDLL(None)
        mutex = ctypes.create_string_buffer(64)  # zeroed: PTHREAD_MUTEX_INITIALIZER
        libc.pthread_mutex_lock(mutex)
        libc.pthread_mutex_lock(mutex)


    def say_ready_and_hang_forever():
        # SIGINT may land before the C call (even inside the print): a stop that swallows the
        # KeyboardInterrupt and hangs on, so where the signal lands does not decide the case
        ready = False
        while True:
            try:
                if not ready:
                    ready = True
                    print('ready', flush=True)
                hang_in_c()
            except KeyboardInterrupt:
                pass


    if mode.startswith('node'):  # a real node's main(): run_main, its clean stop hung
        from sub_autopilot.nodes import end_guard
        from sub_autopilot.nodes.actuator import ActuatorNode
        from sub_autopilot.nodes.shell import run_main

        end_guard.END_TIMEOUT_S = 1.0
        activate = ActuatorNode.activate

        def activate_then_say(self):
            activate(self)
            print('ready', flush=True)
            if mode == 'node_shutdown':  # finalized by its lifecycle 0.2 s later, no signal
                timer = []

                def shut():
                    timer[0].cancel()
                    self.trigger_shutdown()

                from rclpy.clock import Clock, ClockType

                timer.append(self.create_timer(0.2, shut, clock=Clock(clock_type=ClockType.STEADY_TIME)))

        ActuatorNode.activate = activate_then_say
        if mode == 'node_shutdown':
            ActuatorNode.destroy_node = lambda self: hang_in_c()
        else:
            ActuatorNode.deactivate = lambda self: hang_in_c()
        sys.exit(run_main(ActuatorNode, ['actuator_node', '--ros-args', '--params-file', sys.argv[2],
                                         '-p', 'autostart:=true']))
    guard = EndGuard(1.0).install() if mode != 'no_guard' else None
    if mode == 'sigterm_before_ros':
        print('ready', flush=True)
        os.read(os.pipe()[0], 1)  # SIGTERM comes here, before rclpy.init
    import rclpy

    rclpy.init()
    if guard is not None:
        guard.ros_started()
    if mode == 'past_faulthandler':
        guard.arm()
        faulthandler.cancel_dump_traceback_later()  # as during interpreter finalization
        print('ready', flush=True)
        hang_in_c()
    say_ready_and_hang_forever()
    """
)


def _start(mode, ros_env, tmp_path):
    err = tmp_path / f'{mode}.err'
    p = subprocess.Popen(
        [sys.executable, '-c', PROGRAM, mode, str(PARAMS / 'actuator.yaml')],
        env=dict(ros_env),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=open(err, 'wb'),
        start_new_session=True,
    )
    line = p.stdout.readline()  # blocks until the program is at its hang (or died)
    assert line.strip() == b'ready', err.read_text(errors='replace')
    return p, err


def _wait(p, timeout=60.0):
    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_a_stop_signal_bounds_a_hung_stop_and_says_where_it_hung(sig, ros_env, tmp_path):
    p, err = _start('hang_in_c', ros_env, tmp_path)
    p.send_signal(sig)
    code = _wait(p)
    text = err.read_text(errors='replace')
    assert code == 1, f'exit {code}, stderr:\n{text}'
    assert 'Timeout (0:00:01)!' in text, text
    assert 'File "<string>"' in text, text  # the main thread's stack: where it hung


def test_without_the_guard_the_same_hang_outlives_sigterm(ros_env, tmp_path):
    p, _ = _start('no_guard', ros_env, tmp_path)
    p.send_signal(signal.SIGTERM)
    time.sleep(4.0)  # four deadlines of the guarded case
    alive = p.poll() is None
    _wait(p, timeout=0.0)
    assert alive, 'the control program ended by itself: the hang under test is not a hang'


@pytest.mark.parametrize(
    'mode, sig',
    [
        ('node', signal.SIGTERM),
        ('node_sigint_ignored', signal.SIGINT),  # as `node &` in a non-interactive shell
        ('node_shutdown', None),  # the lifecycle shutdown, no signal: the end of the spin loop arms it
    ],
)
def test_a_node_whose_clean_stop_hangs_ends_by_its_deadline(mode, sig, ros_env, tmp_path):
    """run_main of a real node (the actuator, autostarted) whose deactivate() (after a signal)
    or destroy_node() (after its lifecycle shutdown) never returns."""
    p, err = _start(mode, ros_env, tmp_path)
    if sig is not None:
        p.send_signal(sig)
    code = _wait(p)
    text = err.read_text(errors='replace')
    assert code == 1, f'exit {code}, stderr:\n{text}'
    where = 'in run_main' if mode == 'node_shutdown' else 'in end'
    assert 'Timeout (0:00:01)!' in text and where in text and 'in run_main' in text, text


def test_sigalrm_ends_the_process_once_faulthandler_is_gone(ros_env, tmp_path):
    p, _ = _start('past_faulthandler', ros_env, tmp_path)
    assert _wait(p) == -signal.SIGALRM


def test_sigterm_before_rclpy_init_ends_the_process_at_once(ros_env, tmp_path):
    p, err = _start('sigterm_before_ros', ros_env, tmp_path)
    p.send_signal(signal.SIGTERM)
    assert _wait(p) == 128 + signal.SIGTERM, err.read_text(errors='replace')


def test_the_guard_refuses_a_bad_deadline():
    from sub_autopilot.nodes.end_guard import EndGuard

    for bad in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='timeout_s must be a positive number'):
            EndGuard(bad)
