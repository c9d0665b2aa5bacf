"""Output targets: checked before anything runs, written without ever being replaced by
something else, never left half-written.

* A regular file (or a new one) is written atomically (:func:`write_atomic`): a temporary
  file in the same folder, flushed to disk, renamed over the target. A reader sees the old
  file or the whole new one, two writers never mix (the last rename wins), and a failure
  leaves the old file and no temporary. A symbolic link is followed: its target is replaced,
  the link stays.
* A target that is not a regular file is a stream, written through in place and never
  replaced: a character device (``/dev/null`` as a sink, a terminal), a FIFO (the write waits
  for a reader, and a signal ends the wait), a Unix socket (connected to, as ``nc -U`` does).
  The rename would have replaced them by a regular file (``/dev/null`` itself, as root).
* Anything else is refused before the run (:func:`file_problem`, :func:`folder_problem`): a
  folder where a file is wanted and the reverse, a block device, an input of the run, a
  folder that is missing or refuses a new file (tried for real with a probe file, which also
  catches read-only file systems and root's rights), a device or FIFO without write
  permission.

Every step that holds a temporary file (the probe, the write) is a held section
(:mod:`quadtrack.process`): a signal there is recorded, never raised between the file's
creation and its removal or rename.
"""

from __future__ import annotations

import errno
import os
import socket
import stat
import tempfile
import time
from pathlib import Path

from quadtrack import process

INPUT_SUFFIXES = (".ssd", ".ssv", ".ssp", ".fmu")


def _stat(path: Path):
    try:
        return os.stat(path)  # follows links: what a write would reach
    except OSError:
        return None


def is_stream(path) -> bool:
    """True if ``path`` exists and is a character device, a FIFO or a socket: written through
    in place, never replaced."""
    st = _stat(Path(path))
    return st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)
                               or stat.S_ISSOCK(st.st_mode))


def _kind(mode: int) -> str:
    return ("a character device" if stat.S_ISCHR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "a socket")


@process.held
def _probe(folder: Path) -> str | None:
    """Why ``folder`` refuses a new file (tried: a probe file created and removed), or None."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".quadtrack-", suffix=".probe", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def file_problem(path, option: str = "--output-file", inputs=(),
                 input_suffixes=INPUT_SUFFIXES) -> str | None:
    """Why results cannot be written to the file ``path`` (named ``option`` in the message),
    found before the run, or None. ``inputs``: files of the run that must not be overwritten
    (a file ending in one of ``input_suffixes`` is refused too: by default any
    .ssd/.ssv/.ssp/.fmu)."""
    path = Path(path)
    st = _stat(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        mode = st.st_mode
        if stat.S_ISDIR(mode):
            return f"{option} {path} is a folder"
        if stat.S_ISBLK(mode):
            return f"{option} {path} is a block device (a disk); results are not written onto one"
        if not (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):
            return f"{option} {path} is neither a file nor a device, FIFO or socket"
        if not os.access(path, os.W_OK):
            return f"{option} {path} is {_kind(mode)} without write permission"
        return None  # a stream: written through in place when the results are there
    if path.suffix.lower() in input_suffixes:
        return f"{option} {path} would overwrite an input ({path.suffix} file)"
    for i in inputs:
        if _same(path, i):
            return f"{option} {path} is the input {i}"
    target = Path(os.path.realpath(path))  # a dangling link: where its target would go
    folder = target.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        return f"{option} {path}: {folder} {what}"
    longest = _name_max(folder) - 14  # the temporary is ".<name>.XXXXXXXX.tmp"
    if len(os.fsencode(target.name)) > longest:
        return (f"{option} {path}: the file name is {len(os.fsencode(target.name))} bytes "
                f"long, more than {folder} takes ({longest} with the temporary file's suffix)")
    why = _probe(folder)
    if why:
        return f"{option} {path}: cannot create a file in {folder} ({why})"
    return None


def _same(a, b) -> bool:
    """True if the paths ``a`` and ``b`` name one file: the same path once links are
    resolved (a file not made yet included), or one existing file (a hard link too)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def clash_problem(targets, inputs=()) -> str | None:
    """Why the outputs of one run would destroy something of it, found before it runs, or
    None: ``targets`` are ``(what, path)`` pairs (``("--output-file", p)``, ``("its partial
    file", q)``, ...), ``inputs`` the files the run reads. Refused: a target that is one of
    the inputs, or another target of the run (a stream, written through and never
    replaced, may take several)."""
    seen: list[tuple[str, Path]] = []
    for what, path in targets:
        if path is None:
            continue
        for i in inputs:
            if i is not None and _same(path, i):
                return f"{what} {path} is the input {i} of the same run"
        if is_stream(path):
            continue
        for other, p in seen:
            if _same(path, p):
                return f"{what} {path} is also {other} of the same run"
        seen.append((what, Path(path)))
    return None


#: The longest name of a folder made from user text (a campaign's name and its suffixes,
#: a system's name), in UTF-8 bytes: below every file system's 255 with room for suffixes.
NAME_BYTES = 200


