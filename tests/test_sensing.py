"""Target sensing and estimation (issue 12): the TargetSensor and TargetEstimator models, their
FMUs, the sensed systems through our master and through an assembled FMU, and the filter's
consistency."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmu_helpers import ERROR, needs_front, status_of, unzipped
from scipy.stats import chi2

from quadtrack import contract
from quadtrack.contract.variables import ParameterError
from quadtrack.controllers.estimator import TargetEstimator, predict, update
from quadtrack.orchestration import catalog
from quadtrack.orchestration.analysis import sensing
from quadtrack.orchestration.catalog import run_scenario, scenario
from quadtrack.orchestration.cosim import Results, System, simulate
from quadtrack.orchestration.fmi import FmuInstance
from quadtrack.paths import SPECS_DIR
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


# -- the filter -------------------------------------------------------------------------------
def test_predict_and_update_are_the_kalman_equations():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    P = a @ a.T + np.eye(3)
    Pt = (P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2])
    x = np.array([0.3, -1.0, 2.0])
    d, q = 0.04, 3.0
    F = np.array([[1, d, d * d / 2], [0, 1, d], [0, 0, 1]])
    Q = q * np.array([[d**5 / 20, d**4 / 8, d**3 / 6], [d**4 / 8, d**3 / 3, d**2 / 2],
                      [d**3 / 6, d**2 / 2, d]])
    x1, P1 = predict(tuple(x), Pt, d, q)
    Pn = F @ P @ F.T + Q
    assert np.allclose(x1, F @ x) and np.allclose(P1, Pn[np.triu_indices(3)])
    H = np.array([[1.0, 0, 0]])
    K = (P @ H.T / (P[0, 0] + 0.01)).ravel()
    x2, P2 = update(tuple(x), Pt, 1.0, 0.01)
    assert np.allclose(x2, x + K * (1.0 - x[0]))
    assert np.allclose(P2, ((np.eye(3) - np.outer(K, H)) @ P)[np.triu_indices(3)])
    # predicting in two pieces is predicting at once (the white-jerk model composes)
    xa, Pa = predict(*predict(tuple(x), Pt, 0.01, q), 0.03, q)
    xb, Pb = predict(tuple(x), Pt, 0.04, q)
    assert np.allclose(xa, xb) and np.allclose(Pa, Pb)


def test_estimator_recovers_a_constant_acceleration_target_and_predicts_through_dropouts():
    s = TargetSensor(rate_hz=100.0, sigma_m=0.0, latency_s=0.02, dropout=0.3, seed=2)
    e = TargetEstimator(jerk_psd=0.0, sigma_meas=1e-3)
    for k in range(1500):
        t = k * STEP
        truth = [0.5 + 1.0 * t + 0.5 * 0.4 * t * t, -2.0 * t, 0.3 * t * t]
        y = _tick(e, t, _tick(s, t, truth))
    t = 1499 * STEP
    assert y[0:3] == pytest.approx([0.5 + t + 0.2 * t * t, -2.0 * t, 0.3 * t * t], abs=1e-3)
    assert y[3:6] == pytest.approx([1.0 + 0.4 * t, -2.0, 0.6 * t], abs=1e-2)
    assert y[6:9] == pytest.approx([0.4, 0.0, 0.6], abs=0.05)
    assert all(v > 0 for v in y[9:])


def _nees_runs(n_runs, *, latency=0.0, dropout=0.0, compensate=1, steps=1500):
    """NEES of the 9-state estimate (3 axes × p, v, a) at every 10 ms over ``n_runs`` seeds
    on a constant-acceleration target; (times, array n_runs × samples)."""
    sigma, p0 = 0.05, (2.0, 2.0, 2.0)
    out = []
    for seed in range(n_runs):
        s = TargetSensor(rate_hz=50.0, sigma_m=sigma, latency_s=latency, dropout=dropout,
                         seed=seed + 1)
        e = TargetEstimator(jerk_psd=0.0, sigma_meas=sigma, sigma0_pos=p0[0],
                            sigma0_vel=p0[1], sigma0_acc=p0[2], predict_to_now=compensate)
        # the truth's initial velocity and acceleration are drawn from the prior (mean 0)
        r = np.random.default_rng(1000 + seed)
        v0, a0 = r.normal(0, p0[1], 3), r.normal(0, p0[2], 3)
        row = []
        for k in range(steps):
            t = k * STEP
            truth = [v0[i] * t + 0.5 * a0[i] * t * t for i in range(3)]
            y = _tick(e, t, _tick(s, t, truth))
            if k % 10 == 9 and t > 0.2:
                err = np.array([y[0] - truth[0], y[1] - truth[1], y[2] - truth[2],
                                y[3] - (v0[0] + a0[0] * t), y[4] - (v0[1] + a0[1] * t),
                                y[5] - (v0[2] + a0[2] * t), y[6] - a0[0], y[7] - a0[1],
                                y[8] - a0[2]])
                # the covariance the outputs were computed with: the update advance made, at t
                nees = 0.0
                for ax in range(3):
                    c = e.covariance(ax, t)
                    P = np.array([[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]])
                    ea = err[[ax, 3 + ax, 6 + ax]]
                    nees += float(ea @ np.linalg.solve(P, ea))
                row.append(nees)
        out.append(row)
    return np.array(out)


@pytest.mark.parametrize(("latency", "dropout"), [(0.0, 0.0), (0.05, 0.1)])
def test_nees_stays_in_its_95_percent_chi_square_bounds(latency, dropout):
    n = 60
    nees = _nees_runs(n, latency=latency, dropout=dropout)
    mean = nees.mean(axis=0)  # average over the runs at each time
    lo, hi = chi2.ppf(0.025, 9 * n) / n, chi2.ppf(0.975, 9 * n) / n
    inside = np.mean((mean >= lo) & (mean <= hi))
    assert inside >= 0.9, (inside, lo, hi, mean.min(), mean.max())
    assert lo < mean.mean() < hi  # and on the whole, centred on 9


def test_nees_shows_an_uncompensated_latency():
    """The same test fails when the filter takes delayed measurements as current: the test can
    tell a consistent filter from an inconsistent one."""
    nees = _nees_runs(30, latency=0.1, compensate=0)
    hi = chi2.ppf(0.975, 9 * 30) / 30
    assert np.mean(nees.mean(axis=0) > hi) > 0.9


# -- the sensed systems ----------------------------------------------------------------------
def _with_true_target(res: Results) -> Results:
    return sensing.true_view(res)


@pytest.mark.parametrize("controller", ["pcstsm", "smc2"])
def test_ideal_grade_matches_perfect_information_within_1_mm_after_1_s(fmu_dir, controller):
    # A Kalman filter needs a prior; the sensor gives positions only, so the target's initial
    # velocity is the prior mean here. (Without it the first step's velocity estimate is 0; the
    # APF&PC's bearing around the target is neutral, so that one step leaves ~3 cm: the report.)
    prior = {"TargetEstimator.v0_x": 1.0, "TargetEstimator.v0_y": 1.0,
             "TargetEstimator.sigma0_vel": 1e-3, "TargetEstimator.sigma0_acc": 1e-3}
    system = System.load(catalog.sensed_file(controller), [catalog.grade_file("ideal")],
                         start_values=prior, fmu_dir=fmu_dir)
    sensed = _with_true_target(simulate(system, 3.0, STEP, output_interval=STEP))
    perfect = run_scenario(scenario("ground", "nominal", controller, 3.0), "inprocess",
                           output_interval=STEP)
    assert np.allclose(sensed.time, perfect.time)
    late = perfect.time >= 1.0
    d = np.sqrt(sum((sensed[q] - perfect[q]) ** 2 for q in "xyz"))
    assert d[late].max() < 1e-3
    # the estimate is the true target to well below a millimetre there
    est = np.max([np.abs(sensed[f"TargetEstimator.target_{q}"] - perfect[f"target_{q}"])[late]
                  for q in "xyz"])
    assert est < 1e-6
    # and the sensed system really is a different system (it saw the target through a sensor)
    assert "TargetSensor" in system.components and sensed["meas_valid"][-1] == 1.0


def test_sensed_master_equals_the_in_process_models(fmu_dir):
    res = sensing.run_sensed("pcstsm", "poor", stop_time=1.0, output_interval=1e-2, seed=1,
                             fmu_dir=fmu_dir)
    ref = sensing.run_sensed("pcstsm", "poor", stop_time=1.0, output_interval=1e-2, seed=1,
                             route="inprocess")
    for n in ("x", "y", "meas_x", "meas_valid", "TargetEstimator.target_vx", "est_var_ax"):
        assert np.array_equal(res[n], ref[n]), n
    assert 0.0 in res["meas_valid"][20:]  # a dropout happened (seed 1, 10 %)


def test_sensed_system_as_one_fmu_through_fmpy_simulate(fmu_dir, tmp_path):
    from quadtrack.orchestration.build.container import build_container

    system = System.load(catalog.sensed_file("pcstsm"), [catalog.grade_file("typical")],
                         fmu_dir=fmu_dir)
    fmu = build_container(system, tmp_path / "Sensed.fmu", stop_time=2.0)
    assert fmpy.validation.validate_fmu(str(fmu)) == []
    out = fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3)
    cont = Results(out.dtype.names, np.column_stack([out[n] for n in out.dtype.names]))
    res = simulate(system, 1.0, STEP, output_interval=1e-3)
    for n in ("x", "z", "meas_x", "TargetEstimator.target_x", "TargetTrajectory.target_y"):
        assert np.max(np.abs(res[n] - cont[n])) < 1e-9, n
    # 30 Hz with 50 ms latency: the first measurement arrives at 50 ms
    t = cont["time"]
    assert np.all(cont["meas_valid"][t < 0.0495] == 0.0) and cont["meas_valid"][-1] == 1.0


# -- the sensor through its FMU ----------------------------------------------------------------
def _sensor(fmu_dir, tmp_path, name) -> FmuInstance:
    return FmuInstance(name, unzipped(fmu_dir / "TargetSensor.fmu", tmp_path / name))


def _steps(inst, k0, n):
    out = []
    for k in range(k0, k0 + n):
        t = k * STEP
        inst.set_inputs([t, math.sin(t), 0.0])
        inst.do_step(t, STEP)
        out.append(inst.get_outputs())
    return out


def test_sensor_fmu_is_deterministic_and_restores_its_generator(fmu_dir, tmp_path):
    params = {"rate_hz": 200.0, "sigma_m": 0.1, "latency_s": 0.02, "dropout": 0.2, "seed": 77}
    with _sensor(fmu_dir, tmp_path, "s1") as a, _sensor(fmu_dir, tmp_path, "s2") as b:
        for inst in (a, b):
            inst.initialize(values=params, inputs=[0.0, 0.0, 0.0])
        first = _steps(a, 0, 100)
        assert _steps(b, 0, 100) == first  # same seed, same noise
        state = a.get_state()
        blob = a.serialize(state)
        ahead = _steps(a, 100, 200)
        a.set_state(state)
        assert _steps(a, 100, 200) == ahead  # the generator and the queue came back
        b.set_state(b.deserialize(blob))  # serialized, into the other instance
        assert _steps(b, 100, 200) == ahead
        model, expected = TargetSensor(**params), []
        for k in range(300):  # the FMU's outputs after doStep(t_k): at t_k + h, inputs of t_k
            u = [k * STEP, math.sin(k * STEP), 0.0]
            expected.append(contract.step(model, k * STEP, u, STEP))
        assert expected == first + ahead
        a.reset()
        a.initialize(values=params, inputs=[0.0, 0.0, 0.0])
        assert _steps(a, 0, 100) == first  # reset restarts the generator from the seed
        assert not a.messages(ERROR) and not b.messages(ERROR)


@needs_front
def test_sensor_fmu_refuses_bad_parameters_and_inputs_with_a_log_line(fmu_dir, tmp_path):
    with _sensor(fmu_dir, tmp_path, "bad") as inst:
        inst.setup(0.0)
        inst.enter_initialization_mode()
        assert status_of(inst.set_values, {"dropout": 1.5}) == ERROR
        assert "parameter dropout=1.5 must be >= 0 and < 1" in inst.messages(ERROR)[-1]
    with _sensor(fmu_dir, tmp_path, "nan") as inst:
        inst.initialize(inputs=[0.0, 0.0, 0.0])
        _steps(inst, 0, 3)
        inst.set_inputs([math.nan, 0.0, 0.0])
        assert status_of(inst.do_step, 3 * STEP, STEP) == ERROR
        assert "input target_x=nan is not finite" in inst.messages(ERROR)[-1]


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


def test_campaign_spec_varies_the_grade_and_the_seed(fmu_dir):
    import tomllib

    from quadtrack.orchestration.campaigns.spec import SpecError, parse_spec
    from quadtrack.paths import SYSTEMS_DIR

    path = SPECS_DIR / "sensed.toml"
    raw = tomllib.loads(path.read_text())
    for system in raw["system"]:  # the session's FMUs: a clean clone has no fmus/build/
        system["fmu_dir"] = str(fmu_dir)
    spec = parse_spec(raw, path)
    assert [s.ssv for s in spec.systems] == [(str(SYSTEMS_DIR / "sensor-typical.ssv"),),
                                             (str(SYSTEMS_DIR / "sensor-poor.ssv"),)]
    assert all(s.ssd.endswith("pcstsm-sensed.ssd") for s in spec.systems)
    seed = next(f for f in spec.factors if f.name == "TargetSensor.seed")
    draws = [seed.values(u)["TargetSensor.seed"] for u in (1e-9, 0.5, 1 - 1e-12)]
    assert draws == [1, 50001, 100000] and all(d == int(d) for d in draws)
    raw["system"][0]["sensor"] = "superb"
    with pytest.raises(SpecError, match="unknown sensor grade 'superb'"):
        parse_spec(raw, path)
