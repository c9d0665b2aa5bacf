"""Stopping a run between two steps: a flag that signal handlers set and the master reads."""

from __future__ import annotations

import ctypes
import signal
import threading
from contextlib import contextmanager


class StopRequest:
    """A flag set by a signal handler (:func:`stop_on_signals`), or by another thread, and
    read by the master between steps: ``signum`` is 0 until a stop is requested. It is held
    in C memory (``flag``, a ctypes int) that the stepping kernel (cosim/kernel.c) reads at
    every step."""

    __slots__ = ("flag",)

    def __init__(self):
        self.flag = ctypes.c_int(0)

    @property
    def signum(self) -> int:
        return self.flag.value

    @signum.setter
    def signum(self, value: int) -> None:
        self.flag.value = value


@contextmanager
def stop_on_signals(signums=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, the signals ``signums`` only set the :class:`StopRequest` it yields
    (the master stops between two steps with :class:`Interrupted`); the previous handlers
    are restored afterwards. Why: a pythonfmu slave runs its Python code in this process, so
    the KeyboardInterrupt of the default handler would be raised inside the slave and turned
    into fmi2Fatal. Outside the main thread no handler can be installed: a plain flag."""
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        stop.signum = stop.signum or signum

    old = {s: signal.signal(s, handler) for s in signums}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)
