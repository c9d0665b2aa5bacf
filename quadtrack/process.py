"""The process and its signals: SIGINT, SIGTERM and SIGHUP caught from the entry point to the
process's end, and the exit status they give (128 + the signal: 130, 143, 129).

:func:`install` (the first thing the ``quadtrack`` entry point does) puts one handler on the
three signals, and it is never taken off. It only records until :func:`arm` (the first thing
inside the CLI's error boundary, so that no KeyboardInterrupt can fall outside it; a signal
recorded before is raised there). The handler records the first signal, then:

* outside every *held* section, it raises KeyboardInterrupt, once per process, so that a
  long import, a build or a report stops at once and unwinds (``finally`` blocks run);
* inside a held section (:func:`hold`, :func:`held`), it only records. A section is held
  while this process has FMU instances (a raise inside a pythonfmu slave's Python code would
  be fmi2Fatal), while a temporary file or folder is between its creation and its
  registration for removal, and while results are being written. The code in a held section
  looks at :func:`pending` where stopping is safe (the master between two steps) and ends by
  itself, with its partial results.

After the first raise, or once a stop has been acted on (:func:`acted`), further signals are
only recorded, so cleanup, the partial file and the removal of temporary folders at exit
are never cut short, however many signals follow. :func:`exiting` makes every signal
record-only until the process ends (the exit handlers that remove extraction folders), and
:func:`worker` does the same in a worker process, whose parent decides when to stop.

A signal that was ignored when the process started (``nohup`` ignores SIGHUP, a
non-interactive shell's ``&`` ignores SIGINT) stays ignored, as Python itself does for
SIGINT. Only the main thread can install handlers; elsewhere :func:`install` does nothing.
The interval between the interpreter's start and :func:`install` (the interpreter's own
startup, before any line of quadtrack runs) cannot be covered from inside the process.

:func:`keep_freed` is the process's memory: a campaign's worker keeps the memory it frees for
its next chunk, up to a bound (glibc's mallopt).
"""

from __future__ import annotations

import os
import signal
import threading
import weakref
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals a quadtrack process stops on."""


def exit_status(signum: int) -> int:
    """The exit status of a process stopped by ``signum``, as a shell reports a process killed
    by it: 128 + the signal (SIGINT 130, SIGTERM 143, SIGHUP 129)."""
    return 128 + int(signum)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class _State:
    """The process's signal state (one per process; a forked child starts from a copy, which
    :func:`worker` resets)."""

    first = 0          # the first signal received, 0 before any
    count = 0          # how many were received
    held = 0           # depth of held sections in the main thread
    acted = False      # the stop was acted on (raised, or reported by the code that saw it)
    raising = True     # False: record only (a worker, or the process is exiting)
    previous = None    # {signum: handler} before install(), for uninstall()
    status = None      # the exit status decided (exiting()), for the last exit handler
    guarded = False    # guard_exit() has registered its exit handler
    early_mp = False   # multiprocessing was imported before guard_exit()


_state = _State()


class _Arrivals:
    """The order the signals arrived in. CPython's C handler only flags a signal; the Python
    handlers of the signals flagged between two bytecodes then run in the order of their
    numbers (SIGINT before SIGTERM), not of their arrival: on a loaded machine a SIGTERM
    followed 10 ms later by a SIGINT was taken for a SIGINT first. The C handler also writes
    each signal's number into the wakeup fd as it arrives, so a pipe there holds the true
    order (:func:`_first_arrived`)."""

    read_fd = -1
    write_fd = -1


_arrivals = _Arrivals()


def _open_arrivals() -> None:
    """The pipe of arrivals as this process's wakeup fd, unless another one is set (an event
    loop's: then the handler falls back to the order it is called in)."""
    if _arrivals.read_fd >= 0:
        return
    r, w = os.pipe()
    os.set_blocking(r, False)
    os.set_blocking(w, False)
    try:
        old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    except ValueError:  # not the main thread
        old = None
    if old != -1:
        if old is not None:
            signal.set_wakeup_fd(old)
        os.close(r)
        os.close(w)
        return
    _arrivals.read_fd, _arrivals.write_fd = r, w


def _close_arrivals(*, restore: bool = True) -> None:
    if _arrivals.read_fd < 0:
        return
    if restore:
        try:
            old = signal.set_wakeup_fd(-1)
            if old != _arrivals.write_fd:  # not ours any more (an event loop's): put it back
                signal.set_wakeup_fd(old)
        except ValueError:  # not the main thread
            pass
    for fd in (_arrivals.read_fd, _arrivals.write_fd):
        os.close(fd)
    _arrivals.read_fd = _arrivals.write_fd = -1


