"""FMU log messages, collected by instance: the one fmi2 logger callback of the process (and the
one fmi3 logger callback), and the :class:`LogBook` they route messages to."""

from __future__ import annotations

import ctypes
import itertools
import sys
from collections import deque

from fmpy.fmi2 import (
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.fmi3 import fmi3LogMessageCallback
from fmpy.logging import addLoggerProxy

from .errors import STATUS

# fmpy's logger proxy (it formats the variadic FMI message) keeps ONE Python logger per process,
# the last one registered, and a logger collected while an FMU still logs crashes the process.
# So one logger lives as long as the process and routes each message by the
# componentEnvironment of the callbacks its instance was created with.
_SINKS: dict[int, object] = {}


_KEYS = itertools.count(1)


def _dispatch(env, instance_name, status, category, message):
    sink = _SINKS.get(env or 0)
    if sink is not None:
        sink(instance_name, status, category, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


def _dispatch3(env, status, category, message):
    # FMI 3.0 passes no instance name: every instance has a key of its own (instance_sink)
    sink = _SINKS.get(env or 0)
    if sink is not None:
        sink(None, status, category, message)


#: the fmi3 logger callback of every FMI 3.0 instance (one for the process, like _LOGGER)
LOGGER3 = fmi3LogMessageCallback(_dispatch3)


_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)


_FREE = fmi2CallbackFreeMemoryTYPE(free)


def log_callbacks(sink) -> tuple[fmi2CallbackFunctions, int]:
    """fmi2 callbacks whose log messages go to ``sink(instance, status, category, message)``
    (bytes, int, bytes, bytes), and the key to pass to :func:`drop_sink` when done."""
    key = next(_KEYS)
    _SINKS[key] = sink
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = ctypes.c_void_p(key)
    addLoggerProxy(ctypes.byref(cb))
    return cb, key


def drop_sink(key: int) -> None:
    _SINKS.pop(key, None)


def instance_sink(book: LogBook, name: str) -> int:
    """A key (an FMI 3.0 instanceEnvironment, for :data:`LOGGER3`) whose messages go to
    ``book`` as instance ``name``'s; drop it with :func:`drop_sink`."""
    key = next(_KEYS)
    encoded = name.encode()

    def sink(_instance, status, category, message):
        book.add(encoded, status, category, message)

    _SINKS[key] = sink
    return key


class LogBook:
    """Collects FMU log messages by instance name (the last ``keep`` lines of each) for the
    instances created with its :attr:`callbacks`. Messages of status ``echo_level`` or worse
    (0 = every message) are also printed to ``stream`` as they come (default: none)."""

    def __init__(self, keep: int = 200, echo_level: int | None = None, stream=None):
        self.lines: dict[str, deque] = {}
        self.entries: dict[str, deque] = {}  # (status, category, text) by instance name
        self.worst: dict[str, int] = {}  # the worst status each instance has logged
        self.counts: dict[str, int] = {}  # messages each instance has logged, ever
        self.keep = keep
        self.echo_level, self.stream = echo_level, stream
        self.callbacks, self.key = log_callbacks(self.add)

    def add(self, instance_name, status, category, message) -> None:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        text = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
        line = f"[{STATUS.get(status, status)}] {text}"
        self.lines.setdefault(name, deque(maxlen=self.keep)).append(line)
        category = category.decode(errors="replace") if isinstance(category, bytes) else category
        self.entries.setdefault(name, deque(maxlen=self.keep)).append(
            (int(status), category or "", text))
        self.counts[name] = self.counts.get(name, 0) + 1
        if isinstance(status, int) and status > self.worst.get(name, 0):
            self.worst[name] = status
        if self.echo_level is not None and status >= self.echo_level:
            print(f"{name}: {line}", file=self.stream or sys.stderr, flush=True)

    def of(self, name: str) -> list[str]:
        return list(self.lines.get(name, ()))

    def messages(self, name: str, status: int | None = None) -> list[str]:
        """The texts instance ``name`` logged (of one ``status`` only, if given)."""
        return [text for s, _, text in self.entries.get(name, ())
                if status is None or s == status]

    def mark(self, name: str) -> int:
        """How many messages instance ``name`` has logged so far (for :meth:`since`)."""
        return self.counts.get(name, 0)

    def since(self, name: str, mark: int) -> list[tuple[int, str, str]]:
        """(status, category, text) of the messages ``name`` logged after :meth:`mark` gave
        ``mark`` (the last ``keep`` of them at most)."""
        new = self.counts.get(name, 0) - max(mark, 0)
        entries = self.entries.get(name, ())
        return list(entries)[-new:] if new > 0 else []

    def clear(self, name: str) -> None:
        """Forget what instance ``name`` logged: its lines, entries and worst status (after a
        fmi2Reset, say, so that later checks see only what came after)."""
        for book in (self.lines, self.entries, self.worst, self.counts):
            book.pop(name, None)

    def close(self) -> None:
        """Stop collecting (call after every instance of this book is freed)."""
        drop_sink(self.key)
