"""Sobol' sensitivity indices of a campaign's outputs (docs/campaigns.md), with SALib.

``method = "saltelli"`` in ``[sampling]`` draws Saltelli's design: N base points of a scrambled
Sobol' sequence in 2D dimensions give, for each base point i, the D + 2 rows A_i, AB_i^(1) …
AB_i^(D), B_i (AB^(j) is A with its column j taken from B), N·(D + 2) parameter sets in all. The
rows are points of the unit cube, mapped through each factor's law like any other design, so
the indices are those of the factors' distributions (uniform, truncated normal, scale).

From the outputs of one system on that design, SALib's estimators give each factor's
first-order index S1 (the share of the output's variance due to the factor alone) and total
index ST (its share with all its interactions), each with the half-width of a 95 % bootstrap
confidence interval. An output that is missing in some run (a metric that does not exist, a
failed run) or constant has no indices (NaN, with the reason).

The report shows an output's indices only where they can rank the factors (:func:`withheld`):
at least :data:`MIN_BASE_POINTS` base points, and every shown interval's half-width at most
:data:`MAX_HALF_WIDTH`. Otherwise it says why and how many base points would do, from the
bootstrap's 1/sqrt(N) shrinking of the half-width.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..extras import require

#: Bootstrap resamples of the confidence intervals.
RESAMPLES = 200
CONF_LEVEL = 0.95
COLUMNS = ("system", "output", "factor", "S1", "S1_conf", "ST", "ST_conf")
#: Fewer base points than this: a bootstrap of so few blocks says nothing about the spread.
MIN_BASE_POINTS = 8
#: A wider 95 % half-width cannot tell factors apart: the indices live in [0, 1].
MAX_HALF_WIDTH = 0.2
#: The half-width a study of the shipped specs aims at (issue 30); the report says whether a
#: design reaches it (robustness.toml needs about 32 768 base points, aerial.toml about
#: 65 536: docs/campaigns.md, Measured).
TARGET_HALF_WIDTH = 0.03
#: The smallest prefix of a convergence study (:func:`convergence`).
CONVERGENCE_START = 16
#: Past this many base points the 1/sqrt(N) estimate says only "far more" (an interval far
#: outside [0, 1] comes from a heavy-tailed or nearly constant output, not from N alone).
MAX_SUGGESTED = 4096


def rows_per_base(dims: int) -> int:
    """Parameter sets of Saltelli's design per base point (first and total indices only)."""
    return dims + 2


def saltelli_design(dims: int, n: int, seed: int) -> np.ndarray:
    """(n·(dims + 2), dims) points in [0, 1]: Saltelli's design of ``n`` base points (a power
    of 2) of the scrambled Sobol' sequence seeded with ``seed``. The block of base point i is
    the same whatever ``n`` is."""
    sobol = require("SALib.sample.sobol")

    problem = {"num_vars": dims, "names": [f"u{j}" for j in range(dims)],
               "bounds": [[0.0, 1.0]] * dims}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the balance note of a prefix
        return np.asarray(sobol.sample(problem, n, calc_second_order=False, scramble=True,
                                       seed=seed))


def base_points_needed(base_points: int, half_width: float) -> int:
    """The power of 2 of base points that would bring a 95 % half-width of ``half_width``
    (found with ``base_points``) down to :data:`MAX_HALF_WIDTH`, at least
    :data:`MIN_BASE_POINTS`: the half-width shrinks as 1/sqrt(N)."""
    need = float(MIN_BASE_POINTS)
    if math.isfinite(half_width) and half_width > MAX_HALF_WIDTH:
        need = max(need, base_points * (half_width / MAX_HALF_WIDTH) ** 2)
    elif not math.isfinite(half_width):
        need = max(need, 4.0 * base_points)
    return 1 << max(0, math.ceil(math.log2(need) - 1e-9))


def _needed(base_points: int, half_width: float) -> str:
    n = base_points_needed(base_points, half_width)
    return f"about {n}" if n <= MAX_SUGGESTED else f"more than {MAX_SUGGESTED}"


def withheld(cells: list[tuple[str, float, float]], base_points: int) -> str | None:
    """Why the indices ``cells`` ((factor, index, half-width), from :func:`largest_total`) of
    a design of ``base_points`` mean nothing, or None when they can be shown."""
    widest = max((conf for _, _, conf in cells), default=0.0)
    widest = widest if math.isfinite(widest) else math.inf
    if base_points < MIN_BASE_POINTS:
        few = "1 base point is" if base_points == 1 else f"{base_points} base points are"
        return (f"withheld: {few} too few for a bootstrap interval, "
                f"{_needed(base_points, widest)} needed")
    if widest > MAX_HALF_WIDTH:
        return (f"withheld: interval ± {widest:.2g}, wider than ± {MAX_HALF_WIDTH:g}; "
                f"{_needed(base_points, widest)} base points needed")
    return None


