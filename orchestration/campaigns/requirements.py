"""Requirements in Signal Temporal Logic, checked on every run (docs/campaigns.md).

A requirement is a named STL formula (rtamt's syntax) over the signals of one run: every
recorded output with a plain name (``x``, ``U1``, ``target_x``, ``phi_d`` ...), the derived
signals of :data:`DERIVED` that the metrics use (``rho``, the distance to the target, exists for
every system, 2-SMC included), and the constants of :func:`constants`. Its quantitative
robustness is a number in the unit of the compared signal: positive when the run satisfies the
formula (by that margin), negative when it violates it.

Time semantics: discrete time at the campaign's output interval (rtamt's offline discrete-time
monitor). The signals are the recorded samples, time bounds are in seconds and must be
multiples of the output interval, and the robustness is the formula's value at t = 0. A time
window that reaches past the end of the record is cut at the last sample (``always`` then asks
only of the recorded samples, ``eventually`` can only be met by them); :func:`parse` refuses a
bounded formula that looks past the stop time, so this happens only to unbounded ``always`` /
``eventually`` (which mean "to the end of the run") and to runs that failed early, whose
robustness is not evaluated (NaN).

Who evaluates: the array evaluator (stl.py) computes a formula of its fragment on every run of
a batch at once, equal to rtamt within 1e-12; rtamt is the reference, and evaluates a formula
outside the fragment (:func:`fallback_reason` says why) and a run the evaluator defers (a NaN,
a division by zero).
"""

from __future__ import annotations

import logging
import math
import re
from contextlib import contextmanager
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from quadtrack.contract.errors import UsageError
from quadtrack.controllers.apfpc import APFPC_POSITION_CONTROLLER

from ..analysis import metrics
from ..extras import require
from . import stl as arrays

#: Derived signals (name: unit, meaning). They win over a recorded output of the same name
#: (the APF&PC controller records a ``rho`` of its own: the same distance, bit for bit).
DERIVED = {
    "rho": "m: the distance to the target ‖P − P_d‖ (metrics.distance)",
    "rho_error": "m: ρ − ρd, with the spec's rho_d",
    "att_error": "rad: ‖Θ − Θd‖∞, the largest attitude error of the three axes",
    "e_phi": "rad: φ − φd, wrapped to (−π, π]",
    "e_theta": "rad: θ − θd, wrapped",
    "e_psi": "rad: ψ − ψd, wrapped",
}
#: The names of :func:`constants` (no signal takes them).
CONSTANTS = ("rho_d", "band", "rho_min", "rho_max")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_KEYS = {"name", "stl", "description"}
# a time bound with a unit (rtamt accepts `[0ms, 500ms]`): ours are seconds, plain numbers
_UNIT = re.compile(r"[\d.]\s*(s|ms|us|ns)\s*[,\]]")


#: The size of a formula rtamt is given: its parser and monitors recurse once per nesting
#: level and per operand of a chain (``a and b and ...``), so 400 of either ended in a
#: RecursionError; these bounds keep well below (200 of each were measured fine).
MAX_DEPTH = 100
MAX_TOKENS = 400
MAX_CHARS = 4000
_TOKENS = re.compile(r"[A-Za-z_]\w*|(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|\S")
# a time window: [low, high] (or rtamt's [low:high]) after a temporal operator
_BOUNDS = re.compile(r"\[\s*([^\[\],:]*?)\s*[,:]\s*([^\[\],:]*?)\s*\]")
#: What a formula's arithmetic raises on values outside its domain (``sqrt``/``pow`` of a
#: negative number, ``exp`` overflow, a division by zero).
DOMAIN_ERRORS = (ValueError, OverflowError, ZeroDivisionError, FloatingPointError)


class RequirementError(UsageError):
    """A [[requirement]] entry is malformed or names a signal the runs do not have."""


@dataclass(frozen=True)
class Requirement:
    """One named STL formula; ``column`` is its robustness column in runs.parquet."""

    name: str
    stl: str
    description: str = ""

    @property
    def column(self) -> str:
        return f"req.{self.name}"


def constants(rho_d: float, band: float) -> dict[str, float]:
    """Named numbers a formula may use: the spec's ``rho_d`` and ``band`` (m), and the APF&PC
    controller's ``rho_min`` and ``rho_max`` (m, its parameter defaults)."""
    apf = APFPC_POSITION_CONTROLLER.defaults()
    values = (rho_d, band, apf["rho_min"], apf["rho_max"])
    return {k: float(v) for k, v in zip(CONSTANTS, values, strict=True)}


