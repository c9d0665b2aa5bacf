"""The array STL evaluator (campaigns/stl.py) against rtamt, the reference, as requirements.py
builds it: random formulas of the fragment on random traces of several worlds (hypothesis),
rtamt's own grouping and window rules on hand-made cases, the sliding extrema against their
definition, the refusals, and the fallback of requirements.evaluate_many."""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, reject, settings
from hypothesis import strategies as st
from rtamt.exception.exception import RTAMTException

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.campaigns import requirements as rq
from quadtrack.orchestration.campaigns import stl
from quadtrack.orchestration.cosim import Results

CONSTS = rq.constants(2.0, 0.02)
SIGNALS = ("a", "b", "c")
TOL = 1e-12


def reference(text: str, sig: dict[str, np.ndarray], period: float) -> np.ndarray:
    """rtamt's robustness at t = 0 of every world (NaN where it raises)."""
    worlds, n = next(iter(sig.values())).shape
    t = np.arange(n) * period
    out = []
    for w in range(worlds):
        try:
            out.append(rq.robustness(rq.Requirement("r", text), t,
                                     {k: v[w] for k, v in sig.items()}, CONSTS, period))
        except (*rq.DOMAIN_ERRORS, IndexError):
            out.append(math.nan)
    return np.array(out)


def close(got, want) -> bool:
    """Equal within TOL, infinities of one sign equal."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    with np.errstate(invalid="ignore"):
        same = (got == want) | (np.abs(got - want) <= TOL)
    return bool(same.all())


# -- random formulas of the fragment -------------------------------------------------------

_CMP = ("<", "<=", ">", ">=", "==", "!==")
_ARITH = ("+", "-", "*", "/")
_LOGIC = ("and", "or", "implies", "&", "|", "->")


def _formula(draw, depth: int, n: int, period: float) -> tuple[str, bool]:
    """(text, is a bare signal), printed with parentheses only sometimes: both parsers read
    the same text, so a tree regrouped by rtamt's precedences is still compared like for
    like."""
    paren = draw(st.booleans())
    kinds = ["signal", "number", "constant"] + (["cmp", "arith", "logic", "not", "abs",
                                                 "temporal", "temporal"] if depth else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "signal":
        return draw(st.sampled_from(SIGNALS)), True
    if kind == "number":
        v = draw(st.sampled_from([0, 1, -1, 2, 0.5, -0.25, 3.75, 1e-3]))
        return repr(v) if isinstance(v, float) else str(v), False
    if kind == "constant":
        return draw(st.sampled_from(list(CONSTS))), False
    if kind == "not":
        child = _formula(draw, depth - 1, n, period)[0]
        return f"{draw(st.sampled_from(['not ', '!']))}({child})", False
    if kind == "abs":
        return f"abs({_formula(draw, depth - 1, n, period)[0]})", False
    if kind == "temporal":
        op = draw(st.sampled_from(["always", "eventually", "G", "F"]))
        child, bare = _formula(draw, depth - 1, n, period)
        if draw(st.booleans()):
            low = draw(st.integers(0, n + 2))
            high = draw(st.integers(low, low + n + 2))
            if bare and high >= n:  # rtamt's own way there (stl.Unsupported): kept apart
                high = n - 1
                low = min(low, high)
            p = Decimal(repr(period))
            sep = draw(st.sampled_from([",", ", ", ":"]))
            op += f"[{format(p * low, 'f')}{sep}{format(p * high, 'f')}]"
        space = " " if op[-1] != "]" or draw(st.booleans()) else ""
        return f"{op}{space}({child})" if paren or not bare else f"{op} {child}", False
    left = _formula(draw, depth - 1, n, period)[0]
    right = _formula(draw, depth - 1, n, period)[0]
    op = draw(st.sampled_from({"cmp": _CMP, "arith": _ARITH, "logic": _LOGIC}[kind]))
    text = f"{left} {op} {right}"
    return (f"({text})" if paren else text), False


@st.composite
def cases(draw):
    period = draw(st.sampled_from([0.01, 0.1, 0.25, 1.0, 0.001, 0.5]))
    n = draw(st.integers(2, 30))  # rtamt fails on one sample (its `duration` is unset)
    worlds = draw(st.integers(1, 4))
    text, _ = _formula(draw, draw(st.integers(1, 4)), n, period)
    values = st.one_of(st.sampled_from([0.0, 1.0, -1.0, 2.0, 0.02]),
                       st.floats(-5, 5, allow_nan=False, allow_infinity=False))
    sig = {s: np.array(draw(st.lists(values, min_size=worlds * n, max_size=worlds * n)),
                       dtype=float).reshape(worlds, n) for s in SIGNALS}
    return text, sig, period


def _check_case(text, sig, period):
    try:  # a text rtamt refuses (its parser reports an ambiguity) never reaches a run
        rq.horizon(text, SIGNALS, CONSTS)
    except RTAMTException:
        reject()
    f = stl.compile(text, CONSTS, period)
    got = f.robustness(sig, sig['a'].shape)
    want = reference(text, {k: sig[k] for k in f.signals} or sig, period)
    ok = ~got.deferred
    event("some world deferred" if got.deferred.any() else "no world deferred")
    assert close(got.values[ok], want[ok]), (text, got.values, want)
    # on finite traces a NaN comes from a division or from the infinity of a window that
    # starts past the end (inf - inf): nothing else defers
    assert "/" in text or "[" in text or not got.deferred.any(), text


@pytest.mark.slow
@settings(max_examples=1200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_random_formulas_equal_rtamt(case):
    """≥ 1000 random formulas of the fragment on random traces of 1-4 worlds: the array
    evaluator's robustness equals rtamt's within 1e-12 on every world it does not defer
    (about 1 % of the cases defer a world: `--hypothesis-show-statistics`)."""
    _check_case(*case)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_random_formulas_equal_rtamt_quick(case):
    """The default tier's small version of the test above."""
    _check_case(*case)


