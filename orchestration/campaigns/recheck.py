"""Rechecking a campaign folder whose recorded files changed (``quadtrack campaign
--recheck-files``, ``run_campaign(recheck_files=True)``).

A folder records the digest of every file its runs read (campaign.json "files": the .ssd and
.ssv files, the FMUs, the spec); a resume or growth with any of them changed is refused
(store.check_files), because it would mix runs of two models. An FMU rebuilt from the same
sources used to be another archive (a new GUID and build time), so a rebuild alone made a
folder unusable. The recheck settles it by evidence: it re-runs a sample of the stored runs of
each system with the current files (:data:`RECHECK_RUNS` of them, spread over the stored
samples: :func:`spread`) and compares every stored value bit for bit, every runs.parquet
column but ``wall_s`` and the stored ρ(t). Only if all are equal does the campaign record the
current digests (with a history entry, :func:`history_entry`) and go on; the first difference
refuses with its sample, system, column and both values. The recheck writes nothing into the
folder: refused or stopped by a signal, the folder is as it was.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import store
from .sampling import iter_samples
from .spec import CampaignSpec
from .store import CampaignFolderError, pa, pc  # the campaigns extra, required by store

#: the stored runs of each system run again by a recheck (all of them if it holds fewer)
RECHECK_RUNS = 32
#: the column a recheck does not compare: the wall time of a run is not a result
UNCOMPARED = ("wall_s",)


def spread(samples: Sequence[int], k: int = RECHECK_RUNS) -> list[int]:
    """``k`` of the distinct ``samples``, evenly spread over them in sorted order (the first
    and the last among them), all of them if there are no more than ``k``. Deterministic:
    the same stored samples, the same choice. ValueError if ``k`` < 1."""
    if k < 1:
        raise ValueError(f"recheck runs per system {k!r}: at least 1")
    s = sorted({int(x) for x in samples})
    if len(s) <= k:
        return s
    if k == 1:
        return [s[0]]
    # the step (len - 1) / (k - 1) exceeds 1, so the rounded positions are distinct
    return [s[round(i * (len(s) - 1) / (k - 1))] for i in range(k)]


def same(a, b) -> bool:
    """True if the stored value ``a`` and the new one ``b`` are the same bit for bit: floats
    by their IEEE 754 bits (NaN equals the same NaN, -0.0 is not 0.0), anything else by
    ``==`` (None, strings, integers)."""
    if isinstance(a, float) or isinstance(b, float):
        if not (isinstance(a, int | float) and isinstance(b, int | float)):
            return False
        return struct.pack("<d", float(a)) == struct.pack("<d", float(b))
    return a == b


def first_difference(stored: dict, now: dict, columns) -> tuple[str, object, object] | None:
    """The first of ``columns`` (but :data:`UNCOMPARED`) whose value differs between the
    stored row and the new one: (column, stored, now); None if every one is the same."""
    for c in columns:
        if c not in UNCOMPARED and not same(stored.get(c), now.get(c)):
            return c, stored.get(c), now.get(c)
    return None


def rho_difference(stored, row: dict) -> str | None:
    """How the stored ρ record ``stored`` ((dt_s, ρ array) or None) differs from the new
    run's (``_rho_dt``, ``_rho`` of ``row``), or None."""
    new = None if "_rho" not in row else (row["_rho_dt"], np.asarray(row["_rho"], float))
    if stored is None or new is None:
        return None if stored is None and new is None else (
            f"ρ(t) was {'not ' if stored is None else ''}stored, the new run has "
            f"{'none' if new is None else 'one'}")
    if not same(float(stored[0]), float(new[0])):
        return f"ρ(t)'s step was {stored[0]!r} s, now {new[0]!r} s"
    a, b = np.asarray(stored[1], float), new[1]
    if a.shape != b.shape:
        return f"ρ(t) had {a.size} points, now {b.size}"
    bad = np.flatnonzero(a.view(np.uint64) != b.view(np.uint64))
    if bad.size:
        i = int(bad[0])
        return f"ρ(t) at t = {i * float(stored[0]):g} s (point {i}) was {a[i]!r} m, now {b[i]!r} m"
    return None