def derived(res, name: str, rho_d: float, *, rho=None, attitude=None) -> np.ndarray:
    """One :data:`DERIVED` signal of a run's Results (samples,), or of runs stacked
    (runs, samples) when ``res[column]`` gives such arrays (the metrics are elementwise).
    ``rho``, ``attitude``: ``metrics.distance(res)`` and ``metrics.attitude_error(res)``
    computed before (:class:`Stacked` computes each once)."""
    if name in ("rho", "rho_error"):
        rho = metrics.distance(res) if rho is None else rho
        return rho if name == "rho" else rho - rho_d
    e = metrics.attitude_error(res) if attitude is None else attitude
    if name == "att_error":
        return np.max(np.abs(e), axis=1)
    return e[:, ("e_phi", "e_theta", "e_psi").index(name)]


def signal_names(recorded) -> set[str]:
    """The signals a formula may use, given the recorded column names of a system: the plain
    names (a ``Component.variable`` column is no STL identifier), not ``time``, and the
    derived ones."""
    plain = {n for n in recorded if _NAME.match(n)} - {"time", *CONSTANTS}
    return plain | set(DERIVED)


def used(stl: str, names) -> list[str]:
    """The names of ``names`` that the formula mentions, sorted."""
    return sorted(set(_TOKEN.findall(stl)) & set(names))


@contextmanager
def _quiet_rtamt():
    """rtamt logs a warning on the root logger for an undeclared name, then fails: we report
    the failure ourselves."""
    def drop(record):
        return "not explicitely declared" not in record.getMessage()

    root = logging.getLogger()
    root.addFilter(drop)
    try:
        yield
    finally:
        root.removeFilter(drop)


def _monitor(stl: str, variables: tuple[str, ...], consts: tuple[tuple[str, float], ...],
             period: float):
    rtamt = require("rtamt")

    spec = rtamt.StlDiscreteTimeSpecification()
    for v in variables:
        spec.declare_var(v, "float")
    for k, value in consts:
        spec.declare_const(k, "float", value)
    spec.spec = stl
    with _quiet_rtamt():
        spec.parse()
    # an exact period: the bounds' multiples are checked in rational arithmetic
    spec.set_sampling_period(Fraction(repr(period)), "s", 0.1)
    return spec


_MONITORS: dict[tuple, object] = {}


def _cached_monitor(stl, variables, consts, period):
    key = (stl, variables, consts, period)
    m = _MONITORS.get(key)
    if m is None:
        m = _MONITORS[key] = _monitor(stl, variables, consts, period)
    return m


def horizon(stl: str, variables, consts) -> float | None:
    """How far ahead (s) the formula looks from t = 0; None if it is unbounded (an ``always``
    or ``eventually`` without bounds, which reaches the end of the record)."""
    RTAMTException = require("rtamt.exception.exception").RTAMTException
    StlHorizon = require("rtamt.pastifier.stl.horizon").StlHorizon

    spec = _monitor(stl, tuple(variables), tuple(consts.items()), 1.0)
    try:
        return float(max(StlHorizon().visit(node) for node in spec.ast.specs))
    except RTAMTException:
        return None


def robustness(req: Requirement, time, signals: dict[str, np.ndarray], consts: dict[str, float],
               period: float) -> float:
    """rtamt's robustness of ``req`` at t = 0 on sampled ``signals`` (name: array over
    ``time``, s), in discrete time with the sampling ``period`` (s): the reference."""
    variables = tuple(used(req.stl, signals))
    mon = _cached_monitor(req.stl, variables, tuple(sorted(consts.items())), period)
    data = {"time": np.asarray(time, dtype=float).tolist()}
    for v in variables:
        data[v] = np.asarray(signals[v], dtype=float).tolist()
    return float(mon.evaluate(data)[0][1])


_FORMULAS: dict[tuple, object] = {}


def _array_formula(stl: str, consts: dict[str, float], period: float):
    """The array evaluator's formula for ``stl``, or the reason it cannot take it (cached)."""
    key = (stl, tuple(sorted(consts.items())), period)
    got = _FORMULAS.get(key)
    if got is None:
        try:
            got = arrays.compile(stl, consts, period)
        except arrays.Unsupported as exc:
            got = str(exc)
        _FORMULAS[key] = got
    return got


def fallback_reason(stl: str) -> str | None:
    """Why the array evaluator does not take the formula (rtamt evaluates it on every run),
    or None. The output interval aside: a bound that is not a multiple of it is refused by
    :func:`parse`."""
    return arrays.why_not(stl, CONSTANTS)


