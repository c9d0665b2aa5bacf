"""The first signal a quadtrack process received is the one that arrived first (quadtrack/
process.py): CPython runs the Python handlers of the signals that arrived while the main
thread was in C code in the order of their numbers, SIGINT before SIGTERM, so a SIGTERM and
then a SIGINT 20 ms later would end the process with 130 instead of 143 (seen under load in
tests/cli/test_edges.py)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import threading
import time

import pytest

from quadtrack import process

LIBC = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)


def _send_while_the_main_thread_is_in_c(signums, gap: float = 0.02) -> None:
    """Send ``signums`` to this process ``gap`` s apart from another thread while the main
    thread sleeps in libc with the signals blocked there: the other thread takes them (the C
    handler runs at once, in their order), and no Python handler can run until the main
    thread is back in bytecode."""
    ours = process.SIGNALS

    def send():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, ours)  # this thread takes them
        time.sleep(0.05)  # the main thread is in usleep by then
        for s in signums:
            os.kill(os.getpid(), s)
            time.sleep(gap)

    signal.pthread_sigmask(signal.SIG_BLOCK, ours)
    try:
        t = threading.Thread(target=send)
        t.start()
        LIBC.usleep(int((len(signums) * gap + 0.25) * 1e6))
        t.join()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, ours)
    time.sleep(0.01)  # the Python handlers run here, in the main thread


@pytest.fixture
def recording():
    assert process.install(raising=False)
    try:
        yield
    finally:
        process.uninstall()


@pytest.mark.parametrize("first, then", [(signal.SIGTERM, signal.SIGINT),
                                         (signal.SIGHUP, signal.SIGINT),
                                         (signal.SIGTERM, signal.SIGHUP)])
def test_the_first_signal_is_the_first_to_arrive_not_the_lowest_number(recording, first,
                                                                      then):
    _send_while_the_main_thread_is_in_c([first, then])
    assert process.received() == first
    assert process.exit_status(process.received()) == 128 + first


def test_what_arrived_before_a_reset_is_forgotten(recording):
    _send_while_the_main_thread_is_in_c([signal.SIGTERM])
    assert process.received() == signal.SIGTERM
    process.reset()
    _send_while_the_main_thread_is_in_c([signal.SIGINT])
    assert process.received() == signal.SIGINT


def test_uninstall_gives_the_wakeup_fd_back():
    before = signal.set_wakeup_fd(-1)
    signal.set_wakeup_fd(before)
    assert process.install(raising=False)
    process.uninstall()
    now = signal.set_wakeup_fd(-1)
    signal.set_wakeup_fd(now)
    assert now == before