# -- rtamt's rules, case by case -------------------------------------------------------------

RAMP = {"a": np.array([[1.0, 2.0, 3.0, 4.0, 5.0]]), "b": np.array([[2.0, 2.0, 2.0, 2.0, 2.0]]),
        "c": np.array([[4.0, 4.0, 4.0, 4.0, 4.0]])}


@pytest.mark.parametrize(("text", "value"), [
    ("a - b + c", 1 - (2 + 4)),            # + binds tighter than -
    ("a - b - c", (1 - 2) - 4),            # left to right
    ("a / b * c", 1 / (2 * 4)),            # * binds tighter than /
    ("a * b / c", (1 * 2) / 4),
    ("a <= b", 2 - 1), ("a < b", 2 - 1), ("a >= b", 1 - 2), ("a > b", 1 - 2),
    ("a == b", -1.0), ("a !== b", 1.0),
    ("not a >= 1 and b >= 3", min(-(1 - 1), 2 - 3)),  # not takes the comparison only
    ("always a >= 3 or b >= 1", max(1 - 3, 2 - 1)),   # always takes the comparison only
    ("a >= 2 implies b >= 1", max(-(1 - 2), 1)),
    ("always[0.25, 0.5] (a >= 0)", 2.0),   # samples 1..2 at 0.25 s
    ("eventually[0.25, 0.5] (a >= 0)", 3.0),
    ("always[0.75, 5] (a >= 0)", 4.0),     # cut at the last sample (1 s)
    ("eventually[0.75, 5] (a >= 0)", 5.0),
    ("always[1.25, 2] (a >= 0)", math.inf),  # starts past the end
    ("eventually[1.25, 2] (a >= 0)", -math.inf),
    ("always[1,1] a", 5.0), ("G a", 1.0), ("F a", 5.0),
    ("eventually[0, 0.5] (always (a >= 2))", -1.0 + 2.0),
    ("a >= -1", 2.0), ("abs(0 - a) >= rho_d", -1.0),
])
def test_grouping_and_windows_are_rtamts(text, value):
    """rtamt's grouping (its grammar's precedences), comparisons and window rules: the
    number by hand, and rtamt's own."""
    got = stl.compile(text, CONSTS, 0.25).robustness(RAMP)
    assert close(got.values, [value])
    assert close(reference(text, RAMP, 0.25), [value])