def stacked(runs, names, rho_d: float, cols: Stacked | None = None) -> dict[str, np.ndarray]:
    """The signals ``names`` (recorded or :data:`DERIVED`) of runs of one system and length,
    each an array (runs, samples): what the array evaluator reads. ``cols``: the runs'
    :class:`Stacked` columns, made before (what a derived signal computed there is reused)."""
    cols = Stacked(runs) if cols is None else cols
    return {n: cols.derived(n, rho_d) if n in DERIVED else cols[n] for n in names}


class Stacked:
    """The columns of runs of one system and length as arrays (runs, samples), each stacked
    once, and the :data:`DERIVED` signals computed from them once per ρd
    (:meth:`derived`): what the array evaluator, the metrics and a campaign's worker read
    (``stacked[name]``). A chunk's worker computes ρ and the attitude error here once for
    the figures, the requirements and the decimated ρ: they cost a run about 0.4 ms each
    time (the angle wrapping is sin, cos and arctan2 of three columns)."""

    def __init__(self, runs) -> None:
        self.runs = runs
        self.cols: dict[str, np.ndarray] = {}
        self._derived: dict[tuple[str, float | None], np.ndarray] = {}
        self._slabs = _slabs(runs)

    def __getitem__(self, name: str) -> np.ndarray:
        got = self.cols.get(name)
        if got is None:
            if self._slabs is None:
                got = np.stack([np.asarray(r[name], dtype=float) for r in self.runs])
            else:  # the same values, copied by one take per block of records
                c = self.runs[0].names.index(name)
                got = np.concatenate([base[at, :, c] for base, at in self._slabs])
            self.cols[name] = got
        return got

    def derived(self, name: str, rho_d: float) -> np.ndarray:
        """The :data:`DERIVED` signal ``name`` of the runs (runs, samples), computed once
        (:func:`derived`, elementwise: each row equals that run's own, bit for bit)."""
        key = (name, float(rho_d))
        got = self._derived.get(key)
        if got is None:
            distance = name in ("rho", "rho_error")
            got = self._derived[key] = derived(
                self, name, rho_d, rho=self._once("distance", metrics.distance) if distance
                else None, attitude=None if distance else
                self._once("attitude", metrics.attitude_error))
        return got

    def _once(self, what: str, metric) -> np.ndarray:
        """``metric(self)`` (a metrics function of the columns), computed once."""
        got = self._derived.get((what, None))
        if got is None:
            got = self._derived[(what, None)] = metric(self)
        return got


def _slabs(runs) -> list[tuple[np.ndarray, slice | np.ndarray]] | None:
    """The runs' records as (block, indices) when each is a whole slab ``block[i]`` of a 3-D
    float64 block (the batched runner's records of one call: a chunk's runs come from one
    or two), consecutive runs of one block together; None otherwise (a column is then
    stacked run by run, ~20 µs a run and column)."""
    out: list[tuple[np.ndarray, list[int]]] = []
    for r in runs:
        data = getattr(r, "data", None)
        base = getattr(data, "base", None)
        if not isinstance(base, np.ndarray) or base.ndim != 3 or base.dtype != np.float64 \
                or data.shape != base.shape[1:] or data.strides != base.strides[1:]:
            return None
        offset = data.__array_interface__["data"][0] - base.__array_interface__["data"][0]
        i, rest = divmod(offset, base.strides[0])
        if rest or not 0 <= i < base.shape[0]:
            return None
        if out and out[-1][0] is base:
            out[-1][1].append(i)
        else:
            out.append((base, [i]))
    # a block's whole range is read as a view (a strided copy), a part of it by a take
    return [(base, slice(at[0], at[-1] + 1) if at == list(range(at[0], at[-1] + 1)) else
             np.array(at)) for base, at in out] if out else None


def groups(runs) -> dict[tuple, list[int]]:
    """The indices of ``runs`` (Results, or None) by (length, column names): the runs that
    stack together; a None is in none."""
    out: dict[tuple, list[int]] = {}
    for i, res in enumerate(runs):
        if res is not None:
            out.setdefault((len(res), tuple(res.names)), []).append(i)
    return out


