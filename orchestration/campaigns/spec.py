"""Campaign specification files (TOML): what runs, for how long, and what is varied.

A spec names one or more systems (an .ssd with .ssv sets, or a controller and a case), the run
settings, the sampling design and one *factor* per sampled dimension. A factor is either one
``Component.parameter`` with a law, or a tie: one sampled scale applied to several parameters'
nominal values (m, Ixx, Iyy, Izz scaled together). Every system runs on the same samples.
The requirements are STL formulas whose robustness is kept for every run (requirements.py).
:func:`load_spec` checks everything against the systems' FMUs before anything runs and raises
:class:`SpecError` with a message that names the offending entry. The format is documented
in docs/campaigns.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import QuadtrackError, UsageError
from quadtrack.paths import BUILD_DIR, SYSTEMS_DIR

from ..analysis import metrics
from ..catalog import (
    CASES,
    CONTROLLERS,
    GRADES,
    grade_file,
    is_shipped,
    parameter_path,
    parameter_sets,
    sensed_file,
    system_file,
    system_path,
)
from ..cosim import MODES, Limits, System, check_run
from ..cosim.output import name_problem
from ..cosim.validate import block_of, check_value
from . import scenario as scenarios
from .requirements import Requirement, RequirementError
from .requirements import parse as parse_requirements
from .sensitivity import rows_per_base

METHODS = ("sobol", "lhs", "random", "saltelli", "grid")
LAWS = ("uniform", "normal", "relative", "scale")


class SpecError(UsageError):
    """A campaign spec is malformed or names something that does not exist."""


@dataclass(frozen=True)
class SystemRef:
    """Where a system's files are: absolute paths, so that every worker finds them."""

    name: str
    ssd: str
    ssv: tuple[str, ...] = ()
    fmu_dir: str | None = None
    label: str = ""
    #: a digest of the files it reads (:func:`_read_files`), so that a worker's cache
    #: (worker.py) takes a changed file for another system; not part of the spec's raw form
    stamp: str = ""

    def load(self) -> System:
        return System.load(self.ssd, list(self.ssv), fmu_dir=self.fmu_dir)

    @property
    def key(self) -> tuple:
        return (self.ssd, self.ssv, self.fmu_dir, self.stamp)

    def words(self) -> dict:
        """The system as a spec's raw form holds it (:attr:`CampaignSpec.raw`): every field
        but :attr:`stamp`, so that a spec's fingerprint is that of its words, whatever the
        files' contents (store.check_files and the recheck judge those)."""
        return {k: v for k, v in vars(self).items() if k != "stamp"}


