"""Reproducible FMU builds (fmus/reproducible.py): one Python FMU block (FMI 2.0, 3.0 and its
clocked variant) and its native twins, built twice into two folders in two processes, are the
same bytes; the GUID is a digest, not pythonfmu's random one, and the front holds it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import uuid
import zipfile

import pytest
from fmu_helpers import needs_front, needs_gcc
from tree import ROOT

from quadtrack.fmus.reproducible import EPOCH_VARIABLE, FIXED_EPOCH

BLOCK = "STSMAttitudeController"  # a paper controller: it has a clocked variant too


def _built_twice_alike(tmp_path, module: str, suffix: str) -> list[str]:
    """``python -m module -d DIR --force BLOCK`` into two folders, without SOURCE_DATE_EPOCH:
    the three FMUs of BLOCK + ``suffix`` (FMI 2.0, 3.0 and clocked) in each, the same bytes in
    both; their names."""
    env = {k: v for k, v in os.environ.items() if k != EPOCH_VARIABLE}
    for d in ("a", "b"):
        subprocess.run([sys.executable, "-m", module, "-d", str(tmp_path / d), BLOCK, "--force"],
                       cwd=ROOT, env=env, check=True, capture_output=True, timeout=300)
    names = sorted(p.name for p in (tmp_path / "a").glob("*.fmu"))
    assert names == [f"{BLOCK}{suffix}{v}.fmu" for v in ("", "3", "3Clocked")]
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    return names


def _build_id(path) -> str | None:
    """The GNU build id ``readelf -n`` reads from the library ``path``, or None without
    readelf."""
    if shutil.which("readelf") is None:
        return None
    out = subprocess.run(["readelf", "-n", str(path)], capture_output=True, text=True,
                         check=True).stdout
    return next(line.split()[-1] for line in out.splitlines() if "Build ID" in line)


@pytest.mark.slow
@needs_front
def test_a_python_fmu_built_twice_is_the_same_bytes(tmp_path):
    for name in _built_twice_alike(tmp_path, "quadtrack.fmus.build", ""):
        with zipfile.ZipFile(tmp_path / "a" / name) as z:
            xml = z.read("modelDescription.xml").decode()
            assert {i.date_time for i in z.infolist()} == {(2021, 1, 1, 0, 0, 0)}
            front = z.read(next(n for n in z.namelist() if n.endswith(f"/{BLOCK}.so")))
        assert 'generationDateAndTime="2021-01-01T00:00:00Z"' in xml  # FIXED_EPOCH
        token = xml.split('guid="' if name == f"{BLOCK}.fmu" else 'instantiationToken="')[1]
        token = token.split('"')[0]
        assert uuid.UUID(token.strip("{}")).version == 5, token  # a digest, not uuid1
        assert token.encode() in front  # the front checks every call against it
        assert b"quadtrack_front_" not in front  # nothing of the temporary folder
    assert FIXED_EPOCH == 1609459200


@pytest.mark.slow
@needs_gcc
def test_a_twin_built_twice_is_the_same_bytes(tmp_path):
    _built_twice_alike(tmp_path, "quadtrack.fmus.native.build", "C")
    with zipfile.ZipFile(tmp_path / "a" / f"{BLOCK}C.fmu") as z:
        lib = z.read(f"binaries/linux64/{BLOCK}C.so")
    for d in "ab":
        (tmp_path / d / "lib.so").write_bytes(lib)
    assert _build_id(tmp_path / "a" / "lib.so") in (None, _build_id(tmp_path / "b" / "lib.so"))
