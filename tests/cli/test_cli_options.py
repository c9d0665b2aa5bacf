"""``quadtrack simulate`` with fmpy's options (issue 14).

Option parsing and every error found before a run are tested in-process through
``quadtrack.orchestration.cli.main`` (no FMU is instantiated there: the system files are read, the
FMUs' modelDescriptions parsed); runs that step FMUs go through a subprocess. The FMUs come from the
session's ``fmu_dir``; the system files are copies pointing at it.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.simulation import Input
from fmu_helpers import needs_front

from quadtrack.contract.errors import UsageError
from quadtrack.contract.signals import APPLIED
from quadtrack.orchestration import cli
from quadtrack.orchestration.analysis.plots import (
    signal_figures,
    signal_panels,
    write_signal_plots,
)
from quadtrack.orchestration.analysis.units import axis_label, parameter_unit, unit_text
from quadtrack.orchestration.commands import simulate as simulate_cmd
from quadtrack.orchestration.cosim import Results, System
from quadtrack.orchestration.cosim.inputs import InputFile, InputFileError, interpolate
from quadtrack.orchestration.cosim.ssp import SystemFileError, ssd_text
from quadtrack.orchestration.fmi import LogBook
from quadtrack.paths import SYSTEMS_DIR
from quadtrack.plant import TARGET_TRAJECTORY

INPUTS = ["U1", "U2", "U3", "U4", "d1_x", "d1_y", "d1_z", "d2_phi", "d2_theta", "d2_psi"]
STATES = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "phi_dot", "theta_dot",
          "psi_dot"]


# -- fixtures and helpers ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def native_fmu(tmp_path_factory, build_in_subprocess) -> Path:
    if shutil.which("gcc") is None:
        pytest.skip("no gcc: the native plant cannot be built")
    out = tmp_path_factory.mktemp("native")
    build_in_subprocess("quadtrack.fmus.native.build", out)
    return out / "QuadrotorPlantC.fmu"


def run(*args, cwd) -> subprocess.CompletedProcess:
    """``quadtrack simulate ...`` in a subprocess (FMUs are loaded there, not in pytest)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "simulate",
                           *map(str, args),
                           "--quiet"], cwd=cwd, capture_output=True, text=True, timeout=600,
                          env=env)


