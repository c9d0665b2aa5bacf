"""``quadtrack falsify``: the ARCH-COMP falsification protocol on a spec's parameter box
(docs/campaigns.md): ``runs`` independently seeded runs of an optimizer (search.py) and as many
of uniform random sampling, each at the same budget of simulations on the same requirement, with
the protocol's statistics (arch.py), its validation CSV, and every counterexample simulated
again through the Python FMUs.

A run searches the unit cube of the spec's factors, each point mapped through its factor's law
like a campaign sample, one population (a batch) at a time on the campaign's engine: the same
Tasks, the same workers reusing their FMU instances, the batched runner where the system can run
batched. A method's runs go side by side (:func:`~.search.side_by_side`): each round, the
batches of every run still going are one call to the engine, so that it gets batches large
enough to batch; each run sees the values it would see alone. Run r of a method uses seed
``seed + r``, stores every evaluation in ``DIR/runs/<method>-<r>.parquet`` (the columns of
runs.parquet plus ``robustness``; ``sample`` is the evaluation's number in the run) and ends at
its first violation (``until="violation"``, the protocol) or spends its whole budget on the
worst one (``until="budget"``). The run with the lowest robustness of the optimizer gives
``DIR/worst.ssv`` (every sampled parameter, tied ones included, on top of the system's own .ssv
files: ``quadtrack simulate SYSTEM.ssd --parameters DIR/worst.ssv`` replays it), run once more
with its record kept for the report's figure. Each falsified run's counterexample (its first
violating point) goes to ``DIR/counterexamples/<method>-<r>.ssv`` and is simulated again from
that file through the master and the Python FMUs, independent of the batched runner; its
robustness must be the same (:data:`REPLAY_TOLERANCE`).

Resume: each run is deterministic given its seed and the robustness values it sees, so the
same command on the same DIR runs it again and takes every evaluation already stored instead of
simulating it (after checking that the stored point is the one asked for, bit for bit). A run
that fails counts as the worst possible violation (robustness −inf).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim import write_text
from . import arch, search, store
from . import recheck as recheck_mod
from .engine import RECHECK_HINT, CampaignError, Runner, task
from .sampling import point_values
from .spec import CampaignSpec, SpecError
from .store import CampaignFolderError

RUNS = "runs"
COUNTEREXAMPLES = "counterexamples"
WORST = "worst.ssv"
META = "falsify.json"
RANDOM = "random"
#: Random points per batch: its points do not depend on the values, so a batch can be as
#: large as the batched runner likes; the simulations past the first violation of a batch are
#: stored but not counted.
RANDOM_BATCH = 32
#: The ends of a run: at its first violation (the protocol), or after its whole budget.
UNTIL = ("violation", "budget")
#: |robustness of the Python-FMU replay − the batch's| that validates a counterexample: none.
#: The native twins and the Python FMUs compute the same numbers in the same order (bit for
#: bit, tests/fmus/test_twins.py), and a .ssv holds each value's repr (it reads back
#: exactly), so any difference is a fault, not round-off.
REPLAY_TOLERANCE = 0.0


def run_folder(out: Path, method: str, run: int) -> Path:
    """Where run ``run`` of ``method`` stores its evaluations."""
    return Path(out) / RUNS / f"{method}-{run:02d}.parquet"


def counterexample_path(out: Path, method: str, run: int) -> Path:
    return Path(out) / COUNTEREXAMPLES / f"{method}-{run:02d}.ssv"


def csv_path(out: Path, method: str) -> Path:
    """The ARCH-COMP validation CSV of ``method``'s runs."""
    return Path(out) / f"arch-{method}.csv"


@dataclass
class Validation:
    """A counterexample simulated again through the Python FMUs: the batch's robustness, the
    replay's (−inf: the replay failed as the batch's run did), and whether they agree."""

    method: str
    run: int
    batch: float
    replay: float
    error: str = ""

    @property
    def agrees(self) -> bool:
        if math.isinf(self.batch) or math.isinf(self.replay):
            return self.batch == self.replay
        return abs(self.replay - self.batch) <= REPLAY_TOLERANCE


