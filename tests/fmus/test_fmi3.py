"""The FMI 3.0 Python FMUs, ``<Block>3.fmu`` (issue 23), next to the FMI 2.0 ones: the same
variables, the same numbers bit for bit, fmpy's validation and simulation, the start time, the
FMI 3.0 front, our master over FMI 3.0 and mixed systems, and the processes that host them.

The call sequence of every FMI 3.0 FMU, refusal by refusal, is tests/fmus/test_call_sequence.py's
matrix (run for both versions).
"""

from __future__ import annotations

import csv
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.util import read_csv
from fmpy.validation import validate_fmu
from fmu_helpers import ERROR, OK, needs_front, status_of, unzipped

from quadtrack.fmus.blocks import entries, entry, system
from quadtrack.fmus.build import fmu_filename
from quadtrack.fmus.reference import START, STEP, STOP, input_signal, reference_run
from quadtrack.orchestration.cosim import System, simulate
from quadtrack.orchestration.fmi import Fmi2, Fmi3, FmuInstance
from quadtrack.plant.target import Target

NAMES = [e.name for e in entries()]
N_REF = int(round((STOP - START) / STEP))
START_TIME_VR = 2147483647  # fmus/fmi3.py's, written out: the front refuses it from importers


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    """(name, FMI version) -> the FmuFile of its unzip folder."""
    root = tmp_path_factory.mktemp("fmi3")
    return {(n, v): unzipped(fmu_dir / fmu_filename(n, v), root / f"{n}{v}")
            for n in NAMES for v in (2, 3)}


def run(f, name: str, steps: int, start: float = START) -> list[list[float]]:
    """The outputs of a fresh instance of ``f`` on the reference inputs, fmpy's grid."""
    inst = FmuInstance("r", f)
    try:
        inst.initialize(start, inputs=input_signal(name, start))
        out = [inst.get_outputs()]
        for k in range(steps):
            t = start + k * STEP
            inst.set_inputs(input_signal(name, t))
            inst.do_step(t, (start + (k + 1) * STEP) - t)
            out.append(inst.get_outputs())
        assert not inst.messages(ERROR)
    finally:
        inst.free()
    return out


# -- the FMUs --------------------------------------------------------------------------------------
def test_file_names_cannot_clash():
    assert fmu_filename("QuadrotorPlant", 2) == "QuadrotorPlant.fmu"
    assert fmu_filename("QuadrotorPlant", 3) == "QuadrotorPlant3.fmu"
    with pytest.raises(ValueError, match="ends in a digit"):
        fmu_filename("Filter2", 3)


@pytest.mark.parametrize("name", NAMES)
def test_validate_reports_no_problems(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / fmu_filename(name, 3))) == []


ATTRIBUTES = ("valueReference", "causality", "variability", "initial", "start", "unit", "min",
              "max", "description")


@pytest.mark.parametrize("name", NAMES)
def test_variables_and_structure_are_the_fmi2_fmus(fmus, name):
    """Every variable of <Block>.fmu is in <Block>3.fmu with the same attributes (Real is
    Float64, Integer Int32), and ``time`` (independent, s) follows them; the same outputs with
    the same dependencies, the same initial unknowns, the same capabilities."""
    md2, md3 = fmus[(name, 2)].md, fmus[(name, 3)].md
    assert (md2.fmiVersion, md3.fmiVersion) == ("2.0", "3.0")
    assert md3.modelName == md2.modelName == name
    assert md3.coSimulation.modelIdentifier == name
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate",
                 "canHandleVariableCommunicationStepSize"):
        assert getattr(md3.coSimulation, flag) is True, flag
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    assert list(v3) == [*v2, "time"]
    for n, a in v2.items():
        b = v3[n]
        assert {"Real": "Float64", "Integer": "Int32"}[a.type] == b.type, n
        for attr in ATTRIBUTES:
            assert getattr(a, attr) == getattr(b, attr), (n, attr)
    time = v3["time"]
    assert (time.causality, time.variability, time.unit, time.start) == (
        "independent", "continuous", "s", None)
    assert time.valueReference == len(v2)
    assert {u.name for u in md3.unitDefinitions} == {u.name for u in md2.unitDefinitions} | {"s"}

    def structure(md):
        return ([(u.variable.name, [d.name for d in u.dependencies or []]) for u in md.outputs],
                [u.variable.name for u in md.initialUnknowns])
    assert structure(md3) == structure(md2)
    block = entry(name).block
    deps = list(block.input_names) if block.direct_feedthrough else []
    assert structure(md3)[0] == [(o, deps) for o in block.output_names]