def _after_fork_in_child() -> None:
    """A forked child writes its signals into its own pipe, never into its parent's."""
    if _arrivals.read_fd >= 0:
        _close_arrivals()
        if installed():
            _open_arrivals()


os.register_at_fork(after_in_child=_after_fork_in_child)


def _drain() -> bytes:
    """Every signal number that arrived since the last look, oldest first."""
    out = b""
    while _arrivals.read_fd >= 0:
        try:
            chunk = os.read(_arrivals.read_fd, 4096)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    return out


def _first_arrived(signum: int) -> int:
    """The signal that arrived first among those not yet seen (``signum``, the one whose
    handler runs, if the pipe of arrivals is not in use)."""
    ours = {int(s) for s in SIGNALS}  # the pipe has every signal Python handles
    return next((n for n in _drain() if n in ours), signum)


def _handler(signum, frame) -> None:
    st = _state
    st.count += 1
    arrived = _first_arrived(signum)
    if not st.first:
        st.first = arrived
    if not st.acted:
        for stop in list(_WATCHED):  # C flags that compiled code polls (the stepping kernel)
            stop.flag.value = stop.flag.value or signum
    if st.raising and not st.held and not st.acted:
        st.acted = True
        raise KeyboardInterrupt(signal_name(st.first))


#: the stop requests whose C ``flag`` the handler sets (weakly held: a finished run's goes)
_WATCHED: weakref.WeakSet = weakref.WeakSet()


def watch(stop) -> None:
    """Have the handler also write each signal into ``stop.flag`` (a ctypes int) until
    ``stop`` is collected: compiled code that runs many steps per call polls it."""
    _WATCHED.add(stop)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def installed() -> bool:
    """True while this process's handler is on its signals."""
    return _state.previous is not None


def install(*, raising: bool = True) -> bool:
    """Put the handler on SIGINT, SIGTERM and SIGHUP (those not ignored at start); True if
    this call installed it, False if it was installed already or this is not the main
    thread. ``raising``: see the module docstring (False: record only)."""
    if installed() or not _main_thread():
        return False
    # everything the handler reads is set before it is on: a signal that comes while the
    # handlers go on is recorded (and raised or not) as asked, never forgotten
    _state.raising = raising
    _open_arrivals()
    reset(held=False)  # FMU instances made before the handlers are still held sections
    previous = {}
    for s in SIGNALS:
        old = signal.getsignal(s)
        if old is signal.SIG_IGN:  # nohup, a background job: the parent's choice stands
            continue
        previous[s] = old
        signal.signal(s, _handler)
    _state.previous = previous
    return True


def uninstall() -> None:
    """Put back the handlers :func:`install` replaced and forget every signal (for callers of
    ``main()`` inside a longer-lived process, such as the tests)."""
    previous, _state.previous = _state.previous, None
    for s, h in (previous or {}).items():
        signal.signal(s, h)
    _close_arrivals()
    reset(held=False)


def reset(*, held: bool = True) -> None:
    """Forget every recorded signal (and, with ``held``, every held section: a forked
    worker's are its parent's)."""
    _state.first = _state.count = 0
    _state.acted = False
    _drain()  # what arrived before is forgotten too
    if held:
        _state.held = 0


def received() -> int:
    """The first signal this process received (0: none)."""
    return _state.first


def pending() -> int:
    """The first signal if no one has acted on it yet, else 0: what a held section polls."""
    return 0 if _state.acted else _state.first


def acted() -> None:
    """The stop has been acted on (the run stopped and says so): later signals are only
    recorded, so the partial results and the cleanup are not cut short. Nothing when no
    signal was received (a stop its owner requested)."""
    if _state.first:
        _state.acted = True


def arm() -> None:
    """From now on a signal outside a held section raises KeyboardInterrupt (once); one
    recorded before (while only recording) raises here. The CLI arms inside its error
    boundary, so that no KeyboardInterrupt can fall outside it."""
    _state.raising = True
    check()


def check() -> None:
    """At a point where unwinding is safe: KeyboardInterrupt if a signal is pending."""
    if pending():
        _state.acted = True
        raise KeyboardInterrupt(signal_name(_state.first))


def hold_acquire() -> None:
    """Enter a held section (main thread only; other threads never run the handler)."""
    if _main_thread():
        _state.held += 1


