"""``quadtrack falsify``: search a spec's parameter box for the sample that violates a
requirement most (docs/campaigns.md).

The search (search.py: differential evolution over the unit cube of the spec's factors, each
point mapped through its factor's law like a campaign sample) evaluates one population at a
time on the campaign's engine: the same Tasks, the same workers reusing their FMU instances.
Every evaluation is stored in ``DIR/evaluations.parquet`` (the columns of runs.parquet plus
``robustness``; ``sample`` is the evaluation's number), then the same budget of plain random
samples in ``DIR/random.parquet`` for comparison. The most violating sample is written as
``DIR/worst.ssv`` (every sampled parameter, tied ones included, on top of the system's own
.ssv files: ``quadtrack simulate SYSTEM.ssd --parameters DIR/worst.ssv`` replays it) and run
once more with its record kept, for the report's figure and to check that it replays.

Resume: the search is deterministic given its seed and the robustness values it sees, so the
same command on the same DIR runs it again and takes every evaluation already stored instead of
simulating it (after checking that the stored point is the one asked for, bit for bit). A run
that fails counts as the worst possible violation (robustness −inf).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim import write_text
from . import search, store
from .engine import CampaignError, Runner, task
from .sampling import point_values
from .spec import CampaignSpec, SpecError
from .store import CampaignFolderError

EVALUATIONS = "evaluations.parquet"
RANDOM = "random.parquet"
WORST = "worst.ssv"
META = "falsify.json"


@dataclass
class FalsifyOutcome:
    """What one falsification found (both searches, in evaluation order)."""

    system: str
    requirement: str
    budget: int
    search: search.SearchResult
    random: search.SearchResult
    simulated: int = 0  # evaluations run by this invocation (the rest came from DIR)
    wall_s: float = 0.0
    worst: dict[str, float] = field(default_factory=dict)
    replayed: float = math.nan  # robustness of the worst sample run again

    @property
    def found(self) -> bool:
        return self.search.first_violation is not None


def _fingerprint(spec: CampaignSpec, system: str, requirement: str, seed: int,
                 budget: int) -> str:
    text = json.dumps([spec.fingerprint(), system, requirement, seed, budget])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class _Evaluations:
    """One search's evaluations: the stored ones first (checked), new ones on the runner."""

    def __init__(self, spec, system, requirement, folder: Path, runner, counter,
                 engine: str = "batch"):
        self.spec, self.system, self.req, self.engine = spec, system, requirement, engine
        self.runner, self.counter = runner, counter
        self.store = store.PartStore(folder, store.runs_schema(
            spec.columns, [r.column for r in spec.requirements], extra=("robustness",)))
        table = store.read_dataset(folder)
        self.stored = {}
        if table is not None:
            cols = {n: table[n].to_pylist() for n in ("sample", *spec.columns, "robustness")}
            for i, k in enumerate(cols["sample"]):
                self.stored[k] = ({c: cols[c][i] for c in spec.columns}, cols["robustness"][i])
        self.next = 0

    def __call__(self, points) -> np.ndarray:
        values = [point_values(self.spec.factors, u) for u in points]
        idx = list(range(self.next, self.next + len(values)))
        self.next += len(values)
        out = np.empty(len(values))
        todo = []
        for k, v in zip(idx, values, strict=True):
            if k in self.stored:
                params, rob = self.stored[k]
                if any(params[c] != v[c] for c in self.spec.columns):
                    raise CampaignError(f"evaluation {k} in {self.store.folder} is not the "
                                        "point this search asks for (not the same search)")
                out[k - idx[0]] = rob
            else:
                todo.append(task(self.spec, self.system, k, v, engine=self.engine))
        if todo:
            rows = self.runner(todo)
            for r in rows:
                r["robustness"] = robustness_of(r, self.req)
            self.store.append(rows)
            self.counter(len(rows))
            for r in rows:
                out[r["sample"] - idx[0]] = r["robustness"]
        return out


def robustness_of(row: dict, requirement) -> float:
    """A run's robustness for the search: its requirement column; −inf if it failed."""
    value = row.get(requirement.column, math.nan)
    return -math.inf if row["status"] != "ok" or math.isnan(value) else float(value)


