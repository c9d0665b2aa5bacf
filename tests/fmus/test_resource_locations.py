"""The resource location of the Python FMUs in every form a host may pass (issue 28): the
FMI 2.0 FMUs crashed (SIGSEGV) and the FMI 3.0 ones hung on anything but ``file:///path`` or
the plain path, pythonfmu reading its slave from whatever it was given. The front
(fmus/shim/qt_front.h) parses the location per RFC 8089, checks the folder is this FMU's
resources, and refuses anything else with NULL and one log line."""

from __future__ import annotations

import ctypes
import shutil
import zipfile
from pathlib import Path

import pytest

from quadtrack.orchestration.fmi.logbook import LOGGER3, LogBook, instance_sink

PLANT = "QuadrotorPlant"


def _pct(path: Path) -> str:
    """``file://`` and every byte of the path percent-encoded but the slashes."""
    return "file://" + "".join("/" if b == ord("/") else f"%{b:02X}" for b in str(path).encode())


@pytest.fixture(scope="module", params=["2", "3"])
def fmu(request, fmu_dir, tmp_path_factory):
    """One extraction of the FMI ``param`` plant, in a folder whose name needs encoding,
    its library loaded once, and ``instantiate(location)``: (the handle or None, the lines
    logged)."""
    from fmpy import read_model_description

    name = PLANT if request.param == "2" else f"{PLANT}3"
    root = tmp_path_factory.mktemp("res") / "a b#é%"
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        z.extractall(root)
    md = read_model_description(str(root / "modelDescription.xml"))
    if request.param == "2":
        from fmpy.fmi2 import FMU2Slave

        slave = FMU2Slave(guid=md.guid, unzipDirectory=str(root), instanceName="r",
                          modelIdentifier=md.coSimulation.modelIdentifier)
    else:
        from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback

        slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=str(root),
                          instanceName="r", modelIdentifier=md.coSimulation.modelIdentifier)
    made = []

    def instantiate(location: str | None):
        book = LogBook()
        loc = None if location is None else location.encode()
        if request.param == "2":
            c = slave.fmi2Instantiate(b"r", 1, md.guid.encode(), loc,
                                      ctypes.byref(book.callbacks), 0, 0)
        else:
            key = instance_sink(book, "r")
            c = slave.fmi3InstantiateCoSimulation(
                b"r", md.instantiationToken.encode(), loc, 0, 0, 0, 0, None, 0,
                ctypes.c_void_p(key), LOGGER3, fmi3IntermediateUpdateCallback())
        if c:
            made.append(c)
        return c or None, book.messages("r")

    instantiate.version, instantiate.root, instantiate.slave = request.param, root, slave
    yield instantiate
    free = slave.fmi2FreeInstance if request.param == "2" else slave.fmi3FreeInstance
    for c in made:
        free(c)


def _works(fmu, c) -> bool:
    """The instance runs: initialized and stepped once with status OK."""
    s = fmu.slave
    if fmu.version == "2":
        return (s.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
                and s.fmi2EnterInitializationMode(c) == 0 and s.fmi2ExitInitializationMode(c) == 0
                and s.fmi2DoStep(c, 0.0, 1e-3, 1) == 0)
    return (s.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0) == 0
            and s.fmi3ExitInitializationMode(c) == 0
            and s.fmi3DoStep(c, 0.0, 1e-3, 1, ctypes.byref(ctypes.c_bool()),
                             ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_bool()),
                             ctypes.byref(ctypes.c_double())) == 0)


@pytest.mark.parametrize("form", ["file:///", "file:/", "file://localhost/", "FILE://LocalHost/",
                                  "percent-encoded", "trailing slash", "plain path",
                                  "plain path, trailing slash"])
def test_every_form_of_the_resources_folder_instantiates(fmu, form):
    res = fmu.root / "resources"
    enc = res.as_uri().removeprefix("file://")  # the path, encoded: "a b#é%" is no URI text
    location = {"file:///": res.as_uri(), "file:/": f"file:{enc}",
                "file://localhost/": f"file://localhost{enc}",
                "FILE://LocalHost/": f"FILE://LocalHost{enc}", "percent-encoded": _pct(res),
                "trailing slash": res.as_uri() + "/", "plain path": str(res),
                "plain path, trailing slash": f"{res}/"}[form]
    c, lines = fmu(location)
    assert c is not None, lines
    assert lines == [] and _works(fmu, c)


@pytest.mark.parametrize(("case", "words"), [
    ("missing", "{loc}': {root}/nope does not exist"),
    ("empty", "the resource location is empty (expected this FMU's resources folder"),
    ("the FMU's root", "is not this FMU's resources folder (it has no slavemodule.txt)"),
    ("a file", "resources/slavemodule.txt is not a folder"),
    ("another block's", "is not this FMU's resources folder (it names the slave of another "
                        "block)"),
    ("no slave script", "is not this FMU's resources folder (its slave script is missing)"),
    ("another host", "names the host 'elsewhere': only local files are read"),
    ("http", "is neither a file: URI nor a path"),
    ("relative URI", "is not absolute (file:///path or /path)"),
    ("relative path", "is not absolute (file:///path or /path)"),
    ("bad percent", "a '%' is not followed by two hexadecimal digits"),
    ("NUL", "encodes a NUL byte"),
    ("query", "has a query or a fragment"),
])
def test_an_unusable_location_is_refused_with_null_and_one_line(fmu, case, words, tmp_path):
    res = fmu.root / "resources"
    other = tmp_path / "other"
    if case == "another block's":
        shutil.copytree(res, other)
        (other / "slavemodule.txt").write_text("quadtrack_targettrajectory_0123\n")
    elif case == "no slave script":
        other.mkdir()
        (other / "slavemodule.txt").write_text((res / "slavemodule.txt").read_text())
    location = {
        "missing": (fmu.root / "nope").as_uri(), "empty": "", "the FMU's root": fmu.root.as_uri(),
        "a file": (res / "slavemodule.txt").as_uri(), "another block's": other.as_uri(),
        "no slave script": other.as_uri(),
        "another host": "file://elsewhere" + res.as_uri().removeprefix("file://"),
        "http": "http://example.com/resources", "relative URI": "file:resources",
        "relative path": "resources", "bad percent": res.as_uri() + "%zz",
        "NUL": res.as_uri() + "%00x", "query": res.as_uri() + "?x=1"}[case]
    if case == "another block's" and fmu.version == "3":
        (other / "slavemodule.txt").write_text("quadtrack3_targettrajectory_0123\n")
    c, lines = fmu(location)
    assert c is None
    expected = words.format(loc=location, root=fmu.root)
    assert len(lines) == 1 and lines[0].startswith(f"{PLANT} 'r': ") and expected in lines[0], \
        lines


def test_no_location_at_all_is_refused(fmu):
    c, lines = fmu(None)
    arg = "fmuResourceLocation" if fmu.version == "2" else "resourcePath"
    assert c is None and lines == [f"{PLANT} 'r': no {arg} (the FMU runs the code of its "
                                   "resources folder)"]