def hold_release() -> None:
    """Leave a held section entered with :func:`hold_acquire`. A signal recorded meanwhile is
    left for :func:`pending` (never raised here: the caller may hold results to save)."""
    if _main_thread() and _state.held > 0:
        _state.held -= 1


@contextmanager
def hold():
    """Within the block, signals are only recorded (see the module docstring)."""
    hold_acquire()
    try:
        yield
    finally:
        hold_release()


def held(function):
    """``function`` run as a held section (a decorator)."""
    def run(*args, **kwargs):
        hold_acquire()
        try:
            return function(*args, **kwargs)
        finally:
            hold_release()
    run.__name__, run.__qualname__, run.__doc__ = (function.__name__, function.__qualname__,
                                                   function.__doc__)
    run.__module__ = function.__module__  # where it is defined (the packages' lazy faces)
    run.__wrapped__ = function
    return run


def exiting(status: int | None = None) -> None:
    """From now on until the process ends, signals are only recorded: the exit handlers
    (removing the extraction folders) run to their end. ``status``: the exit status decided
    (for :func:`guard_exit`)."""
    _state.raising = False
    _state.acted = True
    _state.status = status


def guard_exit() -> None:
    """Register the last exit handler of the process. Call it first thing, before anything
    registers its own: exit handlers run last-registered first, so this one runs after all
    of them (multiprocessing's, which remove the extraction folders, included). It ends the
    process there with ``os._exit``: with the status :func:`exiting` was given, or 128 + the
    signal if one came at any time. What it skips is the interpreter's teardown (freeing
    modules, libraries' static destructors), which has nothing to save and during which a
    signal could not be caught any more (Python's finalization puts back the default
    actions: measured, the last 0.1 to 0.3 s of every run). Where multiprocessing was
    imported before this call, its exit handler would run after this one, so the process
    then only ignores the signals from this point and ends normally."""
    import atexit
    import sys

    if not _state.guarded:
        _state.guarded = True
        _state.early_mp = "multiprocessing.util" in sys.modules
        atexit.register(_last_exit_handler)


def _last_exit_handler() -> None:
    if _state.status is None or _state.early_mp:  # the interpreter's teardown follows: the
        for s in (_state.previous or {}):         # signals ignored, or Python's finalization
            try:                                  # would put back their default action
                signal.signal(s, signal.SIG_IGN)
            except (OSError, ValueError):
                pass
        return
    # the handler stays on to the last instruction: a signal until here is in the status
    end_now(exit_status(_state.first) if _state.first else _state.status)


def end_now(status: int) -> None:
    """End the process with ``status`` now, its Python and C streams (an FMU's own printf)
    flushed first, without the interpreter's teardown (:func:`guard_exit` says why)."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    try:  # C streams are flushed by exit(), not by os._exit
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    os._exit(status)


def worker() -> None:
    """In a worker process (a pool's initializer): forget what the parent had recorded,
    record signals only (the run in progress stops between two steps, the parent decides
    the rest), and unblock the signals the parent blocked while it started the worker."""
    if installed():
        _state.raising = False
    else:
        install(raising=False)
    reset()
    if _main_thread():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


#: glibc's mallopt parameters (malloc.h): the size of free memory at the top of the heap
#: above which free() gives it back to the kernel, and the size of a request above which
#: malloc maps pages of its own (unmapped again by free)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: and the most arenas (glibc gives a thread that allocates an arena of its own: heaps of at
#: most 64 MiB, each unmapped whole when it empties, whatever the trim threshold)
_M_ARENA_MAX = -8
#: What a campaign process keeps of the memory it frees (bytes, :func:`keep_freed`): at most
#: this much free memory at the heap's top stays in the process (its RSS is at most its
#: live memory plus this), and a request above MMAP_ABOVE is mapped and unmapped as glibc
#: does by default. MMAP_ABOVE is above the records of one call of the batched runner
#: (cosim/batch.py CHUNK_BYTES, checked by tests/unit/quadtrack/test_keep_freed.py), so a
#: chunk's records are reused too.
KEEP_FREED = 256 << 20
MMAP_ABOVE = 128 << 20


def keep_freed(keep: int = KEEP_FREED, mmap_above: int = MMAP_ABOVE) -> bool:
    """Have this process keep up to ``keep`` bytes of freed memory for its next requests
    (glibc's ``mallopt``: M_TRIM_THRESHOLD ``keep``, M_MMAP_THRESHOLD ``mmap_above``, and one
    arena, M_ARENA_MAX 1); True if all three were set. Call it before the process starts
    threads (a thread that allocated before keeps its own arena). A campaign's worker
    allocates and frees the same temporaries for every chunk (the records, the signals
    stacked over the worlds, a few MB each); glibc's default (its mmap threshold raised as
    big blocks are freed, the heap trimmed past twice that) gave most of them back to the
    kernel and faulted them in again: ~35 minor page faults and ~0.4 ms of system time a run
    of robustness.toml, about a tenth of its CPU (141 s of 1453 s in the 100 000-set study,
    18.8 M faults). A Dask worker runs its tasks in a thread of its own, which glibc gives an
    arena of 64 MiB heaps, each unmapped as it empties whatever the trim threshold: with the
    two thresholds alone a chunk of one system in two still faulted ~9 pages a run; with one
    arena none (bench.study split; docs/campaigns.md gives the figures). The threads then
    share the main arena's lock: our C threads allocate only before they step. Elsewhere
    (musl, macOS, Windows: no ``mallopt``, or another allocator with its own policy) it does
    nothing and returns False: the figures are glibc's."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # no such symbol: not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # each returns 1 when glibc took the value (it refuses an mmap threshold above its
    # heaps' limit on older versions); the trim first: setting it fixes the mmap threshold
    return bool(mallopt(_M_TRIM_THRESHOLD, int(keep)) & mallopt(_M_MMAP_THRESHOLD,
                                                                 int(mmap_above))
                & mallopt(_M_ARENA_MAX, 1))


