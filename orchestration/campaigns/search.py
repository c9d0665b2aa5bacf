"""The falsifier's search (docs/campaigns.md): scipy's differential evolution over the unit
cube of a spec's factors, minimizing a requirement's robustness within a budget of
evaluations, one batch (a population) at a time.

Pure: the robustness comes from a callable that evaluates a whole batch of points (on Dask
workers, in falsify.py; a cheap function in the tests). The search is deterministic given its
seed and the values it is given, which is how a falsification resumes: the same search runs
again and takes the values it already has from the store instead of simulating them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadtrack.contract.errors import RunError

from .sampling import _EPS

#: Generations a small budget is shared into, at least.
_GENERATIONS = 10
#: Crossover probability: high, since the factors act together (mass with disturbance).
RECOMBINATION = 0.9


def population_size(dims: int, budget: int) -> int:
    """Members of the population, the size of a batch: 2·D (a small population runs more
    generations on a simulation budget; on planted violations in 4 and 6 dimensions it found
    them in fewer evaluations than scipy's default 15·D), fewer for a budget below 10
    generations, and at least 5 (the least differential evolution works with)."""
    return max(5, min(2 * dims, budget // _GENERATIONS))


@dataclass
class SearchResult:
    """What the search saw. ``values[k]`` is the robustness of the k-th evaluation, ``points[k]``
    its unit-cube point; ``best`` indexes the lowest."""

    points: list[np.ndarray] = field(default_factory=list)
    values: list[float] = field(default_factory=list)

    @property
    def best(self) -> int:
        return int(np.argmin(self.values))

    @property
    def first_violation(self) -> int | None:
        """Index of the first evaluation with negative robustness, or None."""
        neg = np.flatnonzero(np.asarray(self.values) < 0)
        return int(neg[0]) if neg.size else None


def differential_evolution(evaluate, dims: int, budget: int, seed: int,
                           stop_at_violation: bool = False) -> SearchResult:
    """Minimize ``evaluate`` over the unit cube with at most ``budget`` evaluations (fewer
    with ``stop_at_violation``: none after the batch that holds the first negative value,
    as a run of the ARCH-COMP protocol ends at its first falsification).

    ``evaluate(points)`` takes an (n, dims) array of points in (0, 1) and returns their n
    values (robustness; −inf for a run that failed). The initial population is a Latin
    hypercube of :func:`population_size` points; each generation is one batch. The last
    batch is cut to what is left of the budget; a search scipy ends early (a collapsed
    population) restarts from a new Latin hypercube (seed + 1, + 2, ...). No local polishing
    (it would spend the budget on finite differences of a simulation).
    """
    from scipy.optimize import differential_evolution as de
    from scipy.stats import qmc

    if budget < 1:
        raise ValueError(f"budget must be at least 1, got {budget}")
    out = SearchResult()
    size = population_size(dims, budget)
    init = np.clip(qmc.LatinHypercube(dims, seed=seed).random(size), _EPS, 1.0 - _EPS)

    def batch(x):  # x: (dims, n), scipy's vectorized layout
        full = np.full(x.shape[1], np.inf)  # points past the budget are not evaluated
        left = budget - len(out.values)
        if left <= 0 or (stop_at_violation and out.first_violation is not None):
            return full
        u = np.clip(np.asarray(x, dtype=float).T, _EPS, 1.0 - _EPS)[:left]
        values = np.asarray(evaluate(u), dtype=float)
        values = np.where(np.isnan(values), -np.inf, values)  # no value: treated as failed
        out.points.extend(u)
        out.values.extend(values.tolist())
        full[:len(values)] = values
        return full

    def spent(intermediate_result) -> bool:  # after each generation: True stops scipy
        return len(out.values) >= budget or (stop_at_violation
                                             and out.first_violation is not None)

    restart = 0
    # scipy stops early when the population has collapsed onto one point (all its values
    # equal: a small population does, pinned at a bound): start again from a new Latin
    # hypercube until the budget is spent, so a run never ends with budget left
    while not spent(None):
        de(batch, [(0.0, 1.0)] * dims, init=init, maxiter=budget, tol=0.0, atol=0.0,
           polish=False, updating="deferred", vectorized=True, rng=seed + restart,
           recombination=RECOMBINATION, callback=spent)
        restart += 1
        init = np.clip(qmc.LatinHypercube(dims, seed=seed + restart).random(size), _EPS,
                       1.0 - _EPS)
    return out


def random_search(evaluate, dims: int, budget: int, seed: int, batch: int,
                  stop_at_violation: bool = False) -> SearchResult:
    """The baseline: ``budget`` independent uniform points (the spec's ``random`` design with
    this seed), evaluated ``batch`` at a time (``stop_at_violation``: none after the batch
    with the first negative value)."""
    from .sampling import _EPS

    # drawn a batch at a time from one generator: the same rows as the spec's whole ``random``
    # design (row-major draws), without holding budget x dims numbers at once
    rng = np.random.default_rng(seed)
    out = SearchResult()
    for i in range(0, budget, batch):
        u = np.clip(rng.random((min(batch, budget - i), dims)), _EPS, 1.0 - _EPS)
        values = np.asarray(evaluate(u), dtype=float)
        out.points.extend(u)
        out.values.extend(np.where(np.isnan(values), -np.inf, values).tolist())
        if stop_at_violation and out.first_violation is not None:
            break
    return out


#: CMA-ES's initial step size on the unit cube: a third of the box, so the first generation
#: spreads over most of it.
CMA_SIGMA0 = 0.3


def cma_es(evaluate, dims: int, budget: int, seed: int,
           stop_at_violation: bool = False) -> SearchResult:
    """Minimize ``evaluate`` over the unit cube with CMA-ES (the ``cma`` package) restarted with
    a doubled population whenever it stops (IPOP-CMA-ES, Auger and Hansen, CEC 2005), each
    restart from a new uniform point, until ``budget`` evaluations (``stop_at_violation``: or
    the batch with the first negative value). One generation is one batch; the first
    population is cma's default 4 + ⌊3 ln D⌋. Deterministic given ``seed``: every random
    number comes from one generator of this seed, never numpy's global one. MissingExtraError
    (a UsageError) without the ``cma`` package (the ``falsify`` extra)."""
    from ..extras import require

    cma = require("cma")  # MissingExtraError (a UsageError) naming the falsify extra

    if budget < 1:
        raise ValueError(f"budget must be at least 1, got {budget}")
    rng = np.random.default_rng(seed)
    out = SearchResult()
    popsize = 4 + int(3 * np.log(max(dims, 1)))
    while len(out.values) < budget and not (stop_at_violation and out.first_violation
                                            is not None):
        x0 = rng.uniform(0.25, 0.75, dims)  # inside, so the first steps are not all clipped
        es = cma.CMAEvolutionStrategy(x0, CMA_SIGMA0, {
            "bounds": [0.0, 1.0], "popsize": popsize, "verbose": -9,
            "randn": lambda *shape: rng.standard_normal(shape), "seed": int(seed) + 1,
            "tolfun": 1e-12, "tolx": 1e-9, "maxfevals": budget})
        while not es.stop():
            left = budget - len(out.values)
            if left <= 0:
                break
            xs = es.ask()
            u = np.clip(np.asarray(xs, dtype=float), _EPS, 1.0 - _EPS)[:left]
            values = np.asarray(evaluate(u), dtype=float)
            values = np.where(np.isnan(values), -np.inf, values)
            out.points.extend(u)
            out.values.extend(values.tolist())
            if stop_at_violation and out.first_violation is not None:
                break
            if len(values) < len(xs):
                break  # the budget ends inside this generation
            # cma ranks by value: −inf (a failed run) as the worst violation, the lowest
            es.tell(xs, np.where(np.isinf(values), -1e300, values).tolist())
        popsize *= 2
    return out


#: The optimizers ``quadtrack falsify --optimizer`` offers, by name.
OPTIMIZERS = {"de": differential_evolution, "cma": cma_es}


class _Stopped(RunError):
    """Raised in a search's thread when :func:`side_by_side` gives up on it (the caller
    failed or was interrupted); caught at the top of that thread, never seen outside it (no
    search catches a RunError of its evaluations)."""


#: How often (s) the caller's thread wakes while the searches compute: a signal's handler runs
#: there, between two waits, however long the searches take.
_POLL_S = 0.1


def side_by_side(searches, dispatch) -> list:
    """Run ``searches`` (callables ``search(evaluate) -> result``, each deterministic given
    the values ``evaluate`` returns) side by side, and every round of their evaluations in one
    call: ``dispatch({i: points})`` gets the points every unfinished search asks for at once
    and returns ``{i: values}``; it runs in the caller's thread (where signals arrive), each
    search in its own. A search's result is what it would be alone (it sees the same values),
    but R searches of G generations make G calls of R batches instead of R·G calls of one:
    the engine gets batches large enough to batch. The results in order; the first exception
    of a search or of ``dispatch`` is raised here, after every thread has ended."""
    import threading

    n = len(searches)
    cond = threading.Condition()
    asked: dict[int, object] = {}
    answers: dict[int, object] = {}
    results: list = [None] * n
    errors: list[BaseException] = []
    ended: set[int] = set()
    stop = [False]

    def body(i):
        def evaluate(points):
            with cond:
                asked[i] = points
                cond.notify_all()
                while i not in answers and not stop[0]:
                    cond.wait()
                if stop[0]:
                    raise _Stopped
                return answers.pop(i)
        try:
            results[i] = searches[i](evaluate)
        except _Stopped:
            pass
        except BaseException as exc:  # handed to the caller's thread, raised there
            with cond:
                errors.append(exc)
        finally:
            with cond:
                ended.add(i)
                cond.notify_all()

    threads = [threading.Thread(target=body, args=(i,), daemon=True,
                                name=f"quadtrack-search-{i}") for i in range(n)]
    for t in threads:
        t.start()
    try:
        while True:
            with cond:
                while not errors and len(asked) + len(ended) < n:
                    cond.wait(_POLL_S)
                if errors:
                    raise errors[0]
                if len(ended) == n:
                    break
                todo = dict(asked)
                asked.clear()
            got = dispatch(todo)  # outside the lock: the searches wait for it anyway
            with cond:
                answers.update(got)
                cond.notify_all()
    finally:
        with cond:
            stop[0] = True
            cond.notify_all()
        for t in threads:
            t.join()
    return results
