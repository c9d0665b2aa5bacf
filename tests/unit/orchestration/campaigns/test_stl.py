"""Requirements in STL, Sobol' indices and the falsifier's search (issue 22): the pure parts,
on signals and functions whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.campaigns import requirements as rq
from quadtrack.orchestration.campaigns import search, sensitivity
from quadtrack.orchestration.cosim import Results

DT = 0.01
STOP = 8.0
CONVERGES = rq.Requirement("converges", "eventually[0,2] (always (abs(rho_error) <= band))")


def record(rho: np.ndarray, t: np.ndarray | None = None) -> Results:
    """A run whose quadrotor is ``rho`` m from a target at the origin, along x."""
    t = np.arange(rho.size) * DT if t is None else t
    z = np.zeros_like(t)
    cols = {"time": t, "x": rho, "y": z, "z": z, "target_x": z, "target_y": z, "target_z": z}
    return Results(list(cols), np.column_stack(list(cols.values())))


def converges(res: Results) -> float:
    return rq.evaluate([CONVERGES], res, 2.0, 0.02, DT)["req.converges"]


# -- requirements --------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(amp=st.floats(0.05, 1.0), tau=st.floats(0.05, 2.0), omega=st.floats(0.0, 12.0),
       bump_at=st.floats(0.0, 7.9), bump=st.floats(-0.06, 0.06), offset=st.floats(-0.03, 0.03))
def test_converges_sign_agrees_with_the_settle_metric(amp, tau, omega, bump_at, bump, offset):
    """Robustness > 0 exactly when metrics.settling_time (2 cm band) is below 2 s, on damped
    oscillations with a late bump and a steady offset."""
    t = np.arange(int(round(STOP / DT)) + 1) * DT
    rho = 2.0 + offset + amp * np.exp(-t / tau) * np.cos(omega * t)
    rho += bump * np.exp(-((t - bump_at) / 0.05) ** 2)
    res = record(rho, t)
    r = converges(res)
    ts = metrics.settling_time(t, rho - 2.0, 0.02)
    assert r != 0.0
    assert (r > 0) == (ts < 2.0), (r, ts)
    # the margin: the worst |ρ − ρd| from the best start ≤ 2 s, to the end, below the band
    err = np.abs(rho - 2.0)
    tail = np.maximum.accumulate(err[::-1])[::-1]
    assert r == pytest.approx(0.02 - tail[: int(round(2.0 / DT)) + 1].min(), abs=1e-12)


def test_requirement_on_a_real_settle_and_a_late_one():
    t = np.arange(801) * DT
    fast = record(2.0 + 0.5 * np.exp(-3 * t), t)  # in the band from 1.06 s
    slow = record(2.0 + 0.5 * np.exp(-1 * t), t)  # from 3.22 s
    assert converges(fast) == pytest.approx(0.02 - 0.5 * math.exp(-6.0), rel=1e-9)
    assert converges(slow) == pytest.approx(0.02 - 0.5 * math.exp(-2.0), rel=1e-9)
    keep = rq.Requirement("keep", "always (rho >= rho_min)")
    v = rq.evaluate([keep], slow, 2.0, 0.02, DT)["req.keep"]
    assert v == pytest.approx(2.0 + 0.5 * math.exp(-8.0) - rq.constants(2.0, 0.02)["rho_min"])


def test_windows_are_cut_at_the_end_of_a_short_record():
    """A bounded window past the end sees only the recorded samples."""
    t = np.arange(101) * DT  # 1 s
    res = record(2.0 + 0.5 * np.exp(-3 * t), t)
    req = rq.Requirement("r", "always[0,4] (rho <= 2.6)")
    assert rq.evaluate([req], res, 2.0, 0.02, DT)["req.r"] == pytest.approx(0.1)
    ev = rq.Requirement("e", "eventually[0,4] (rho <= 2.0)")  # never within the second
    assert rq.evaluate([ev], res, 2.0, 0.02, DT)["req.e"] == pytest.approx(-0.5 * math.exp(-3))


NAMES = {"sys": ["time", "x", "y", "z", "target_x", "target_y", "target_z", "phi", "theta",
                 "psi", "phi_d", "theta_d", "psi_d", "U1", "Other.rho"]}


def parse(*entries, stop=STOP):
    return rq.parse(list(entries), NAMES, stop_time=stop, period=DT, rho_d=2.0, band=0.02)


def test_parse_accepts_signals_derived_and_constants():
    reqs = parse({"name": "a", "stl": "always (att_error <= 0.5 and U1 > 0)",
                  "description": "why"},
                 {"name": "b", "stl": "always[0,8] (rho >= rho_min)"})
    assert [r.column for r in reqs] == ["req.a", "req.b"]
    assert rq.signal_names(NAMES["sys"]) >= {"U1", "phi", "rho", "e_psi"}
    assert "Other.rho" not in rq.signal_names(NAMES["sys"])


@pytest.mark.parametrize("entry, message", [
    ({"name": "a", "stl": "always (foo > 1)"}, "unknown signal 'foo' in system sys"),
    ({"name": "a", "stl": "eventually (rho >"}, "Syntax ERROR"),
    ({"name": "a", "stl": "always[0,0.005] (rho > 1)"}, "multiple of the sampling period"),
    ({"name": "a", "stl": "always[0,9] (rho > 1)"}, "looks 9 s ahead, past the runs' stop_time"),
    ({"name": "a", "stl": "always[2,1] (rho > 1)"}, "cannot be evaluated"),
    ({"name": "a", "stl": "always[0ms,500ms] (rho > 1)"}, "written without a unit"),
    ({"name": "a b", "stl": "rho > 1"}, "must be an identifier"),
    ({"name": "a"}, "stl = \"...\" (an STL formula) is missing"),
    ({"name": "a", "stl": "rho > 1", "horizon": 2}, "unknown key(s) horizon"),
])
def test_parse_refuses_bad_requirements(entry, message):
    with pytest.raises(rq.RequirementError) as exc:
        parse(entry)
    assert message in str(exc.value)


def test_parse_refuses_a_name_twice():
    with pytest.raises(rq.RequirementError, match="defined twice"):
        parse({"name": "a", "stl": "rho > 1"}, {"name": "a", "stl": "rho > 2"})


# -- Sobol' indices -------------------------------------------------------------------------


def ishigami(u: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    x = -math.pi + 2 * math.pi * u
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_exact(a: float = 7.0, b: float = 0.1):
    """Analytic first-order and total indices of the Ishigami function."""
    pi4, pi8 = math.pi ** 4, math.pi ** 8
    v = a * a / 8 + b * pi4 / 5 + b * b * pi8 / 18 + 0.5
    v1, v2, v13 = 0.5 * (1 + b * pi4 / 5) ** 2, a * a / 8, b * b * pi8 * (1 / 18 - 1 / 50)
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_indices_of_the_ishigami_function():
    u = sensitivity.saltelli_design(3, 2048, seed=7)
    assert u.shape == (2048 * 5, 3) and (u >= 0).all() and (u <= 1).all()
    s = sensitivity.indices(ishigami(u), ["x1", "x2", "x3"], seed=7)
    s1, st_ = ishigami_exact()
    for key, exact in (("S1", s1), ("ST", st_)):
        err = np.abs(s[key] - exact)
        assert (err < 0.03).all(), (key, s[key], exact)
        # the bootstrap interval is of the size of the error, not far below it
        assert (err <= 2 * s[f"{key}_conf"] + 0.005).all(), (key, err, s[f"{key}_conf"])
        assert (s[f"{key}_conf"] < 0.08).all()
    rows, skipped = sensitivity.table({("f", "y"): ishigami(u)}, ["x1", "x2", "x3"], 7)
    assert not skipped and [r["factor"] for r in rows] == ["x1", "x2", "x3"]
    top = sensitivity.largest_total(rows, "f", "y")
    assert [f for f, _, _ in top] == ["x1", "x2"]


def test_saltelli_blocks_do_not_depend_on_n_and_bad_outputs_have_no_indices():
    small, big = (sensitivity.saltelli_design(4, n, seed=3) for n in (16, 64))
    assert np.array_equal(small, big[: 16 * 6])
    # each block: A, AB^(1..D), B; AB^(j) is A with column j from B
    a, b = big[0], big[5]
    for j in range(4):
        expect = a.copy()
        expect[j] = b[j]
        assert np.array_equal(big[1 + j], expect)
    y = ishigami(np.c_[big[:, :3]])
    assert "no value in 1 of" in sensitivity.indices(np.r_[y[:-1], np.nan], list("abcd"), 1)
    assert "constant" in sensitivity.indices(np.ones(y.size), list("abcd"), 1)
    assert "not a whole design" in sensitivity.indices(y[:-1], list("abcd"), 1)


# -- the falsifier's search -----------------------------------------------------------------

PLANTED = np.array([0.83, 0.12, 0.61, 0.37])


def planted(u: np.ndarray) -> np.ndarray:
    """Robustness of a cheap 'system': negative only within 0.05 of PLANTED (a ball of 3e-5
    of the cube's volume, which 300 random points miss)."""
    return np.linalg.norm(u - PLANTED, axis=1) - 0.05


def test_falsifier_finds_a_planted_violation_that_random_sampling_misses():
    batches = []

    def evaluate(u):
        batches.append(len(u))
        return planted(u)

    found = search.differential_evolution(evaluate, 4, 300, seed=3)
    assert len(found.values) == 300 and sum(batches) == 300
    assert set(batches[:-1]) == {search.population_size(4, 300)}
    assert found.values[found.best] < -0.04  # near the bottom of the planted ball
    assert np.linalg.norm(found.points[found.best] - PLANTED) < 0.01
    assert found.first_violation is not None and found.first_violation < 200
    rand = search.random_search(planted, 4, 300, seed=3, batch=8)
    assert len(rand.values) == 300 and min(rand.values) > 0 and rand.first_violation is None


def test_search_is_deterministic_and_counts_a_missing_value_as_failed():
    a = search.differential_evolution(planted, 4, 120, seed=5)
    b = search.differential_evolution(planted, 4, 200, seed=5)
    assert a.values == b.values[:120]  # what resuming relies on
    assert all(np.array_equal(p, q) for p, q in zip(a.points, b.points[:120], strict=False))
    failed = search.differential_evolution(lambda u: np.full(len(u), np.nan), 2, 20, seed=1)
    assert failed.values == [-math.inf] * 20  # a run without a value counts as failed