@contextmanager
def blocked():
    """Within the block, the main thread's SIGINT, SIGTERM and SIGHUP are blocked (delivered
    when it ends): a child forked meanwhile starts with them blocked and unblocks them in
    :func:`worker`, once it has its handler."""
    if not _main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def run_child(cmd, *, grace: float = 30.0, **kwargs):
    """:func:`subprocess.run` (``capture_output``, ``text``, ``cwd``, ``env``, ``input``), except
    when this process stops while the child runs (a signal's KeyboardInterrupt): the child
    then gets SIGTERM, not SIGKILL, and is waited for (SIGKILL after ``grace`` s), so that it
    removes its own temporary files (a compiler's, a build's folder) before this process
    goes on unwinding."""
    import subprocess

    capture = kwargs.pop("capture_output", False)
    data = kwargs.pop("input", None)
    if capture:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
    if data is not None:
        kwargs.setdefault("stdin", subprocess.PIPE)
    with subprocess.Popen(cmd, **kwargs) as child:
        try:
            out, err = child.communicate(data)
        except BaseException:
            with hold():
                child.terminate()
                try:
                    child.communicate(timeout=grace)
                except subprocess.TimeoutExpired:
                    child.kill()
                    child.communicate()
            raise
    return subprocess.CompletedProcess(cmd, child.returncode, out, err)


def temporary_directory(**kwargs):
    """:class:`tempfile.TemporaryDirectory` made in a held section: a signal cannot fall
    between the folder's creation and the registration of its removal."""
    import tempfile

    with hold():
        return tempfile.TemporaryDirectory(**kwargs)


def interruption(exc: BaseException) -> bool:
    """True if ``exc`` is how a signal stopped the code it interrupted: the handler's
    KeyboardInterrupt, or any error raised once a signal has come (code that catches the
    KeyboardInterrupt and raises its own error instead: numpy's import raises ImportError,
    Dask's client its own errors)."""
    return isinstance(exc, KeyboardInterrupt) or (isinstance(exc, Exception) and
                                                  received() != 0)


def main_guarded(main, argv=None) -> int:
    """``main(argv)`` as a command of its own (a ``python -m`` tool of the build): the
    handlers on (:func:`install`, :func:`guard_exit`), armed, and a signal ending it with 128
    + the signal after its ``finally`` blocks and ``with`` statements (its temporary folders)
    have run."""
    install(raising=False)
    guard_exit()
    status = 1
    try:
        try:
            arm()
            status = main(argv)
        except BaseException as exc:
            if not interruption(exc):
                raise
            status = exit_status(received() or signal.SIGINT)
    finally:
        exiting(status)
    return status


__all__ = ["SIGNALS", "acted", "arm", "blocked", "check", "end_now", "exit_status", "exiting",
           "guard_exit", "keep_freed",
           "held", "hold", "main_guarded", "run_child", "temporary_directory",
           "hold_acquire", "hold_release", "install", "installed", "interruption", "pending",
           "received",
           "reset", "signal_name", "uninstall", "worker"]
