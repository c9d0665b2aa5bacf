"""The report's Sobol' indices in bounded memory (sensitivity.analyze: the bootstrap a block
of resamples at a time) are SALib's own analyze, bit for bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import sensitivity

sobol = pytest.importorskip("SALib.analyze.sobol")


def _salib(y, d, seed):
    problem = {"num_vars": d, "names": [f"x{j}" for j in range(d)], "bounds": [[0, 1]] * d}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = sobol.analyze(problem, y, calc_second_order=False,
                          num_resamples=sensitivity.RESAMPLES,
                          conf_level=sensitivity.CONF_LEVEL, seed=seed)
    return {k: np.asarray(s[k], float) for k in ("S1", "S1_conf", "ST", "ST_conf")}, caught


def _ours(y, d, seed):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = sensitivity.analyze(sobol, y, d, seed)
    return got, caught


def _design_outputs(n, d, rng, kind):
    """Outputs of a Saltelli design of n base points: a smooth model with interactions, a
    heavy-tailed one, or a 0/1 indicator (a requirement's satisfaction)."""
    u = rng.random((n * (d + 2), d))
    u = u[:, [j % d for j in range(max(d, 3))]]  # at least 3 columns for the models
    if kind == "smooth":
        return np.sin(3 * u[:, 0]) + u[:, 1] * u[:, 2] ** 2 + 0.1 * u[:, -1]
    if kind == "tails":
        return np.exp(4 * u[:, 0] * u[:, 1]) - 1 / (u[:, 2] + 0.01)
    return (u[:, 0] + 0.3 * u[:, 1] > 1.1).astype(float)


@pytest.fixture
def blocked(monkeypatch):
    """analyze() in blocks from 2048 base points on (the default), or at every size."""
    def at(n):
        monkeypatch.setattr(sensitivity, "BLOCKS_FROM", n)
    return at


@pytest.mark.parametrize("kind", ["smooth", "tails", "indicator"])
@pytest.mark.parametrize("n, d", [(16, 2), (64, 5), (1024, 3), (2048, 5), (4096, 2),
                                  (6000, 4)])
def test_the_bootstrap_in_blocks_is_salibs_to_the_bit(kind, n, d):
    y = _design_outputs(n, d, np.random.default_rng(n + d), kind)
    want, _ = _salib(y, d, seed=11)
    got, _ = _ours(y, d, seed=11)
    for k in want:
        assert got[k].tobytes() == want[k].tobytes(), k


def test_blocks_of_every_shape_and_a_last_block_of_one_resample(monkeypatch, blocked):
    y = _design_outputs(2048, 4, np.random.default_rng(3), "tails")
    want, _ = _salib(y, 4, seed=5)
    for block in (1, 7, 199, 500):  # 1: taken as 2; 7 leaves 4 at the end; 199 leaves 1
        monkeypatch.setattr(sensitivity, "RESAMPLE_BLOCK", block)
        got, _ = _ours(y, 4, seed=5)
        for k in want:
            assert got[k].tobytes() == want[k].tobytes(), (block, k)


def test_a_constant_bootstrap_warns_as_salib_does(blocked):
    # every output but one equal: the intervals are 0 where the resamples see no spread
    blocked(1)
    y = np.zeros(8 * 4)
    y[5] = 1.0
    want, w_want = _salib(y, 2, seed=2)
    got, w_got = _ours(y, 2, seed=2)
    for k in want:
        assert got[k].tobytes() == want[k].tobytes(), k
    assert sorted(str(w.message) for w in w_got) == sorted(str(w.message) for w in w_want)


def test_small_designs_are_salibs_own_call(monkeypatch):
    calls = []
    real = sobol.analyze
    monkeypatch.setattr(sobol, "analyze", lambda *a, **k: calls.append(1) or real(*a, **k))
    y = _design_outputs(sensitivity.BLOCKS_FROM // 2, 3, np.random.default_rng(1), "smooth")
    _ours(y, 3, seed=3)
    assert calls == [1]
    _ours(_design_outputs(sensitivity.BLOCKS_FROM, 3, np.random.default_rng(1), "smooth"), 3, 3)
    assert calls == [1]  # from BLOCKS_FROM on, in blocks