#: SALib's own warnings, turned into our words (the count goes into one line of the report)
_SALIB_NOTES = {"Constant values encountered": "bootstrap resamples with constant values"}


#: bootstrap resamples evaluated at a time by :func:`analyze` (at least 2): SALib's own
#: analyze holds every resample at once (five arrays of base points x resamples: about 400 MB
#: at 32 768 base points, the report's peak), this 16 (about 30 MB there)
RESAMPLE_BLOCK = 16
#: base points from which :func:`analyze` takes the resamples in blocks; below, SALib's own
#: analyze (numpy reduces a small matrix's columns in an order that depends on its shape, so
#: a block of a small design need not give the whole matrix's bits; from here on it does,
#: tests/unit/orchestration/campaigns/test_sobol_blocks.py)
BLOCKS_FROM = 2048


def analyze(sobol, y: np.ndarray, d: int, seed: int) -> dict[str, np.ndarray]:
    """SALib's ``sobol.analyze(problem, y, calc_second_order=False, num_resamples=RESAMPLES,
    conf_level=CONF_LEVEL, seed=seed)`` for ``d`` factors and ``seed`` >= 1, the same numbers
    bit for bit (tests/unit/orchestration/campaigns/test_sobol_blocks.py), in bounded memory:
    SALib's estimators (``sobol`` is SALib.analyze.sobol) on the same resample indices, a
    block of :data:`RESAMPLE_BLOCK` resamples at a time from :data:`BLOCKS_FROM` base points
    on (SALib's analyze below). Every block has at least 2 resamples, so that numpy reduces
    each column as it does in the whole matrix (a single column would be summed pairwise).
    S1, S1_conf, ST, ST_conf: arrays over the factors."""
    from scipy.stats import norm

    n = y.size // rows_per_base(d)
    if n < BLOCKS_FROM:
        problem = {"num_vars": d, "names": [f"x{j}" for j in range(d)],
                   "bounds": [[0.0, 1.0]] * d}
        return sobol.analyze(problem, y, calc_second_order=False, num_resamples=RESAMPLES,
                             conf_level=CONF_LEVEL, seed=seed)
    y = (y - y.mean()) / y.std()  # SALib's normalization
    a, b, ab, _ = sobol.separate_output_values(y, d, n, False)
    r = np.random.default_rng(seed).integers(n, size=(n, RESAMPLES))  # SALib's draw
    z = norm.ppf(0.5 + CONF_LEVEL / 2)
    cuts = list(range(0, RESAMPLES, max(2, RESAMPLE_BLOCK))) + [RESAMPLES]
    if len(cuts) > 2 and cuts[-1] - cuts[-2] < 2:
        del cuts[-2]
    blocks = [np.ascontiguousarray(r[:, i:k]) for i, k in zip(cuts, cuts[1:], strict=False)]
    del r  # the blocks are copies of its columns: a second matrix of resamples (105 MB there)
    # SALib's ptp of every resample of A and B at once, as the max and the min of the blocks'
    hi = max(max(a[rb].max(), b[rb].max()) for rb in blocks)
    lo = min(min(a[rb].min(), b[rb].min()) for rb in blocks)
    spread = hi - lo != 0.0
    constant = hi - lo <= np.finfo(float).eps  # SALib's estimators' test of all resamples
    out = {k: np.zeros(d) for k in ("S1", "S1_conf", "ST", "ST_conf")}
    for j in range(d):
        for name, estimator in (("S1", sobol.first_order), ("ST", sobol.total_order)):
            out[name][j] = estimator(a, ab[:, j], b)
            if constant:  # SALib warns once for the call and every resample is 0
                warnings.warn(sobol.CONST_RESULT_MSG, stacklevel=2)
                boot = np.zeros(RESAMPLES)
            else:  # a constant block is 0 as its columns are in the whole (no variance)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    boot = np.concatenate([estimator(a[rb], ab[rb, j], b[rb])
                                           for rb in blocks])
            out[f"{name}_conf"][j] = z * boot.std(ddof=1) if spread else 0.0
    return out