def evaluate_many(reqs, runs, rho_d: float, band: float, period: float, *,
                  reference: bool = False, stacks: dict | None = None):
    """The requirements of many runs at once: ``(values, errors)``, per run of ``runs``
    (Results, or None for a run without a record: ``{}`` and ``[]``) ``{req.column:
    robustness}`` and the lines of :func:`evaluate`'s ``errors``. Runs of one length and
    columns are stacked (runs, samples) and each formula of the fragment is computed on all
    of them in one call of the array evaluator; rtamt evaluates a formula outside it and a
    run it defers. ``reference``: rtamt evaluates everything, run by run (tests, the
    benchmark). ``stacks``: {group key of :func:`groups`: :class:`Stacked`} of these runs,
    read where it holds a group's and filled where not (the caller reuses the derived
    signals)."""
    RTAMTException = require("rtamt.exception.exception").RTAMTException

    runs = list(runs)
    values: list[dict[str, float]] = [{} for _ in runs]
    errors: list[list[str]] = [[] for _ in runs]
    if not reqs:
        return values, errors
    consts = constants(rho_d, band)
    stacks = {} if stacks is None else stacks
    for key, idx in groups(runs).items():
        group = [runs[i] for i in idx]
        known = signal_names(key[1])
        cols = stacks.get(key)
        if cols is None or len(cols.runs) != len(idx):
            cols = stacks[key] = Stacked(group)
        sig = stacked(group, {n for r in reqs for n in used(r.stl, known)}, rho_d, cols)
        for r in reqs:
            got = "the reference" if reference else _array_formula(r.stl, consts, period)
            if not isinstance(got, str):
                try:
                    got = got.robustness(sig, (len(idx), len(group[0])))
                except arrays.Unsupported as exc:  # this evaluation only: rtamt's way
                    got = str(exc)
            for j, i in enumerate(idx):
                if not isinstance(got, str) and not got.deferred[j]:
                    values[i][r.column] = float(got.values[j])
                    continue
                try:
                    values[i][r.column] = robustness(r, group[j].time,
                                                     {n: a[j] for n, a in sig.items()},
                                                     consts, period)
                except (*DOMAIN_ERRORS, RTAMTException, IndexError) as exc:
                    values[i][r.column] = math.nan
                    errors[i].append(f"requirement {r.name!r} cannot be evaluated on this "
                                     f"run: {_message(exc) or type(exc).__name__}")
    return values, errors


def evaluate(reqs, res, rho_d: float, band: float, period: float,
             errors: list | None = None) -> dict[str, float]:
    """``{req.column: robustness}`` of every requirement on one run's Results (only the
    signals the formulas use are computed; :func:`evaluate_many` with one run). A requirement
    that cannot be evaluated on this run (its arithmetic leaves its domain: ``sqrt`` of a
    negative signal, ``exp`` overflow, a division by zero) gets NaN and one line naming it in
    ``errors``: the requirement's error, not the run's."""
    values, errs = evaluate_many(reqs, [res], rho_d, band, period)
    if errors is not None:
        errors.extend(errs[0])
    return values[0]


def _check_size(stl: str, where: str) -> None:
    """RequirementError for a formula past :data:`MAX_CHARS`, :data:`MAX_TOKENS` or
    :data:`MAX_DEPTH` (found before rtamt, whose recursion would fail on it)."""
    if len(stl) > MAX_CHARS:
        raise RequirementError(f"{where}: the formula has {len(stl)} characters, more than "
                               f"{MAX_CHARS}")
    tokens = _TOKENS.findall(stl)
    if len(tokens) > MAX_TOKENS:
        raise RequirementError(f"{where}: the formula has {len(tokens)} tokens (names, "
                               f"numbers, operators), more than {MAX_TOKENS}; split it into "
                               "several requirements")
    depth = deepest = 0
    for tok in tokens:
        if tok in "([":
            depth += 1
            deepest = max(deepest, depth)
        elif tok in ")]":
            depth -= 1
    if deepest > MAX_DEPTH:
        raise RequirementError(f"{where}: parentheses nested {deepest} deep, more than "
                               f"{MAX_DEPTH}")


def _check_bounds(stl: str, where: str) -> None:
    """RequirementError for a time window ``[low, high]`` that is not 0 <= low <= high (in
    s); one rtamt cannot read is left to its parser."""
    from quadtrack.orchestration.cosim.validate import parse_number

    for m in _BOUNDS.finditer(stl):
        try:
            low, high = parse_number(m.group(1)), parse_number(m.group(2))
        except ValueError:
            continue
        if not (math.isfinite(low) and math.isfinite(high)):
            raise RequirementError(f"{where}: the time bounds {m.group(0)} are not finite")
        if low < 0:
            raise RequirementError(f"{where}: the time bounds {m.group(0)} start before 0 "
                                   "(bounds are seconds from now, 0 <= low <= high)")
        if low > high:
            raise RequirementError(f"{where} cannot be evaluated: the time bounds "
                                   f"{m.group(0)} are reversed (0 <= low <= high)")


