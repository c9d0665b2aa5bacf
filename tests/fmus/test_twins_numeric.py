"""The twins' answers to numeric failures, given by the Python FMUs too (issue 28): a step so
large that the plant's state overflows is a Discard naming the state that is not finite, in
the Python FMUs (FMI 2.0 and 3.0) as in their C twins (it was Error "math domain error" from
Python's math.sin(inf)); and a Model Exchange array that is NULL is called NULL."""

from __future__ import annotations

import ctypes
import shutil

import pytest
from fmu_helpers import needs_gcc

from quadtrack.fmus.reference import input_signal
from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance, LogBook

pytestmark = needs_gcc
ERROR = 3


def _step(path, h: float, scale: float):
    """(the error class or "OK", the log lines, the outputs after it) of one doStep(0, h) of
    the plant at ``path`` with its reference inputs times ``scale``."""
    inst = FmuInstance("blk", FmuFile(path), LogBook())
    try:
        inst.initialize(0.0)
        inst.set_inputs([v * scale for v in input_signal("QuadrotorPlant", 0.0)])
        try:
            inst.do_step(0.0, h)
            what = "OK"
        except FmuError as exc:
            what = type(exc).__name__
        y = [repr(v) for v in inst.get_outputs(0.0)] if what == "OK" else None
        return what, inst.messages(), y
    finally:
        inst.free()


@pytest.mark.parametrize("h", [1e300, 1e160, 1e100, 1e50, 1e10, 10.0])
@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_huge_step_answers_as_the_twin(h, fmi, fmu_dir, twins_dir):
    suffix = "3" if fmi == "3" else ""
    for scale in (1.0, 1e150, 1e300):
        py = _step(fmu_dir / f"QuadrotorPlant{suffix}.fmu", h, scale)
        c = _step(twins_dir / f"QuadrotorPlantC{suffix}.fmu", h, scale)
        assert py == c, (h, scale)
        assert py[0] == "FmuDiscard" and "math domain error" not in py[1][-1]
    what, lines, _ = _step(fmu_dir / f"QuadrotorPlant{suffix}.fmu", 1e300, 1.0)
    assert lines[-1] == ("QuadrotorPlant 'blk' step t=0 s, h=1e+300 s discarded: state x=nan "
                         "is not finite")


def _me_plant(path):
    """An instance of the FMI 3.0 plant twin at ``path`` as Model Exchange (fmpy), and the
    list its log lines go to."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model

    md = read_model_description(str(path))
    unzipped = extract(str(path))
    lines: list[str] = []
    fmu = FMU3Model(guid=md.instantiationToken, unzipDirectory=unzipped, instanceName="me",
                    modelIdentifier=md.modelExchange.modelIdentifier)
    fmu.instantiate(loggingOn=True,
                    logMessage=lambda env, status, cat, msg: lines.append(msg.decode()))
    return fmu, lines, unzipped


@pytest.mark.parametrize(("call", "what"), [
    ("GetContinuousStates", "states"), ("SetContinuousStates", "states"),
    ("GetNominalsOfContinuousStates", "nominals"),
    ("GetContinuousStateDerivatives", "derivatives"),
])
def test_a_null_array_of_model_exchange_is_called_null(call, what, twins_dir):
    fmu, lines, unzipped = _me_plant(twins_dir / "QuadrotorPlantC3.fmu")
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        status = getattr(fmu.dll, f"fmi3{call}")(fmu.component, None, 12)
        assert status == ERROR
        assert lines[-1] == f"QuadrotorPlant 'me': fmi3{call}: the {what} array is NULL"
        fmu.dll.fmi3Reset(fmu.component)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        # a real array of the wrong length keeps its own words
        status = getattr(fmu.dll, f"fmi3{call}")(fmu.component, (ctypes.c_double * 12)(), 11)
        assert status == ERROR and lines[-1].endswith(f"fmi3{call}: 11 states, not 12")
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