def indices(y, names, seed: int, notes: dict[str, int] | None = None
            ) -> dict[str, np.ndarray] | str:
    """S1, S1_conf, ST, ST_conf (arrays over ``names``) of the outputs ``y`` of a whole
    Saltelli design in its row order; or the reason why there are none. SALib's warnings
    are counted into ``notes`` (our words -> times), never shown as they come."""
    sobol = require("SALib.analyze.sobol")

    y = np.asarray(y, dtype=float)
    d = len(names)
    if y.size == 0 or y.size % rows_per_base(d):
        return f"{y.size} values, not a whole design of {rows_per_base(d)} per base point"
    missing = int((~np.isfinite(y)).sum())
    if missing:
        return f"no value in {missing} of {y.size} runs"
    if np.ptp(y) == 0:
        return "constant: no variance to share"
    # SALib draws its bootstrap from an unseeded generator when seed is 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = analyze(sobol, y, d, seed + 1)
    if notes is not None:
        for w in caught:
            text = str(w.message)
            key = next((ours for theirs, ours in _SALIB_NOTES.items() if theirs in text),
                       text.splitlines()[0] if text else type(w.message).__name__)
            notes[key] = notes.get(key, 0) + 1
    return {k: np.asarray(s[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf")}


def table(outputs: dict[tuple[str, str], np.ndarray], names, seed: int,
          notes: dict[str, int] | None = None):
    """Rows of sensitivity.parquet (dicts with :data:`COLUMNS`) for ``{(system, output): y}``,
    and ``{(system, output): reason}`` for the outputs without indices; SALib's warnings
    counted into ``notes`` (:func:`indices`)."""
    rows, skipped = [], {}
    for (system, output), y in outputs.items():
        s = indices(y, names, seed, notes)
        if isinstance(s, str):
            skipped[(system, output)] = s
            continue
        for j, factor in enumerate(names):
            rows.append({"system": system, "output": output, "factor": factor,
                         **{k: float(s[k][j]) for k in ("S1", "S1_conf", "ST", "ST_conf")}})
    return rows, skipped


def convergence(y, names, seed: int, base_points: int) -> list[dict]:
    """The indices of the prefixes of a Saltelli design's outputs ``y``: N = 16, 32, ... up to
    ``base_points`` base points (the block of base point i is the same whatever N is, so a
    prefix is the design of N base points). Rows {N, factor, S1, S1_conf, ST, ST_conf}; a
    prefix without indices (a missing value, constant) is left out."""
    y = np.asarray(y, dtype=float)
    per = rows_per_base(len(names))
    rows = []
    n = CONVERGENCE_START
    sizes = []
    while n < base_points:
        sizes.append(n)
        n *= 2
    for n in [*sizes, base_points]:
        s = indices(y[: n * per], names, seed)
        if isinstance(s, str):
            continue
        rows += [{"N": n, "factor": f, **{k: float(s[k][j]) for k in
                                          ("S1", "S1_conf", "ST", "ST_conf")}}
                 for j, f in enumerate(names)]
    return rows


def largest_total(rows, system: str, output: str, k: int = 2) -> list[tuple[str, float, float]]:
    """The ``k`` factors of largest ST for one (system, output): (factor, ST, ST_conf)."""
    sel = [r for r in rows if r["system"] == system and r["output"] == output
           and math.isfinite(r["ST"])]
    sel.sort(key=lambda r: -r["ST"])
    return [(r["factor"], r["ST"], r["ST_conf"]) for r in sel[:k]]


def campaign_outputs(columns: dict[str, np.ndarray], systems, outputs, points: int):
    """``{(system, output): y}`` in design order from a campaign's columns (runs.parquet as
    arrays), and ``{(system, output): reason}`` where the design is not whole."""
    got, skipped = {}, {}
    for s in systems:
        sel = columns["system"] == s
        order = np.argsort(columns["sample"][sel], kind="stable")
        idx = columns["sample"][sel][order].astype(int)
        for o in outputs:
            if not np.array_equal(idx, np.arange(points)):
                skipped[(s, o)] = f"incomplete: {idx.size} of {points} runs stored"
            else:
                got[(s, o)] = columns[o][sel][order]
    return got, skipped


def write(directory, rows) -> Path:
    """DIR/sensitivity.parquet: one row per (system, output, factor), :data:`COLUMNS`."""
    pa, pq = require("pyarrow"), require("pyarrow.parquet")

    schema = pa.schema([("system", pa.string()), ("output", pa.string()),
                        ("factor", pa.string())] + [(k, pa.float64()) for k in COLUMNS[3:]])
    from ..cosim import write

    table = pa.Table.from_pylist(rows, schema=schema)
    return write(Path(directory) / "sensitivity.parquet",  # the one writer
                 lambda f: pq.write_table(table, f), binary=True)