@needs_front
@pytest.mark.parametrize("name", NAMES)
def test_the_fmi3_front_is_in_front_of_pythonfmu3(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / fmu_filename(name, 3)) as z:
        files = set(z.namelist())
        front = z.read(f"binaries/x86_64-linux/{name}.so")
        real = z.read(f"binaries/x86_64-linux/{name}_pythonfmu.so")
    assert b"%s is not supported: %s" in front and b"the FMU has no " in front  # ours
    assert b"PySlaveInstance" in real  # pythonfmu3's own library, next to the front
    assert "resources/pythonfmu3/fmi3slave.py" in files
    assert not [f for f in files if f.startswith("binaries/linux64/")]


# -- results -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_simulate_fmu_reproduces_the_reference_csv_bit_for_bit(fmu_dir, name):
    ref = read_csv(fmu_dir / f"{name}_ref.csv")
    in_csv = fmu_dir / f"{name}_in.csv"
    block = entry(name).block
    res = fmpy.simulate_fmu(str(fmu_dir / fmu_filename(name, 3)), start_time=START,
                            stop_time=STOP, output_interval=STEP,
                            input=read_csv(in_csv) if in_csv.exists() else None,
                            output=list(block.output_names))
    assert len(res) == len(ref) == N_REF + 1
    np.testing.assert_array_equal(res["time"], ref["time"])
    for n in block.output_names:
        np.testing.assert_array_equal(res[n], ref[n], err_msg=n)


