"""The ARCH-COMP protocol's statistics (issue 30): on a planted requirement whose violating
fraction of the box is known exactly, the falsification rate and the simulations to the first
violation of uniform random sampling follow their known laws; Fisher's and the Mann-Whitney
tests against the formulas; the validation CSV reads back bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import arch, search

P = 0.02  # the violating fraction of the box: u0 < P
BUDGET = 60


def planted(u: np.ndarray) -> np.ndarray:
    """Robustness negative exactly on the slab u0 < P (a fraction P of the unit cube)."""
    return u[:, 0] - P


def _runs(n: int, seed0: int) -> arch.MethodStats:
    runs = []
    for r in range(n):
        got = search.random_search(planted, 3, BUDGET, seed0 + r, batch=6,
                                   stop_at_violation=True)
        pts = [{"a": p[0], "b": p[1], "c": p[2]} for p in got.points]
        runs.append(arch.summarize(got.values, np.full(len(got.values), 0.01), pts, BUDGET))
    return arch.MethodStats("random", BUDGET, tuple(runs))


def test_random_sampling_on_a_known_fraction_follows_the_geometric_law():
    st = _runs(200, 1000)
    q = 1 - (1 - P) ** BUDGET  # P(a run falsifies) = 0.702
    sd = math.sqrt(q * (1 - q) / 200)
    assert abs(st.fr - q) < 3 * sd  # k ~ Binomial(200, q)
    # the simulations to the first violation, given one within the budget: a truncated
    # geometric law, its mean sum(k p (1-p)^(k-1), k <= n) / q
    k = np.arange(1, BUDGET + 1)
    pk = P * (1 - P) ** (k - 1) / q
    mean = float((k * pk).sum())
    sd_mean = math.sqrt(float(((k - mean) ** 2 * pk).sum()) / st.k)
    assert abs(st.mean_simulations - mean) < 3 * sd_mean
    median = int(k[np.searchsorted(np.cumsum(pk), 0.5)])
    assert abs(st.median_simulations - median) <= 4
    # each falsified run's counterexample is a violating point, the first one it met
    for r in st.runs:
        if r.falsified:
            assert r.values["a"] < P and r.best == r.values["a"] - P
            assert r.time_s == pytest.approx(0.01 * r.simulations)
        else:  # the whole budget, none violating
            assert r.best > 0 and r.time_s == pytest.approx(0.01 * BUDGET)


def test_a_run_stops_at_its_first_violating_batch():
    got = search.random_search(planted, 3, BUDGET, 7, batch=6, stop_at_violation=True)
    first = got.first_violation
    assert first is not None and len(got.values) == (first // 6 + 1) * 6
    full = search.random_search(planted, 3, BUDGET, 7, batch=6)
    assert full.values[:len(got.values)] == got.values and len(full.values) == BUDGET
    de = search.differential_evolution(planted, 3, 300, 4, stop_at_violation=True)
    size = search.population_size(3, 300)
    assert de.first_violation is not None and len(de.values) % size == 0
    assert de.first_violation >= len(de.values) - size  # in the last batch it ran


def _stats(sims, budget=100):
    runs = tuple(arch.RunSummary(s, -1.0 if s else 1.0, 0.0, {"a": 0.0} if s else None)
                 for s in sims)
    return arch.MethodStats("m", budget, runs)


def test_fisher_and_mann_whitney_against_their_formulas():
    a = _stats([3, 5, 8, 2, 9, 4, 6, 7, 5, None])  # 9 of 10
    b = _stats([40, None, None, 77, None, None, 12, None, None, None])  # 3 of 10
    assert (a.k, a.fr, b.k) == (9, 0.9, 3)
    assert a.mean_simulations == pytest.approx(49 / 9) and a.median_simulations == 5
    assert b.ranked == [40, 101, 101, 77, 101, 101, 12, 101, 101, 101]
    c = arch.compare(a, b)

    # two-sided Fisher: the hypergeometric tables at most as likely as the one seen
    def h(x):
        return math.comb(10, x) * math.comb(10, 12 - x) / math.comb(20, 12)

    seen = h(9)
    assert c.fisher_p == pytest.approx(sum(h(x) for x in range(2, 11) if h(x) <= seen * (1 + 1e-9)))
    # U from its definition (pairs a < b, ties half), the p-value's normal law with ties
    ra, rb = np.array(a.ranked), np.array(b.ranked)
    u = float(((ra[:, None] < rb[None, :]) + 0.5 * (ra[:, None] == rb[None, :])).sum())
    assert u == 93.5  # a is faster in nearly every pair
    assert c.mannwhitney_p < 0.002
    same = arch.compare(_stats([None] * 10), _stats([None] * 10))
    assert same.fisher_p == 1.0 and math.isnan(same.mannwhitney_p)


def test_the_validation_csv_reads_back():
    runs = (arch.RunSummary(4, -0.25, 1.5, {"x": 0.1 + 0.2, "y": 1e-17}),
            arch.RunSummary(None, 0.5, 3.25, None))
    st = arch.MethodStats("de", 50, runs)
    text = arch.validation_csv("pcstsm", "converges", st, ["x", "y"])
    assert text.splitlines()[0] == "system,property,simulations,time,falsified,input"
    rows = arch.read_validation_csv(text)
    assert rows[0]["input"] == [0.1 + 0.2, 1e-17]  # bit for bit
    assert (rows[0]["simulations"], rows[0]["falsified"], rows[0]["time"]) == (4, True, 1.5)
    assert (rows[1]["simulations"], rows[1]["falsified"], rows[1]["input"]) == (50, False, [])


def test_summaries_count_only_the_budget_and_a_failed_run_as_a_violation():
    s = arch.summarize([0.3, 0.2, -math.inf, -1.0], [1, 1, math.nan, 1],
                       [{"a": i} for i in range(4)], 4)
    assert (s.simulations, s.best, s.time_s, s.values) == (3, -math.inf, 2.0, {"a": 2})
    s = arch.summarize([0.3, 0.2, -1.0], [1, 1, 1], [{"a": i} for i in range(3)], 2)
    assert not s.falsified and s.best == 0.2 and s.time_s == 2.0


BALL = np.array([0.83, 0.12, 0.61, 0.37])


def ball(u: np.ndarray) -> np.ndarray:
    """Negative only within 0.05 of BALL: 3e-5 of the cube, which 300 random points miss."""
    return np.linalg.norm(u - BALL, axis=1) - 0.05


def test_cma_es_spends_its_budget_exactly_and_repeats_itself():
    def bowl(u):  # its minimum, -0.1, at (0.3, 0.7)
        return np.linalg.norm(u - [0.3, 0.7], axis=1) - 0.1

    a = search.cma_es(bowl, 2, 60, 5)
    b = search.cma_es(bowl, 2, 60, 5)
    assert len(a.values) == 60 and a.values == b.values  # what resuming relies on
    assert min(a.values) < -0.02 < np.median(a.values[:6])  # it closes in on the minimum
    stopped = search.cma_es(bowl, 2, 60, 5, stop_at_violation=True)
    assert stopped.values == a.values[:len(stopped.values)]
    assert stopped.first_violation >= len(stopped.values) - 6  # in its last generation
    failed = search.cma_es(lambda u: np.full(len(u), np.nan), 2, 20, seed=1)
    assert failed.values == [-math.inf] * 20  # a run without a value counts as failed


@pytest.mark.slow
def test_cma_es_falsifies_a_small_ball_in_every_run_where_random_sampling_does_not():
    cma = [search.cma_es(ball, 4, 300, s, stop_at_violation=True) for s in range(10)]
    rnd = [search.random_search(ball, 4, 300, s, 32, stop_at_violation=True)
           for s in range(10)]
    for r in cma:
        assert r.first_violation is not None
        assert np.linalg.norm(r.points[r.first_violation] - BALL) < 0.05
    assert sum(r.first_violation is not None for r in rnd) == 0


def test_differential_evolution_restarts_a_collapsed_population_until_its_budget():
    # every value equal: scipy calls the population converged after its first generation
    got = search.differential_evolution(lambda u: np.ones(len(u)), 3, 100, 1)
    assert len(got.values) == 100
    first = search.population_size(3, 100)
    assert not np.allclose(got.points[first], got.points[0])  # a new Latin hypercube


def test_runs_side_by_side_see_what_they_would_alone_in_one_call_per_generation():
    """search.side_by_side (falsify.py runs a method's R runs so): each run's evaluations are
    the ones it makes alone, bit for bit, and a round holds every unfinished run's batch, so
    R runs of G generations make max G calls instead of their sum."""
    runs = [lambda ev, s=s: search.differential_evolution(ev, 4, 120, s, stop_at_violation=True)
            for s in range(4)] + [
        lambda ev, s=s: search.cma_es(ev, 4, 60, s) for s in range(2)]
    alone = [r(ball) for r in runs]
    calls = []

    def dispatch(asked):
        calls.append(sorted(asked))
        return {i: ball(np.asarray(p)) for i, p in asked.items()}

    together = search.side_by_side(runs, dispatch)
    assert [t.values for t in together] == [a.values for a in alone]
    assert all(np.array_equal(np.asarray(t.points), np.asarray(a.points))
               for t, a in zip(together, alone, strict=True))
    size = search.population_size(4, 120)
    generations = [len(a.values) // size for a in alone[:4]] + [
        math.ceil(len(a.values) / (4 + int(3 * np.log(4)))) for a in alone[4:]]
    assert len(calls) <= max(generations) + 2 < sum(generations)  # + cma's cut last batches
    assert calls[0] == list(range(6))  # the first round: every run's first batch


def test_a_failing_search_or_dispatch_ends_every_run_and_is_raised():
    def dispatch(asked):
        return {i: planted(np.asarray(p)) for i, p in asked.items()}

    def broken(ev):
        ev(np.full((2, 3), 0.5))
        raise ValueError("search broke")

    runs = [lambda ev: search.random_search(ev, 3, 10_000, 1, 4), broken]
    with pytest.raises(ValueError, match="search broke"):
        search.side_by_side(runs, dispatch)

    def stopped(asked):
        raise KeyboardInterrupt  # a signal in the caller's thread, during a round

    with pytest.raises(KeyboardInterrupt):
        search.side_by_side([lambda ev: search.random_search(ev, 3, 100, 1, 4)] * 3, stopped)
    import threading
    assert not [t for t in threading.enumerate() if t.name.startswith("quadtrack-search")]