def test_sliding_equals_its_definition():
    """Every window (low, high), past the end included, for records of 1-40 samples:
    van Herk / Gil-Werman equals the minimum (maximum) over the window."""
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 7, 19):
        x = rng.integers(-3, 4, size=(3, n)).astype(float)  # ties too
        for low in range(n + 2):
            for high in range(low, n + 3):
                for red, fill in ((np.minimum, np.inf), (np.maximum, -np.inf)):
                    want = np.array([[red.reduce(x[w, i + low:i + high + 1])
                                      if i + low < n else fill for i in range(n)]
                                     for w in range(3)])
                    got = stl.sliding(x, low, high, red, fill)
                    assert np.array_equal(got, want), (n, low, high)
                    assert np.array_equal(stl.sliding(x, low, high, red, fill, 1),
                                          want[:, :1])


@pytest.mark.parametrize(("text", "why"), [
    ("a until b", "until"), ("historically a", "historically"), ("sqrt(a) >= 0", "sqrt"),
    ("always[0,1s] a", "'1s'"), ("always[0, rho_d] a", "bound 'rho_d'"),
    ("always[0, 0.333] (a >= 0)", "not a multiple"), ("always[1, 0] a", "reversed"),
    ("a >= 0 // note", "comment"), ("a.x >= 0", "fields"), ("a <-> b", "'<->'"),
    ("0 - - a", "sign of a number"), ("a >= 01", "leading zero"), ("(a >= 0", "expected )"),
    ("a >= 0)", "unexpected"), ("a b", "unexpected"),
])
def test_outside_the_fragment_says_why(text, why):
    with pytest.raises(stl.Unsupported, match=why.replace("(", r"\(").replace(")", r"\)")):
        stl.compile(text, CONSTS, 0.01)


def test_bad_signals_are_usage_errors():
    f = stl.compile("always (a >= b)", CONSTS, 1.0)
    with pytest.raises(UsageError, match="reads the signal 'b'"):
        f.robustness({"a": RAMP["a"]})
    with pytest.raises(UsageError, match="expected \\(worlds, samples\\)"):
        f.robustness({"a": RAMP["a"][0], "b": RAMP["b"][0]})
    with pytest.raises(UsageError, match="shapes differ"):
        f.robustness({"a": RAMP["a"], "b": RAMP["b"][:, :3]})
    with pytest.raises(UsageError, match="not given"):
        stl.compile("1 >= 0", CONSTS, 1.0).robustness({})


def test_why_not_reads_the_text_without_a_period():
    assert stl.why_not("eventually[0,2] (always (abs(rho_error) <= band))", CONSTS) is None
    assert "until" in stl.why_not("a until b", CONSTS)


def test_a_bare_signal_window_past_the_end_is_rtamts():
    """rtamt extends the signal's own list there, and a later use of it fails: that
    evaluation is refused, so requirements.py asks rtamt."""
    f = stl.compile("always[0,10] a and a >= 0", CONSTS, 1.0)
    with pytest.raises(stl.Unsupported, match="past the end"):
        f.robustness(RAMP)
    with pytest.raises(IndexError):  # what rtamt does with it
        rq.robustness(rq.Requirement("r", "always[0,10] a and a >= 0"), np.arange(5.0),
                      {"a": RAMP["a"][0]}, CONSTS, 1.0)


