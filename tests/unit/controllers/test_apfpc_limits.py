"""APF&PC's saturation-aware references (issue 31, docs/model.md §3.10): the thrust vector in a
cone of half-angle ``tilt_max`` and under ``U1_max``, d̂1 frozen while limited; off by
default."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.contract import ParameterError
from quadtrack.controllers.apfpc import APFPC, limit_demand, thrust_and_attitude

M, G = 0.5, 9.8


def random_inputs(rng, n):
    """``n`` input vectors: the quadrotor 0.5..4 m from the target, any side, moving."""
    for _ in range(n):
        target = rng.uniform(-2, 2, 3)
        offset = rng.normal(size=3)
        offset *= rng.uniform(0.5, 4.0) / np.linalg.norm(offset)
        yield [*(target + offset), *rng.normal(0, 2, 3), *target, *rng.normal(0, 1, 3),
               *rng.normal(0, 2, 3)]


@pytest.mark.parametrize("tilt", [0.2, 0.6, 1.2])
def test_the_references_stay_in_the_cone(tilt):
    rng = np.random.default_rng(3)
    free, limited = APFPC(), APFPC(tilt_max=tilt)
    beyond = 0
    for u in random_inputs(rng, 300):
        U1, phi_d, theta_d, _, _ = limited.outputs(0.0, u)
        F1, fphi, ftheta, _, _ = free.outputs(0.0, u)
        # the thrust direction's angle from the vertical: cos = cos φd · cos θd
        cone = math.acos(min(1.0, math.cos(phi_d) * math.cos(theta_d)))
        assert cone <= tilt + 1e-12 and abs(phi_d) <= tilt + 1e-12 and abs(theta_d) <= tilt + 1e-12
        if math.acos(min(1.0, math.cos(fphi) * math.cos(ftheta))) > tilt:
            beyond += 1
            assert U1 <= F1 * (1 + 1e-12)  # limiting never asks for more thrust
        else:  # inside the cone the references are the free ones, to rounding
            np.testing.assert_allclose([U1, phi_d, theta_d], [F1, fphi, ftheta], rtol=1e-12,
                                       atol=1e-12)
    assert 30 < beyond < 300  # both cases happen


def test_a_downward_demand_becomes_level_and_no_thrust():
    """Uz + g < 0 (what makes θd pass π/2 in the aerial case, docs/model.md §3.9): in the cone
    it is cut to a vertical part of 0, so U1 = 0 and φd = θd = 0."""
    Ux, Uy, w, limited = limit_demand(3.0, -1.0, -15.0, M, G, math.tan(0.5), 0.0)
    assert limited and (Ux, Uy, w) == (0.0, 0.0, 0.0)
    assert thrust_and_attitude(Ux, Uy, w - G, M, G, 1.0)[0] == 0.0
    free = thrust_and_attitude(3.0, -1.0, -15.0, M, G, math.pi / 3)
    assert abs(free[2]) > math.pi / 2  # without the cone: a pitch reference past π/2


def test_the_thrust_limit_keeps_the_direction():
    rng = np.random.default_rng(4)
    for _ in range(200):
        Ux, Uy, Uz = rng.normal(0, 20, 3)
        a = limit_demand(Ux, Uy, Uz, M, G, 0.0, 7.0)
        U1 = M * math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
        assert U1 <= 7.0 * (1 + 1e-15)
        free = np.array([Ux, Uy, Uz + G])
        if M * np.linalg.norm(free) > 7.0:
            assert a[3]
            np.testing.assert_allclose(np.array(a[:3]) / np.linalg.norm(a[:3]),
                                       free / np.linalg.norm(free), rtol=1e-12, atol=1e-14)
        else:
            assert not a[3] and a[:3] == (Ux, Uy, Uz + G)


def test_the_adaptation_is_frozen_while_limited():
    rng = np.random.default_rng(5)
    frozen = moved = 0
    for u in random_inputs(rng, 100):
        c = APFPC(tilt_max=0.3, U1_max=8.0)
        c.outputs(0.0, u)
        before = list(c.d_hat)
        free = APFPC()
        free.outputs(0.0, u)
        free.advance(0.0, u, 1e-2)
        c.advance(0.0, u, 1e-2)
        Ux, Uy, Uz, *_ = c._law_at(u)
        if limit_demand(Ux, Uy, Uz, M, G, math.tan(0.3), 8.0)[3]:
            assert c.d_hat == before
            frozen += 1
        else:
            assert c.d_hat == free.d_hat != before
            moved += 1
    assert frozen and moved


@pytest.mark.parametrize("name,bad", [("tilt_max", -0.1), ("tilt_max", math.pi / 2),
                                      ("tilt_max", 2.0), ("U1_max", -1.0),
                                      ("U1_max", math.inf)])
def test_out_of_range_limits_are_refused(name, bad):
    with pytest.raises(ParameterError, match=name):
        APFPC(**{name: bad})
