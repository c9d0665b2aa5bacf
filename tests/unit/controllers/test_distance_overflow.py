"""ρ at the limits of a double (issue 28): the controllers' distance is the plain
√(x² + y² + z²) wherever that sum is finite (so every ordinary run keeps its bits), and a
representable distance whose squares overflow is computed, not inf (which the start-up
fallback turned into DBL_MAX with status OK)."""

from __future__ import annotations

import math
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack.controllers.apfpc import APFPC
from quadtrack.controllers.common import distance

finite = st.floats(-1e150, 1e150, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(x=finite, y=finite, z=finite)
def test_the_plain_form_where_the_sum_is_finite(x, y, z):
    assert distance(x, y, z) == math.sqrt(x * x + y * y + z * z)  # bit for bit


@pytest.mark.parametrize(("xyz", "rho"), [
    ((1e305, 0.0, 0.0), 1e305),
    ((-1e308, 0.0, 0.0), 1e308),
    ((3e200, 4e200, 0.0), 5e200),
    ((1e200, 1e200, 1e200), math.sqrt(3.0) * 1e200),
    ((sys.float_info.max, 0.0, 0.0), sys.float_info.max),
])
def test_a_distance_whose_squares_overflow_is_computed(xyz, rho):
    assert distance(*xyz) == pytest.approx(rho, rel=4e-16)
    assert math.isfinite(distance(*xyz))


def test_past_the_largest_double_it_is_inf_and_nan_stays_nan():
    big = sys.float_info.max
    assert distance(big, big, 0.0) == math.inf
    assert distance(math.inf, 0.0, 0.0) == math.inf
    assert math.isnan(distance(math.nan, 1e300, 0.0))


def test_the_apfpc_rho_output_of_a_far_target_is_its_distance():
    # the target 1e305 m away along x: its squared distance overflows
    ctrl = APFPC()
    u = [0.0] * 15
    u[6] = -1e305  # target_x
    y = ctrl.outputs(0.0, u)
    assert y[4] == 1e305  # was sys.float_info.max