def test_nan_and_division_by_zero_are_deferred():
    sig = {"a": np.array([[1.0, math.nan, 3.0], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]),
           "b": np.array([[1.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])}
    got = stl.compile("always (a / b >= 0)", CONSTS, 1.0).robustness(sig)
    assert got.deferred.tolist() == [True, True, False]
    assert got.values[2] == 1.0
    # a NaN no window at t = 0 reaches changes nothing: not deferred
    got = stl.compile("eventually[0,0] (a >= 0)", CONSTS, 1.0).robustness(sig)
    assert not got.deferred.any() and got.values.tolist() == [1.0, 1.0, 1.0]


# -- requirements.evaluate_many: the fallback ----------------------------------------------

def _runs(rhos) -> list[Results]:
    t = np.arange(len(rhos[0])) * 0.01
    z = np.zeros_like(t)
    out = []
    for rho in rhos:
        cols = {"time": t, "x": rho, "y": z, "z": z, "target_x": z, "target_y": z,
                "target_z": z, "U1": rho - 2.0}
        out.append(Results(list(cols), np.column_stack(list(cols.values()))))
    return out


def test_evaluate_many_falls_back_to_rtamt_and_equals_one_by_one():
    """A formula outside the fragment (sqrt) and a run the evaluator defers (a division by
    zero) are rtamt's: values and errors equal evaluating every run on its own with rtamt."""
    t = np.arange(201) * 0.01
    rhos = [2.0 + 0.3 * np.exp(-t / tau) * np.cos(5 * t) for tau in (0.1, 0.3, 1.0)]
    rhos.append(np.where(t < 1, 2.5, 2.0))  # U1 = 0 from 1 s on: a division by zero
    reqs = (rq.Requirement("conv", "eventually[0,1] (always (abs(rho_error) <= band))"),
            rq.Requirement("root", "sqrt(abs(U1)) <= 1"),
            rq.Requirement("ratio", "always (rho / U1 >= -1000)"))
    runs = _runs(rhos)
    values, errors = rq.evaluate_many(reqs, [*runs, None], 2.0, 0.02, 0.01)
    assert values[-1] == {} and errors[-1] == []
    for res, v in zip(runs, values, strict=False):
        for r in reqs:
            sig = {n: rq.derived(res, n, 2.0) if n in rq.DERIVED else res[n]
                   for n in rq.used(r.stl, rq.signal_names(res.names))}
            try:
                want = rq.robustness(r, res.time, sig, CONSTS, 0.01)
            except ZeroDivisionError:
                want = math.nan
            assert close(v[r.column], want) or (math.isnan(want) and math.isnan(v[r.column]))
    assert "float division by zero" in errors[3][0] and not any(errors[:3])
    ref, ref_errors = rq.evaluate_many(reqs, runs, 2.0, 0.02, 0.01, reference=True)
    assert ref_errors == errors[:4]
    for v, w in zip(values, ref, strict=False):
        assert all(close(v[k], w[k]) or (math.isnan(v[k]) and math.isnan(w[k])) for k in w)
    assert rq.fallback_reason(reqs[1].stl) and rq.fallback_reason(reqs[0].stl) is None


def test_the_report_names_the_requirements_rtamt_evaluated():
    from quadtrack.orchestration.campaigns.report import requirements_section

    c = {"system": np.array(["s", "s"]), "sample": np.array([0, 1]),
         "status": np.array(["ok", "ok"]), "req.fast": np.array([0.1, -0.2]),
         "req.slow": np.array([0.3, 0.4])}
    reqs = [{"name": "fast", "stl": "always (rho >= rho_min)"},
            {"name": "slow", "stl": "historically (rho >= rho_min)"}]
    lines = requirements_section(c, ["s"], {}, reqs).splitlines()
    assert "rtamt" not in lines[0]
    assert "evaluated by rtamt" in lines[1] and "historically" in lines[1]
