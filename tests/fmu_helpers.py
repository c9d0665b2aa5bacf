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

from pathlib import Path

import fmpy

from quadtrack.orchestration.fmi import FmuFile, FmuInstance

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

__all__ = ["DISCARD", "ERROR", "FATAL", "OK", "WARNING", "FmuFile", "FmuInstance",
           "status_of", "unzipped"]


def status_of(method, *args, **kwargs) -> int:
    """The FMI status of ``method(*args)``, a bound method of an FmuInstance
    (:meth:`FmuInstance.status_of`): OK or Warning if it returned, else its FmuError's."""
    return method.__self__.status_of(method, *args, **kwargs)


def unzipped(fmu: Path, folder: Path) -> FmuFile:
    """``fmu`` extracted into ``folder`` by the test itself, as an FmuFile used in place."""
    return FmuFile(fmpy.extract(str(fmu), str(folder)))
