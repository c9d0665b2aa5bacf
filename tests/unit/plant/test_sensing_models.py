"""Target sensing models (issue 12): the TargetSensor, and the sensor-estimator chain in
process (the estimator's own tests: tests/unit/controllers/test_estimator.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.contract.variables import ParameterError
from quadtrack.orchestration import catalog
from quadtrack.orchestration.analysis import sensing
from quadtrack.plant.sensor import STATE_HEAD, TargetSensor, gaussian
from quadtrack.plant.target import Target

STEP = 1e-3


# -- the sensor model ---------------------------------------------------------------------------
def _tick(model, t, u):
    """The outputs at ``t`` (s) for ``u``, then the step [t, t + STEP] with ``u`` held."""
    y = model.outputs(t, u)
    model.advance(t, u, STEP)
    return y


def _run_sensor(sensor, n, path=lambda t: (t, 2.0 * t, -t)):
    return [_tick(sensor, k * STEP, path(k * STEP)) for k in range(n)]


def test_sensor_samples_at_its_rate_holds_and_delays():
    s = TargetSensor(rate_hz=50.0, sigma_m=0.0, latency_s=0.03, dropout=0.0)
    out = _run_sensor(s, 200)
    for k, (x, y, z, valid, age) in enumerate(out):
        t = k * STEP
        if t < 0.03 - 1e-12:  # nothing has arrived yet
            assert valid == 0.0 and (x, y, z) == (0.0, 0.0, 0.0)
            assert age == pytest.approx(t, abs=1e-12)
            continue
        taken = math.floor((t - 0.03) * 50.0 + 1e-9) / 50.0  # the last sample that has arrived
        assert valid == 1.0
        assert age == pytest.approx(t - taken, abs=1e-9)
        assert (x, y, z) == pytest.approx((taken, 2.0 * taken, -taken), abs=1e-9)


def test_sensor_noise_has_its_sigma_and_is_seeded():
    a = _run_sensor(TargetSensor(rate_hz=1000.0, sigma_m=0.2, seed=11), 4000)
    b = _run_sensor(TargetSensor(rate_hz=1000.0, sigma_m=0.2, seed=11), 4000)
    c = _run_sensor(TargetSensor(rate_hz=1000.0, sigma_m=0.2, seed=12), 4000)
    assert a == b and a != c
    err = np.array([[o[0] - k * STEP, o[1] - 2 * k * STEP, o[2] + k * STEP]
                    for k, o in enumerate(a)])
    assert abs(err.mean()) < 0.01  # 12000 draws of σ = 0.2: the mean's std is 0.002
    assert err.std() == pytest.approx(0.2, rel=0.03)
    assert abs(np.corrcoef(err[:-1, 0], err[1:, 0])[0, 1]) < 0.05  # white


def test_gaussian_generator_moments():
    state, xs = 3, []
    for _ in range(20000):
        state, n = gaussian(state)
        xs.append(n)
    xs = np.array(xs)
    assert abs(xs.mean()) < 0.03 and xs.std() == pytest.approx(1.0, rel=0.03)
    assert np.mean(np.abs(xs) > 1.96) == pytest.approx(0.05, abs=0.007)


def test_sensor_dropout_rate_and_what_a_dropout_holds():
    s = TargetSensor(rate_hz=1000.0, sigma_m=0.0, dropout=0.3, seed=4)
    out = _run_sensor(s, 5000)
    valid = np.array([o[3] for o in out])
    assert np.mean(valid == 0.0) == pytest.approx(0.3, abs=0.03)
    for k in range(1, len(out)):
        if out[k][3] == 0.0:  # positions held from the last valid sample, age restarts
            assert out[k][:3] == out[k - 1][:3] and out[k][4] == 0.0
    # changing the dropout does not change the noise of the samples that survive
    n1 = _run_sensor(TargetSensor(rate_hz=1000.0, sigma_m=0.1, dropout=0.0, seed=4), 300)
    n2 = _run_sensor(TargetSensor(rate_hz=1000.0, sigma_m=0.1, dropout=0.5, seed=4), 300)
    same = [k for k in range(300) if n2[k][3] == 1.0]
    assert same and all(n1[k][:3] == n2[k][:3] for k in same)


def test_sensor_state_round_trip_and_parameter_errors():
    params = {"rate_hz": 30.0, "sigma_m": 0.05, "latency_s": 0.1, "dropout": 0.2, "seed": 9}

    def go(sensor, k0, n):
        return [_tick(sensor, k * STEP, (k * STEP, 2.0 * k * STEP, 0.0))
                for k in range(k0, k0 + n)]

    s = TargetSensor(**params)
    go(s, 0, 123)
    saved = s.get_state()
    assert len(saved) == STATE_HEAD + 5 * s.capacity and saved[STATE_HEAD - 1] > 0  # in flight
    ahead = go(s, 123, 300)
    r = TargetSensor(**params)
    r.set_state(saved)
    assert go(r, 123, 300) == ahead
    with pytest.raises(ParameterError, match="samples in flight"):
        TargetSensor(rate_hz=1e5, latency_s=1.0)
    with pytest.raises(ParameterError, match="dropout=1.0 must be"):
        TargetSensor(dropout=1.0)
    with pytest.raises(ValueError, match="state has"):
        r.set_state(saved[:-1])


# -- the sensed systems ----------------------------------------------------------------------
def test_grades_and_systems_are_current():
    from quadtrack.orchestration.catalog import files
    from quadtrack.paths import SYSTEMS_DIR

    for name, text in files().items():
        if "sensed" in name or name.startswith("sensor-"):
            assert (SYSTEMS_DIR / name).read_text() == text, name
    g = catalog.GRADES
    assert [g[k][0]["rate_hz"] for k in g] == [1000.0, 100.0, 30.0, 10.0]
    assert [g[k][0]["sigma_m"] for k in g] == [0.0, 0.01, 0.05, 0.1]
    assert [g[k][0]["latency_s"] for k in g] == [0.0, 0.0, 0.05, 0.1]
    assert [g[k][0]["dropout"] for k in g] == [0.0, 0.0, 0.0, 0.1]


def test_target_free_sensor_estimator_chain_in_process():
    """The in-process route wires the true target to the sensor only."""
    res = sensing.run_sensed("pcstsm", "good", stop_time=0.5, route="inprocess")
    truth = Target()
    t = res.time
    tx = np.array([truth.outputs(v)[0] for v in t])
    assert np.allclose(res["TargetTrajectory.target_x"], tx)
    assert np.max(np.abs(res["TargetEstimator.target_x"][t > 0.2] - tx[t > 0.2])) < 0.03
    assert not np.array_equal(res["TargetEstimator.target_x"], tx)


