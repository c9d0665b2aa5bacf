"""The metrics' ρ is the controllers' distance bit for bit (issue 28), overflow included: the
derived STL signal ``rho`` and APF&PC's recorded ``rho`` stay the same number."""

from __future__ import annotations

import numpy as np

from quadtrack.controllers.common import distance
from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.cosim import Results


def test_metrics_distance_is_the_controllers_distance_bit_for_bit():
    rng = np.random.default_rng(28)
    n = 400
    scale = 10.0 ** rng.uniform(-3, 308, size=(n, 1))  # ordinary to overflowing squares
    p = rng.normal(size=(n, 3)) * scale
    p[:7] = [[1e305, 0, 0], [-1e308, 0, 0], [3e200, 4e200, 0], [1e-200, 0, 0], [0, 0, 0],
             [1.5, -2.0, 0.5], [1e154, 1e154, 1e154]]
    t = np.arange(n) * 0.01
    zero = np.zeros(n)
    res = Results(["time", "x", "y", "z", "target_x", "target_y", "target_z"],
                  np.column_stack([t, p[:, 0], p[:, 1], p[:, 2], zero, zero, zero]))
    got = metrics.distance(res)
    want = np.array([distance(*row) for row in p.tolist()])
    assert np.array_equal(got, want)
    assert np.isfinite(got).all() and got[0] == 1e305 and got[1] == 1e308
