"""The factors' laws applied to whole columns of a design (Factor.values_array, how a
campaign maps its samples) give each point the bits the law gives it alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import sampling
from quadtrack.orchestration.campaigns.spec import Factor, load_spec
from quadtrack.orchestration.catalog.specs import spec_path

LAWS = [
    Factor("u", "uniform", -0.3, 0.7, ("A.u",), (0.0,)),
    Factor("n", "normal", 1.0, 0.2, ("A.n",), (1.0,), low=0.5, high=1.6),
    Factor("s", "scale", 0.7, 1.3, ("A.m", "A.I"), (0.5, 0.004)),
    Factor("k", "uniform", 1.0, 9.0, ("A.seed",), (1.0,), integer=True),
]


@pytest.mark.parametrize("factor", LAWS, ids=lambda f: f.law + ("-int" if f.integer else ""))
def test_a_column_maps_each_draw_as_one_draw_alone(factor):
    u = np.random.default_rng(7).random(500)
    u[:3] = [1e-12, 0.5, 1 - 1e-12]  # the design's clipped faces and the middle
    column = factor.values_array(u)
    for i, ui in enumerate(u):
        alone = factor.values(float(ui))
        assert list(alone) == list(column)
        for name, v in alone.items():
            assert type(v) is float and v == column[name][i]
            assert np.signbit(v) == np.signbit(column[name][i])


def test_the_normal_law_is_truncated_and_the_integers_stay_in_range():
    u = np.linspace(1e-12, 1 - 1e-12, 1001)
    x = LAWS[1].values_array(u)["A.n"]
    assert x.min() >= 0.5 and x.max() <= 1.6 and np.all(np.diff(x) >= 0)
    k = LAWS[3].values_array(u)["A.seed"]
    assert set(k) == set(range(1, 10))  # every integer of [1, 9], none outside


def test_blocks_of_a_design_are_its_points_one_by_one(monkeypatch):
    spec = dataclasses.replace(load_spec(spec_path("robustness")), samples=8)
    monkeypatch.setattr(sampling, "BLOCK", 5)  # blocks that split the design unevenly
    u = sampling.unit_design(spec.method, len(spec.factors), spec.samples, spec.seed)
    got = list(sampling.iter_samples(spec))
    assert len(got) == len(u) == 8 * 7
    assert got == [sampling.point_values(spec.factors, row) for row in u]