@dataclass
class FalsifyOutcome:
    """What a falsification found: per method (the optimizer's name, ``random``) each run's
    :class:`~.search.SearchResult` and the protocol's :class:`~.arch.MethodStats`, their
    :class:`~.arch.Comparison`, every counterexample's :class:`Validation`."""

    system: str
    requirement: str
    budget: int
    optimizer: str
    results: dict[str, list[search.SearchResult]]
    stats: dict[str, arch.MethodStats]
    comparison: arch.Comparison
    validations: list[Validation] = field(default_factory=list)
    simulated: int = 0  # evaluations run by this invocation (the rest came from DIR)
    wall_s: float = 0.0
    worst: dict[str, float] = field(default_factory=dict)
    worst_run: int = 0  # the optimizer's run that holds the worst sample
    replayed: float = math.nan  # robustness of the worst sample run again

    @property
    def search(self) -> search.SearchResult:
        """The optimizer's run with the lowest robustness."""
        return self.results[self.optimizer][self.worst_run]

    @property
    def random(self) -> search.SearchResult:
        return self.results[RANDOM][0]

    @property
    def found(self) -> bool:
        return self.stats[self.optimizer].k > 0


def _fingerprint(spec: CampaignSpec, system: str, requirement: str, seed: int,
                 budget: int, runs: int, until: str, optimizer: str) -> str:
    key = [spec.fingerprint(), system, requirement, seed, budget]
    if (runs, until, optimizer) != (1, "budget", "de"):  # the one search of before: same key
        key += [runs, until, optimizer]
    return hashlib.sha256(json.dumps(key).encode()).hexdigest()[:16]


class _Evaluations:
    """One run's evaluations: the stored ones first (checked), new ones on the runner."""

    def __init__(self, spec, system, requirement, folder: Path, runner, counter,
                 engine: str = "batch"):
        self.spec, self.system, self.req, self.engine = spec, system, requirement, engine
        self.runner, self.counter = runner, counter
        self.store = store.PartStore(folder, store.runs_schema(
            spec.columns, [requirement.column], extra=("robustness",)))
        table = store.read_dataset(folder)
        self.stored = {}
        if table is not None:
            cols = {n: table[n].to_pylist()
                    for n in ("sample", *spec.columns, "robustness", "wall_s")}
            for i, k in enumerate(cols["sample"]):
                self.stored[k] = ({c: cols[c][i] for c in spec.columns}, cols["robustness"][i],
                                  cols["wall_s"][i])
        self.next = 0
        self.values: list[dict[str, float]] = []  # every point asked for, in order
        self.wall: list[float] = []  # and its worker seconds

    def ask(self, points, offset: int = 0) -> list:
        """The Tasks of ``points`` not stored yet, each task's ``sample`` its evaluation's
        number plus ``offset`` (runs side by side in one runner call must not share a
        (sample, system) key); :meth:`answer` takes their rows."""
        values = [point_values(self.spec.factors, u) for u in points]
        idx = list(range(self.next, self.next + len(values)))
        self.next += len(values)
        self.values += values
        out = np.empty(len(values))
        wall = np.full(len(values), math.nan)
        todo = []
        for k, v in zip(idx, values, strict=True):
            if k in self.stored:
                params, rob, w = self.stored[k]
                if any(params[c] != v[c] for c in self.spec.columns):
                    raise CampaignError(f"evaluation {k} in {self.store.folder} is not the "
                                        "point this search asks for (not the same search)")
                out[k - idx[0]], wall[k - idx[0]] = rob, math.nan if w is None else w
            else:  # only the one requirement: the others' robustness would cost as much again
                todo.append(dataclasses.replace(
                    task(self.spec, self.system, k + offset, v, engine=self.engine),
                    requirements=(self.req,)))
        self._asked = (idx[0] if idx else self.next, out, wall)
        return todo

    def answer(self, rows, offset: int = 0) -> np.ndarray:
        """The values of the points :meth:`ask` was given, ``rows`` the runs of its Tasks
        (stored here, their ``sample`` the evaluation's number again)."""
        first, out, wall = self._asked
        for r in rows:
            r["sample"] -= offset
            r["robustness"] = robustness_of(r, self.req)
        if rows:
            self.store.append(rows)
            self.counter(len(rows))
        for r in rows:
            out[r["sample"] - first] = r["robustness"]
            wall[r["sample"] - first] = r.get("wall_s", math.nan)
        self.wall += wall.tolist()
        return out

    def __call__(self, points) -> np.ndarray:
        """Evaluate ``points`` alone (one run on the runner)."""
        todo = self.ask(points)
        return self.answer(self.runner(todo) if todo else [])