def check_folder(out: Path, meta: dict, files: dict) -> None:
    """``out`` must be missing, empty, or a falsification of the same search made with the
    same files; CampaignFolderError (a UsageError, exit 2) otherwise, before anything is
    written: a user's folder (a report.md of theirs, a campaign's folder) is never written
    into."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CampaignFolderError(f"--out {out} is not a folder")
    path = out / META
    if not path.is_file():
        store.refuse_foreign(out, META, "falsification")
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CampaignFolderError(f"{path} does not read ({exc}); restore it, or give another "
                                  "--out") from None
    if not isinstance(old, dict) or old.get("fingerprint") != meta["fingerprint"]:
        old = old if isinstance(old, dict) else {}
        raise CampaignFolderError(
            f"{out} holds another falsification ({old.get('requirement')} on "
            f"{old.get('system')}, seed {old.get('seed')}, budget {old.get('budget')}); "
            "use another --out")
    store.check_files(out, old, files)


def _check_meta(out: Path, meta: dict, files: dict) -> None:
    check_folder(out, meta, files)
    store.write_json(out / META, meta)


def write_worst_ssv(spec: CampaignSpec, system: str, values: dict[str, float], path: Path):
    """The worst sample as one parameter set: the system's .ssv values, then the sample's."""
    from ..cosim.ssp import read_ssv, ssv_text

    ref = spec.system(system)
    merged: dict[str, float] = {}
    for p in ref.ssv:
        merged.update(read_ssv(p))
    integer = {t for f in spec.factors if f.integer for t in f.targets}
    merged.update({k: int(v) if k in integer else float(v) for k, v in values.items()})
    return write_text(path, ssv_text("worst", merged))  # the one writer


def falsify(spec: CampaignSpec, requirement: str, out, *, budget: int,
            system: str | None = None, seed: int | None = None, workers: int | None = None,
            scheduler: str | None = None, client=None, progress=None,
            limits=None, engine: str = "batch") -> FalsifyOutcome:
    """Search ``spec``'s box for the lowest robustness of ``requirement`` on ``system``
    (needed when the spec has several) within ``budget`` evaluations, then as many random
    samples; store everything in ``out`` (see the module docstring). ``seed`` defaults to the
    spec's. ``progress(done, total)`` after each batch. SpecError for a bad name, UsageError for a
    bad budget or seed, LimitError for a budget past the ``samples`` limit of ``limits`` (a
    :class:`~..cosim.validate.Limits`), CampaignFolderError for a folder that is not this
    falsification's (a user's, another search's, one made with other files), or one in use.
    ``engine``: as a campaign's (``batch``: each generation's evaluations in chunks on the
    batched runner where the system can run batched; ``fmu``: every one through the
    master)."""
    req = next((r for r in spec.requirements if r.name == requirement), None)
    if req is None:
        names = ", ".join(r.name for r in spec.requirements) or "none"
        raise SpecError(f"{spec.path}: no requirement named {requirement!r} (the spec has: "
                        f"{names})")
    names = [s.name for s in spec.systems]
    if system is None:
        if len(names) > 1:
            raise SpecError(f"{spec.path} has {len(names)} systems ({', '.join(names)}): "
                            "choose one with --system")
        system = names[0]
    if system not in names:
        raise SpecError(f"{spec.path}: no system named {system!r} ({', '.join(names)})")
    from ..cosim.validate import DEFAULT_LIMITS, whole

    budget = whole(budget, "--budget", 1)
    seed = spec.seed if seed is None else whole(seed, "--seed", 0)
    # each of the two searches runs ``budget`` simulations: the campaign's sample limit
    (limits or DEFAULT_LIMITS).check("samples", budget, "--budget")
    out = Path(out)
    meta = {"fingerprint": _fingerprint(spec, system, requirement, seed, budget),
            "name": spec.name, "spec": spec.raw, "system": system,
            "label": spec.system(system).label, "requirement": req.name, "stl": req.stl,
            "seed": seed, "budget": budget, "parameters": spec.columns,
            "factors": [f.name for f in spec.factors],
            "population": search.population_size(len(spec.factors), budget),
            "files": spec.files}  # what the runs read, by content (a resume checks it)
    check_folder(out, meta, spec.files)
    with store.locked(out, "falsification"):  # one writer; checked again under the lock
        return _falsify(spec, req, out, meta, system, budget, seed, workers, scheduler,
                        client, progress, engine)


def _falsify(spec, req, out, meta, system, budget, seed, workers, scheduler, client,
             progress, engine) -> FalsifyOutcome:
    _check_meta(out, meta, spec.files)
    dims = len(spec.factors)
    t0 = time.perf_counter()
    simulated = [0]
    done = [0]

    def counted(n):
        simulated[0] += n

    with Runner(workers=workers, scheduler=scheduler, client=client) as runner:
        def tracked(evaluations):
            def call(points):
                values = evaluations(points)
                done[0] += len(points)
                if progress is not None:
                    progress(done[0], 2 * budget)
                return values
            return call

        de_eval = _Evaluations(spec, system, req, out / EVALUATIONS, runner, counted, engine)
        found = search.differential_evolution(tracked(de_eval), dims, budget, seed)
        rnd_eval = _Evaluations(spec, system, req, out / RANDOM, runner, counted, engine)
        rnd = search.random_search(tracked(rnd_eval), dims, budget, seed,
                                   search.population_size(dims, budget))
        for e in (de_eval, rnd_eval):
            e.store.compact()
        worst = point_values(spec.factors, found.points[found.best])
        write_worst_ssv(spec, system, worst, out / WORST)
        again = runner([task(spec, system, found.best, worst, trace=True, engine=engine)])[0]
    res = FalsifyOutcome(system, req.name, budget, found, rnd, simulated[0],
                         time.perf_counter() - t0, worst, robustness_of(again, req))
    trace = again.get("_trace")
    if trace is not None:
        store.write_trace(out, system, found.best, *trace)
    store.write_json(out / META, {**meta, "replayed": res.replayed})
    return res
