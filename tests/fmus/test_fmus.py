"""The six block FMUs through fmpy (issue 3): description, results, isolation, state, reset,
instance cycles, bad input and a property-based abuse test.

Every FMU here is built by the session fixture ``fmu_dir`` in a subprocess and extracted once
per module. All FMUs of this module run in this process, next to the host's own
``quadtrack.plant`` package (imported below on purpose), so the isolation of the packaged
model code is exercised by every test.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.util import read_csv
from fmpy.validation import validate_fmu
from fmu_helpers import DISCARD, ERROR, FATAL, OK, needs_front, status_of, unzipped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tree import ROOT

import quadtrack.plant
from quadtrack.contract import step
from quadtrack.controllers.apfpc import apf_b
from quadtrack.fmus.blocks import entries, entry
from quadtrack.fmus.build import tree_digest
from quadtrack.fmus.reference import START, STEP, STOP, input_signal, reference_run
from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance
from quadtrack.plant.disturbance import Disturbance
from quadtrack.plant.quadrotor import Quadrotor
from quadtrack.plant.target import AERIAL, Target

NAMES = [s.name for s in entries()]
WITH_INPUTS = [n for n in NAMES if entry(n).block.inputs]
CONTROLLERS = [s.name for s in entries() if s.block.kind == "controller"]
N_REF = int(round((STOP - START) / STEP))


# -- fixtures ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory) -> dict[str, FmuFile]:
    """name -> the FmuFile of its unzip folder, each FMU extracted once (here) and its
    library loaded once for all the instances of this module."""
    root = tmp_path_factory.mktemp("unzipped")
    assert str(root).isascii() and not any(c in str(root) for c in "+#% ")  # pythonfmu URIs
    return {name: unzipped(fmu_dir / f"{name}.fmu", root / name) for name in NAMES}


@pytest.fixture(scope="module")
def references():
    """name -> (times, inputs, outputs) of the in-process model under fmpy's sampling."""
    return {name: reference_run(entry(name)) for name in NAMES}


def new(fmus, name, inst="i", **kw) -> FmuInstance:
    return FmuInstance(inst, fmus[name], **kw)


def u0(name, t=START):
    return input_signal(name, t)


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def grid(k: int) -> tuple[float, float]:
    """(t_k, h_k) of fmpy's Co-Simulation sampling, which quadtrack.fmus.reference follows."""
    t = START + k * STEP
    return t, (START + (k + 1) * STEP) - t


def run_reference_inputs(inst: FmuInstance, name: str, steps: int):
    """Initialize with the reference inputs at START, then ``steps`` steps on fmpy's grid;
    the outputs at every communication point."""
    inst.initialize(START, inputs=u0(name))
    out = [inst.get_outputs()]
    for k in range(steps):
        t, h = grid(k)
        inst.set_inputs(input_signal(name, t))
        inst.do_step(t, h)
        out.append(inst.get_outputs())
    return out


def read_opt(path: Path) -> dict[str, float]:
    opts = {}
    for line in path.read_text().splitlines():
        if line.strip():
            key, value = line.split(",", 1)
            opts[key.strip()] = float(value)
    return opts


# -- the packaged model code -----------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_every_packaged_module_has_checked_hash_bytecode_of_its_source(fmu_dir, name):
    """fmus/build.py ``bytecode``: beside each .py of resources/qtcode, a PEP 552 pyc for this
    interpreter, flagged hash-based and checked, whose source hash is that of the module's
    text and whose code is what compiling that text gives."""
    import importlib.util
    import marshal

    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        names = set(z.namelist())
        sources = [n for n in names if n.startswith("resources/qtcode/") and n.endswith(".py")]
        assert len(sources) >= 10
        for src in sources:
            folder, _, file = src.rpartition("/")
            pyc = f"{folder}/__pycache__/{file[:-3]}.{sys.implementation.cache_tag}.pyc"
            assert pyc in names, src
            data, text = z.read(pyc), z.read(src)
            assert data[:4] == importlib.util.MAGIC_NUMBER, pyc
            assert int.from_bytes(data[4:8], "little") == 0b11, pyc  # hash-based, checked
            assert data[8:16] == importlib.util.source_hash(text), pyc
            assert marshal.loads(data[16:]).co_code == compile(text, src, "exec").co_code, pyc


_COMPILED = textwrap.dedent("""
    import importlib.machinery, json, sys
    compiled = []
    original = importlib.machinery.SourceFileLoader.source_to_code
    def counting(self, data, path, *args, **kwargs):
        compiled.append(str(path))
        return original(self, data, path, *args, **kwargs)
    importlib.machinery.SourceFileLoader.source_to_code = counting
    from quadtrack.orchestration.fmi import FmuInstance
    inst = FmuInstance("p", sys.argv[1])
    inst.initialize(0.0)
    inst.free()
    print(json.dumps(compiled))
""")


