"""The plant at the limits of a double (issue 28): a step that overflows an angle is a
DivergenceError naming the first state that is not finite, as in the C twin (Python's
math.sin(inf) raised "math domain error"), and the state is kept."""

from __future__ import annotations

import math

import pytest

from quadtrack.contract.variables import DivergenceError
from quadtrack.plant.quadrotor import Quadrotor, derivatives, rk4_step, solve_inertia

HOVER = [0.65 * 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize(("h", "u", "words"), [
    (1e300, [1.0, 0.1, 0.1, 0.1, 0, 0, 0, 0, 0, 0], "state x=nan is not finite"),
    (1e50, [1.0, 0.1, 0.1, 0.1, 0, 0, 0, 0, 0, 0], "state phi=inf is not finite"),
    (10.0, [1e150, 1e150, 1e150, 1e150, 0, 0, 0, 0, 0, 0], "state phi=nan is not finite"),
])
def test_a_step_that_overflows_is_a_divergence_naming_the_state(h, u, words):
    plant = Quadrotor()
    before = plant.get_state()
    with pytest.raises(DivergenceError) as info:
        plant.advance(0.0, u, h)
    assert str(info.value) == words
    assert plant.get_state() == before


def test_an_infinite_angle_runs_as_nan_and_ordinary_ones_are_untouched():
    s = [0.0] * 12
    s[6] = math.inf
    d = derivatives(s, HOVER, 0.65, 9.81, 7.5e-3, 7.5e-3, 1.3e-2)
    assert all(math.isnan(v) for v in d[3:5])  # sin/cos of inf: NaN, as C's
    s[6] = 0.1
    step = rk4_step(s, HOVER, 1e-3, 0.65, 9.81, 7.5e-3, 7.5e-3, 1.3e-2)
    assert all(math.isfinite(v) for v in step)


def test_a_singular_inertia_gives_cs_signed_infinity():
    # det = Ixx * i11 + j13 * i13 = 0: C's 1/0 is inf (Python's raised ZeroDivisionError)
    got = solve_inertia(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    assert all(math.isnan(v) for v in got)  # 0 * inf, as in C
    # Ixx = j13 = j22 = j33 = 1, j23 = 0: det = 1 - 1 = +0, numerators (1, 0, -1)
    a, b, c = solve_inertia(1.0, 1.0, 1.0, 0.0, 1.0, 2.0, 5.0, 1.0)
    assert a == math.inf and math.isnan(b) and c == -math.inf
