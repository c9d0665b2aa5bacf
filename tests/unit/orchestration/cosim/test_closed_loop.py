"""Closed loop in process (the in-process route, quadtrack.orchestration.cosim.inprocess):
the paper's scenarios, 20 s at 1 ms.

Settling time = last exit from the band |ρ − ρd| < 2 cm (5 cm for the 2-SMC baseline).
Measured with this suite's models (1 ms RK4 plant): ground nominal 1.66 s, disturbed 1.66 s,
heavy 1.66 s, light 1.78 s; aerial nominal 2.11 s, disturbed 2.12 s; 2-SMC (variant 1) ground
nominal 2.02 s (5 cm band).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from model_helpers import settling_time

from quadtrack.orchestration.analysis.metrics import distance
from quadtrack.orchestration.catalog import run_scenario, scenario
from quadtrack.orchestration.cosim import SimulationError

RHO_D = 2.0
STOP, STEP = 20.0, 1e-3
N_SAMPLES = int(round(STOP / STEP)) + 1


def _with_params(sc, block: str, values: dict):
    """A copy of the frozen scenario ``sc`` with ``values`` merged into ``block``'s params."""
    params = {name: dict(p) for name, p in sc.params.items()}
    params.setdefault(block, {}).update(values)
    return dataclasses.replace(sc, params=params)


@pytest.fixture(scope="module")
def runs():
    """Each scenario simulated at most once per module: ``runs(case, variation, controller)``."""
    cache = {}

    def get(case, variation="nominal", controller="pcstsm"):
        key = (case, variation, controller)
        if key not in cache:
            sc = scenario(case, variation, controller, stop_time=STOP)
            cache[key] = run_scenario(sc, "inprocess", step=STEP)
        return cache[key]

    return get


def _settle(res, band):
    return settling_time(res.time, distance(res) - RHO_D, band)


def _attitude_error(res):
    return np.abs(np.column_stack([res[a] - res[f"{a}_d"] for a in ("phi", "theta", "psi")]))


@pytest.mark.parametrize("variation", ["nominal", "disturbed"])
def test_ground_target_settles_within_2cm_under_2s(runs, variation):
    res = runs("ground", variation)
    assert len(res) == N_SAMPLES and res.time[-1] == pytest.approx(STOP)
    rho = distance(res)
    assert rho[0] == pytest.approx(1.5)  # starts inside ρd: pushed outward first
    t_s = _settle(res, 0.02)
    assert 1.0 < t_s < 2.0, f"ground {variation}: settled at {t_s:.3f} s"
    assert np.abs(rho[res.time >= 10.0] - RHO_D).max() < 5e-3
    assert rho.min() > 1.4  # never pulled towards the target (ρmin = 0.96)


@pytest.mark.parametrize("variation", ["heavy", "light"])
def test_ground_target_robust_to_mass_and_inertia(runs, variation):
    """Plant m, I ×1.3 / ×0.7 (controllers nominal), with both disturbances."""
    res = runs("ground", variation)
    t_s = _settle(res, 0.02)
    assert t_s < 2.5, f"ground {variation}: settled at {t_s:.3f} s"
    assert np.abs(distance(res)[res.time >= 10.0] - RHO_D).max() < 5e-3


@pytest.mark.parametrize("variation", ["nominal", "disturbed"])
def test_aerial_target_settles_within_2cm(runs, variation):
    res = runs("aerial", variation)
    assert distance(res)[0] == pytest.approx(math.sqrt(2.0))
    t_s = _settle(res, 0.02)
    assert 1.0 < t_s < 3.0, f"aerial {variation}: settled at {t_s:.3f} s"
    assert np.abs(distance(res)[res.time >= 10.0] - RHO_D).max() < 1e-2


@pytest.mark.parametrize("case", ["ground", "aerial"])
def test_attitude_tracks_references(runs, case):
    """Θ follows the APF&PC's Θd; ψ goes to ψd = π/3; the radial field keeps the initial
    relative direction (ground: the UAV ends ≈ 2 m above the car)."""
    res = runs(case, "disturbed")
    t = res.time
    assert _attitude_error(res)[t >= 3.0].max() < 0.01
    assert abs(res["psi"][-1] - math.pi / 3) < 1e-3
    pr = np.column_stack([res[q] - res[f"target_{q}"] for q in "xyz"])
    n0, nT = pr[0] / np.linalg.norm(pr[0]), pr[-1] / np.linalg.norm(pr[-1])
    assert n0 @ nT > 0.98
    if case == "ground":
        assert nT[2] > 0.99


def test_disturbance_actually_applied(runs):
    """The disturbed runs differ from the nominal one (the scale reaches the plant)."""
    nom, dist = runs("ground", "nominal"), runs("ground", "disturbed")
    assert np.all(nom["d2_psi"] == 0.0) and dist["d2_psi"].max() == pytest.approx(0.7, abs=1e-3)
    assert np.abs(nom["x"] - dist["x"]).max() > 1e-3


def test_smc2_heading_variant_settles_within_5cm(runs):
    """2-SMC, variant 1 (heading frame + feed-forward, the default), ground nominal: settles
    within 5 cm (2.02 s measured), later than APF&PC+STSM in the same band (paper: 3.8 vs 1.8 s)."""
    res = runs("ground", "nominal", "smc2")
    assert len(res) == N_SAMPLES
    t_s = _settle(res, 0.05)
    assert t_s < 4.0, f"2-SMC settled at {t_s:.3f} s"
    assert _settle(runs("ground", "nominal"), 0.05) < t_s
    assert abs(res["psi"][-1] - math.pi / 3) < 1e-3


def test_smc2_literal_variant_diverges_at_psi_d_pi_over_3():
    """The literal 2-SMC law (variant 0) at ψd = π/3 DIVERGES: it ignores the x↔φ / y↔θ
    coupling through sin ψ, the roll oscillation grows every second (|φ| ≈ 0.08, 0.23, 0.30,
    0.41, 0.73 rad at t = 1…5 s) until φ leaves (−π/2, π/2) at t ≈ 5.58 s, and the runner
    raises SimulationError (its partial results end there, ρ ≈ 2.48 m)."""
    sc = _with_params(scenario("ground", "nominal", "smc2", stop_time=STOP),
                      "SMC2Controller", {"variant": 0})
    assert sc.params["SMC2Controller"] == {"variant": 0}
    with pytest.raises(SimulationError, match="phi") as info:
        run_scenario(sc, "inprocess", step=STEP)
    res = info.value.results
    assert res is not None and 3.0 < res.time[-1] < 10.0
    assert abs(res["phi"][-1]) > 1.5
    peaks = [np.abs(res["phi"][(res.time >= k) & (res.time < k + 1)]).max() for k in range(1, 5)]
    assert all(b > a for a, b in zip(peaks, peaks[1:], strict=False))  # growing oscillation
    assert abs(distance(res)[-1] - RHO_D) > 0.2


def test_smc2_literal_variant_is_stable_at_psi_d_pi_over_4():
    """…whereas at ψd = π/4 the same literal law stays bounded and settles within 5 cm
    (2.25 s measured): the failure is the heading coupling, not the law as such."""
    sc = _with_params(scenario("ground", "nominal", "smc2", stop_time=STOP),
                      "SMC2Controller", {"variant": 0, "psi_ref": math.pi / 4})
    res = run_scenario(sc, "inprocess", step=STEP)
    assert len(res) == N_SAMPLES
    assert _settle(res, 0.05) < 4.0
    assert np.abs(res["phi"]).max() < 0.5
