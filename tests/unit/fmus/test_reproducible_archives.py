"""Reproducible archives (fmus/reproducible.py): the build time, the members' headers and
order, without building an FMU (tests/fmus/test_reproducible.py builds a block twice)."""

from __future__ import annotations

import zipfile

import pytest

from quadtrack.fmus import reproducible
from quadtrack.fmus.reproducible import EPOCH_VARIABLE, FIXED_EPOCH


def test_the_build_time_is_source_date_epoch_or_the_constant(monkeypatch):
    monkeypatch.delenv(EPOCH_VARIABLE, raising=False)
    assert reproducible.build_epoch() == FIXED_EPOCH
    assert reproducible.generation_time() == "2021-01-01T00:00:00Z"
    monkeypatch.setenv(EPOCH_VARIABLE, "1735689600")
    assert reproducible.generation_time() == "2025-01-01T00:00:00Z"
    assert reproducible.member("a").date_time == (2025, 1, 1, 0, 0, 0)
    # another build time makes other bytes: the FMUs' fingerprints hold it
    assert reproducible.epoch_text() == "epoch 1735689600"
    monkeypatch.setenv(EPOCH_VARIABLE, "0")  # before the zip format's 1980: clamped there
    assert reproducible.member("a").date_time == (1980, 1, 1, 0, 0, 0)
    for bad in ("soon", "-5", "1.5"):
        monkeypatch.setenv(EPOCH_VARIABLE, bad)
        with pytest.raises(ValueError, match=EPOCH_VARIABLE):
            reproducible.build_epoch()


def test_an_archive_is_its_members_whatever_their_order(tmp_path, monkeypatch):
    monkeypatch.delenv(EPOCH_VARIABLE, raising=False)
    members = [("modelDescription.xml", b"<x/>"), ("binaries/linux64/a.so", b"\x7fELF" * 50),
               ("resources/b.py", b"print(1)\n")]
    a = reproducible.write_archive(tmp_path / "a.fmu", members)
    b = reproducible.write_archive(tmp_path / "b.fmu", members[::-1])
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as z:
        infos = z.infolist()
        assert [i.filename for i in infos] == sorted(n for n, _ in members)
        assert {(i.date_time, i.external_attr >> 16, i.compress_type) for i in infos} == {
            ((2021, 1, 1, 0, 0, 0), 0o100644, zipfile.ZIP_DEFLATED)}
        assert z.read("resources/b.py") == b"print(1)\n"
    with zipfile.ZipFile(tmp_path / "c.fmu", "w") as z:  # another tool's times and order
        for name, data in members[::-1]:
            z.writestr(zipfile.ZipInfo(name, (2001, 2, 3, 4, 5, 6)), data)
    assert reproducible.normalize(tmp_path / "c.fmu").read_bytes() == a.read_bytes()
    with pytest.raises(ValueError, match="given twice"):
        reproducible.write_archive(tmp_path / "d.fmu", members + members[:1])