def name_problem(text, what: str) -> str | None:
    """Why ``text`` (a spec's or a system's name) cannot name a folder inside its parent, or
    None: it must be a plain name, neither empty nor ``.`` or ``..``, without ``/``, ``\\``
    or control characters, at most :data:`NAME_BYTES` bytes."""
    text = str(text)
    if not text.strip():
        return f"{what} {text!r} is empty; it names a folder"
    if text in (".", ".."):
        return f"{what} {text!r} would name the folder above or itself"
    bad = [c for c in text if c in "/\\" or ord(c) < 32 or ord(c) == 127]
    if bad:
        return (f"{what} {text!r} holds {bad[0]!r}; it names a folder, so it must be a plain "
                "name (no '/', '\\' or control characters)")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > NAME_BYTES:
        return f"{what} {text[:40]!r}... is {size} bytes long; a folder name takes at most " \
               f"{NAME_BYTES}"
    return None


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def folder_problem(path, option: str = "--out") -> str | None:
    """Why the folder ``path`` cannot take results (it is not a folder, or it or the folder
    it would be made in refuses a new file), found before anything runs, or None."""
    path = Path(path)
    st = _stat(path)
    if st is not None and not stat.S_ISDIR(st.st_mode):
        return f"{option} {path} is not a folder"
    existing = path
    while not existing.exists():  # the folder it will be made in
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        return f"{option} {path}: {existing} is not a folder"
    why = _probe(existing)
    if why:
        where = "in it" if existing == path else f"in {existing}"
        return f"{option} {path}: cannot create a file {where} ({why})"
    return None


def write(path, write_rows, *, binary: bool = False) -> Path:
    """Write to ``path`` what ``write_rows(f)`` writes into an open file ``f`` (text, or
    bytes with ``binary``): a stream in place (:func:`is_stream`), anything else atomically.
    OSError if that fails; a regular file at ``path`` is then unchanged. (The same as
    :func:`write_atomic`, whose name says what it does to files.)"""
    return write_atomic(path, write_rows, binary=binary)


def write_text(path, text: str) -> Path:
    """``text`` (UTF-8) to ``path`` by :func:`write`."""
    return write(path, lambda f: f.write(text))


def save_figure(fig, path, **kwargs) -> Path:
    """A matplotlib figure to ``path`` by :func:`write` (the format from the suffix)."""
    path = Path(path)
    return write(path, lambda f: fig.savefig(f, format=path.suffix.lstrip(".") or "png",
                                             **kwargs), binary=True)


@process.held
def write_atomic(path, write_rows, *, binary: bool = False) -> Path:
    """Write to ``path`` what ``write_rows(f)`` writes into an open file ``f``: a temporary
    file in the same folder (of a link's target: the link stays), fsync, rename over the
    target, fsync the folder. On any failure (disk full, ...) the temporary file is removed
    and the exception propagates; ``path`` then still holds its previous content. A held
    section: a signal is recorded, not raised, from the temporary's creation to its rename.
    A stream (:func:`is_stream`: a device, a FIFO, a socket) cannot be replaced atomically,
    and must not be replaced at all: it is written through in place."""
    path = Path(path)
    if is_stream(path):
        _write_stream(path, write_rows, binary)
        return path
    target = Path(os.path.realpath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else
                                                      {"newline": "", "encoding": "utf-8"})) as f:
            write_rows(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a result file is ordinary
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable; not every file system lets a folder be fsynced
        dfd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return path


def _write_stream(path: Path, write_rows, binary: bool) -> None:
    """Write through to a character device, a FIFO or a socket, in place."""
    mode = os.stat(path).st_mode
    if stat.S_ISSOCK(mode):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.connect(str(path))
            with s.makefile("wb" if binary else "w", **({} if binary else
                                                        {"newline": "", "encoding": "utf-8"})) as f:
                write_rows(f)
        return
    fd = _open_fifo(path) if stat.S_ISFIFO(mode) else os.open(path, os.O_WRONLY)
    with os.fdopen(fd, "wb" if binary else "w", **({} if binary else
                                                  {"newline": "", "encoding": "utf-8"})) as f:
        write_rows(f)


def _open_fifo(path: Path, poll: float = 0.05) -> int:
    """A FIFO opened for writing once a reader has it open. A blocking open could not be
    interrupted inside a held section (the signal is only recorded, and the open resumed),
    so it is polled; a signal ends the wait with OSError (EINTR)."""
    while True:
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            if exc.errno != errno.ENXIO:  # ENXIO: no reader yet
                raise
        else:
            os.set_blocking(fd, True)
            return fd
        if process.received():
            raise OSError(errno.EINTR, f"no reader opened the FIFO {path} before "
                          f"{process.signal_name(process.received())}")
        time.sleep(poll)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


__all__ = ["INPUT_SUFFIXES", "NAME_BYTES", "clash_problem", "file_problem", "folder_problem",
           "is_stream", "name_problem", "save_figure", "write", "write_atomic", "write_text"]