def chosen(out, runs_per_system: int = RECHECK_RUNS) -> dict[str, list[dict]]:
    """System -> the stored rows (as dicts) a recheck runs again: :func:`spread` over the
    samples the folder holds of it; none for a folder that holds no run (nothing to mix)."""
    try:
        table = store.read_runs(out)
    except FileNotFoundError:
        return {}
    rows: dict[str, list[dict]] = {}
    for system in sorted(set(table["system"].to_pylist())):
        of = table.filter(pc.equal(table["system"], system))
        picked = pa.array(spread(of["sample"].to_pylist(), runs_per_system), pa.int64())
        rows[system] = of.filter(pc.is_in(of["sample"], picked)).to_pylist()
    return rows


def recheck(spec: CampaignSpec, out, run: Callable[[list], list[dict]], task,
            runs_per_system: int = RECHECK_RUNS, changed: Sequence[str] = ()) -> dict[str, int]:
    """Re-run, with the current files, the stored runs :func:`chosen` picks, through ``run``
    (a list of Tasks -> their rows in order; the campaign's runner) with Tasks made by
    ``task(spec, system, sample, values)``, and compare each with what the folder holds
    (``changed``: the files that changed, named in the refusal).
    Returns system -> runs rechecked; CampaignFolderError at the first difference (nothing
    is written). A stored system the spec has not, or a sample beyond its design, is a
    difference too (the folder is not this campaign's)."""
    picked = chosen(out, runs_per_system)
    names = {s.name for s in spec.systems}
    foreign = sorted(set(picked) - names)
    if foreign:
        raise CampaignFolderError(f"{out}: recheck: it holds runs of {', '.join(foreign)}, "
                                  "which this spec does not run; give another --out")
    wanted = {r["sample"] for rows in picked.values() for r in rows}
    values = {}
    for i, v in enumerate(iter_samples(spec)):
        if i in wanted:
            values[i] = v
        if len(values) == len(wanted):
            break
    beyond = sorted(wanted - set(values))
    if beyond:
        raise CampaignFolderError(f"{out}: recheck: it holds sample {beyond[0]}, beyond this "
                                  f"spec's {spec.points} parameter sets; give another --out")
    order = [(system, r) for system, rows in picked.items() for r in rows]
    # one call for every system: a cluster is started once
    got = run([task(spec, system, r["sample"], values[r["sample"]]) for system, r in order])
    rho = {(system, s): (dt, r) for system, rows in picked.items()
           for s, dt, r in store.iter_rho(out, system, [r["sample"] for r in rows])}
    for (system, old), new in zip(order, got, strict=True):
        diff = first_difference(old, new, old.keys())
        why = (f"{diff[0]} was {diff[1]!r}, now {diff[2]!r}" if diff is not None
               else rho_difference(rho.get((system, old["sample"])), new))
        if why is not None:
            raise CampaignFolderError(
                f"{out}: recheck with the current files: sample {old['sample']} on {system}: "
                f"{why}; its runs do not hold for the changed file(s) {named_files(changed)}: "
                "restore them, or give another --out (the folder is unchanged)")
    return {system: len(rows) for system, rows in picked.items()}


def named_files(paths: Sequence[str], most: int = 4) -> str:
    """The file names of ``paths``, at most ``most`` of them and how many more."""
    names = [Path(p).name for p in paths]
    more = f" and {len(names) - most} more" if len(names) > most else ""
    return (", ".join(names[:most]) + more) or "(none named)"


def history_entry(old_files: dict, files: dict, counts: dict[str, int],
                  when: float | None = None) -> dict:
    """campaign.json's record of one recheck that held: when (UTC, ISO 8601), each changed
    file's digest before and after (None: not recorded before, or gone), and the runs
    rechecked per system and in all."""
    changed = store.changed_files(old_files, files)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() if when is None
                                                             else when))
    return {"when": stamp, "files": {p: {"was": old_files.get(p), "now": files.get(p)}
                                     for p in changed},
            "runs": dict(counts), "total_runs": sum(counts.values())}
