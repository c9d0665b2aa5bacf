"""STL at its edges (issue 28): a formula too large or too deep for rtamt's recursion, time
bounds before 0 or reversed, arithmetic out of its domain at parse time and on a run, a spec
with a byte-order mark, and the falsifier's budget and seed."""

from __future__ import annotations

import math
import tracemalloc
from types import SimpleNamespace

import numpy as np
import pytest

from quadtrack import UsageError
from quadtrack.orchestration.campaigns import requirements as rq
from quadtrack.orchestration.campaigns import search
from quadtrack.orchestration.campaigns.sampling import unit_design
from quadtrack.orchestration.cosim import Results

DT = 0.01
NAMES = {"sys": ["time", "x", "y", "z", "target_x", "target_y", "target_z", "U1"]}


def parse(stl: str, stop: float = 8.0):
    return rq.parse([{"name": "r", "stl": stl}], NAMES, stop_time=stop, period=DT, rho_d=2.0,
                    band=0.02)


@pytest.mark.parametrize(("stl", "words"), [
    ("(" * 3000 + "U1 > 0" + ")" * 3000, "more than 4000"),
    ("(" * 150 + "U1 > 0" + ")" * 150, "parentheses nested 150 deep, more than 100"),
    (" and ".join(["U1 > 0"] * 3000), "characters, more than 4000"),
    ("&".join(["U1>0"] * 500), "tokens (names, numbers, operators), more than 400"),
])
def test_a_formula_too_large_for_the_parser_is_refused_in_one_line(stl, words):
    # each of these was a RecursionError out of rtamt
    with pytest.raises(rq.RequirementError) as info:
        parse(stl)
    assert str(info.value).startswith("requirement 'r': ") and words in str(info.value)


def test_a_formula_within_the_bounds_still_parses():
    assert parse("(" * 100 + "U1 > 0" + ")" * 100)[0].name == "r"
    assert parse(" and ".join(["U1 > 0"] * 100))[0].name == "r"


@pytest.mark.parametrize(("stl", "words"), [
    ("always[-1,0.5] (rho > 1)", "the time bounds [-1,0.5] start before 0"),
    ("eventually[ -0.5 , 1 ] (rho > 1)", "start before 0"),
    ("always[0.5,0.2] (rho > 1)", "cannot be evaluated: the time bounds [0.5,0.2] are reversed"),
    ("always (eventually[3, 1e400] (rho > 1))", "are not finite"),
])
def test_time_bounds_are_ordered_and_not_negative(stl, words):
    with pytest.raises(rq.RequirementError) as info:
        parse(stl)
    assert words in str(info.value)


def test_bounds_at_the_edges_are_fine():
    assert parse("always[0,0] (rho > 1)") and parse("always[0.5,0.5] (rho > 1)")
    assert parse("always[0:2] (rho > 1)")  # rtamt's other form


@pytest.mark.parametrize(("stl", "words"), [
    ("always (sqrt(0 - U1) > 0)", "math domain error"),
    ("always (exp(1000 * U1) > 0)", "math range error"),
    ("always (pow(0 - U1, 0.5) > 0)", "math domain error"),
])
def test_arithmetic_out_of_its_domain_at_parse_time(stl, words):
    with pytest.raises(rq.RequirementError) as info:
        parse(stl)
    text = str(info.value)
    assert "cannot be evaluated on a constant record of ones" in text and words in text
    assert "\n" not in text


def run(x: np.ndarray) -> Results:
    t = np.arange(x.size) * DT
    z = np.zeros_like(t)
    cols = {"time": t, "x": x, "y": z, "z": z, "target_x": z, "target_y": z, "target_z": z,
            "U1": 1.0 - t}
    return Results(list(cols), np.column_stack(list(cols.values())))


def test_a_requirement_that_cannot_be_evaluated_on_a_run_is_its_own_error():
    # U1 = 1 - t goes negative after 1 s: sqrt fails on this run, not at parse time; the
    # other requirement still has its value, and the run is not "failed"
    reqs = (*parse("always (sqrt(U1) >= 0)"), rq.Requirement("near", "always[0,2] (rho >= 0.5)"))
    errors: list[str] = []
    got = rq.evaluate(reqs, run(np.full(301, 0.75)), 2.0, 0.02, DT, errors)
    assert math.isnan(got["req.r"])
    assert got["req.near"] == pytest.approx(0.25, abs=1e-15)
    assert errors == ["requirement 'r' cannot be evaluated on this run: math domain error"]
    # on a run where U1 stays positive it has its value
    short = run(np.full(51, 0.75))
    assert rq.evaluate(reqs, short, 2.0, 0.02, DT)["req.r"] == pytest.approx(math.sqrt(0.5))


def test_a_spec_with_a_byte_order_mark_is_read(tmp_path):
    from quadtrack.orchestration.campaigns.spec import SpecError, load_spec

    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfname = 1\n")
    with pytest.raises(SpecError) as info:  # read past the mark: the spec's own error now
        load_spec(path)
    assert "Invalid statement" not in str(info.value) and "line 1, column 1" not in str(info.value)


def test_the_random_baseline_is_drawn_a_batch_at_a_time():
    seen = []

    def evaluate(u):
        seen.append(u.copy())
        return np.ones(len(u))

    out = search.random_search(evaluate, 3, 50, seed=7, batch=8)
    assert [len(u) for u in seen] == [8] * 6 + [2]
    # the same points as the spec's whole random design, bit for bit
    assert np.array_equal(np.vstack(seen), unit_design("random", 3, 50, 7))
    assert len(out.values) == 50

    class Enough(Exception):
        pass

    def first(u):
        raise Enough

    tracemalloc.start()
    with pytest.raises(Enough):  # a budget of 1e9 allocates one batch, not 1e9 x dims
        search.random_search(first, 4, 10**9, seed=1, batch=8)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2**20


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"budget": 10**9}, "--budget: 1e+09 samples, more than the limit of 1e+06 samples"),
    ({"budget": 0}, "--budget: 0 is not a whole number >= 1"),
    ({"budget": 5, "seed": -1}, "--seed: -1 is not a whole number >= 0"),
    ({"budget": 5, "seed": 1.5}, "--seed: 1.5 is not a whole number >= 0"),
])
def test_falsify_checks_its_budget_and_seed_before_it_starts(kwargs, words, tmp_path):
    from quadtrack.orchestration.campaigns.falsify import falsify

    # only what falsify reads before its checks
    spec = SimpleNamespace(path="spec.toml", seed=0, systems=(SimpleNamespace(name="a"),),
                           requirements=(rq.Requirement("r", "always (rho > 0)"),))
    with pytest.raises(UsageError) as info:
        falsify(spec, "r", tmp_path / "f", **kwargs)
    assert str(info.value).startswith(words), str(info.value)
    assert not (tmp_path / "f").exists()