@pytest.mark.parametrize("name", ["QuadrotorPlant", "APFPCPositionController"])
def test_fmpy_simulate_command_reproduces_the_reference_and_exits_0(fmu_dir, tmp_path, name):
    """``fmpy simulate`` itself, in its own process: exit status 0 and the reference values."""
    out = tmp_path / "out.csv"
    in_csv = fmu_dir / f"{name}_in.csv"
    cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu_dir / fmu_filename(name, 3)),
           "--stop-time", str(STOP), "--output-interval", str(STEP), "--output-file", str(out)]
    if in_csv.exists():
        cmd += ["--input-file", str(in_csv)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with out.open() as f:
        got = list(csv.reader(f))
    with (fmu_dir / f"{name}_ref.csv").open() as f:
        want = list(csv.reader(f))
    assert [h.strip('"') for h in got[0]] == want[0]
    assert len(got) == len(want) == N_REF + 2
    for row_got, row_want in zip(got[1:], want[1:], strict=True):
        assert [float(x) for x in row_got] == [float(x) for x in row_want]


@pytest.mark.parametrize("name", NAMES)
def test_outputs_equal_the_fmi2_fmus_bit_for_bit(fmus, name):
    steps = 400
    got3 = run(fmus[(name, 3)], name, steps)
    assert got3 == run(fmus[(name, 2)], name, steps)
    assert got3 == [list(y) for y in reference_run(entry(name), stop=START + steps * STEP)[2]]


@needs_front
# -- what FMI 3.0 does differently -------------------------------------------------------------
def test_the_start_time_reaches_the_slave(fmus):
    """pythonfmu3 drops fmi3EnterInitializationMode's startTime; the front passes it on: the
    target at t0 = 1.5 s after initialization, and one step later at 1.501 s."""
    inst = FmuInstance("late", fmus[("TargetTrajectory", 3)])
    target = Target()
    try:
        inst.initialize(1.5)
        assert inst.get_outputs() == target.outputs(1.5, [])
        assert inst.get_values(["time"]) == [1.5]
        inst.do_step(1.5, STEP)
        assert inst.get_outputs() == target.outputs(1.5 + STEP, [])
        assert inst.get_values(["time"]) == [1.5 + STEP]
    finally:
        inst.free()
    late = run(fmus[("QuadrotorPlant", 3)], "QuadrotorPlant", 20, start=0.7)
    assert late == run(fmus[("QuadrotorPlant", 2)], "QuadrotorPlant", 20, start=0.7)


@needs_front
def test_the_start_time_value_reference_is_refused_from_the_importer(fmus):
    inst = FmuInstance("imp", fmus[("TargetTrajectory", 3)])
    try:
        vr = (Fmi3.types["Real"][0] * 1)(3.0)
        ref = (type(inst.refs([]))._type_ * 1)(START_TIME_VR)
        assert inst.fmi["fmi3SetFloat64"](inst.c, ref, 1, vr, 1) == ERROR
        # refused as any value reference the FMU lacks (and in Error, as after any refusal)
        assert inst.messages(ERROR) == ["TargetTrajectory 'imp': fmi3SetFloat64: value "
                                        f"reference {START_TIME_VR} does not exist"]
        assert inst.fmi["fmi3Reset"](inst.c) == OK
        inst.initialize(0.25)  # the front's own call still works, and the value is not 3.0
        assert inst.get_values(["time"]) == [0.25]
    finally:
        inst.free()


@needs_front
def test_time_is_the_independent_variable_and_cannot_be_set(fmus):
    inst = FmuInstance("t", fmus[("QuadrotorPlant", 3)])
    try:
        inst.initialize()
        assert status_of(inst.set_values, {"time": 1.0}) == ERROR
        assert inst.messages(ERROR) == ["QuadrotorPlant 't': fmi3SetFloat64: time is the "
                                        "independent variable; it cannot be set"]
    finally:
        inst.free()


_UNSUPPORTED = textwrap.dedent("""
    # every call pythonfmu3 does not implement: it throws out of extern "C" and aborts the
    # host without the front; with it, fmi3Error and a line, and the instance goes on
    import ctypes, json, sys
    from quadtrack.orchestration.fmi import FmuInstance
    inst = FmuInstance("u", sys.argv[1])
    f, c = inst.fmi, inst.c
    vr = (ctypes.c_uint * 1)(0)
    out = {}
    out["GetFloat32"] = f["fmi3GetFloat32"](c, vr, 1, (ctypes.c_float * 1)(), 1)
    out["SetUInt16"] = f["fmi3SetUInt16"](c, vr, 1, (ctypes.c_uint16 * 1)(), 1)
    out["GetBoolean0"] = f["fmi3GetBoolean"](c, vr, 0, (ctypes.c_bool * 1)(), 0)
    out["GetString"] = f["fmi3GetString"](c, vr, 1, (ctypes.c_char_p * 1)(), 1)
    out["Reset"] = f["fmi3Reset"](c)  # GetString of a Float64 is a misuse: the instance is in Error
    out["EnterEventMode"] = f["fmi3EnterEventMode"](c)
    out["EnterStepMode"] = f["fmi3EnterStepMode"](c)
    out["GetNumberOfContinuousStates"] = f["fmi3GetNumberOfContinuousStates"](
        c, ctypes.byref(ctypes.c_size_t()))
    out["EnterConfigurationMode"] = f["fmi3EnterConfigurationMode"](c)
    inst.initialize()
    out["outputs"] = inst.get_outputs()
    out["messages"] = inst.messages()
    inst.free()
    print(json.dumps(out))
""")


@needs_front
def test_functions_pythonfmu3_does_not_implement_answer_error_not_abort(fmu_dir, tmp_path):
    script = tmp_path / "u.py"
    script.write_text(_UNSUPPORTED)
    proc = subprocess.run([sys.executable, script, fmu_dir / fmu_filename("QuadrotorPlant", 3)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    import json

    out = json.loads(proc.stdout.strip().splitlines()[-1])
    for call in ("GetFloat32", "SetUInt16", "GetString", "EnterEventMode", "EnterStepMode",
                 "GetNumberOfContinuousStates", "EnterConfigurationMode"):
        assert out[call] == ERROR, call
    assert out["GetBoolean0"] == OK  # nothing asked, nothing refused
    assert out["Reset"] == OK
    assert "QuadrotorPlant 'u': fmi3GetString: value reference 0 is the Float64 m, not a String" \
        in out["messages"]
    assert out["outputs"][:3] == [0.0, 0.0, 1.5]
    assert "u: fmi3GetFloat32 is not supported: the FMU has no Float32 variables" \
        in out["messages"]
    assert "u: fmi3EnterEventMode is not supported: the FMU is Co-Simulation only, without " \
        "event mode, clocks or derivatives" in out["messages"]


@needs_front
def test_a_model_exchange_or_scheduled_instance_is_refused(fmus):
    f = fmus[("QuadrotorPlant", 3)]
    lib = f.load()
    messages = []
    from fmpy.fmi3 import fmi3LogMessageCallback

    log = fmi3LogMessageCallback(lambda env, status, cat, msg: messages.append(msg.decode()))
    assert not lib.fmi3InstantiateModelExchange(b"me", f.md.guid.encode(), b"", False, False,
                                                None, log)
    assert messages == ["me: fmi3InstantiateModelExchange is not supported: the FMU is "
                        "Co-Simulation only"]


# -- our master ------------------------------------------------------------------------------------
def test_pcstsm_fmi3_equals_pcstsm_bit_for_bit_through_our_master(systems, fmu_dir):
    """The shipped pcstsm-fmi3.ssd (every block FMI 3.0) against pcstsm.ssd, 4 s at 1 ms with
    the paper's disturbance: every column of every row."""
    a = simulate(System.load(systems / "pcstsm.ssd"), 4.0)
    b3 = System.load(systems / "pcstsm-fmi3.ssd")
    assert {c.fmu.api for c in b3.components.values()} == {Fmi3}
    b = simulate(b3, 4.0)
    assert a.names == b.names and a.data.shape == (4001, len(a.names))
    np.testing.assert_array_equal(a.data, b.data)
    # the loop closed: the quadrotor holds the stand-off distance rho_d = 2 m to the target
    d = np.sqrt(sum((b[q][-1] - b[f"target_{q}"][-1]) ** 2 for q in "xyz"))
    assert abs(d - 2.0) < 0.05, d


def test_a_system_mixing_fmi2_and_fmi3_components_runs_bit_for_bit(systems, tmp_path):
    """The plant and STSM as FMI 3.0, the rest FMI 2.0 (Real outputs into Float64 inputs and
    back), in both schemes, against the all-FMI 2.0 system."""
    mixed = (systems / "pcstsm.ssd").read_text()
    for b in ("QuadrotorPlant", "STSMAttitudeController"):
        mixed = mixed.replace(f"/{b}.fmu\"", f"/{b}3.fmu\"")
    path = systems / "pcstsm-mixed-test.ssd"  # next to the parameter set it binds
    path.write_text(mixed)
    try:
        system = System.load(path)
        versions = {n: c.fmu.api for n, c in system.components.items()}
        assert versions["QuadrotorPlant"] is Fmi3 and versions["TargetTrajectory"] is Fmi2
        for mode in ("gauss-seidel", "jacobi"):
            a = simulate(System.load(systems / "pcstsm.ssd"), 1.0, mode=mode)
            b = simulate(system, 1.0, mode=mode)
            np.testing.assert_array_equal(a.data, b.data, err_msg=mode)
    finally:
        path.unlink()


@needs_front
def test_a_discard_of_an_fmi3_plant_is_retried_like_an_fmi2_ones(systems):
    """The paper's disturbance x400 makes the plant leave its domain: the master's Discard
    retries and its final message are the same for both versions, with each version's call."""
    from quadtrack.orchestration.cosim import MasterError

    errors = {}
    for name in ("pcstsm", "pcstsm-fmi3"):
        system = System.load(systems / f"{name}.ssd",
                             start_values={"PaperDisturbance.scale": 400.0})
        with pytest.raises(MasterError) as exc:
            simulate(system, 3.0)
        errors[name] = str(exc.value)
    assert "QuadrotorPlant answered Discard to fmi2DoStep(" in errors["pcstsm"]
    assert "QuadrotorPlant answered Discard to fmi3DoStep(" in errors["pcstsm-fmi3"]
    assert errors["pcstsm-fmi3"].replace("fmi3DoStep", "fmi2DoStep").replace(
        "pcstsm-fmi3", "pcstsm") == errors["pcstsm"]


# -- processes ---------------------------------------------------------------------------------
HOST = textwrap.dedent("""
    # the five FMI 3.0 FMUs of PC&STSM through our master, freed, and a normal exit
    import sys
    from quadtrack.orchestration.cosim import System, simulate
    res = simulate(System.load(sys.argv[1]), 0.3)
    assert len(res) == 301
""")


def test_processes_hosting_fmi3_fmus_exit_with_status_0(systems, tmp_path):
    """pythonfmu3 0.3.4 releases its interpreter state twice at exit, as pythonfmu 0.7.0 does
    (valgrind, docs/fmus.md); the front releases it first. Several fresh processes, our master
    and fmpy's simulate, each must end with its own status 0, never a signal."""
    script = tmp_path / "host.py"
    script.write_text(HOST)
    procs = [subprocess.run([sys.executable, script, systems / "pcstsm-fmi3.ssd"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300) for _ in range(4)]
    procs += [subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate",
                              _fmu(systems, "QuadrotorPlant"), "--stop-time", "0.5",
                              "--output-file", tmp_path / f"o{i}.csv"], cwd=tmp_path,
                             capture_output=True, text=True, timeout=300) for i in range(4)]
    assert [p.returncode for p in procs] == [0] * len(procs), [p.stderr[-400:] for p in procs]


def _fmu(systems: Path, name: str) -> Path:
    """The FMI 3.0 FMU of block ``name`` that the session's systems point at."""
    text = (systems / "pcstsm-fmi3.ssd").read_text()
    marker = f"/{name}3.fmu"
    end = text.index(marker) + len(marker)
    start = text.rindex('"', 0, end) + 1
    return Path(text[start:end])


def test_the_shipped_fmi3_system_is_pcstsm_with_fmi3_sources():
    from quadtrack.orchestration.catalog import files, shipped

    texts = files()
    assert "pcstsm-fmi3" in shipped()
    want = texts["pcstsm.ssd"]
    for e in system("pcstsm"):
        want = want.replace(f"/{e.name}.fmu\"", f"/{e.name}3.fmu\"")
    assert texts["pcstsm-fmi3.ssd"] == want


def test_the_fmi3_container_equals_our_master_bit_for_bit(systems, container3_fmu):
    """fmpy's container builds an FMI 3.0 FMU around the FMI 3.0 block FMUs
    (QuadrotorTracking3.fmu, as `quadtrack build` does): fmpy simulates it, and our master runs
    it as one FMU, with our master's numbers over pcstsm.ssd."""
    from quadtrack.orchestration.catalog import load

    path = container3_fmu
    assert validate_fmu(str(path)) == []
    # the platforms its components have binaries for, in FMI 3.0's folder names
    assert fmpy.supported_platforms(str(path)) == ["linux64", "win64"]
    with zipfile.ZipFile(path) as z:
        own = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and
               n.count("/") > 1}
    assert own == {"x86_64-linux", "x86_64-windows"}
    f = FmuInstance("probe", path)
    assert f.api is Fmi3 and f.file.md.modelName == "QuadrotorTracking3"
    f.free()
    ours = simulate(System.load(systems / "pcstsm.ssd"), 1.0)
    res = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=STEP)
    as_one = simulate(load(path), 1.0)
    assert len(res) == len(ours) == len(as_one) == 1001
    for n in ours.names:
        np.testing.assert_array_equal(res[n], ours[n], err_msg=n)
        np.testing.assert_array_equal(as_one[n], ours[n], err_msg=n)
