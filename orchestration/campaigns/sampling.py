"""The campaign's samples: unit-cube designs (scipy.stats.qmc) mapped through each factor's law.

Sample i depends only on the seed, the method, the number of factors and i (for ``lhs``, also
on the number of samples: a Latin hypercube stratifies the whole design). ``saltelli`` is
Saltelli's design of ``samples`` base points (sensitivity.py): samples·(D + 2) points; ``grid``
is the full grid of ``samples`` levels per factor (samples^D points, the envelope maps of
envelope.py), at the centres of equal cells of the unit cube (a factor's quantiles). The
points are drawn here, once, by the client; workers receive plain parameter values, so the
results cannot depend on how many workers there are.

A design is *prefix-stable* when its first points do not depend on the sample count: a
campaign of it can grow (``quadtrack campaign --samples N`` on the folder of fewer runs only
the points it lacks, :data:`GROWS`).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

from .sensitivity import saltelli_design
from .spec import CampaignSpec, Factor

# keep draws off the cube's faces: a normal law's inverse CDF is infinite there
_EPS = 1e-12

#: Whether a design can grow, and why: the prefix-stable designs (their first points are the
#: same at any count, so a folder of n samples is the first part of one of N > n) map to
#: None, the others to the reason they cannot. tests/unit/orchestration/campaigns/
#: test_grow.py checks each claim on the designs themselves.
GROWS: dict[str, str | None] = {
    "saltelli": None,  # base point i's block of D + 2 rows is the same whatever N is
    "sobol": None,  # the first n points of one scrambled sequence
    "random": None,  # row-major draws of one generator
    "lhs": "a Latin hypercube stratifies the whole design, so every point moves with the "
           "count",
    "grid": "a grid's levels are the centres of samples equal cells, so every point moves "
            "with the count",
}


def growth_problem(method: str) -> str | None:
    """None if a campaign of design ``method`` can grow to more samples (:data:`GROWS`),
    else why it cannot."""
    if method not in GROWS:
        raise ValueError(f"unknown sampling method {method!r}")
    return GROWS[method]


def unit_design(method: str, dims: int, n: int, seed: int) -> np.ndarray:
    """(n, dims) points in (0, 1): ``sobol`` (scrambled), ``lhs`` or ``random``; for
    ``saltelli``, the n·(dims + 2) points of Saltelli's design of n base points; for
    ``grid``, the n^dims points of :func:`grid_design`."""
    if method == "saltelli":
        u = saltelli_design(dims, n, seed)
    elif method == "grid":
        u = grid_design(dims, n)
    elif method == "sobol":
        with warnings.catch_warnings():
            # scipy warns that balance needs n = 2^k; any prefix of the sequence is still valid
            warnings.simplefilter("ignore", UserWarning)
            u = qmc.Sobol(dims, scramble=True, seed=seed).random(n)
    elif method == "lhs":
        u = qmc.LatinHypercube(dims, seed=seed).random(n)
    elif method == "random":
        # row-major draws: row i is the same whatever n is
        u = np.random.default_rng(seed).random((n, dims))
    else:
        raise ValueError(f"unknown sampling method {method!r}")
    return np.clip(u, _EPS, 1.0 - _EPS)


def grid_design(dims: int, n: int) -> np.ndarray:
    """(n^dims, dims) points: the centres (i + 1/2)/n of n equal cells per axis, the last
    axis fastest (point k of a 2-D grid is cell (k // n, k % n))."""
    levels = (np.arange(n) + 0.5) / n
    idx = np.indices((n,) * dims).reshape(dims, -1).T
    return levels[idx]


def point_values(factors: tuple[Factor, ...], u) -> dict[str, float]:
    """The parameter values of one point ``u`` of the unit cube (one coordinate per factor)."""
    return points_values(factors, np.asarray(u, float).reshape(1, -1))[0]


def points_values(factors: tuple[Factor, ...], u: np.ndarray) -> list[dict[str, float]]:
    """:func:`point_values` of each row of ``u`` (shape (n, factors)), the laws applied to
    whole columns (Factor.values_array: the same bits as one point at a time)."""
    columns: dict[str, list[float]] = {}
    for f, ui in zip(factors, u.T, strict=True):
        columns.update((k, v.tolist()) for k, v in f.values_array(ui).items())
    names = list(columns)
    return [dict(zip(names, row, strict=True)) for row in zip(*columns.values(), strict=True)]


#: rows of the unit design mapped at a time by :func:`iter_samples` (their dicts, ~1 KB
#: each, are held only for one block)
BLOCK = 4096


def samples(spec: CampaignSpec) -> list[dict[str, float]]:
    """Parameter values of every sample, ``{"Component.parameter": value}``, in sample order."""
    return list(iter_samples(spec))


def iter_samples(spec: CampaignSpec):
    """:func:`samples` one at a time: only the unit design is held (8 bytes per factor and
    point), not a dict per sample (about 1 KB each: 10^6 samples would not fit in 1 GiB)."""
    u = unit_design(spec.method, len(spec.factors), spec.samples, spec.seed)
    for start in range(0, len(u), BLOCK):
        yield from points_values(spec.factors, u[start:start + BLOCK])
