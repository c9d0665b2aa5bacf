"""Test conveniences for driving the quadtrack FMUs, built on the project's one FMU driver
(``quadtrack.orchestration.fmi.FmuInstance``).

Not a fixture module: tests import it. Loading an FMU runs its packaged Python code inside the
calling process, so only load FMUs that were built in another process (``fmu_dir`` fixture).

    f = unzipped(fmu_dir / "QuadrotorPlant.fmu", tmp / "plant")  # FmuFile of an unzip folder
    inst = FmuInstance("plant", f)               # its own LogBook; the library loaded once per f
    inst.initialize(0.0, {"m": 0.6}, inputs=[4.9, 0, ...])
    status_of(inst.do_step, 0.0, 1e-3)           # the FMI status instead of FmuError
    inst.get_outputs(); inst.messages(ERROR)     # values; the fmi2Error log messages
    inst.free()
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest

from quadtrack.fmus.build import c_compiler
from quadtrack.orchestration.fmi import FmuFile, FmuInstance

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

__all__ = ["DISCARD", "ERROR", "FATAL", "OK", "WARNING", "FmuFile", "FmuInstance",
           "fmpy_compile_sources", "fmu3_slave", "needs_front", "needs_gcc", "status_of",
           "tick_by_hand", "unzipped", "value_references"]

#: A test of what the Python FMUs' FMI front (fmus/shim/) does: their build compiles it with the
#: C compiler it finds (fmus/build.py c_compiler); without one they are built without it, and
#: the pythonfmu defects it repairs (a refusal answered OK, Fatal on misuse) apply.
needs_front = pytest.mark.skipif(
    c_compiler() is None, reason="no C compiler: the Python FMUs were built without their FMI "
    "front (fmus/shim/), whose answers this test checks")
#: A test of the native twins (fmus/native/) or the stepping kernel, which only gcc builds.
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None,
                               reason="gcc is not on PATH: the native twins and the stepping "
                               "kernel are not built")


def status_of(method, *args, **kwargs) -> int:
    """The FMI status of ``method(*args)``, a bound method of an FmuInstance
    (:meth:`FmuInstance.status_of`): OK or Warning if it returned, else its FmuError's."""
    return method.__self__.status_of(method, *args, **kwargs)


def unzipped(fmu: Path, folder: Path) -> FmuFile:
    """``fmu`` extracted into ``folder`` by the test itself, as an FmuFile used in place."""
    return FmuFile(fmpy.extract(str(fmu), str(folder)))


def fmpy_compile_sources(built: Path, folder: Path) -> Path:
    """A copy of the twin ``built`` in ``folder`` with its binaries stripped, rebuilt from its
    sources/ alone by ``fmpy compile`` (cmake, all warnings as errors); the copy's path."""
    bare = folder / built.name
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(bare, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    fmpy_cli = Path(sys.executable).parent / "fmpy"
    proc = subprocess.run([str(fmpy_cli), "compile", str(bare), "--all-warnings",
                           "--warning-as-error"], capture_output=True, text=True, timeout=300,
                          cwd=folder)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    return bare


def fmu3_slave(path: Path, name: str, event_mode: bool = True):
    """fmpy's FMU3Slave of ``path`` instantiated (``eventModeUsed=event_mode``), its model
    description and the list its log lines go to: a host driving an FMI 3.0 FMU by hand
    (tests/fmus/test_clocks*.py)."""
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(path))
    log: list[str] = []
    slave = FMU3Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)

    def logger(env, status, category, message):
        log.append(message.decode())

    try:
        slave.instantiate(eventModeUsed=event_mode, logMessage=logger)
    except Exception as exc:  # fmpy raises a plain Exception: keep the FMU's line with it
        raise RuntimeError(f"{exc}: {log}") from exc
    return slave, md, log


def value_references(md, names) -> list[int]:
    """The value references of the variables ``names`` of the model description ``md``."""
    v = {x.name: x.valueReference for x in md.modelVariables}
    return [v[n] for n in names]


def tick_by_hand(path: Path, component, run, rate: float, step: float, every: int) -> None:
    """Drive the clocked FMI 3.0 FMU ``path`` by hand through fmpy's FMU3Slave, as an
    importer with event mode would: its clock's interval 1/``rate`` s, then a tick every
    ``every`` base steps of ``step`` s with the inputs the master's ``run`` recorded there
    (``component``: the system's component of that FMU). Asserts that each tick's outputs
    equal the run's bit for bit and that the step after it holds them."""
    from quadtrack.fmus.clocks import CLOCK_NAME, INTERVAL

    slave, md, _ = fmu3_slave(path, "hand")
    ins = [i for i, _, _ in component.inputs]
    src = [o if o in run.names else f"{s}.{o}" for _, s, o in component.inputs]
    outs = list(component.outputs)
    in_vr, out_vr = value_references(md, ins), value_references(md, outs)
    (clock,) = value_references(md, [CLOCK_NAME])
    slave.enterInitializationMode(startTime=0.0)
    slave.setFloat64(value_references(md, [INTERVAL.name]), [1.0 / rate])
    slave.setFloat64(in_vr, [run[c][0] for c in src])
    slave.exitInitializationMode()  # Event Mode
    slave.updateDiscreteStates()
    slave.enterStepMode()
    t = 0.0
    for k in range(0, len(run["time"]) - 1, every):
        slave.enterEventMode()
        slave.setFloat64(in_vr, [run[c][k] for c in src])
        slave.setClock([clock], [True])
        slave.updateDiscreteStates()
        assert slave.getFloat64(out_vr) == [run[o][k] for o in outs], k  # bit for bit
        slave.enterStepMode()
        slave.doStep(t, every * step)
        assert slave.getFloat64(out_vr) == [run[o][k] for o in outs], k  # held
        t += every * step
    slave.terminate()
    slave.freeInstance()