def parse(entries, recorded: dict[str, list[str]], *, stop_time: float, period: float,
          rho_d: float, band: float) -> tuple[Requirement, ...]:
    """Check the spec's ``[[requirement]]`` tables against the recorded columns of every system
    (``{system: names}``) and the run settings; raises RequirementError naming the entry.

    Each formula is parsed by rtamt and evaluated once on a constant record of the run's
    length, so a syntax error, an unknown signal or a bound that is not a multiple of the
    output interval is found before anything runs.
    """
    if entries is None:
        return ()
    if not isinstance(entries, list):
        raise RequirementError("requirement: expected [[requirement]] tables")
    consts = constants(rho_d, band)
    out: list[Requirement] = []
    for i, e in enumerate(entries):
        where = f"[[requirement]] #{i + 1}"
        if not isinstance(e, dict):
            raise RequirementError(f"{where}: expected a table")
        extra = set(e) - _KEYS
        if extra:
            raise RequirementError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
        name, stl = e.get("name"), e.get("stl")
        if not isinstance(name, str) or not _NAME.match(name):
            raise RequirementError(f"{where}: name = {name!r} must be an identifier "
                                   "(letters, digits, _)")
        where = f"requirement {name!r}"
        if any(r.name == name for r in out):
            raise RequirementError(f"{where} is defined twice")
        if not isinstance(stl, str) or not stl.strip():
            raise RequirementError(f"{where}: stl = \"...\" (an STL formula) is missing")
        description = e.get("description", "")
        if not isinstance(description, str):
            raise RequirementError(f"{where}: description must be a string")
        if _UNIT.search(stl):
            raise RequirementError(f"{where}: time bounds are in seconds, written without a "
                                   "unit (always[0,0.5], not always[0ms,500ms])")
        _check_size(stl, where)
        _check_bounds(stl, where)
        req = Requirement(name, stl.strip(), description)
        for system, names in recorded.items():
            _check(req, signal_names(names), consts, system, stop_time, period, where)
        out.append(req)
    return tuple(out)


def _check(req, names, consts, system, stop_time, period, where) -> None:
    RTAMTException = require("rtamt.exception.exception").RTAMTException

    variables = used(req.stl, names)
    try:
        h = horizon(req.stl, variables, consts)
    except KeyError as exc:  # rtamt's message for a name it was not told about
        raise RequirementError(f"{where}: unknown signal {exc.args[0]!r} in system {system} "
                               f"(signals: {', '.join(sorted(names))}; constants: "
                               f"{', '.join(consts)})") from None
    except RTAMTException as exc:
        raise RequirementError(f"{where}: {_message(exc)}") from None
    except RecursionError:  # a shape _check_size did not foresee
        raise RequirementError(f"{where}: the formula is nested too deeply for the STL "
                               "parser; split it into several requirements") from None
    if h is not None and h > stop_time + 1e-9:
        raise RequirementError(f"{where} looks {h:g} s ahead, past the runs' stop_time "
                               f"{stop_time:g} s (its windows would be cut at the end of the "
                               "record): lengthen stop_time or shorten the bounds")
    n = int(round(stop_time / period)) + 1
    t = np.arange(n) * period
    try:
        value = robustness(req, t, dict.fromkeys(variables, np.ones(n)), consts, period)
    except RTAMTException as exc:
        raise RequirementError(f"{where}: {_message(exc)} (output_interval {period:g} s)") \
            from None
    except RecursionError:
        raise RequirementError(f"{where}: the formula is nested too deeply for the STL "
                               "monitor; split it into several requirements") from None
    except (*DOMAIN_ERRORS, IndexError) as exc:
        raise RequirementError(f"{where}: cannot be evaluated on a constant record of ones "
                               f"({exc}): its arithmetic leaves its domain (sqrt or pow of a "
                               "negative number, exp overflow, a division by zero)") from None
    if math.isnan(value):
        raise RequirementError(f"{where}: evaluates to NaN on a constant record")


def _message(exc) -> str:
    """rtamt's message without its prefix and the parser's placeholder tokens."""
    return str(exc).replace("RTAMT Exception:", "").replace("<INVALID>, ", "").strip()