#: The sample numbers of run r's Tasks in a round of runs side by side start at r · _STRIDE
#: (more than any budget the ``samples`` limit allows, 2^40)
_STRIDE = 1 << 40


def _rounds(evaluations: list[_Evaluations], runner, after):
    """``dispatch`` of :func:`search.side_by_side` for the runs ``evaluations``: every run's
    points of a round in one runner call; ``after(points)`` once the round is stored."""
    def dispatch(asked: dict) -> dict:
        todo = {i: evaluations[i].ask(p, i * _STRIDE) for i, p in asked.items()}
        flat = [t for ts in todo.values() for t in ts]
        rows: dict[int, list] = {i: [] for i in asked}
        for r in (runner(flat) if flat else []):
            rows[r["sample"] // _STRIDE].append(r)
        got = {i: evaluations[i].answer(rows[i], i * _STRIDE) for i in asked}
        after(sum(len(p) for p in asked.values()))
        return got
    return dispatch


def robustness_of(row: dict, requirement) -> float:
    """A run's robustness for the search: its requirement column; −inf if it failed."""
    value = row.get(requirement.column, math.nan)
    return -math.inf if row["status"] != "ok" or math.isnan(value) else float(value)


def check_folder(out: Path, meta: dict, files: dict, recheck_files: bool = False) -> None:
    """``out`` must be missing, empty, or a falsification of the same search made with the
    same files (with ``recheck_files``, other files: the falsification rechecks them,
    :func:`recheck_folder`); CampaignFolderError (a UsageError, exit 2)
    otherwise, before anything is written: a user's folder (a report.md of theirs, a
    campaign's folder) is never written into."""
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
        runs = "" if old.get("runs", 1) == 1 else f", {old.get('runs')} runs"
        raise CampaignFolderError(
            f"{out} holds another falsification ({old.get('requirement')} on "
            f"{old.get('system')}, seed {old.get('seed')}, budget {old.get('budget')}{runs}); "
            "use another --out")
    if not recheck_files:
        store.check_files(out, old, files, RECHECK_HINT)


def _check_meta(out: Path, meta: dict, files: dict, recheck=None) -> dict | None:
    """Check the folder again (under its lock) and write its falsify.json. ``recheck(old
    files, changed)`` (or None): recheck a folder whose files changed before anything is
    written, and record it (``rechecks``, as a campaign's); its entry, or None."""
    check_folder(out, meta, files, recheck_files=recheck is not None)
    path = out / META
    old = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    old_files = old.get("files")
    changed = (store.changed_files(old_files, files)
               if recheck is not None and isinstance(old_files, dict) else [])
    entry = None
    if changed:
        entry = recheck_mod.history_entry(old_files, files, recheck(changed))
    # kept in ``meta``: the falsification writes it again at its end
    meta["rechecks"] = [*old.get("rechecks", ()), *([entry] if entry else [])]
    store.write_json(path, meta)
    return entry


def write_worst_ssv(spec: CampaignSpec, system: str, values: dict[str, float], path: Path):
    """The worst sample as one parameter set: the system's .ssv values, then the sample's."""
    from ..cosim.ssp import read_ssv, ssv_text

    ref = spec.system(system)
    merged: dict[str, float] = {}
    for p in ref.ssv:
        merged.update(read_ssv(p))
    integer = {t for f in spec.factors if f.integer for t in f.targets}
    merged.update({k: int(v) if k in integer else float(v) for k, v in values.items()})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text(path, ssv_text(path.stem, merged))  # the one writer


def replay(spec: CampaignSpec, system: str, requirement, files, runner) -> list[tuple]:
    """Simulate ``system`` with each parameter file of ``files`` (a counterexample's .ssv)
    through the master and the Python FMUs (the ``fmu`` engine: never the batched runner), at
    the spec's stop time, step, output interval and mode, on ``runner``'s workers: per file the
    requirement's robustness and "", or −inf and the error of a run that failed. The values
    come from the file, read back: the file is what is checked."""
    from ..cosim.ssp import read_ssv

    todo = []
    for k, path in enumerate(files):
        values = read_ssv(path)
        todo.append(dataclasses.replace(
            task(spec, system, k, {c: values[c] for c in spec.columns}, engine="fmu"),
            requirements=(requirement,)))
    rows = sorted(runner(todo), key=lambda r: r["sample"]) if todo else []
    return [(robustness_of(r, requirement), "" if r["status"] == "ok" else str(r["error"]))
            for r in rows]


def _target(spec: CampaignSpec, requirement: str, system: str | None):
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
    return req, system


def falsify(spec: CampaignSpec, requirement: str, out, *, budget: int,
            system: str | None = None, seed: int | None = None, runs: int = 1,
            until: str = "budget", optimizer: str = "de", validate: bool = True,
            workers: int | None = None, scheduler: str | None = None, client=None,
            progress=None, limits=None, engine: str = "batch",
            recheck_files: bool = False) -> FalsifyOutcome:
    """Search ``spec``'s box for violations of ``requirement`` on ``system`` (needed when the
    spec has several): ``runs`` runs of ``optimizer`` (:data:`~.search.OPTIMIZERS`) and as many
    of random sampling, each of at most ``budget`` evaluations, run r at seed ``seed + r``
    (``seed`` defaults to the spec's), each ending as ``until`` says (:data:`UNTIL`); store
    everything in ``out`` (see the module docstring) and, with ``validate``, simulate every
    counterexample again through the Python FMUs. ``progress(done, total)`` after each round
    (the batches of a method's runs still going, run together).
    SpecError for a bad name, UsageError for a bad budget, run count, seed or option,
    LimitError for ``runs × budget`` past the ``samples`` limit of ``limits`` (a
    :class:`~..cosim.validate.Limits`), CampaignFolderError for a folder that is not this
    falsification's (a user's, another search's, one made with other files), or one in use.
    ``engine``: as a campaign's (``batch``: each generation's evaluations in chunks on the
    batched runner where the system can run batched; ``fmu``: every one through the
    master). ``recheck_files``: a folder made with other files is rechecked (a sample of
    its evaluations again, every value compared: :mod:`.recheck`) instead of refused. The
    defaults are the one worst-case search of before; :func:`arch_protocol` has the
    protocol's."""
    from quadtrack.contract.errors import UsageError

    from ..cosim.validate import DEFAULT_LIMITS, whole

    req, system = _target(spec, requirement, system)
    budget = whole(budget, "--budget", 1)
    runs = whole(runs, "--runs", 1)
    seed = spec.seed if seed is None else whole(seed, "--seed", 0)
    if until not in UNTIL:
        raise UsageError(f"--until {until!r}: choose from {', '.join(UNTIL)}")
    if optimizer not in search.OPTIMIZERS:
        raise UsageError(f"--optimizer {optimizer!r}: choose from "
                         f"{', '.join(search.OPTIMIZERS)}")
    # each method runs up to runs x budget simulations: the campaign's sample limit
    limits = limits or DEFAULT_LIMITS
    limits.check("samples", budget, "--budget")
    limits.check("samples", budget * runs, "--runs x --budget")
    out = Path(out)
    meta = {"fingerprint": _fingerprint(spec, system, requirement, seed, budget, runs, until,
                                        optimizer),
            "name": spec.name, "spec": spec.raw, "system": system,
            "label": spec.system(system).label, "requirement": req.name, "stl": req.stl,
            "seed": seed, "budget": budget, "runs": runs, "until": until,
            "optimizer": optimizer, "parameters": spec.columns,
            "factors": [f.name for f in spec.factors],
            "population": search.population_size(len(spec.factors), budget),
            "files": spec.files,  # what the runs read, by content (a resume checks it)
            **runs_had(spec, system)}
    check_folder(out, meta, spec.files, recheck_files)
    with store.locked(out, "falsification"):  # one writer; checked again under the lock
        return _falsify(spec, req, out, meta, system, workers, scheduler, client, progress,
                        engine, validate, recheck_files)


def arch_protocol(spec: CampaignSpec, requirement: str, out, *, runs: int = 10,
                  budget: int = 300, seed: int | None = None, system: str | None = None,
                  optimizer: str = "de", **options) -> FalsifyOutcome:
    """The ARCH-COMP protocol (``quadtrack falsify``'s defaults, and what ``quadtrack
    verify`` calls): :func:`falsify` with ``runs`` runs per method that each end at their first
    violation, every counterexample validated. The per-method statistics are the outcome's
    ``stats`` (``{"de" or "cma": MethodStats, "random": MethodStats}``: ``fr``,
    ``mean_simulations``, ``median_simulations``, ``best``), the comparison its
    ``comparison`` (``fisher_p``, ``mannwhitney_p``), the validations its ``validations``.
    ``options``: :func:`falsify`'s others (workers, scheduler, engine, progress, limits)."""
    return falsify(spec, requirement, out, budget=budget, system=system, seed=seed, runs=runs,
                   until="violation", optimizer=optimizer, validate=True, **options)


def runs_had(spec: CampaignSpec, system: str) -> dict:
    """What the runs of ``system`` had, for the report (scenario.py, as a campaign's meta
    holds it): ``values`` ({system: {"Component.parameter": [value, source, unit]}}) and the
    spec's stated ``scenario`` (None if it states none)."""
    return {"values": {system: spec.values[system]}, "scenario": spec.scenario}


def recheck_rows(out, runs_per_method: int = recheck_mod.RECHECK_RUNS) -> list[tuple[str, dict]]:
    """The stored evaluations of the falsification folder ``out`` a recheck runs again:
    (run folder's name, row) for :func:`.recheck.spread` over each method's evaluations (its runs'
    rows one after the other, run by run, in evaluation order)."""
    by_method: dict[str, list[tuple[str, dict]]] = {}
    for folder in sorted((Path(out) / RUNS).glob("*.parquet")):
        table = store.read_dataset(folder)
        if table is None:
            continue
        method = folder.stem.rpartition("-")[0]
        by_method.setdefault(method, []).extend((folder.stem, r) for r in table.to_pylist())
    picked = []
    for rows in by_method.values():
        picked += [rows[i] for i in recheck_mod.spread(range(len(rows)), runs_per_method)]
    return picked


def recheck_folder(spec: CampaignSpec, out, system: str, requirement,
                          run: Callable[[list], list[dict]], task,
                          runs_per_method: int = recheck_mod.RECHECK_RUNS,
                          changed: Sequence[str] = ()) -> dict[str, int]:
    """:func:`.recheck.recheck` for a falsification folder: the evaluations
    :func:`recheck_rows` picks, run again on ``system`` with ``requirement`` alone (as
    the search ran them) from the parameter values they stored, every stored column but
    ``wall_s`` compared bit for bit (the requirement's and the search's ``robustness``
    included). Returns run folder's method -> evaluations rechecked; CampaignFolderError at
    the first difference (nothing is written)."""
    picked = recheck_rows(out, runs_per_method)
    todo = [dataclasses.replace(task(spec, system, k, {c: row[c] for c in spec.columns}),
                                requirements=(requirement,))
            for k, (_, row) in enumerate(picked)]
    got = run(todo) if todo else []
    counts: dict[str, int] = {}
    for (name, old), new in zip(picked, got, strict=True):
        new = {**new, "sample": old["sample"], "robustness": robustness_of(new, requirement)}
        diff = recheck_mod.first_difference(old, new, old.keys())
        if diff is not None:
            raise CampaignFolderError(
                f"{out}: recheck with the current files: evaluation {old['sample']} of run "
                f"{name}: {diff[0]} was {diff[1]!r}, now {diff[2]!r}; its evaluations do not "
                f"hold for the changed file(s) {recheck_mod.named_files(changed)}: restore "
                "them, or give another --out (the folder is unchanged)")
        method = name.rpartition("-")[0]
        counts[method] = counts.get(method, 0) + 1
    return counts


def _falsify(spec, req, out, meta, system, workers, scheduler, client, progress, engine,
             validate, recheck_files=False) -> FalsifyOutcome:
    def recheck(changed):  # the stored evaluations again, on the search's engine and workers
        def rerun(todo):
            with Runner(workers=workers, scheduler=scheduler, client=client) as runner:
                return runner(todo)

        return recheck_folder(
            spec, out, system, req, rerun, lambda *a: task(*a, engine=engine), changed=changed)

    _check_meta(out, meta, spec.files, recheck if recheck_files else None)
    dims, budget, runs, seed = len(spec.factors), meta["budget"], meta["runs"], meta["seed"]
    stop = meta["until"] == "violation"
    optimizer = meta["optimizer"]
    t0 = time.perf_counter()
    simulated = [0]
    done = [0]

    def counted(n):
        simulated[0] += n

    methods = {optimizer: search.OPTIMIZERS[optimizer],
               RANDOM: lambda f, d, b, s, stop_at_violation: search.random_search(
                   f, d, b, s, RANDOM_BATCH, stop_at_violation)}
    results: dict[str, list[search.SearchResult]] = {m: [] for m in methods}
    summaries: dict[str, list[arch.RunSummary]] = {m: [] for m in methods}
    with Runner(workers=workers, scheduler=scheduler, client=client) as runner:
        def after(points):
            done[0] += points
            if progress is not None:
                progress(done[0], 2 * runs * budget)

        for name, method in methods.items():
            # the method's runs side by side: one runner call per generation of all of them
            evs = [_Evaluations(spec, system, req, run_folder(out, name, r), runner, counted,
                                engine) for r in range(runs)]
            got = search.side_by_side(
                [lambda evaluate, r=r, method=method: method(
                    evaluate, dims, budget, seed + r, stop_at_violation=stop)
                 for r in range(runs)], _rounds(evs, runner, after))
            for ev, res in zip(evs, got, strict=True):
                ev.store.compact()
                results[name].append(res)
                summaries[name].append(arch.summarize(res.values, ev.wall, ev.values, budget))
        best = [min(res.values) for res in results[optimizer]]
        worst_run = int(np.argmin(best))
        found = results[optimizer][worst_run]
        worst = point_values(spec.factors, found.points[found.best])
        write_worst_ssv(spec, system, worst, out / WORST)
        again = runner([dataclasses.replace(task(spec, system, found.best, worst, trace=True,
                                                 engine=engine), requirements=(req,))])[0]
        stats = {m: arch.MethodStats(m, budget, tuple(s)) for m, s in summaries.items()}
        cases = []  # (method, run, the batch's robustness, the counterexample's file)
        for name, st in stats.items():
            write_text(csv_path(out, name), arch.validation_csv(system, req.name, st,
                                                                spec.columns))
            for r, run in enumerate(st.runs):
                if run.falsified:
                    path = write_worst_ssv(spec, system, run.values,
                                           counterexample_path(out, name, r))
                    cases.append((name, r, results[name][r].values[run.simulations - 1], path))
        replays = replay(spec, system, req, [c[3] for c in cases], runner) if validate else []
    res = FalsifyOutcome(system, req.name, budget, optimizer, results, stats,
                         arch.compare(stats[optimizer], stats[RANDOM]),
                         [Validation(m, r, b, *got) for (m, r, b, _), got
                          in zip(cases, replays, strict=False)],
                         simulated[0], 0.0, worst, worst_run, robustness_of(again, req))
    trace = again.get("_trace")
    if trace is not None:
        store.write_trace(out, system, found.best, *trace)
    res.wall_s = time.perf_counter() - t0
    store.write_json(out / META, {
        **meta, "replayed": res.replayed, "worst_run": worst_run,
        "stats": {m: s.as_dict() for m, s in stats.items()},
        "comparison": res.comparison.as_dict(),
        "validations": [{**dataclasses.asdict(v), "batch": arch._num(v.batch),
                         "replay": arch._num(v.replay), "agrees": v.agrees}
                        for v in res.validations],
        "wall_s": res.wall_s})
    return res