def main_error(capsys, *args) -> str:
    """Run ``cli.main(["simulate", ...])`` expecting exit 2; the error text."""
    assert cli.main(["simulate", *map(str, args)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: "), err
    return err


def plant_parameters(system: Path, *ssv: Path) -> list[str]:
    """The plant's bound parameters of a system as NAME VALUE words (exact repr)."""
    params = System.load(system, list(ssv)).components["QuadrotorPlant"].parameters
    return [w for k, v in params.items() for w in (k, repr(float(v)))]


# -- --start-values ------------------------------------------------------------------------------
def test_start_values_take_several_pairs_after_one_flag_and_the_flag_repeats():
    args = cli.parser().parse_args(["simulate", "s.ssd", "--start-values", "P.m", "0.6",
                                    "P.g", "-9.7", "--start-values", "P.z0", "2e0"])
    assert args.start_values == [["P.m", "0.6", "P.g", "-9.7"], ["P.z0", "2e0"]]
    assert simulate_cmd.start_value_pairs(args.start_values) == {"P.m": 0.6, "P.g": -9.7,
                                                                 "P.z0": 2.0}


@pytest.mark.parametrize("words, message", [
    (["QuadrotorPlant.m", "0.6", "QuadrotorPlant.z0"], "takes NAME VALUE pairs; got 3 words"),
    (["QuadrotorPlant.m", "heavy"], "start value QuadrotorPlant.m='heavy' is not a number"),
    (["QuadrotorPlant.m", "nan"], "is not finite"),
    (["QuadrotorPlant.mass", "0.6"], "QuadrotorPlant has no parameter 'mass'"),
    (["Rotor.m", "0.6"], "has no component 'Rotor'"),
])
def test_bad_start_values_stop_before_the_run(systems, tmp_path, capsys, words, message):
    out = tmp_path / "r.csv"
    err = main_error(capsys, systems / "pcstsm.ssd", "--start-values", *words,
                     "--output-file", out)
    assert message in err
    assert not out.exists()


def test_single_fmu_start_values_accept_plain_and_component_names(fmu_dir):
    s = System.single_fmu(fmu_dir / "QuadrotorPlant.fmu", {"z0": 3.0, "QuadrotorPlant.g": 10})
    assert list(s.components) == ["QuadrotorPlant"]
    assert s.components["QuadrotorPlant"].parameters == {"z0": 3.0, "g": 10}
    assert s.components["QuadrotorPlant"].inputs == []  # nothing connected
    with pytest.raises(SystemFileError, match="has no variable 'zz0'"):
        System.single_fmu(fmu_dir / "QuadrotorPlant.fmu", {"zz0": 1.0})
    with pytest.raises(SystemFileError, match="does not exist"):
        System.single_fmu(fmu_dir / "Nothing.fmu")


# -- --output-variables --------------------------------------------------------------------------
def test_output_variables_resolve_contract_and_component_names(systems, fmu_dir, tmp_path):
    s = System.load(systems / "pcstsm.ssd")
    assert s.columns_for(["z", "QuadrotorPlant.x", "rho", "z"]) == ["z", "x", "rho"]
    with pytest.raises(SystemFileError, match="records no output 'zz'"):
        s.columns_for(["z", "zz"])
    # two components with the same outputs: the bare name is ambiguous, Component.name is not
    src = fmu_dir / "QuadrotorPlant.fmu"
    two = tmp_path / "two.ssd"
    two.write_text(ssd_text("two", [("A", str(src), {}, {}), ("B", str(src), {}, {})], []))
    s2 = System.load(two)
    assert s2.columns_for(["B.z", "A.z"]) == ["B.z", "A.z"]
    with pytest.raises(SystemFileError, match="'z' is ambiguous in two: 2 components output it; "
                       "write one of A.z, B.z"):
        s2.columns_for(["z"])


def test_unknown_output_variable_stops_before_the_run(systems, tmp_path, capsys):
    out = tmp_path / "r.csv"
    err = main_error(capsys, systems / "pcstsm.ssd", "--output-variables", "x", "altitude",
                     "--output-file", out)
    assert "records no output 'altitude'" in err and "its outputs: target_x" in err
    assert not out.exists()


def test_system_run_with_several_options(systems, tmp_path):
    """--output-variables, --start-values (two pairs after one flag, then a second flag),
    --start-time, --output-interval and --show-plot (Agg: nothing shown), closed loop."""
    out = tmp_path / "r.csv"
    proc = run(systems / "pcstsm.ssd", "--start-time", "1", "--stop-time", "1.2",
               "--output-interval", "0.01", "--output-variables", "QuadrotorPlant.z", "rho",
               "x", "y", "target_x", "target_y", "target_z",
               "--start-values", "QuadrotorPlant.z0", "1.8", "TargetTrajectory.x_offset", "0.5",
               "--start-values", "TargetTrajectory.x_rate", "2", "--show-plot",
               "--output-file", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = Results.read_csv(out)
    assert res.names == ("time", "z", "rho", "x", "y", "target_x", "target_y", "target_z")
    np.testing.assert_allclose(res.time, 1.0 + 0.01 * np.arange(21), rtol=0, atol=1e-12)
    assert res["z"][0] == 1.8
    rates = {p.name: p.default for p in TARGET_TRAJECTORY.parameters}
    np.testing.assert_allclose(res["target_x"], 0.5 + 2.0 * res.time, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["target_y"], rates["y_amp"] * np.sin(rates["y_freq"]
                                                                     * res.time), atol=1e-12)
    # the position controller's rho is the quadrotor-target distance at the same instant
    rho = np.sqrt((res["x"] - res["target_x"]) ** 2 + (res["y"] - res["target_y"]) ** 2
                  + (res["z"] - res["target_z"]) ** 2)
    np.testing.assert_allclose(res["rho"], rho, rtol=1e-12)


# -- a single FMU: ours and a third-party one ----------------------------------------------------
@pytest.mark.parametrize("which", ["python", "native"])
def test_single_fmu_free_fall_from_start_values(fmu_dir, native_fmu, tmp_path, which):
    """No thrust (U1 keeps its start 0): z = z0 - g (t - t0)^2 / 2, vz = -g (t - t0), from
    --start-time 0.5; RK4 integrates the parabola exactly."""
    fmu = fmu_dir / "QuadrotorPlant.fmu" if which == "python" else native_fmu
    out = tmp_path / "r.csv"
    proc = run(fmu, "--start-time", "0.5", "--stop-time", "1.5", "--start-values", "z0", "3",
               "QuadrotorPlant.g", "10", "phi0", "0", "--output-variables", "z", "vz", "phi",
               "--output-file", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = Results.read_csv(out)
    assert res.names == ("time", "z", "vz", "phi")
    tau = res.time - 0.5
    assert res.time[0] == 0.5 and res.time[-1] == pytest.approx(1.5) and len(res) == 1001
    np.testing.assert_allclose(res["z"], 3.0 - 5.0 * tau**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["vz"], -10.0 * tau, rtol=0, atol=1e-12)
    assert np.all(res["phi"] == 0.0)


# -- --input-file --------------------------------------------------------------------------------
def _fmpy_interpolate(time, t, table, discrete):
    v, _ = Input.interpolate(time, t, table.T, discrete=discrete, after_event=True)
    return np.asarray(v)


def test_interpolation_follows_fmpy_input():
    """Against fmpy's own Input.interpolate (as applied before a co-simulation step), with a
    step change (repeated time) and times before, at, between and after the samples."""
    t = np.array([0.0, 0.1, 0.25, 0.25, 0.5, 1.0])
    table = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [-3.0, -30.0], [4.0, 40.0],
                      [5.0, 50.0]])
    times = [-1.0, 0.0, 0.05, 0.1, 0.2, 0.25, 0.3, 0.5, 0.75, 1.0, 2.0]
    for discrete in (False, True):
        mask = np.array([discrete, discrete])
        for tt in times:
            np.testing.assert_array_equal(interpolate(tt, t, table, mask),
                                          _fmpy_interpolate(tt, t, table, discrete),
                                          err_msg=f"t={tt}, discrete={discrete}")
    # a mixed table: column 0 continuous, column 1 discrete
    v = interpolate(0.05, t, table, np.array([False, True]))
    assert v[0] == pytest.approx(1.5) and v[1] == 10.0
    # at a sample time (within 1e-9) the sample itself, exactly
    assert interpolate(0.1 + 1e-12, t, table, np.array([False, False]))[0] == 2.0
    assert interpolate(0.3 * 3 - 0.4, t, table, np.array([False, False]))[0] == 4.0


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_input_file_columns_are_checked(systems, fmu_dir, tmp_path, capsys):
    closed = System.load(systems / "pcstsm.ssd")
    alone = System.single_fmu(fmu_dir / "QuadrotorPlant.fmu")
    good = _write(tmp_path / "good.csv", "time,QuadrotorPlant.U1,d2_psi\n0,4.9,0\n1,5.0,0.1\n")
    f = InputFile.read(good, alone)
    assert f.targets == [("QuadrotorPlant", "U1"), ("QuadrotorPlant", "d2_psi")]
    np.testing.assert_allclose(f.values(0.5), [4.95, 0.05])
    cases = [
        ("time,U1\n0,4.9\n", closed, "QuadrotorPlant.U1 is connected (from "
                                     "APFPCPositionController.U1)"),
        ("time,thrust\n0,4.9\n", alone, "column 'thrust': no component has a variable"),
        ("time,z\n0,1\n", alone, "QuadrotorPlant.z is not an input (causality output)"),
        ("time,U1\n0,4.9\n1,x\n", alone, "line 3, column U1: 'x' is not a number"),
        ("time,U1\n1,4.9\n0,5\n", alone, "the time column decreases"),
        ("U1,U2\n4.9,0\n4.9,0\n", alone, "the first column must be 'time' (s), as in "
                                          "fmpy's input files; found 'U1', 'U2'"),
        ("time,U1,QuadrotorPlant.U1\n0,1,1\n", alone, "driven by two columns"),
        ("time,U1\n", alone, "at least one row"),
    ]
    for text, system, message in cases:
        with pytest.raises(InputFileError) as exc:
            InputFile.read(_write(tmp_path / "bad.csv", text), system)
        assert message in str(exc.value)
    # fmpy finds the time column by its name, wherever it is
    moved = InputFile.read(_write(tmp_path / "moved.csv", "U1,time\n4.9,0\n5.0,1\n"), alone)
    assert moved.time.tolist() == [0.0, 1.0] and moved.table[:, 0].tolist() == [4.9, 5.0]
    # the encoding: UTF-8 with or without a byte-order mark; anything else is named
    (tmp_path / "bom.csv").write_bytes("time,U1\n0,4.9\n".encode("utf-8-sig"))
    assert InputFile.read(tmp_path / "bom.csv", alone).targets == [("QuadrotorPlant", "U1")]
    for data, message in [("time,U1\n0,4.9\n".encode("utf-16"), "is UTF-16 text"),
                          (b"time,U1\n0,\x004.9\n", "not a text file (it holds NUL bytes)"),
                          (bytes(range(128, 256)), "is not UTF-8 text (byte 0")]:
        (tmp_path / "enc.csv").write_bytes(data)
        with pytest.raises(InputFileError, match=re.escape(message)):
            InputFile.read(tmp_path / "enc.csv", alone)
    with pytest.raises(InputFileError, match="is a folder"):
        InputFile.read(tmp_path, alone)
    # and through the CLI: exit 2 before the run
    bad = _write(tmp_path / "bad.csv", "time,U1,x_rate\n0,4.9,1\n")
    err = main_error(capsys, systems / "pcstsm.ssd", "--input-file", bad)
    assert "U1 is connected" in err and "'x_rate': TargetTrajectory.x_rate is not an input" in err


def test_plant_alone_driven_by_recorded_inputs_reproduces_the_closed_loop(systems, fmu_dir,
                                                                          tmp_path):
    """The closed loop (disturbed ground case, every step recorded) gives U1…U4, d1, d2 at each
    t_k; the Gauss-Seidel master holds those over [t_k, t_k + h]. The plant FMU alone, driven
    by that file (exact at the samples) with the same parameters, retraces the states."""
    ssd, ssv = systems / "pcstsm.ssd", systems / "disturbed.ssv"
    closed_csv = tmp_path / "closed.csv"
    proc = run(ssd, "--parameters", ssv, "--stop-time", "2", "--output-file", closed_csv,
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    closed = Results.read_csv(closed_csv)
    assert np.ptp(closed["d1_x"]) > 0 and np.ptp(closed["U2"]) > 0  # the inputs do vary
    inputs = tmp_path / "inputs.csv"
    Results(["time", *INPUTS], np.column_stack([closed.time, *[closed[n] for n in INPUTS]])) \
        .write_csv(inputs)
    alone_csv = tmp_path / "alone.csv"
    proc = run(fmu_dir / "QuadrotorPlant.fmu", "--stop-time", "2", "--input-file", inputs,
               "--start-values", *plant_parameters(ssd, ssv), "--output-file", alone_csv,
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    alone = Results.read_csv(alone_csv)
    assert alone.names == ("time", *STATES, *APPLIED)
    np.testing.assert_array_equal(alone.time, closed.time)
    for n in STATES:
        np.testing.assert_allclose(alone[n], closed[n], rtol=0, atol=1e-12, err_msg=n)
    assert np.ptp(closed["x"]) > 1.0  # it went somewhere: the target moves at 1 m/s


# -- --validate ----------------------------------------------------------------------------------
def test_validate_lists_fmpy_problems_and_stops(fmu_dir, tmp_path, capsys):
    bad = tmp_path / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(fmu_dir / "QuadrotorPlant.fmu") as zin, \
            zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'name="U2"', b'name="U1"', 1)
            zout.writestr(item, data)
    err = main_error(capsys, bad, "--validate", "--output-file", tmp_path / "r.csv")
    assert "1 problem(s) found by fmpy's validation" in err
    assert 'QuadrotorPlant.fmu: The variable name "U1"' in err and "is not unique" in err
    assert not (tmp_path / "r.csv").exists()


def test_our_fmus_pass_fmpy_validation(systems):
    assert simulate_cmd.validation_problems(System.load(systems / "pcstsm.ssd")) == []
    assert simulate_cmd.validation_problems(System.load(systems / "smc2.ssd")) == []


# -- logging -------------------------------------------------------------------------------------
def test_logbook_echoes_messages_from_its_level(capsys):
    quiet, loud = LogBook(echo_level=2), LogBook(echo_level=0)
    try:
        for book in (quiet, loud):
            book.add(b"plant", 0, b"logAll", b"stepped")
            book.add(b"plant", 1, b"logStatusWarning", b"odd")
            book.add(b"plant", 3, b"logStatusError", b"broken")
        err = capsys.readouterr().err.splitlines()
        assert err == ["plant: [Error] broken",
                       "plant: [OK] stepped", "plant: [Warning] odd", "plant: [Error] broken"]
        assert quiet.of("plant") == ["[OK] stepped", "[Warning] odd", "[Error] broken"]
    finally:
        quiet.close()
        loud.close()


def test_logging_flags_choose_the_echo_level_and_the_fmi_logger():
    for flags, level, fmi in (([], 2, False), (["--debug-logging"], 0, False),
                              (["--fmi-logging"], 2, True)):
        args = cli.parser().parse_args(["simulate", "m.fmu", *flags])
        opts = simulate_cmd.master_options(args)
        assert opts["echo_level"] == level and ("fmi_logger" in opts) == fmi


def test_fmi_logging_prints_every_call_of_the_run(fmu_dir, tmp_path):
    proc = run(fmu_dir / "QuadrotorPlant.fmu", "--stop-time", "0.005", "--fmi-logging",
               "--start-values", "U1", "4.9", "--output-file", tmp_path / "r.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    calls = [ln for ln in proc.stderr.splitlines() if ln.startswith("[FMI] ")]
    names = [ln[6:].split("(")[0] for ln in calls]
    assert names[:2] == ["fmi2Instantiate", "fmi2SetupExperiment"]
    assert names.count("fmi2DoStep") == 5 and names[-2:] == ["fmi2Terminate", "fmi2FreeInstance"]
    # the start value set with its value reference and value, and the status
    vr = next(v.valueReference for v in System.single_fmu(fmu_dir / "QuadrotorPlant.fmu")
              .components["QuadrotorPlant"].fmu.md.modelVariables if v.name == "U1")
    assert any(f"vr=[{vr}], nvr=1, value=[4.9]) -> OK" in ln for ln in calls), calls[:6]
    steps = [ln for ln in calls if ln.startswith("[FMI] fmi2DoStep")]
    assert "currentCommunicationPoint=0.004, communicationStepSize=0.001" in steps[-1]
    gets = [ln for ln in calls if ln.startswith("[FMI] fmi2GetReal")]
    assert all(ln.endswith("-> OK") and "nvr=17" in ln for ln in gets)  # 12 states, 5 applied


def _without_bound(src: Path, dst: Path, name: str) -> Path:
    """A copy of the FMU ``src`` whose modelDescription gives ``name`` no min: an FMU whose
    ranges are not this checkout's block's, so the host leaves the range to the FMU."""
    import zipfile

    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info.filename)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                at = text.index(f'name="{name}"')
                end = text.index("</ScalarVariable>", at)
                data = (text[:at] + text[at:end].replace(' min="0.0"', "") + text[end:]).encode()
            zo.writestr(info, data)
    return dst


@needs_front
def test_fmu_errors_are_shown_as_they_come_without_flags(fmu_dir, tmp_path):
    """m = -1: the validation layer refuses it before anything loads (exit 2, the plant's own
    range); on a plant whose modelDescription gives m no range (an FMU of other code: the
    host leaves the range to it), the FMU refuses it: it logs at Error, without
    --debug-logging that line still reaches stderr as it comes, and the run stops (exit 1)."""
    proc = run(fmu_dir / "QuadrotorPlant.fmu", "--stop-time", "0.01", "--start-values", "m",
               "-1", "--output-file", tmp_path / "r.csv", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "error: --start-values: QuadrotorPlant.m=-1.0: must be > 0\n"
    other = _without_bound(fmu_dir / "QuadrotorPlant.fmu", tmp_path / "QuadrotorPlant.fmu", "m")
    proc = run(other, "--stop-time", "0.01", "--start-values", "m", "-1", "--output-file",
               tmp_path / "r.csv", cwd=tmp_path)
    assert proc.returncode == 1
    echoed = [ln for ln in proc.stderr.splitlines() if ln.startswith("QuadrotorPlant: [Error]")]
    assert echoed and "m=-1" in echoed[0], proc.stderr


# -- --show-plot ---------------------------------------------------------------------------------
def test_signal_figures_group_the_signals_with_their_units_six_panels_at_most(tmp_path):
    names = ["time", "x", "y", "z", "target_x", "phi", "phi_d", "rho", "U1", "U2", "U3", "U4",
             "vx", "vy", "vz", "phi_dot", "theta_dot", "custom", "d1_x", "d2_phi"]
    units = {"x": "m", "y": "m", "z": "m", "target_x": "m", "phi": "rad", "phi_d": "rad",
             "rho": "m", "U1": "N", "U2": "N.m", "U3": "N.m", "U4": "N.m", "vx": "m/s",
             "vy": "m/s", "vz": "m/s", "phi_dot": "rad/s", "theta_dot": "rad/s",
             "d1_x": "N", "d2_phi": "rad/s2"}
    t = np.linspace(0.0, 1.0, 11)
    res = Results(names, np.column_stack([t] + [np.sin(t + k) for k in range(len(names) - 1)]),
                  meta={"units": units})
    panels = signal_panels(res.names, units)
    assert [p for p, _ in panels] == ["position (m)", "attitude (rad)", "distance ρ (m)",
                                      "thrust U1 (N)", "torques U2–U4 (N·m)", "velocity (m/s)",
                                      "angle rate (rad/s)", "custom", "d1_x (N)",
                                      "d2_phi (rad/s²)"]
    figs = signal_figures(res, "run")  # units from res.meta
    assert [len(f.get_axes()) for f in figs] == [5, 5]  # the tracking panels, then the rest
    axes = [ax for f in figs for ax in f.get_axes()]
    assert [ax.get_ylabel() for ax in axes] == [p for p, _ in panels]
    assert [[ln.get_label() for ln in ax.get_lines()] for ax in axes] == [m for _, m in panels]
    x, target = axes[0].get_lines()[0], axes[0].get_lines()[3]
    assert target.get_label() == "target_x" and target.get_linestyle() == "--"
    assert target.get_color() == x.get_color()  # a target in its signal's colour
    np.testing.assert_array_equal(axes[5].get_lines()[1].get_ydata(), res["vy"])
    assert [f.get_axes()[0].get_title() for f in figs] == ["run (1/2)", "run (2/2)"]
    assert all(f.get_axes()[-1].get_xlabel() == "time (s)" for f in figs)
    # a signal whose unit differs from its family's gets a panel of its own
    split = signal_panels(["time", "vx", "vy"], {"vx": "m/s", "vy": "km/h"})
    assert split == [("vx (m/s)", ["vx"]), ("vy (km/h)", ["vy"])]
    # few signals: one figure; qualified names group by their variable
    one = Results(["time", "QuadrotorPlant.z", "APFPCPositionController.U1"],
                  np.column_stack([t, t, t]))
    assert [p for p, _ in signal_panels(one.names)] == ["position", "thrust U1"]
    written = write_signal_plots(res, tmp_path / "signals.png", "run")
    assert written == [tmp_path / "signals.png", tmp_path / "signals-2.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written)
    pdf = write_signal_plots(res, tmp_path / "signals.pdf", "run")
    assert pdf == [tmp_path / "signals.pdf"]
    assert pdf[0].read_bytes()[:5] == b"%PDF-" and pdf[0].read_bytes().count(b"/Type /Page\n") \
        + pdf[0].read_bytes().count(b"/Type /Page ") + pdf[0].read_bytes().count(
            b"/Type /Page>") >= 2
    with pytest.raises(UsageError, match="give a file ending in .png, .svg, .pdf"):
        write_signal_plots(res, tmp_path / "signals.jpg")


def test_unit_style():
    assert [unit_text(u) for u in ("m/s2", "N.m", "kg.m2", "N.m.s2", "1/s", "1", "", None,
                                   "m2/s5")] == ["m/s²", "N·m", "kg·m²", "N·m·s²", "1/s", "",
                                                 "", "", "m²/s⁵"]
    assert axis_label("ρ", "m") == "ρ (m)" and axis_label("seed", "1") == "seed"
    assert parameter_unit("QuadrotorPlant.Ixx") == "kg.m2"
    assert parameter_unit("PIDRoll.kp") == parameter_unit("QuadrotorPlant.nothing") == ""


def test_show_signals_builds_pyplot_figures_and_says_when_there_is_no_display():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quadtrack.orchestration.analysis.plots import can_show, show_signals

    assert not can_show()  # Agg: no window can open
    t = np.linspace(0.0, 2.0, 5)
    res = Results(["time", "z", "U1"], np.column_stack([t, 1.5 - t, 4.9 + 0 * t]),
                  meta={"units": {"z": "m", "U1": "N"}})
    (fig,) = show_signals(res, "alone")
    try:
        assert plt.fignum_exists(fig.number)
        assert [ax.get_ylabel() for ax in fig.get_axes()] == ["position (m)", "thrust U1 (N)"]
        np.testing.assert_array_equal(fig.get_axes()[0].get_lines()[0].get_ydata(), res["z"])
    finally:
        plt.close(fig)


def test_plot_file_and_show_plot_without_a_display(systems, tmp_path):
    proc = run(systems / "pcstsm.ssd", "--stop-time", "0.5", "--plot-file", "run.svg",
               "--show-plot", "--output-file", tmp_path / "r.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "wrote run.svg" in proc.stdout and "wrote run-2.svg" in proc.stdout
    svg = (tmp_path / "run.svg").read_text()
    assert "position (m)" in svg and "torques U2–U4 (N·m)" in svg  # units on the axes
    assert "--show-plot: no display" in proc.stderr and "--plot-file" in proc.stderr


def test_a_bad_plot_file_stops_before_the_run(systems, tmp_path, capsys):
    out = tmp_path / "r.csv"
    err = main_error(capsys, systems / "pcstsm.ssd", "--plot-file", tmp_path / "p.jpg",
                     "--output-file", out)
    assert "give a file ending in .png, .svg, .pdf" in err and not out.exists()
    err = main_error(capsys, systems / "pcstsm.ssd", "--plot-file", tmp_path / "no" / "p.png",
                     "--output-file", out)
    assert "does not exist" in err and not out.exists()


# -- docs/cli.md -----------------------------------------------------------------------------------
def test_docs_cli_lists_every_simulate_option_with_its_fmpy_counterpart():
    from quadtrack.orchestration.commands.docs import FMPY_COUNTERPART

    sub = next(a for a in cli.parser()._actions if a.dest == "command").choices["simulate"]
    ours = {o for a in sub._actions for o in a.option_strings if o.startswith("--")} - {"--help"}
    assert set(FMPY_COUNTERPART) == ours  # a new option needs its counterpart (or "–")
    text = (SYSTEMS_DIR.parent.parent / "docs" / "cli.md").read_text()
    table = text[text.index("### `quadtrack simulate`"):]
    table = table[:table.index("\n### ")]
    rows = [r for r in table.splitlines() if r.startswith("| `--")]
    listed = {r.split("`")[1].split()[0] for r in rows}
    assert listed == ours
    for r in rows:  # the last cell: an fmpy option, or "–"
        last = r.rstrip(" |").rsplit("|", 1)[1].strip()
        assert last == "–" or last.startswith("`--"), r


def test_quadtrack_linearize_takes_linearize_s_own_options(tmp_path, capsys):
    args = cli.parser().parse_args(["linearize", "--quick", "--no-fmu", "--out", str(tmp_path),
                                    "--step", "2e-3"])
    assert (args.quick, args.no_fmu, args.outdir, args.step) == (True, True, tmp_path, 2e-3)
    assert args.fine_step == 1e-4
    # the same options and defaults as ``python -m quadtrack.orchestration.linearize``
    from quadtrack.orchestration.linearize.cli import add_arguments
    own = vars(add_arguments(argparse.ArgumentParser()).parse_args([]))
    ours = vars(cli.parser().parse_args(["linearize"]))
    assert {k: ours[k] for k in own} == own
    # a bad step is refused before anything runs
    assert cli.main(["linearize", "--no-fmu", "--step", "-1", "--out", str(tmp_path)]) == 2
    assert "steps must be positive" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_one_error_boundary_for_every_subcommand(tmp_path):
    """A user's mistake in any subcommand is one ``error:`` line and exit 2, no traceback;
    ``--traceback`` shows it."""
    cases = [["simulate", "no-such-system"],
             ["simulate", "pcstsm", "--parameters", "no-such-set"],
             ["campaign", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "c")],
             ["campaign-report", str(tmp_path / "nothing-here")]]
    for argv in cases:
        proc = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", *argv],
                              capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr, \
            (argv, proc.stderr)
    proc = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "--traceback",
                           "simulate", "no-such-system"], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 1 and "Traceback" in proc.stderr and "UsageError" in proc.stderr
