"""Campaign results on disk: parquet datasets that only ever grow by whole files.

``DIR/runs.parquet/`` is a folder of part files, one per batch of finished runs, each written
to a hidden temporary name and renamed into place (a rename is atomic: a reader or a resumed
campaign sees a part whole or not at all). A (sample, system) pair already stored is never
written again, and reading drops duplicates too (keeping the first), so a crash between two
steps leaves nothing counted twice. ``DIR/rho.parquet/`` holds the decimated ρ(t) of each run
the same way, and ``DIR/traces/<system>/sample-NNNNNN.parquet`` each run's whole record when
asked. :meth:`PartStore.compact` merges the parts into one.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import UsageError

from ..cosim import write_atomic, write_text
from ..cosim.output import name_problem
from ..extras import require
from .worker import METRICS

pa = require("pyarrow")  # the campaigns extra: a clear error where it is not installed
pq = require("pyarrow.parquet")
pc = require("pyarrow.compute")

_log = logging.getLogger("quadtrack.campaign")


class CampaignFolderError(UsageError):
    """A campaign folder cannot be used as it is: not a campaign, or one of its files does
    not read (the message says which, and how to recover)."""

RUNS = "runs.parquet"
#: Rows appended before the parts are merged (keeps a long study's folder to a few files).
#: Counted in rows, not parts: a merge past MERGE_BYTES holds the rows since the last one,
#: and with the batch engine's parts of 256 runs, 500 parts held 128 000 runs' ρ(t) and rows
#: at the end of a campaign (the client's peak: 1367 MiB in the 100 000-set study).
MERGE_ROWS = 16_000
#: Above this many bytes of rows (uncompressed) in a folder, a merge leaves the parts merged
#: before as they are (the memory of a merge stays bounded).
MERGE_BYTES = 64 << 20
COMPACTED = "compacted"
RHO = "rho.parquet"
META = "campaign.json"


def runs_schema(parameters: list[str], requirements=(), extra=()) -> pa.Schema:
    """Columns of runs.parquet: keys, the sampled ``parameters``, the metrics, a robustness
    column per requirement (``req.NAME``), the ``extra`` float columns, the wall time."""
    fields = [("sample", pa.int64()), ("system", pa.string()), ("status", pa.string()),
              ("error", pa.string())]
    fields += [(p, pa.float64()) for p in parameters]
    fields += [(m, pa.float64()) for m in (*METRICS, *requirements, *extra)]
    return pa.schema([*fields, ("wall_s", pa.float64())])


RHO_SCHEMA = pa.schema([("sample", pa.int64()), ("system", pa.string()),
                        ("dt_s", pa.float64()), ("rho_m", pa.list_(pa.float64()))])


def _write_atomic(table: pa.Table, path: Path) -> None:
    write_atomic(path, lambda f: pq.write_table(table, f, use_dictionary=_dictionary(table)),
                 binary=True)


def _dictionary(table: pa.Table) -> list[str]:
    """The columns a part stores dictionary-encoded: its strings (a system's name, a status,
    repeated on every row). Not the floats, nearly all distinct: encoding them too made
    writing a part of 256 runs' ρ(t) take 2.74 ms instead of 0.40 and 415 KB instead of 332
    (bench.study parts). An encoding only: every value reads back the same."""
    return [f.name for f in table.schema if pa.types.is_string(f.type)]


def _size(path: Path) -> int:
    """The uncompressed bytes of a part's rows (its footer), or 0 if it does not read (a
    merge reading it sets it aside)."""
    try:
        md = pq.read_metadata(path)
    except (pa.ArrowException, OSError, ValueError):
        return 0
    return sum(md.row_group(i).total_byte_size for i in range(md.num_row_groups))


def _parts(folder: Path) -> list[Path]:
    return sorted(folder.glob("part-*.parquet"))


SET_ASIDE = "set-aside"
"""Where a resumed campaign moves a part file that does not read (DIR/set-aside/)."""


def _read_part(path: Path, schema: pa.Schema | None, set_aside: bool,
               columns: list[str] | None = None) -> pa.Table | None:
    """One part file (only ``columns`` if given); a part that does not read (cut short,
    empty, of another schema) is moved to DIR/set-aside/ with a warning when ``set_aside``
    (its runs are not stored any more, so a resume does them again; None), else
    CampaignFolderError naming it."""
    try:
        if columns is not None and schema is not None:  # the columns not read, checked
            _check_types(pq.read_schema(path), schema)
        return pq.read_table(path, schema=schema, columns=columns)
    except (pa.ArrowException, OSError, ValueError) as exc:
        reason = str(exc).splitlines()[0][:200]
        campaign = path.parent.parent
        if not set_aside:
            raise CampaignFolderError(
                f"{path} is not a readable part of the campaign ({reason}); running the "
                f"campaign again on {campaign} (the same command) sets it aside in "
                f"{campaign / SET_ASIDE} and does its runs again") from None
        dest = campaign / SET_ASIDE / path.parent.name / path.name
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, dest)
        _log.warning("%s is not a readable part of the campaign (%s): set aside as %s; "
                     "its runs are done again", path, reason, dest)
        return None


def _check_types(found: pa.Schema, schema: pa.Schema) -> None:
    """ValueError if a column of ``found`` has another type in ``schema`` (what reading the
    whole part with ``schema`` refuses; a column it lacks reads as nulls)."""
    for f in found:
        i = schema.get_field_index(f.name)
        if i >= 0 and schema.field(i).type != f.type:
            raise ValueError(f"column {f.name} is {f.type}, not {schema.field(i).type}")


def read_dataset(folder: Path, schema: pa.Schema | None = None, *,
                 set_aside: bool = False, columns: list[str] | None = None,
                 parts: list[Path] | None = None) -> pa.Table | None:
    """Every part of ``folder`` (or the files ``parts``) with duplicate (sample, system)
    rows dropped, sorted by (sample, system), only ``columns`` (with sample and system) if
    given; None if there is no part. A part that does not read: see :func:`_read_part`."""
    if columns is not None:
        columns = ["sample", "system", *(c for c in columns if c not in ("sample", "system"))]
    parts = _parts(folder) if parts is None else parts
    tables = [t for p in parts if (t := _read_part(p, schema, set_aside, columns)) is not None]
    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="default")
    first = pa.array(_first_of_each_key(table), type=pa.int64())
    # sort_by's order from the keys alone, then one take of the whole table: a take and a
    # sort_by were two copies of it (the report's read of 917 504 runs peaked at 858 MiB)
    keys = table.select(["sample", "system"]).take(first)
    order = pc.sort_indices(keys, sort_keys=[("sample", "ascending"), ("system", "ascending")])
    del tables, keys
    return table.take(pc.take(first, order))


def _first_of_each_key(table: pa.Table) -> np.ndarray:
    """The rows of ``table`` that are the first of their (sample, system), in order. As
    arrays (16 bytes a row): a Python tuple per row (about 150 bytes with its set slot) made
    each merge of a long campaign's parts the client's peak of memory (+296 MiB at 300 000
    runs, measured on the store alone)."""
    sample = np.asarray(table["sample"].to_numpy(), dtype=np.int64)
    system = pc.dictionary_encode(table["system"].combine_chunks()).indices
    system = np.asarray(system.to_numpy(), dtype=np.int64)
    _, first = np.unique(np.stack([sample, system]), axis=1, return_index=True)
    return np.sort(first)


class Keys:
    """A set of (sample, system) keys held as one bitmap of sample numbers per system (a bit
    per sample), not as Python tuples: a tuple and its set slot cost about 150 bytes, and
    their allocations, interleaved with each batch's short-lived rows, kept the client's
    memory growing by about 1.5 KB per run; 10^6 runs of 2 systems take 250 KB here. A
    negative sample number (not a campaign's) is kept in a plain set."""

    __slots__ = ("_bits", "_other", "_n")

    def __init__(self, keys=()):
        self._bits: dict[str, bytearray] = {}
        self._other: set[tuple[int, str]] = set()
        self._n = 0
        self.update(keys)

    def add(self, key: tuple[int, str]) -> None:
        sample, system = int(key[0]), str(key[1])
        if sample < 0:
            if (sample, system) not in self._other:
                self._other.add((sample, system))
                self._n += 1
            return
        bits = self._bits.setdefault(system, bytearray())
        byte, bit = divmod(sample, 8)
        if byte >= len(bits):
            bits.extend(bytes(max(byte + 1 - len(bits), len(bits))))  # doubling
        if not bits[byte] >> bit & 1:
            bits[byte] |= 1 << bit
            self._n += 1

    def update(self, keys) -> None:
        for k in keys:
            self.add(k)

    def __ior__(self, keys):
        self.update(keys)
        return self

    def __contains__(self, key) -> bool:
        sample, system = key
        if sample < 0:
            return (sample, system) in self._other
        bits = self._bits.get(system)
        byte, bit = divmod(sample, 8)
        return bits is not None and byte < len(bits) and bool(bits[byte] >> bit & 1)

    def __iter__(self):
        for system, bits in self._bits.items():
            for byte, v in enumerate(bits):
                if v:
                    yield from ((8 * byte + b, system) for b in range(8) if v >> b & 1)
        yield from self._other

    def __len__(self) -> int:
        return self._n

    def __eq__(self, other) -> bool:
        return set(self) == set(other)

    __hash__ = None


class PartStore:
    """One append-only dataset folder with write-time deduplication."""

    def __init__(self, folder: Path, schema: pa.Schema):
        self.folder, self.schema = Path(folder), schema
        self.folder.mkdir(parents=True, exist_ok=True)
        # a resume repairs; the keys alone are read (the rows of 10^6 runs would not fit)
        table = read_dataset(self.folder, schema, set_aside=True, columns=[])
        self.keys = Keys()
        if table is not None:
            self.keys.update(zip(table["sample"].to_pylist(), table["system"].to_pylist(),
                                 strict=True))
        self._seq = max((int(p.name.split("-")[1]) for p in _parts(self.folder)), default=0)
        self._since = 0

    def append(self, rows: list[dict]) -> int:
        """Write the rows not stored yet as one new part; returns how many were written."""
        new, batch = [], set()
        for r in rows:
            k = (int(r["sample"]), str(r["system"]))
            if k not in self.keys and k not in batch:
                batch.add(k)
                new.append(r)
        if not new:
            return 0
        table = pa.Table.from_pylist(new, schema=self.schema)
        self._seq += 1
        _write_atomic(table, self.folder / f"part-{self._seq:07d}-{uuid.uuid4().hex[:8]}.parquet")
        self.keys |= batch
        self._since += len(new)
        if self._since >= MERGE_ROWS:
            self.compact()
        return len(new)

    def compact(self) -> None:
        """Merge the parts into one (written first, then the old parts removed): all of them
        while they hold at most :data:`MERGE_BYTES` (uncompressed), else only those not
        merged before, so that merging never holds more than MERGE_ROWS rows
        whatever the size of the study (the 2·10^6 runs of 10^6 samples: about 125 parts)."""
        parts = _parts(self.folder)
        self._since = 0
        if len(parts) < 2:
            return
        if sum(_size(p) for p in parts) > MERGE_BYTES:
            parts = [p for p in parts if not p.name.endswith(f"-{COMPACTED}.parquet")]
            if len(parts) < 2:
                return
        table = read_dataset(self.folder, self.schema, parts=parts)
        self._seq += 1
        _write_atomic(table, self.folder / f"part-{self._seq:07d}-{COMPACTED}.parquet")
        for p in parts:  # a crash in this loop leaves duplicates, which reading drops
            p.unlink()


def write_trace(directory: Path, system: str, sample: int, names, data) -> Path:
    """One run's record as a columnar parquet file (one column per recorded signal), in
    ``traces/<system>/``: ``system`` is a plain name (the spec refused any other), checked
    again here so that no path leaves ``directory``."""
    problem = name_problem(system, "system name")
    if problem:
        raise CampaignFolderError(problem)
    path = Path(directory) / "traces" / system / f"sample-{sample:06d}.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.asarray(data)
    table = pa.table({n: data[:, i] for i, n in enumerate(names)})
    _write_atomic(table, path)
    return path


def read_trace(directory: Path, system: str, sample: int) -> dict[str, np.ndarray] | None:
    path = Path(directory) / "traces" / system / f"sample-{sample:06d}.parquet"
    if not path.is_file():
        return None
    t = pq.read_table(path)
    return {n: t[n].to_numpy() for n in t.column_names}


def read_runs(directory) -> pa.Table:
    """DIR/runs.parquet, deduplicated and sorted by (sample, system). FileNotFoundError if
    the folder holds no campaign."""
    table = read_dataset(Path(directory) / RUNS)
    if table is None:
        raise FileNotFoundError(f"{directory}: no {RUNS} with any run in it")
    return table


def read_rho(directory) -> pa.Table | None:
    return read_dataset(Path(directory) / RHO, RHO_SCHEMA)


def iter_rho(directory, system: str, samples) -> Iterator[tuple[int, float, np.ndarray]]:
    """(sample, dt_s, ρ(t) in m) of the runs of ``system`` whose sample is in ``samples``,
    each once (the first stored), read one part at a time: the memory is a part's keys, a
    batch of its rows (:data:`RHO_BATCH_ROWS`) and the runs asked for, whatever the size of
    the study (the whole of rho.parquet as Python lists took 3.5 GB for 229 376 runs of
    8 s)."""
    wanted = pa.array(sorted({int(s) for s in samples}), type=pa.int64())
    seen: set[int] = set()
    for path in _parts(Path(directory) / RHO):
        # the keys first (and the part's types checked), then ρ(t) a batch of rows at a time
        # for the rows asked for: a whole part's ρ(t) is 260 MB at 32 352 runs of 10 s
        keys = _read_part(path, RHO_SCHEMA, False, ["sample", "system"])
        mask = pc.and_(pc.equal(keys["system"], system), pc.is_in(keys["sample"], wanted))
        rows = np.flatnonzero(mask.fill_null(False).to_numpy(zero_copy_only=False))
        if rows.size:
            yield from _rho_rows(path, rows, seen)


#: rows of a part's ρ(t) that :func:`iter_rho` decodes at a time (8 MB of runs of 10 s)
RHO_BATCH_ROWS = 1024


def _rho_rows(path: Path, rows: np.ndarray, seen: set[int]):
    """(sample, dt_s, ρ(t)) of the part's ``rows`` (ascending) not in ``seen``, in order."""
    at = 0
    for batch in pq.ParquetFile(path).iter_batches(batch_size=RHO_BATCH_ROWS,
                                                    columns=["sample", "dt_s", "rho_m"]):
        sel = rows[(rows >= at) & (rows < at + batch.num_rows)] - at
        at += batch.num_rows
        if not sel.size:
            continue
        table = batch.take(pa.array(sel, type=pa.int64()))
        for i, s in enumerate(table["sample"].to_numpy()):
            if int(s) in seen:
                continue
            seen.add(int(s))
            yield (int(s), float(table["dt_s"][i].as_py()),
                   table["rho_m"][i].values.to_numpy(zero_copy_only=False))


def write_json(path: Path, data: dict) -> None:
    """``data`` as JSON at ``path``, atomically (:func:`~quadtrack.orchestration.cosim.output
    .write_text`)."""
    write_text(Path(path), json.dumps(data, indent=2, sort_keys=True, default=str))


def write_meta(directory: Path, meta: dict) -> None:
    write_json(Path(directory) / META, meta)


def read_meta(directory: Path) -> dict | None:
    """DIR/campaign.json, or None if there is none; CampaignFolderError if it does not read
    (it names the spec the folder's runs belong to: nothing else can tell)."""
    path = Path(directory) / META
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CampaignFolderError(f"{path} does not read ({exc}); it names the spec of the "
                                  f"runs in {directory}: restore it, or give another --out")\
            from None
    if not isinstance(meta, dict):
        raise CampaignFolderError(f"{path} is not a campaign's description")
    return meta


LOCK = ".quadtrack.lock"
"""The lock file of a folder a campaign or a falsification owns (DIR/.quadtrack.lock)."""

#: Names in an owned folder that are ours without a description file: the lock, and the
#: hidden temporaries of a write cut short.
_OURS = (LOCK,)


@contextlib.contextmanager
def locked(folder: Path, what: str = "campaign"):
    """Hold ``folder``'s lock (an exclusive ``fcntl.flock`` on DIR/.quadtrack.lock, made
    with the folder if need be) while the body runs: a second campaign or falsification into
    the same folder gets CampaignFolderError at once, naming the process that holds it. The
    kernel drops the lock when the process ends, however it ends; the file stays (removing
    it would let a third process lock a new file while the second still holds the old)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EACCES):
                raise
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise CampaignFolderError(
                f"{folder} is in use by another campaign or falsification (process {holder} "
                f"holds {path}); wait for it to end, or give another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield folder
    finally:
        os.close(fd)  # releases the lock


def foreign_files(folder: Path, meta: str) -> list[str]:
    """The names in ``folder`` when it has no description file ``meta`` (campaign.json,
    falsify.json) but holds anything besides our lock: a user's folder, which is never
    written into. Empty for a missing or empty folder, or one that is ours."""
    folder = Path(folder)
    if not folder.is_dir() or (folder / meta).is_file():
        return []
    return sorted(p.name for p in folder.iterdir() if p.name not in _OURS)


def refuse_foreign(folder: Path, meta: str, what: str = "campaign",
                   option: str = "--out") -> None:
    """CampaignFolderError if ``folder`` is a user's folder (:func:`foreign_files`), or
    another kind's (``what``: campaign, falsification)."""
    found = foreign_files(folder, meta)
    if found:
        shown = ", ".join(found[:3]) + (", ..." if len(found) > 3 else "")
        raise CampaignFolderError(f"{option} {folder} is not a {what} folder (it holds "
                                  f"{shown}, and no {meta}); give a new or empty folder, or "
                                  f"the folder of a {what} of this spec")


def changed_files(old: dict, files: dict[str, str]) -> list[str]:
    """The paths, sorted, whose digest in ``files`` differs from the one recorded in ``old``
    (path -> digest), or that one has and the other has not."""
    return sorted(p for p in set(old) | set(files) if old.get(p) != files.get(p))


#: what a refusal for changed files offers by default
RESTORE_HINT = "restore the file(s), or give another --out"


def check_files(folder: Path, meta: dict | None, files: dict[str, str],
                hint: str = RESTORE_HINT) -> None:
    """CampaignFolderError naming every file whose content differs from what the runs in
    ``folder`` were made with (``meta["files"]``: path -> :func:`~.spec.digest`), or that one has
    and the other has not, and ``hint`` (what to do); a folder from before files were
    recorded passes."""
    old = (meta or {}).get("files")
    if not isinstance(old, dict):
        return
    changed = changed_files(old, files)
    if changed:
        shown = ", ".join(changed[:4]) + (f", and {len(changed) - 4} more"
                                          if len(changed) > 4 else "")
        raise CampaignFolderError(
            f"{folder}: its runs were made before a change of {shown}; resuming would mix "
            f"old and new runs: {hint}")
