"""The master algorithm, the SSP systems and the container FMU (issue: orchestration).

Equality across routes: our master and the in-process runner in the same scheme, the container
FMU and our master in Gauss-Seidel; step-size convergence; the paper's claims through the FMUs;
and bad systems rejected before the run starts.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmu_helpers import needs_front

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.catalog import (
    files,
    run_scenario,
    scenario,
    system_file,
    variation_files,
)
from quadtrack.orchestration.cosim import MasterError, Results, System, simulate
from quadtrack.orchestration.cosim.ssp import SystemFileError, read_ssd
from quadtrack.paths import SYSTEMS_DIR


def load(controller="pcstsm", case="ground", variation="nominal", fmu_dir=None, **start):
    return System.load(system_file(controller, case), variation_files(variation),
                       start_values=start, fmu_dir=fmu_dir)


def max_diff(a: Results, b: Results) -> float:
    common = [n for n in a.names[1:] if n in b]
    assert len(common) >= 30
    assert np.array_equal(a.time, b.time)
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in common)


@pytest.mark.parametrize("mode", ["gauss-seidel", "jacobi"])
def test_master_equals_inprocess_in_the_same_scheme(fmu_dir, mode):
    res = simulate(load(variation="disturbed", fmu_dir=fmu_dir), 5.0, 1e-3, mode=mode)
    ref = run_scenario(scenario("ground", "disturbed"), "inprocess", 1e-3, stop_time=5.0, mode=mode)
    assert max_diff(res, ref) < 1e-9


def test_gauss_seidel_and_jacobi_differ_by_the_loop_delay(fmu_dir):
    gs = simulate(load(fmu_dir=fmu_dir), 3.0, 1e-3)
    ja = simulate(load(fmu_dir=fmu_dir), 3.0, 1e-3, mode="jacobi")
    assert max_diff(gs, ja) > 1e-6  # different schemes...
    d_rho = np.max(np.abs(metrics.distance(gs) - metrics.distance(ja)))
    assert d_rho < 0.01  # ...same closed loop: the 2 ms extra delay moves rho by < 1 cm


def test_container_fmu_equals_gauss_seidel_master(fmu_dir, container_fmu):
    assert fmpy.validation.validate_fmu(str(container_fmu)) == []
    out = fmpy.simulate_fmu(str(container_fmu), stop_time=3.0, output_interval=1e-3,
                            start_values={"PaperDisturbance.scale": 1.0})
    cont = Results(out.dtype.names, np.column_stack([out[n] for n in out.dtype.names]))
    res = simulate(load(variation="disturbed", fmu_dir=fmu_dir), 3.0, 1e-3)
    assert max_diff(res, cont) < 1e-9


def test_container_scenario_parameters_are_settable(container_fmu):
    md = fmpy.read_model_description(str(container_fmu))
    # named after the system, not after one of its components (a shadowed name once made it
    # "STSMAttitudeController", and our master's messages with it)
    assert md.modelName == "QuadrotorTracking"
    assert list(System.single_fmu(container_fmu).components) == ["QuadrotorTracking"]
    names = {v.name: v for v in md.modelVariables}
    for p in ("QuadrotorPlant.m", "QuadrotorPlant.z0", "TargetTrajectory.z_rate",
              "PaperDisturbance.scale", "APFPCPositionController.rho_d"):
        assert names[p].causality == "parameter"
    out = fmpy.simulate_fmu(str(container_fmu), stop_time=0.5, output_interval=1e-3,
                            start_values={"QuadrotorPlant.z0": 1.2})
    assert out["z"][0] == 1.2


def test_step_size_convergence(fmu_dir):
    system = load(variation="disturbed", fmu_dir=fmu_dir)
    rho = {}
    for h in (1e-3, 5e-4, 2.5e-4):
        r = simulate(system, 4.0, h, output_interval=1e-3)
        rho[h] = (r.time, metrics.distance(r))
    t = rho[1e-3][0]
    late = t >= 0.5
    for h in (5e-4, 2.5e-4):
        assert np.allclose(rho[h][0], t)
        assert np.max(np.abs(rho[h][1] - rho[1e-3][1])[late]) < 0.01


@pytest.fixture(scope="module")
def paper_runs(fmu_dir):
    runs = {}
    for case, var, ctl in [("ground", "nominal", "pcstsm"), ("ground", "nominal", "smc2"),
                           ("ground", "heavy", "pcstsm"), ("ground", "light", "pcstsm"),
                           ("aerial", "disturbed", "pcstsm")]:
        runs[(case, var, ctl)] = simulate(load(ctl, case, var, fmu_dir=fmu_dir), 20.0, 1e-3,
                                          output_interval=1e-3)
    return runs


def test_claim_ground_nominal_settles_under_2s_and_faster_than_2smc(paper_runs):
    ours = metrics.distance_convergence_time(paper_runs[("ground", "nominal", "pcstsm")],
                                             band=0.02)
    smc = metrics.distance_convergence_time(paper_runs[("ground", "nominal", "smc2")],
                                            band=0.02)
    assert ours < 2.0
    assert ours < smc


@pytest.mark.parametrize("variation", ["heavy", "light"])
def test_claim_robust_to_30_percent_mass_and_inertia(paper_runs, variation):
    t = metrics.distance_convergence_time(paper_runs[("ground", variation, "pcstsm")],
                                          band=0.02)
    assert t < 2.5


def test_claim_aerial_attitude_error_below_009_after_convergence(paper_runs):
    r = paper_runs[("aerial", "disturbed", "pcstsm")]
    t_conv = metrics.attitude_convergence_time(r, band=0.05)
    assert t_conv < 3.0
    e = np.abs(metrics.attitude_error(r))
    assert np.max(e[r.time > t_conv]) < 0.09


# -- bad systems: a clear error before the run ------------------------------------------------
def _copy_system(tmp_path: Path, name="pcstsm.ssd") -> Path:
    for f in SYSTEMS_DIR.iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / name


def test_missing_fmu_file(tmp_path):
    ssd = _copy_system(tmp_path)
    with pytest.raises(SystemFileError, match="TargetTrajectory.fmu does not exist"):
        System.load(ssd, fmu_dir=tmp_path / "nowhere")


@pytest.mark.parametrize("end,match", [
    ("U1_typo", "has no variable 'U1_typo'"),           # a variable that does not exist
    ("d2_mode", "type mismatch Real -> Integer"),       # Real output into an Integer
    ("x", "QuadrotorPlant.x has causality output, not input"),  # output into an output
])
def test_bad_connection_end(tmp_path, fmu_dir, end, match):
    ssd = _copy_system(tmp_path)
    ssd.write_text(ssd.read_text().replace('endElement="QuadrotorPlant" endConnector="U1"',
                                           f'endElement="QuadrotorPlant" endConnector="{end}"', 1))
    with pytest.raises(SystemFileError, match=match):
        System.load(ssd, fmu_dir=fmu_dir)


@pytest.mark.parametrize("damage,match", [
    (lambda t: t[: len(t) // 2], "not well-formed XML"),
    (lambda t: t.replace("ssd:System ", "ssd:Sys ", 1).replace("</ssd:System>", "</ssd:Sys>"),
     "no ssd:System"),
    (lambda t: t.replace('startElement="TargetTrajectory"', 'startElement="Nobody"', 1),
     "unknown component 'Nobody'"),
    (lambda t: t.replace('source="ground.ssv"', 'source="missing.ssv"'), "missing.ssv does not"),
])
def test_malformed_system_files(tmp_path, fmu_dir, damage, match):
    ssd = _copy_system(tmp_path)
    ssd.write_text(damage(ssd.read_text()))
    with pytest.raises(SystemFileError, match=match):
        System.load(ssd, fmu_dir=fmu_dir)


def test_unknown_parameter_and_bad_integer(fmu_dir):
    with pytest.raises(SystemFileError, match="no parameter 'mass'"):
        load(fmu_dir=fmu_dir, **{"QuadrotorPlant.mass": 1.0})
    with pytest.raises(UsageError, match="d2_mode is an Integer"):  # the validation layer's
        load(fmu_dir=fmu_dir, **{"QuadrotorPlant.d2_mode": 0.5})
    with pytest.raises(SystemFileError, match="no component 'Nobody'"):
        load(fmu_dir=fmu_dir, **{"Nobody.m": 1.0})


def test_input_connected_twice(tmp_path, fmu_dir):
    ssd = _copy_system(tmp_path)
    text = ssd.read_text()
    extra = ('<ssd:Connection startElement="STSMAttitudeController" startConnector="U2" '
             'endElement="QuadrotorPlant" endConnector="U1" />')
    ssd.write_text(text.replace("</ssd:Connections>", extra + "</ssd:Connections>"))
    with pytest.raises(SystemFileError, match="connected twice"):
        System.load(ssd, fmu_dir=fmu_dir)


def test_invalid_parameter_value_is_refused_before_any_fmu_runs(fmu_dir):
    """The Block's range, checked by the validation layer when the system loads (the FMU's own
    refusal of the same value is tested in tests/fmus/test_fmus.py)."""
    with pytest.raises(UsageError, match=r"QuadrotorPlant.m=-1.0: must be > 0"):
        load(fmu_dir=fmu_dir, **{"QuadrotorPlant.m": -1.0})


@needs_front
@pytest.mark.parametrize(("start", "failing"), [
    ({"QuadrotorPlant.m": -1.0}, "QuadrotorPlant"),  # the 3rd, when its parameters are set
    ({"APFPCPositionController.rho_min": 3.0}, "APFPCPositionController"),  # the 4th, exchange
])
def test_an_initialization_error_names_only_the_fmu_that_failed(fmu_dir, capsys, start,
                                                                failing):
    """Issue 19: the master terminates only the instances it initialized, so a failed
    initialization no longer makes the others log a refused fmi2Terminate. The value is put
    behind the validation layer's back (which would refuse it before any FMU loads), as for a
    third-party FMU whose ranges the host cannot judge: the FMU itself refuses it."""
    system = load(fmu_dir=fmu_dir)
    for key, value in start.items():
        component, name = key.split(".")
        system.components[component].parameters[name] = value
    assert system.order.index(failing) in (2, 3)
    calls = []
    with pytest.raises(MasterError) as info:
        simulate(system, 0.1, 1e-3, echo_level=2, fmi_logger=calls.append)  # the CLI's echo
    msg, err = str(info.value), capsys.readouterr().err
    assert f"initialization failed: {failing} answered Error" in msg
    assert [n for n in system.order if n in msg + err] == [failing], (msg, err)
    assert "fmi2Terminate" not in err and not any(c.startswith("fmi2Terminate") for c in calls)
    assert sum(c.startswith("fmi2FreeInstance") for c in calls) == len(system.order)


def test_a_run_terminates_every_instance_it_initialized(fmu_dir):
    calls = []
    simulate(load(fmu_dir=fmu_dir), 0.01, 1e-3, fmi_logger=calls.append)
    ends = [c.split("(")[0] for c in calls if c.startswith(("fmi2Terminate", "fmi2FreeInstance"))]
    assert ends == ["fmi2Terminate", "fmi2FreeInstance"] * 5
    assert all(c.endswith("-> OK") for c in calls if c.startswith("fmi2Terminate"))


@needs_front
def test_failure_mid_run_names_fmu_time_and_log_and_keeps_results(fmu_dir):
    system = load(variation="disturbed", fmu_dir=fmu_dir, **{"PaperDisturbance.scale": 400.0})
    with pytest.raises(MasterError) as info:
        simulate(system, 5.0, 1e-3)
    msg = str(info.value)
    assert "QuadrotorPlant answered Discard to fmi2DoStep" in msg
    assert "left |" in msg  # the plant's own log line: the angle left its domain
    partial = info.value.results
    assert partial is not None and len(partial) > 10
    assert np.all(np.isfinite(partial.data))
    t_fail = float(msg.split("stopped at t=")[1].split(" s")[0])
    assert partial.time[-1] == pytest.approx(t_fail, abs=1e-9)


def test_committed_system_files_are_current():
    for name, text in files().items():
        assert (SYSTEMS_DIR / name).read_text() == text, (
            f"{name}: python -m quadtrack.orchestration.catalog")


def test_system_wiring_is_complete():
    desc = read_ssd(system_file("pcstsm", "ground"))
    ends = {(e, c) for _, _, e, c in desc.connections}
    for inp in ("U1", "U2", "U3", "U4", "d1_x", "d2_psi"):
        assert ("QuadrotorPlant", inp) in ends
    assert ("STSMAttitudeController", "phi_d") in ends
    assert ("APFPCPositionController", "target_az") in ends


def test_cli_simulate_writes_csv(tmp_path, fmu_dir):
    from quadtrack.orchestration.cli import main

    ssd = _copy_system(tmp_path)
    ssd.write_text(ssd.read_text().replace("../../fmus/build/", str(fmu_dir) + "/"))
    out = tmp_path / "r.csv"
    assert main(["simulate", str(ssd), "--stop-time", "0.5", "--output-interval", "0.01",
                 "--output-file", str(out), "--quiet"]) == 0
    r = Results.read_csv(out)
    assert r.names[:4] == ("time", "target_x", "target_y", "target_z")
    assert len(r) == 51 and r.time[-1] == pytest.approx(0.5)


def test_snapshot_and_restore_repeat_a_stretch_bit_for_bit(fmu_dir):
    from quadtrack.orchestration.cosim import Cosimulation

    with Cosimulation(load(variation="disturbed", fmu_dir=fmu_dir), 1e-3) as co:
        co.run(0.5)
        snap = co.snapshot()
        first = co.run(1.0)
        co.restore(snap)
        again = co.run(1.0)
        co.release(snap)
    assert np.array_equal(first.data, again.data)
    assert first.time[0] == pytest.approx(0.5) and first.time[-1] == pytest.approx(1.0)
    whole = simulate(load(variation="disturbed", fmu_dir=fmu_dir), 1.0, 1e-3)
    assert np.array_equal(whole.data[500:], first.data)  # resuming equals one run


@needs_front
def test_fmus_get_debug_logging_only_when_every_message_is_wanted(container_fmu, capsys):
    """loggingOn is FMI's debug logging: off by default (fmpy's container then logs none of
    its internal calls), on with ``echo_level=0`` (``--debug-logging``); an error inside the
    container is reported either way, with its component's message."""
    from quadtrack.orchestration.cosim import Cosimulation

    alone = System.single_fmu(container_fmu)
    with Cosimulation(alone, 1e-3) as co:
        co.run(0.002)
        quiet = co._run.logbook.of("QuadrotorTracking")
    with Cosimulation(alone, 1e-3, echo_level=0) as co:
        co.run(0.002)
        loud = co._run.logbook.of("QuadrotorTracking")
    assert quiet == []
    # the container's calls of its five components (the logbook keeps the last 200 lines)
    assert len(loud) > 100 and sum("fmi2DoStep" in line for line in loud) >= 5
    assert "fmi2DoStep" in capsys.readouterr().err
    bad = System.single_fmu(container_fmu, {"QuadrotorPlant.m": -1.0})
    with pytest.raises(MasterError, match=r"parameter m=-1.0 must be > 0"):
        simulate(bad, 0.01)