@dataclass(frozen=True)
class Factor:
    """One sampled dimension. ``law``: ``uniform`` (a, b = low, high), ``normal`` (a, b = mean,
    std; truncated to [low, high]), or ``scale`` (a, b = low, high of a factor applied to each
    target's nominal value; ``relative = r`` in the spec is the scale range [1 − r, 1 + r])."""

    name: str
    law: str
    a: float
    b: float
    targets: tuple[str, ...]
    nominal: tuple[float, ...]
    low: float = -math.inf
    high: float = math.inf
    integer: bool = False  # an Integer parameter (a seed): uniform over the integers a … b

    def values(self, u: float) -> dict[str, float]:
        """The targets' values (their units) for a unit-interval draw ``u`` in (0, 1)."""
        return {t: float(v[0]) for t, v in self.values_array(np.array([u], float)).items()}

    def values_array(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`values` of every draw of ``u`` (shape (n,)) at once: each target's values,
        shape (n,). Elementwise the same operations as on one draw, so the same bits: a
        campaign maps its design a block at a time (scipy's per-call overhead was ~0.1 ms a
        sample, the client's largest cost per run)."""
        if self.integer:
            n = self.b - self.a + 1
            return {self.targets[0]: np.minimum(self.a + np.floor(u * n), self.b)}
        if self.law == "uniform":
            return {self.targets[0]: self.a + u * (self.b - self.a)}
        if self.law == "normal":
            from scipy.stats import norm

            lo, hi = norm.cdf((self.low - self.a) / self.b), norm.cdf((self.high - self.a) / self.b)
            x = self.a + self.b * norm.ppf(lo + u * (hi - lo))
            return {self.targets[0]: np.minimum(np.maximum(x, self.low), self.high)}
        s = self.a + u * (self.b - self.a)
        return {t: v * s for t, v in zip(self.targets, self.nominal, strict=True)}


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    path: str
    systems: tuple[SystemRef, ...]
    factors: tuple[Factor, ...]
    samples: int
    seed: int
    method: str
    stop_time: float
    step: float
    output_interval: float
    mode: str = "gauss-seidel"
    rho_d: float = metrics.RHO_D
    band: float = metrics.RHO_BAND
    settle_goal: float = 2.0
    paired: tuple[str, ...] = ()
    requirements: tuple[Requirement, ...] = ()
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    #: every file the runs read besides the spec, path -> content digest
    #: (:func:`digest`): the .ssd files, the .ssv files they bind and the spec
    #: names, the FMUs (an .ssp package as one); a resume is refused when one changed
    files: dict = field(default_factory=dict, compare=False, repr=False)
    #: the spec's ``[scenario]`` (scenario.py), checked against :attr:`values`; None: none
    scenario: dict | None = None
    #: per system, every parameter's value in its runs (a varied one's: the sample's
    #: instead) and its source (:func:`scenario.system_values`)
    values: dict = field(default_factory=dict, compare=False, repr=False)
    #: the spec's [[envelope]] maps: {name, x, y, points, description} (envelope.py)
    envelopes: tuple = ()

    @property
    def points(self) -> int:
        """Parameter sets each system runs: ``samples``, or for ``saltelli`` the
        samples·(D + 2) rows of Saltelli's design of ``samples`` base points; for ``grid``
        samples^D (``samples`` levels per factor)."""
        if self.method == "saltelli":
            return self.samples * rows_per_base(len(self.factors))
        if self.method == "grid":
            return self.samples ** len(self.factors)
        return self.samples

    @property
    def columns(self) -> list[str]:
        """Every sampled parameter, ``Component.parameter``, in factor order."""
        return [t for f in self.factors for t in f.targets]

    def fingerprint(self) -> str:
        """A hash of everything that decides the samples and the results."""
        return fingerprint(self.raw)

    def growth_key(self) -> str:
        """:meth:`fingerprint` without the sample count (:func:`growth_key`)."""
        return growth_key(self.raw)

    def system(self, name: str) -> SystemRef:
        return next(s for s in self.systems if s.name == name)


def fingerprint(raw: dict) -> str:
    """A hash of a spec as parsed (:attr:`CampaignSpec.raw`, or a campaign folder's
    ``campaign.json`` "spec", which is the same dict through JSON: the same hash)."""
    text = json.dumps(raw, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def growth_key(raw: dict) -> str:
    """The :func:`fingerprint` of ``raw`` without ``sampling.samples``: two specs with the
    same key differ at most in their sample count, so with a prefix-stable design
    (sampling.GROWS) the runs of the smaller are the first runs of the larger. Computed
    from a folder's stored spec, it needs nothing that folders did not always store."""
    sampling = {k: v for k, v in (raw.get("sampling") or {}).items() if k != "samples"}
    rest = {k: v for k, v in raw.items() if k != "sampling"}
    return fingerprint({**rest, "sampling": sampling} if sampling else rest)


_TOP = {"name", "stop_time", "step", "output_interval", "mode", "rho_d", "band", "settle_goal",
        "sampling", "system", "parameters", "tied", "paired", "requirement", "scenario",
        "envelope"}


def _number(where: str, value, *, positive=False, integer=False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SpecError(f"{where}: expected a number, got {value!r}")
    if integer and not isinstance(value, int):
        raise SpecError(f"{where}: expected an integer, got {value!r}")
    if not math.isfinite(value) or (positive and value <= 0):
        raise SpecError(f"{where}: expected a {'positive ' if positive else ''}finite number, "
                        f"got {value!r}")
    return value


def _pair(where: str, value) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise SpecError(f"{where}: expected [low, high], got {value!r}")
    lo, hi = (_number(where, v) for v in value)
    if not lo < hi:
        raise SpecError(f"{where}: low {lo!r} must be below high {hi!r}")
    return float(lo), float(hi)


def _parameter_set(name, base: Path) -> Path:
    """A shipped parameter set's short name, else a path relative to the spec."""
    if str(name).removesuffix(".ssv") in parameter_sets():
        return parameter_path(str(name).removesuffix(".ssv")).resolve()
    return (base / name).resolve()


def _systems(entries, base: Path) -> tuple[SystemRef, ...]:
    if not isinstance(entries, list) or not entries:
        raise SpecError("the spec needs at least one [[system]] table")
    out = []
    for i, e in enumerate(entries):
        where = f"[[system]] #{i + 1}"
        if not isinstance(e, dict):
            raise SpecError(f"{where}: expected a table")
        extra = set(e) - {"name", "label", "controller", "case", "ssd", "system", "parameters",
                          "fmu_dir", "sensor"}
        if extra:
            raise SpecError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
        if "system" in e:  # a shipped system's short name, parameter sets by short name too
            try:
                ssd = system_path(e["system"]).resolve()
            except UsageError as exc:
                raise SpecError(f"{where}: {exc}") from None
            ssv = tuple(str(_parameter_set(p, base)) for p in e.get("parameters", []))
            given = str(e["system"])  # a short name, or a path: named by its file then
            name = e.get("name", given if name_problem(given, "") is None else ssd.stem)
        elif "ssd" in e:
            ssd = (base / e["ssd"]).resolve()
            ssv = tuple(str((base / p).resolve()) for p in e.get("parameters", []))
            name = e.get("name", ssd.stem)
        else:
            controller, case = e.get("controller"), e.get("case", "ground")
            if controller not in CONTROLLERS:
                raise SpecError(f"{where}: unknown system: controller {controller!r} "
                                f"(choose {' | '.join(CONTROLLERS)}, or give ssd = \"file.ssd\")")
            if case not in CASES:
                raise SpecError(f"{where}: unknown case {case!r} (choose {' | '.join(CASES)})")
            ssd = system_file(controller, case)
            ssv = tuple(str((SYSTEMS_DIR / p).resolve()) for p in e.get("parameters", []))
            name = e.get("name", controller)
            if "sensor" in e:  # the sensed system with a sensor grade (catalog.sensors)
                if e["sensor"] not in GRADES:
                    raise SpecError(f"{where}: unknown sensor grade {e['sensor']!r} (choose "
                                    f"{' | '.join(GRADES)})")
                ssd = sensed_file(controller, case)
                ssv = (str(grade_file(e["sensor"])), *ssv)
                name = e.get("name", f"{controller}-{e['sensor']}")
        if not ssd.is_file():
            raise SpecError(f"{where}: unknown system: {ssd} does not exist")
        fmu_dir = e.get("fmu_dir")
        fmu_dir = (str((base / fmu_dir).resolve()) if fmu_dir else
                   str(BUILD_DIR) if is_shipped(ssd) else None)
        out.append(SystemRef(name, str(ssd), ssv, fmu_dir, e.get("label", name)))
    names = [s.name for s in out]
    for i, name in enumerate(names):  # it names DIR/traces/NAME/
        problem = name_problem(name, f"[[system]] #{i + 1}: the system's name")
        if problem:
            raise SpecError(problem)
    if len(set(names)) != len(names):
        raise SpecError(f"system names must differ, got {names}")
    return tuple(out)


def _variable(loaded: dict, target: str, where: str):
    """The FMU variable of ``target`` in every system (must exist in all), and its value in the
    first system (the system files' value, else the FMU's start value), with its valid range
    (the FMU's min/max; :func:`_in_range` applies the validation layer's full rule)."""
    comp, sep, param = target.partition(".")
    if not sep or not param:
        raise SpecError(f"{where}: {target!r} is not 'Component.parameter'")
    first = None
    for name, system in loaded.items():
        c = system.components.get(comp)
        if c is None:
            raise SpecError(f"{where}: system {name} has no component {comp!r} "
                            f"({', '.join(system.components)})")
        v = c.fmu.variables.get(param)
        if v is None or v.causality != "parameter":
            raise SpecError(f"{where}: bad parameter name: {comp} of system {name} has no "
                            f"parameter {param!r}")
        counted = v.type == "Integer" and v.min is not None and v.max is not None
        if v.type != "Real" and not counted:  # an Integer switch (d2_mode) has no range
            raise SpecError(f"{where}: {target} is {v.type}; only Real parameters and Integers "
                            "with a range (a seed) are sampled")
        if first is None:
            nominal = float(c.parameters.get(param, v.start))
            lo = float(v.min) if v.min is not None else -math.inf
            hi = float(v.max) if v.max is not None else math.inf
            first = (nominal, lo, hi)
    return first


def _is_integer(loaded: dict, target: str) -> bool:
    comp, _, param = target.partition(".")
    system = next(iter(loaded.values()))
    return system.components[comp].fmu.variables[param].type == "Integer"


def _in_range(where: str, target: str, low: float, high: float, lo: float, hi: float,
              loaded: dict | None = None) -> None:
    """Both ends of a sampled range through the validation layer (cosim/validate.py: the
    block's own Parameter where it is one of ours, open bounds included), in every system."""
    if low < lo or high > hi:
        raise SpecError(f"{where}: bad range: {target} would take values in [{low:g}, {high:g}], "
                        f"outside its valid range [{lo:g}, {hi:g}]")
    comp, _, param = target.partition(".")
    for system in (loaded or {}).values():
        fmu = system.components[comp].fmu
        for end in (low, high):
            try:
                check_value(fmu, param, end, f"{target}", block_of(fmu))
            except QuadtrackError as exc:
                raise SpecError(f"{where}: bad range: {target} would take values in "
                                f"[{low:g}, {high:g}]: {exc}") from None


def _factor(name: str, entry, targets: list[str], loaded: dict, where: str) -> Factor:
    if not isinstance(entry, dict):
        raise SpecError(f"{where}: expected a table with one of {', '.join(LAWS)}")
    laws = [k for k in entry if k in LAWS]
    extra = set(entry) - set(LAWS) - {"parameters", "min", "max"}
    if extra:
        raise SpecError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
    if len(laws) != 1:
        raise SpecError(f"{where}: give exactly one of {', '.join(LAWS)}, got {laws or 'none'}")
    law = laws[0]
    info = [_variable(loaded, t, where) for t in targets]
    if law in ("relative", "scale"):
        if any(_is_integer(loaded, t) for t in targets):
            raise SpecError(f"{where}: an Integer parameter is sampled with uniform = [a, b]")
        if law == "relative":
            r = _number(f"{where}.relative", entry["relative"], positive=True)
            if r >= 1:
                raise SpecError(f"{where}: bad range: relative = {r!r} must be below 1 "
                                "(a scale of 1 - r must stay positive)")
            a, b = 1.0 - r, 1.0 + r
        else:
            a, b = _pair(f"{where}.scale", entry["scale"])
        for t, (nom, lo, hi) in zip(targets, info, strict=True):
            ends = sorted((nom * a, nom * b))
            _in_range(where, t, ends[0], ends[1], lo, hi, loaded)
        return Factor(name, "scale", a, b, tuple(targets), tuple(i[0] for i in info))
    if len(targets) != 1:
        raise SpecError(f"{where}: a tie of several parameters takes relative or scale")
    nom, lo, hi = info[0]
    integer = _is_integer(loaded, targets[0])
    if law == "uniform":
        a, b = _pair(f"{where}.uniform", entry["uniform"])
        _in_range(where, targets[0], a, b, lo, hi, loaded)
        if integer and (a != int(a) or b != int(b)):
            raise SpecError(f"{where}: {targets[0]} is an Integer; give integer bounds")
        return Factor(name, law, a, b, tuple(targets), (nom,), integer=integer)
    if integer:
        raise SpecError(f"{where}: {targets[0]} is an Integer; sample it with uniform = [a, b]")
    n = entry["normal"]
    if not isinstance(n, dict) or set(n) != {"mean", "std"}:
        raise SpecError(f"{where}.normal: expected {{mean = ..., std = ...}}, got {n!r}")
    mean = _number(f"{where}.normal.mean", n["mean"])
    std = _number(f"{where}.normal.std", n["std"], positive=True)
    # truncated to the parameter's valid range, and to min/max where the spec gives them
    low = max(lo, _number(f"{where}.min", entry["min"])) if "min" in entry else lo
    high = min(hi, _number(f"{where}.max", entry["max"])) if "max" in entry else hi
    if not (low <= mean <= high) or not low < high:
        raise SpecError(f"{where}: bad range: mean {mean:g} outside [{low:g}, {high:g}]")
    return Factor(name, law, float(mean), float(std), tuple(targets), (nom,), low, high)


def parse_spec(raw: dict, path: Path, limits: Limits | None = None) -> CampaignSpec:
    """Validate a parsed TOML document (see the module docstring) against ``limits`` (the
    sample count, each run's steps and record: :mod:`~quadtrack.orchestration.cosim.validate`,
    before any system is loaded); raises SpecError."""
    limits = limits or Limits()
    extra = set(raw) - _TOP
    if extra:
        raise SpecError(f"{path}: unknown key(s) {', '.join(sorted(extra))}")
    base = path.parent
    _check_size(raw, path, limits)
    systems = _systems(raw.get("system"), base)
    try:
        loaded = {s.name: s.load() for s in systems}
    except QuadtrackError as exc:  # SystemFileError, FmuError: both mean "cannot run"
        raise SpecError(f"{path}: a system cannot be loaded: {exc}") from exc
    _check_size(raw, path, limits, 1 + max(len(s.output_columns()) for s in loaded.values()))
    factors, seen = [], set()
    for target, entry in (raw.get("parameters") or {}).items():
        factors.append(_factor(target, entry, [target], loaded, f"[parameters.\"{target}\"]"))
    for name, entry in (raw.get("tied") or {}).items():
        where = f"[tied.{name}]"
        targets = entry.get("parameters") if isinstance(entry, dict) else None
        if not isinstance(targets, list) or not targets:
            raise SpecError(f"{where}: needs parameters = [\"Component.parameter\", ...]")
        factors.append(_factor(name, entry, list(targets), loaded, where))
    for f in factors:
        for t in f.targets:
            if t in seen:
                raise SpecError(f"{path}: {t} is varied twice")
            seen.add(t)
    if not factors:
        raise SpecError(f"{path}: nothing is varied (add [parameters] or [tied] entries)")
    s = raw.get("sampling") or {}
    extra = set(s) - {"samples", "seed", "method"}
    if extra:
        raise SpecError(f"[sampling]: unknown key(s) {', '.join(sorted(extra))}")
    samples = int(_number("sampling.samples", s.get("samples"), positive=True, integer=True))
    seed = int(_number("sampling.seed", s.get("seed", 0), integer=True))
    if seed < 0:
        raise SpecError(f"sampling.seed: must be >= 0, got {seed}")
    method = s.get("method", "sobol")
    if method not in METHODS:
        raise SpecError(f"sampling.method: {method!r} is not one of {', '.join(METHODS)}")
    if method == "grid":  # samples levels per factor: the count is a power of theirs
        limits.check("samples", samples ** len(factors),
                     f"{path}: sampling: a grid of {samples} levels of {len(factors)} factors")
    if method == "saltelli" and samples & (samples - 1):
        lower = 1 << (samples.bit_length() - 1)
        raise SpecError(f"sampling.samples = {samples}: Saltelli's design takes a power of 2 "
                        f"base points (the Sobol' sequence's balance), e.g. {lower} or "
                        f"{2 * lower}")
    stop = float(_number("stop_time", raw.get("stop_time"), positive=True))
    step = float(_number("step", raw.get("step", 1e-3), positive=True))
    every = float(_number("output_interval", raw.get("output_interval", 0.01), positive=True))
    ratio = every / step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise SpecError(f"output_interval {every!r} must be a multiple of step {step!r}")
    paired = tuple(raw.get("paired", [s.name for s in systems] if len(systems) == 2 else []))
    for p in paired:
        if p not in loaded:
            raise SpecError(f"paired: no system named {p!r} ({', '.join(loaded)})")
    if paired and len(paired) != 2:
        raise SpecError(f"paired: expected two system names, got {list(paired)}")
    mode = raw.get("mode", "gauss-seidel")
    if mode not in MODES:
        raise SpecError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
    rho_d = float(_number("rho_d", raw.get("rho_d", metrics.RHO_D), positive=True))
    band = float(_number("band", raw.get("band", metrics.RHO_BAND), positive=True))
    recorded = {n: ["time", *(col for col, _, _ in s.output_columns())]
                for n, s in loaded.items()}
    try:
        reqs = parse_requirements(raw.get("requirement"), recorded, stop_time=stop,
                                  period=every, rho_d=rho_d, band=band)
    except RequirementError as exc:
        raise SpecError(f"{path}: {exc}") from None
    stated, values = _scenario(raw, path, systems, loaded, factors)
    maps = _envelopes(raw.get("envelope"), factors, limits)
    name = str(raw.get("name", path.stem))
    problem = name_problem(name, "the spec's name")
    if problem:  # it names the campaign's folder (out/campaigns/NAME)
        raise SpecError(f"{path}: {problem}")
    files = _read_files(systems, loaded)
    stamped = tuple(dataclasses.replace(x, stamp=_stamp(x, loaded, files)) for x in systems)
    return CampaignSpec(
        name=name, path=str(path), systems=stamped, files=files,
        factors=tuple(factors), samples=samples, seed=seed, method=method, stop_time=stop,
        step=step, output_interval=every, mode=mode, rho_d=rho_d, band=band,
        settle_goal=float(_number("settle_goal", raw.get("settle_goal", 2.0), positive=True)),
        paired=paired, requirements=reqs, raw={**raw, "system": [x.words() for x in systems]},
        scenario=stated, values=values, envelopes=maps)


#: The levels per axis of an envelope map when its entry gives none.
ENVELOPE_POINTS = 100


def _envelopes(entries, factors, limits: Limits) -> tuple[dict, ...]:
    """The spec's [[envelope]] maps: {name, x, y, points}, x and y two different factors'
    names (envelope.py)."""
    if entries is None:
        return ()
    if not isinstance(entries, list):
        raise SpecError("[[envelope]]: expected an array of tables")
    names = [f.name for f in factors]
    out = []
    for i, e in enumerate(entries):
        where = f"[[envelope]] #{i + 1}"
        if not isinstance(e, dict):
            raise SpecError(f"{where}: expected a table")
        extra = set(e) - {"name", "x", "y", "points", "description"}
        if extra:
            raise SpecError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
        for axis in ("x", "y"):
            if e.get(axis) not in names:
                raise SpecError(f"{where}.{axis}: {e.get(axis)!r} is not a factor of the spec "
                                f"({', '.join(names)})")
        if e["x"] == e["y"]:
            raise SpecError(f"{where}: x and y are both {e['x']!r}")
        points = int(_number(f"{where}.points", e.get("points", ENVELOPE_POINTS),
                             positive=True, integer=True))
        if points < 2:
            raise SpecError(f"{where}.points: a map needs at least 2 levels per axis")
        limits.check("samples", points * points, f"{where}: {points} x {points} points")
        name = str(e.get("name", f"{e['x']}-{e['y']}"))
        problem = name_problem(name, f"{where}: the map's name")
        if problem:
            raise SpecError(problem)
        out.append({"name": name, "x": e["x"], "y": e["y"], "points": points,
                    "description": str(e.get("description", ""))})
    if len({m["name"] for m in out}) != len(out):
        raise SpecError("[[envelope]]: map names must differ")
    return tuple(out)


def _scenario(raw: dict, path: Path, systems, loaded: dict, factors) -> tuple:
    """The spec's [scenario] (or None) and every system's run values; SpecError where the
    stated scenario is not what the runs get (:func:`scenario.problems`)."""
    varied = [t for f in factors for t in f.targets]
    bound = {s.name: scenarios.bound(s.ssd, s.fmu_dir, s.ssv) for s in systems}
    values = {s.name: scenarios.system_values(loaded[s.name], bound[s.name][0])
              for s in systems}
    stated, bad = scenarios.stated(raw.get("scenario"))
    if not bad and stated is not None:
        bad = scenarios.problems(stated, values, varied,
                                 {name: case for name, (_, case) in bound.items()})
    if bad:
        raise SpecError(f"{path}: " + "; ".join(bad))
    return stated, values


def digest(path) -> str:
    """The SHA-256 of a file's bytes (of every file under a folder, by relative name, for an
    FMU extracted into one), hex; "missing" for a path that is neither."""
    path = Path(path)
    h = hashlib.sha256()
    if path.suffix.lower() in (".fmu", ".ssp") and path.is_file():
        try:  # an archive by its members' names, sizes and CRCs: a rebuild that only
            # changes the zip's timestamps is the same content
            with zipfile.ZipFile(path) as z:
                for info in sorted(z.infolist(), key=lambda i: i.filename):
                    h.update(f"{info.filename}\0{info.file_size}\0{info.CRC}\n".encode())
            return h.hexdigest()
        except (zipfile.BadZipFile, OSError):
            h = hashlib.sha256()  # not a zip: its bytes
    if path.is_file():
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    elif path.is_dir():
        for p in sorted(q for q in path.rglob("*") if q.is_file()):
            h.update(str(p.relative_to(path)).encode() + b"\0")
            h.update(p.read_bytes())
    else:
        return "missing"
    return h.hexdigest()


def _system_files(ref: SystemRef, loaded: dict) -> list[str]:
    """The files the runs of the system ``ref`` read: its .ssd (or .ssp), .ssv files and
    FMUs."""
    paths = [ref.ssd, *ref.ssv]
    if Path(ref.ssd).suffix.lower() != ".ssp":  # an .ssp's digest covers what is inside it
        system = loaded[ref.name]
        paths += [str(p) for p in system.desc.files]
        paths += [str(c.fmu.path) for c in system.components.values()]
    return paths


def _read_files(systems, loaded: dict) -> dict[str, str]:
    """Every file the runs of ``systems`` read, path -> digest (:attr:`CampaignSpec.files`)."""
    paths: dict[str, None] = {}
    for ref in systems:
        paths.update(dict.fromkeys(_system_files(ref, loaded)))
    return {p: digest(p) for p in paths}


def _stamp(ref: SystemRef, loaded: dict, files: dict[str, str]) -> str:
    """:attr:`SystemRef.stamp`: a digest of the digests of the files ``ref`` reads."""
    text = "\0".join(f"{p}={files[p]}" for p in sorted(set(_system_files(ref, loaded))))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _check_size(raw: dict, path: Path, limits: Limits, columns: int = 1) -> None:
    """The sample count and every run's grid, steps and record, refused before any system
    loads (a spec of 1e11 samples, or stop_time = 1e9, was accepted, then failed at run
    time)."""
    s = raw.get("sampling") if isinstance(raw.get("sampling"), dict) else {}
    n = s.get("samples")
    if isinstance(n, int | float) and not isinstance(n, bool):
        limits.check("samples", n, f"{path}: sampling.samples")
    try:
        stop = float(_number("stop_time", raw.get("stop_time"), positive=True))
        step = float(_number("step", raw.get("step", 1e-3), positive=True))
        every = float(_number("output_interval", raw.get("output_interval", 0.01),
                              positive=True))
    except SpecError:
        return  # parse_spec names the bad setting
    try:  # the record needs the systems' columns: checked again once they are loaded
        check_run(str(path), 0.0, stop, step, every, columns, 0, limits,
                  interval_hint="output_interval")
    except UsageError as exc:
        raise SpecError(str(exc)) from None


def load_spec(path, limits: Limits | None = None, *, samples: int | None = None,
              stop_time: float | None = None) -> CampaignSpec:
    """Read and validate a spec file; raises SpecError (also for a file that is missing, a
    folder, not UTF-8 text or not valid TOML). ``samples`` and ``stop_time`` (s) replace the
    spec's own (a quick try); they are part of the spec's fingerprint, so such a campaign
    needs a folder of its own, except that a folder of fewer samples of a design that grows
    takes more (:func:`growth_key`, engine.check_folder)."""
    path = Path(path).resolve()
    if path.is_dir():
        raise SpecError(f"{path} is a folder, not a campaign spec (.toml)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise SpecError(f"{path} does not exist") from None
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path} is not UTF-8 text ({exc.reason} at byte {exc.start}); a "
                        "campaign spec is a TOML file in UTF-8") from None
    except OSError as exc:
        raise SpecError(f"{path} cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from exc
    if samples is not None:
        raw["sampling"] = {**(raw.get("sampling") or {}), "samples": samples}
    if stop_time is not None:
        raw["stop_time"] = stop_time
    return parse_spec(raw, path, limits)