def test_loading_an_fmu_compiles_none_of_its_model_code(fmu_dir):
    """With the packaged bytecode, a fresh process that loads the plant FMU compiles none of
    the model code's modules (only pythonfmu's slave script, which pythonfmu executes from
    its text)."""
    out = subprocess.run([sys.executable, "-c", _COMPILED, str(fmu_dir / "QuadrotorPlant.fmu")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    compiled = json.loads(out.stdout.strip().splitlines()[-1])
    assert not [p for p in compiled if "qtcode" in p], compiled


# -- modelDescription ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_validate_reports_no_problems(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


def _unit(unit: str) -> str | None:
    return None if unit in ("", "1") else unit


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_the_block_contract(fmus, name):
    block = entry(name).block
    md = fmus[name].md
    var = {v.name: v for v in md.modelVariables}
    expected = {*block.input_names, *block.output_names, *block.parameter_names,
                *(s.name for s, _ in block.calculated)}
    assert set(var) == expected
    assert len(md.modelVariables) == len(expected)
    assert md.modelName == name and md.coSimulation.modelIdentifier == name
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate

    for p in block.parameters:
        v = var[p.name]
        variability = "tunable" if p.tunable else "fixed"
        assert (v.causality, v.variability, v.type) == ("parameter", variability, p.kind), p.name
        assert v.unit == _unit(p.unit), p.name
        assert v.description == p.description, p.name
        if p.kind == "Integer":
            assert int(v.start) == p.default, p.name
        else:
            assert float(v.start) == float(p.default), p.name  # exact, not %.16g
        assert (None if v.min is None else float(v.min)) == p.min, p.name
        assert (None if v.max is None else float(v.max)) == p.max, p.name
    for s in block.inputs:
        v = var[s.name]
        assert (v.causality, v.variability, v.type) == ("input", "continuous", "Real"), s.name
        assert v.unit == _unit(s.unit) and v.description == s.description, s.name
        assert float(v.start) == s.start, s.name
    for s in block.outputs:
        v = var[s.name]
        assert (v.causality, v.variability, v.initial) == ("output", "continuous",
                                                          "calculated"), s.name
        assert v.unit == _unit(s.unit) and v.description == s.description, s.name
    for s, _ in block.calculated:
        v = var[s.name]
        assert (v.causality, v.initial) == ("calculatedParameter", "calculated"), s.name
        # b follows k, c and rho_d, which are tunable
        assert v.variability == ("tunable" if any(p.tunable for p in block.parameters)
                                 else "fixed"), s.name
        assert v.unit == _unit(s.unit) and v.description == s.description, s.name

    units = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in md.modelVariables if v.unit} == units
    # model structure: outputs in contract order, feedthrough dependencies for controllers
    assert [u.variable.name for u in md.outputs] == list(block.output_names)
    deps = list(block.input_names) if block.direct_feedthrough else []
    for u in md.outputs:
        assert [d.name for d in u.dependencies] == deps, u.variable.name


# -- results -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_simulate_fmu_reproduces_the_reference_csv(fmu_dir, name):
    opt = read_opt(fmu_dir / f"{name}_ref.opt")
    ref = read_csv(fmu_dir / f"{name}_ref.csv")
    in_csv = fmu_dir / f"{name}_in.csv"
    block = entry(name).block
    assert in_csv.exists() == bool(block.inputs)
    res = fmpy.simulate_fmu(str(fmu_dir / f"{name}.fmu"), start_time=opt["StartTime"],
                            stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                            input=read_csv(in_csv) if in_csv.exists() else None,
                            output=list(block.output_names))
    assert len(res) == len(ref) == N_REF + 1
    np.testing.assert_allclose(res["time"], ref["time"], rtol=0, atol=1e-12)
    for n in block.output_names:
        assert np.isfinite(res[n]).all(), n
        np.testing.assert_allclose(res[n], ref[n], rtol=opt["RelTol"], atol=1e-12, err_msg=n)


@pytest.mark.parametrize("name", NAMES)
def test_low_level_outputs_equal_the_in_process_model_bit_for_bit(fmus, references, name):
    _, _, expected = references[name]
    inst = new(fmus, name, "bits")
    try:
        got = run_reference_inputs(inst, name, N_REF)
    finally:
        inst.free()
    assert len(got) == len(expected)
    bad = [k for k, (a, b) in enumerate(zip(got, expected, strict=True)) if a != list(b)]
    assert not bad, (f"{len(bad)} samples differ, first at t={START + bad[0] * STEP}: "
                     f"{got[bad[0]]} != {expected[bad[0]]}")
    assert not inst.messages(ERROR)


# -- outputs at t0 -------------------------------------------------------------------------------
def test_plant_outputs_at_t0_are_its_initial_state(fmus):
    x0 = {"x0": 1.25, "y0": -2.0, "z0": 3.5, "phi0": 0.1, "theta0": -0.3, "psi0": 2.5}
    with new(fmus, "QuadrotorPlant", "p0") as inst:
        inst.initialize(0.4, x0)
        y = inst.get_outputs()
        inst.set_inputs(u0("QuadrotorPlant", 0.4))
        inst.do_step(0.4, STEP)
        y1 = inst.get_outputs()
    assert y[:12] == [1.25, -2.0, 3.5, 0.0, 0.0, 0.0, 0.1, -0.3, 2.5, 0.0, 0.0, 0.0]
    assert y[12:] == Quadrotor(**x0).outputs()[12:]  # hover's applied U, not saturated
    assert y1 == step(Quadrotor(**x0), 0.4, u0("QuadrotorPlant", 0.4), STEP)


@pytest.mark.parametrize(("name", "model", "params"), [
    ("TargetTrajectory", Target, AERIAL),
    ("TargetTrajectory", Target, {}),
    ("PaperDisturbance", Disturbance, {"scale": 0.5}),
])
def test_source_outputs_at_t0_are_the_function_at_t0(fmus, name, model, params):
    t0 = 0.7
    with new(fmus, name, "src") as inst:
        inst.initialize(t0, params)
        y = inst.get_outputs()
        inst.do_step(t0, 0.25)
        y1 = inst.get_outputs()
    assert y == model(**params).outputs(t0, [])
    assert y1 == model(**params).outputs(t0 + 0.25, [])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controller_outputs_at_t0_follow_inputs_set_in_initialization(fmus, name):
    spec = entry(name)
    cls = getattr(sys.modules[spec.module], spec.model)
    params = {"STSMAttitudeController": {"lam": 8.0}, "TargetSensor": {"sigma_m": 0.2, "seed": 5},
              "TargetEstimator": {"sigma_meas": 0.2}}.get(name, {"rho_d": 1.7})
    u = input_signal(name, 0.37)
    with new(fmus, name, "c0") as inst:
        inst.initialize(0.37, params, inputs=u)
        y = inst.get_outputs()
        again = inst.get_outputs()  # reading is provisional: it changes no state
        inst.do_step(0.37, STEP)
        y1 = inst.get_outputs()
        calc = inst.get_values([s.name for s, _ in spec.block.calculated])
        assert not inst.messages(ERROR)
    model = cls(**params)
    assert y == again == model.outputs(0.37, u)
    model.advance(0.37, u, STEP)
    assert y1 == model.outputs(0.37 + STEP, u)
    if name == "APFPCPositionController":
        p = model.params
        assert calc == [apf_b(p["k"], p["c"], p["rho_d"], p["rho_min"])]


# -- isolation -----------------------------------------------------------------------------------
def _slave_module(fmus, name: str):
    """The slave module pythonfmu imported for FMU ``name`` (its name carries the code hash)."""
    unzipdir = fmus[name].unzipdir
    return sys.modules[(unzipdir / "resources" / "slavemodule.txt").read_text().strip()]


def _resource_dirs(fmus) -> set[str]:
    return {str(f.unzipdir / "resources") for f in fmus.values()}


def test_different_fmus_coexist_interleaved(fmus, references):
    names = ["QuadrotorPlant", "APFPCPositionController", "STSMAttitudeController",
             "TargetTrajectory"]
    insts = [new(fmus, n, f"mix{i}") for i, n in enumerate(names)]
    steps = 300
    try:
        for inst, n in zip(insts, names, strict=True):
            inst.initialize(inputs=u0(n))
        got = {n: [inst.get_outputs()] for inst, n in zip(insts, names, strict=True)}
        for k in range(steps):
            t, h = grid(k)
            for inst, n in zip(insts, names, strict=True):
                inst.set_inputs(input_signal(n, t))
                inst.do_step(t, h)
                got[n].append(inst.get_outputs())
    finally:
        for inst in insts:
            inst.free()
    for n in names:
        assert got[n] == [list(y) for y in references[n][2][:steps + 1]], n
    # every FMU runs its own packaged copy of the model code, none the host's
    loaded = {n: _slave_module(fmus, n) for n in names}
    for n, mod in loaded.items():
        model_file = Path(mod._models.__file__)
        assert "qtcode" in model_file.parts and not model_file.is_relative_to(ROOT), n
        assert mod._models is not sys.modules[entry(n).module], n
    runtimes = {id(mod._runtime) for mod in loaded.values()}
    assert len(runtimes) == len(names)


def _rebuilt_with_edit(src: Path, dst: Path, path: str, old: bytes, new: bytes) -> str:
    """A copy of FMU ``src`` whose packaged file ``path`` has ``old`` replaced by ``new``,
    re-hashed and renamed like a build from the edited code would be. Returns the new slave
    module name."""
    with zipfile.ZipFile(src) as zin:
        files = {i.filename: zin.read(i.filename) for i in zin.infolist()}
    module = files["resources/slavemodule.txt"].decode().strip()
    script = files.pop(f"resources/{module}.py")
    assert files[path].count(old) == 1, path
    files[path] = files[path].replace(old, new)
    code = dst.parent / f"{dst.stem}_qtcode"
    for name, data in files.items():
        if name.startswith("resources/qtcode/"):
            target = code / name[len("resources/qtcode/"):]
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
    old_digest, digest = module.rsplit("_", 1)[1], tree_digest(code)
    assert digest != old_digest
    module = module.replace(old_digest, digest)
    files[f"resources/{module}.py"] = script.replace(old_digest.encode(), digest.encode())
    files["resources/slavemodule.txt"] = module.encode()
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data in files.items():
            zout.writestr(name, data)
    return module


def test_two_builds_of_one_fmu_from_different_code_coexist(fmus, fmu_dir, tmp_path):
    """Two QuadrotorPlant FMUs whose model code differs (g = 9.8 vs 9.81 by default) in one
    process: each instance runs its own build's code."""
    variant = tmp_path / "QuadrotorPlant.fmu"
    module = _rebuilt_with_edit(fmu_dir / "QuadrotorPlant.fmu", variant,
                                "resources/qtcode/plant/quadrotor.py",
                                b'Parameter("g", 9.8,', b'Parameter("g", 9.81,')
    a = new(fmus, "QuadrotorPlant", "original")
    b = FmuInstance("variant", unzipped(variant, tmp_path / "variant"))
    ma, mb = Quadrotor(), Quadrotor(g=9.81)
    try:
        a.initialize()
        b.initialize()
        for k in range(100):
            t, h = grid(k)
            u = input_signal("QuadrotorPlant", t)
            for inst in (a, b):
                inst.set_inputs(u)
                inst.do_step(t, h)
            assert a.get_outputs() == step(ma, t, u, h)
            assert b.get_outputs() == step(mb, t, u, h)
        assert a.get_values(["g"]) == [9.8] and b.get_values(["g"]) == [9.81]
    finally:
        a.free()
        b.free()
    mine, theirs = _slave_module(fmus, "QuadrotorPlant"), sys.modules[module]
    assert mine is not theirs and mine._models is not theirs._models
    assert theirs._models.G.default == 9.81 and mine._models.G.default == 9.8


def test_two_instances_with_different_parameters_keep_their_own_state(fmus):
    pa, pb = {"m": 0.5}, {"m": 0.8, "z0": 2.0, "Ixx": 0.006}
    a, b = new(fmus, "QuadrotorPlant", "pa"), new(fmus, "QuadrotorPlant", "pb")
    ma, mb = Quadrotor(**pa), Quadrotor(**pb)
    try:
        a.initialize(values=pa)
        b.initialize(values=pb)
        for k in range(200):
            t = k * STEP
            u = input_signal("QuadrotorPlant", t)
            a.set_inputs(u)
            b.set_inputs(u)
            a.do_step(t, STEP)
            b.do_step(t, STEP)
            assert a.get_outputs() == step(ma, t, u, STEP)
            assert b.get_outputs() == step(mb, t, u, STEP)
        assert a.get_values(["m", "z0"]) == [0.5, 1.5] and b.get_values(["m", "z0"]) == [0.8, 2.0]
        assert a.get_outputs() != b.get_outputs()
    finally:
        a.free()
        b.free()


def test_the_host_plant_package_is_neither_used_nor_replaced(fmus, references):
    host = sys.modules["quadtrack.plant"]
    assert host is quadtrack.plant and Path(host.__file__).is_relative_to(ROOT)
    host_fmus = sys.modules.get("quadtrack.fmus")
    path_before = [p for p in sys.path if p not in _resource_dirs(fmus)]
    for name in NAMES:
        inst = new(fmus, name, "host")
        try:
            got = run_reference_inputs(inst, name, 20)
        finally:
            inst.free()
        assert got == [list(y) for y in references[name][2][:21]], name
        assert sys.modules["quadtrack.plant"] is host, name
        assert sys.modules.get("quadtrack.fmus") is host_fmus, name
        assert Path(_slave_module(fmus, name)._models.__file__).parts.count("qtcode") == 1
    # pythonfmu adds each FMU's resources folder (once, the slave drops duplicates); the
    # private model code folder is never left on the path
    assert [p for p in sys.path if p not in _resource_dirs(fmus)] == path_before
    assert all(sys.path.count(d) <= 1 for d in _resource_dirs(fmus))
    assert not [p for p in sys.path if "qtcode" in p]


_NO_HOST_QUADTRACK = textwrap.dedent("""
    import json, sys
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    md = fmpy.read_model_description(sys.argv[1])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(sys.argv[1], sys.argv[2]),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bare")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["U1"], vr["U2"]], [5.2, 1e-3])
    for k in range(10):
        fmu.doStep(k * 1e-3, 1e-3)
    y = fmu.getReal([vr[n] for n in outs])
    fmu.terminate()
    fmu.freeInstance()
    print(json.dumps({"y": y, "outs": outs, "modules": sorted(sys.modules)}))
""")


def test_fmu_runs_in_a_host_without_quadtrack(fmu_dir, tmp_path):
    """A bare fmpy host that never imports quadtrack: the FMU runs its own copy (under its
    private name), imports nothing named quadtrack, and computes what the model computes."""
    proc = subprocess.run([sys.executable, "-c", _NO_HOST_QUADTRACK,
                           str(fmu_dir / "QuadrotorPlant.fmu"), str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    mods = result["modules"]
    assert not [m for m in mods if m.split(".")[0] == "quadtrack"], mods
    private = [m for m in mods if m.startswith("qt_quadrotorplant_")]
    assert {m.split(".", 1)[1] for m in private if "." in m} >= {
        "contract", "contract.variables", "plant", "plant.quadrotor", "fmus.runtime"}
    model = Quadrotor()
    u = [0.0] * len(model.block.inputs)
    u[[s.name for s in model.block.inputs].index("U1")] = 5.2
    u[[s.name for s in model.block.inputs].index("U2")] = 1e-3
    for k in range(10):
        y = step(model, k * 1e-3, u, 1e-3)
    assert result["outs"] == list(model.block.output_names)
    assert result["y"] == y  # bit for bit
    out = dict(zip(result["outs"], y, strict=True))
    # U1 = 5.2 N > m·g = 4.9 N lifts it from z0 = 1.5 m; the roll torque rolls it
    assert out["vz"] > 0.0 and out["z"] > 1.5 and out["phi_dot"] > 0.0 and out["phi"] > 0.0


_MODIFIED_CHECK = textwrap.dedent("""
    import json, sys
    import fmpy
    import quadtrack.plant  # a host that has its own model package imported
    from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance, LogBook
    unzipdir = fmpy.extract(sys.argv[1], sys.argv[2])
    book = LogBook()
    try:
        FmuInstance("modified", FmuFile(unzipdir), book).free()
        result = {"raised": False, "logs": []}
    except FmuError as exc:
        assert "failed to instantiate" in str(exc), exc  # not a load or archive problem
        result = {"raised": True, "logs": [[s, m] for s, _, m in book.entries["modified"]]}
    print(json.dumps(result))
""")


def test_fmu_with_modified_model_code_refuses_to_instantiate(fmu_dir, tmp_path):
    """In a fresh process: pythonfmu imports a slave module once per process, so in this one
    the unmodified FMU's module (same name) has been loaded and checked already."""
    src = fmu_dir / "QuadrotorPlant.fmu"
    dst = tmp_path / "QuadrotorPlant.fmu"
    edited = "resources/qtcode/plant/quadrotor.py"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        assert edited in zin.namelist()
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == edited:
                data += b"\n# an innocent-looking edit\n"
            zout.writestr(item, data)
    proc = subprocess.run([sys.executable, "-c", _MODIFIED_CHECK, str(dst),
                           str(tmp_path / "unzipped")], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["raised"]
    text = " ".join(m for _, m in result["logs"])
    assert "packaged model code" in text and "does not match the build" in text, text
    # and the unmodified copy instantiates fine in a fresh process
    proc = subprocess.run([sys.executable, "-c", _MODIFIED_CHECK, str(src),
                           str(tmp_path / "original")], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"raised": False, "logs": []}


# -- FMU state -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_get_set_and_serialized_state_reproduce_a_step_bit_for_bit(fmus, references, name):
    k = 400  # the STSM filter and v, the APF d̂1 and the 2-SMC n0 are set by then
    spec = entry(name)
    if spec.block.kind == "controller":
        model = getattr(sys.modules[spec.module], spec.model)()
        for j in range(k):
            model.advance(grid(j)[0], input_signal(name, grid(j)[0]), grid(j)[1])
        assert any(abs(v) > 1e-6 for v in model.get_state()), "the state should matter"
    t, h = grid(k)
    u = input_signal(name, t)
    inst = new(fmus, name, "state")
    other = new(fmus, name, "state2")
    try:
        run_reference_inputs(inst, name, k)
        state = inst.get_state()
        inst.set_inputs(u)
        inst.do_step(t, h)
        first = inst.get_outputs()
        inst.do_step(*grid(k + 1))
        first2 = inst.get_outputs()
        assert first == list(references[name][2][k + 1])

        inst.set_state(state)
        inst.set_inputs(u)
        inst.do_step(t, h)
        assert inst.get_outputs() == first
        inst.do_step(*grid(k + 1))
        assert inst.get_outputs() == first2

        blob = inst.serialize(state)
        assert json.loads(blob.rstrip(b"\0"))["version"] == 2
        restored = inst.deserialize(blob)
        for j in range(5):  # wander off first
            inst.set_inputs(input_signal(name, 1.5 + j * STEP))
            inst.do_step(*grid(k + 2 + j))
        inst.set_state(restored)
        inst.set_inputs(u)
        inst.do_step(t, h)
        assert inst.get_outputs() == first

        # a serialized state also moves to another (fresh) instance of the FMU
        other.initialize()
        moved = other.deserialize(blob)
        other.set_state(moved)
        other.set_inputs(u)
        other.do_step(t, h)
        assert other.get_outputs() == first
        for s, owner in ((state, inst), (restored, inst), (moved, other)):
            owner.free_state(s)
        assert not inst.messages(ERROR) and not other.messages(ERROR)
    finally:
        inst.free()
        other.free()


@needs_front
# -- reset ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_reset_returns_to_the_initial_state(fmus, name):
    block = entry(name).block
    p = block.parameters[0]
    changed = {p.name: (p.default + 1) if p.kind == "Real" else p.default}
    inst, fresh = new(fmus, name, "reset"), new(fmus, name, "fresh")
    try:
        inst.initialize(0.3, changed, inputs=u0(name, 0.3))
        for j in range(30):
            inst.set_inputs(input_signal(name, 0.3 + j * STEP))
            inst.do_step(0.3 + j * STEP, STEP)
        if block.inputs:  # make it a failed instance too
            bad = input_signal(name, 0.4)
            bad[0] = math.nan
            inst.set_inputs(bad)
            assert status_of(inst.do_step, 0.33, STEP) == ERROR
            assert status_of(inst.do_step, 0.33, STEP) == ERROR
        assert status_of(inst.reset) == OK
        inst.enter_initialization_mode()  # values can be read from initialization on
        reals = [q for q in block.parameters if q.kind == "Real"]
        ints = [q for q in block.parameters if q.kind == "Integer"]
        assert inst.get_values(q.name for q in reals) == [q.default for q in reals]
        assert inst.get_values(q.name for q in ints) == [q.default for q in ints]
        inst.reset()
        got = run_reference_inputs(inst, name, 50)
        want = run_reference_inputs(fresh, name, 50)
        assert got == want
    finally:
        inst.free()
        fresh.free()


# -- many instances ------------------------------------------------------------------------------
def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


@pytest.mark.slow
def test_1000_instantiate_free_cycles_per_fmu_do_not_grow_memory(fmus, capsys):
    """fmi2Instantiate/fmi2FreeInstance with the library loaded once (how a master reuses an
    FMU); the warm-up cycles also load the library anew each time (``free(unload=True)``: a
    pythonfmu library is dropped by the FmuFile but stays in the process, see fmu.py)."""
    report, total = [], 0.0
    t_all = time.perf_counter()
    for name in NAMES:
        u = u0(name)

        def cycle(unload, name=name, u=u):
            inst = new(fmus, name, "cyc")
            inst.initialize(inputs=u)
            inst.do_step(0.0, STEP)
            assert finite(inst.get_outputs())
            inst.free(unload=unload)

        for _ in range(50):
            cycle(True)
        keep = new(fmus, name, "keep")  # keeps the library of fmus[name] loaded
        try:
            cycle(False)
            before = _rss_mb()
            t0 = time.perf_counter()
            for _ in range(1000):
                cycle(False)
            growth = _rss_mb() - before
            dt = time.perf_counter() - t0
        finally:
            keep.free()
        total += growth
        report.append(f"{name}: {growth:+.2f} MB over 1000 cycles ({dt:.2f} s)")
        assert growth < 15.0, report[-1]
    with capsys.disabled():
        print("\n  " + "\n  ".join(report)
              + f"\n  all: {total:+.2f} MB, {time.perf_counter() - t_all:.1f} s")
    assert total < 30.0, report
    assert all(sys.path.count(d) <= 1 for d in _resource_dirs(fmus))  # 6000 instances later


@needs_front
# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", WITH_INPUTS)
def test_non_finite_inputs_are_discarded_with_an_error_naming_them(fmus, name):
    names = entry(name).block.input_names
    cases = [(i, math.nan) for i in range(len(names))]
    cases += [(0, math.inf), (len(names) - 1, -math.inf)]
    for i, bad in cases:
        with new(fmus, name, f"bad{i}") as inst:
            inst.initialize(inputs=u0(name))
            for j in range(3):
                inst.set_inputs(input_signal(name, j * STEP))
                inst.do_step(j * STEP, STEP)
            before = inst.get_outputs()
            u = input_signal(name, 3 * STEP)
            u[i] = bad
            inst.set_inputs(u)
            assert status_of(inst.do_step, 3 * STEP, STEP) == ERROR
            errors = inst.messages(ERROR)
            assert len(errors) == 1, errors
            assert f"input {names[i]}={bad!r} is not finite" in errors[0], errors
            assert f"at t={3 * STEP:.9g} s" in errors[0] and f"'bad{i}'" in errors[0]
            assert inst.get_outputs() == before  # kept, finite
            # the instance stays failed: it takes no inputs and makes no step
            assert status_of(inst.set_inputs, input_signal(name, 3 * STEP)) == ERROR
            assert inst.messages(ERROR)[-1] == (f"{name} 'bad{i}': fmi2SetReal is not allowed in "
                                                "state Error (call fmi2Reset first)")
            assert status_of(inst.do_step, 3 * STEP, STEP) == ERROR
            assert "fmi2Reset clears it" in inst.messages(ERROR)[-1]
            assert inst.get_outputs() == before and finite(before)


@needs_front
@pytest.mark.parametrize(("name", "param", "value", "text", "applied"), [
    ("QuadrotorPlant", "m", -1.0, "parameter m=-1.0 must be > 0", False),
    ("QuadrotorPlant", "theta0", 1.6, "parameter theta0=1.6 must be > -1.5708 and < 1.5708",
     False),
    ("QuadrotorPlant", "d2_mode", 5, "parameter d2_mode=5 must be one of 0, 1", False),
    ("QuadrotorPlant", "Izz", math.nan, "parameter Izz=nan must be finite", False),
    ("APFPCPositionController", "rho_min", 2.0,
     "parameter rho_min=2.0 must be < rho_d=2.0", True),
    ("APFPCPositionController", "rho_min", 2.5,
     "parameter rho_min=2.5 must be < rho_d=2.0", True),
    ("APFPCPositionController", "c", 1e-3, "no usable model (OverflowError", True),
    ("APFPCPositionController", "lam1", -0.5, "parameter lam1=-0.5 must be >= 0", False),
    ("STSMAttitudeController", "filter_wn", 0.0, "parameter filter_wn=0.0 must be > 0", False),
    ("SMC2Controller", "variant", 2, "parameter variant=2 must be one of 0, 1", False),
    ("PaperDisturbance", "scale", -0.1, "parameter scale=-0.1 must be >= 0", False),
    ("TargetTrajectory", "x_amp", math.inf, "parameter x_amp=inf must be finite", False),
])
def test_invalid_parameters_are_logged_and_the_instance_refuses_to_step(
        fmus, name, param, value, text, applied):
    p = {q.name: q for q in entry(name).block.parameters}[param]
    with new(fmus, name, "param") as inst:
        inst.setup(0.0)
        inst.enter_initialization_mode()
        # a value invalid alone is refused by the setter (fmi2Error through the FMI front,
        # fmus/shim/); one that breaks a relation when the model is built
        assert status_of(inst.set_values, {param: value}) == (OK if applied else ERROR)
        if applied:  # valid alone: refused when the model is built, here by this read
            assert status_of(inst.get_values, [param]) == ERROR
        else:
            read = inst.get_values([param])[0]  # an int for an Integer
            assert type(read) is (int if p.kind == "Integer" else float)
            assert read == p.default
        # in Error since that refusal: initialization cannot end, inputs are refused
        assert status_of(inst.exit_initialization_mode) == ERROR
        assert inst.messages(ERROR)[-1] == (f"{name} 'param': fmi2ExitInitializationMode is not "
                                            "allowed in state Error (call fmi2Reset first)")
        if entry(name).block.inputs:
            assert status_of(inst.set_inputs, u0(name)) == ERROR
        errors = inst.messages(ERROR)
        assert errors and text in errors[0], errors
        assert f"{name} 'param' at t=0 s" in errors[0]
        assert applied or "the value was not applied" in errors[0]
        assert status_of(inst.do_step, 0.0, STEP) == ERROR
        assert "no step after the error" in inst.messages(ERROR)[-1]
        assert errors[0] in inst.messages(ERROR)[-1]  # it names the first error
        assert finite(inst.get_outputs())
        assert status_of(inst.do_step, 0.0, STEP) == ERROR  # still


def test_diverging_plant_step_is_discarded_keeping_the_state_and_a_smaller_step_works(fmus):
    level = {"phi0": 0.0, "theta0": 0.0}  # level: the pitch torque drives θ alone
    u = [4.9, 0.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # U3 = 1 kN·m: θ̈ ≈ 2.5e5 rad/s²
    with new(fmus, "QuadrotorPlant", "div") as inst:
        inst.initialize(values=level)
        inst.set_inputs(input_signal("QuadrotorPlant", 0.0))
        inst.do_step(0.0, STEP)
        before = inst.get_outputs()
        inst.set_inputs(u)
        assert status_of(inst.do_step, STEP, 1e-2) == DISCARD
        assert inst.get_outputs() == before
        discards = inst.messages(DISCARD)
        assert len(discards) == 1 and not inst.messages(ERROR), inst.messages()
        assert "state theta=" in discards[0] and "left |theta| < pi/2" in discards[0], discards
        assert f"'div' step t={STEP:.9g} s, h=0.01 s discarded" in discards[0], discards
        assert status_of(inst.do_step, STEP, 1e-4) == OK  # the master retries smaller
        after = inst.get_outputs()
        assert status_of(inst.do_step, STEP + 1e-4, 1e-4) == OK  # and goes on
        model = Quadrotor(**level)
        model.advance(0.0, input_signal("QuadrotorPlant", 0.0), STEP)
        assert after == step(model, STEP, u, 1e-4) and finite(after)
        assert 0.0 < after[7] < math.pi / 2


# -- property-based abuse ------------------------------------------------------------------------
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
ODD_FLOATS = st.one_of(ANY_FLOAT, st.sampled_from([0.0, -0.0, 1e-300, -1e300, 1e308, 5e-324]))


@st.composite
def scenario(draw, name):
    block = entry(name).block
    by_name = {p.name: p for p in block.parameters}
    params = {}
    for n in draw(st.lists(st.sampled_from(block.parameter_names), max_size=3, unique=True)):
        p = by_name[n]
        if p.kind == "Integer":
            params[p.name] = draw(st.integers(-3, 4))
        else:
            params[p.name] = draw(st.one_of(ODD_FLOATS, st.just(p.default * 2.0),
                                            st.just(-p.default)))
    steps = []
    for _ in range(draw(st.integers(1, 4))):
        u = input_signal(name, draw(st.floats(0.0, 2.0)))
        for i in draw(st.lists(st.integers(0, max(len(u) - 1, 0)), max_size=3)):
            if u:
                u[i] = draw(ODD_FLOATS)
        h = draw(st.one_of(st.just(STEP), st.sampled_from([0.0, -STEP, 0.5, 1e3]), ODD_FLOATS))
        steps.append((u, h))
    return params, steps, draw(st.booleans())


def _check(inst: FmuInstance, call, *args):
    """Run ``call`` (FMI calls of ``inst``); its status, failing on fmi2Fatal or anything but
    FMI errors."""
    status = inst.status_of(call, *args)
    assert status in (OK, 1, DISCARD, ERROR), status
    return status


@pytest.mark.parametrize("name", NAMES)
def test_random_abuse_never_kills_the_instance_or_the_process(fmus, name):
    keep = new(fmus, name, "hyp-lib")

    @settings(max_examples=150, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(case=scenario(name))
    def run(case):
        params, steps, use_state = case
        inst = new(fmus, name, "hyp")  # on the library that keep holds loaded
        try:
            _check(inst, inst.setup, 0.0)
            _check(inst, inst.enter_initialization_mode)
            _check(inst, inst.set_values, params)
            _check(inst, inst.exit_initialization_mode)
            y = []
            _check(inst, lambda: y.append(inst.get_outputs()))
            t, state = 0.0, None
            for k, (u, h) in enumerate(steps):
                if use_state and k == 1:
                    state = inst.get_state()
                _check(inst, inst.set_inputs, u)
                status = _check(inst, inst.do_step, t, h)
                y.clear()
                # Error where the outputs cannot be computed; a read with OK is never NaN/inf
                if _check(inst, lambda: y.append(inst.get_outputs())) == OK:
                    assert finite(y[0]), (u, h, y[0])
                if status == OK:
                    t += h
            if state is not None:
                _check(inst, inst.set_state, state)
                _check(inst, inst.free_state, state)
            # whatever happened, fmi2Reset gives a working instance back
            assert _check(inst, inst.reset) == OK
            inst.initialize(inputs=u0(name))
            inst.set_inputs(u0(name))
            assert status_of(inst.do_step, 0.0, STEP) == OK
            assert finite(inst.get_outputs())
            assert not inst.messages(FATAL)
        finally:
            inst.free()

    try:
        run()
    finally:
        keep.free()


@needs_front
def test_fmu_error_status_is_what_status_of_reads(fmus):
    """The driver's contract that the tests above rely on."""
    with new(fmus, "QuadrotorPlant", "helper") as inst:
        inst.initialize()
        inst.set_inputs([math.nan] + [0.0] * 9)
        with pytest.raises(FmuError) as exc:
            inst.do_step(0.0, STEP)
        assert exc.value.status == ERROR
        assert status_of(inst.do_step, 0.0, STEP) == ERROR
        assert status_of(inst.get_outputs) == OK
