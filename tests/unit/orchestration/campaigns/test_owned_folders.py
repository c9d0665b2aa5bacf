"""Folders a campaign or a falsification owns (issue 28): one writer at a time (a lock), never
a user's folder, and an identity that covers the content of every file the runs read."""

from __future__ import annotations

import os
import zipfile

import pytest

from quadtrack.orchestration.campaigns import store
from quadtrack.orchestration.campaigns.spec import digest
from quadtrack.orchestration.campaigns.store import CampaignFolderError


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    """flock locks belong to open files: a second open, even in this process, conflicts, as a
    second campaign process would; the lock goes with the first writer."""
    out = tmp_path / "out"
    with store.locked(out):
        assert (out / store.LOCK).read_text() == f"{os.getpid()}\n"
        with pytest.raises(CampaignFolderError) as e, store.locked(out):
            pass
        assert str(e.value) == (f"{out} is in use by another campaign or falsification "
                                f"(process {os.getpid()} holds {out / store.LOCK}); wait for "
                                "it to end, or give another --out")
    with store.locked(out):  # released: the next writer gets it
        pass


def test_a_users_folder_is_never_ours(tmp_path):
    out = tmp_path / "out"
    assert store.foreign_files(out, store.META) == []  # missing
    out.mkdir()
    (out / store.LOCK).write_text("1\n")
    assert store.foreign_files(out, store.META) == []  # our lock only
    (out / "report.md").write_text("the user's own notes\n")
    assert store.foreign_files(out, store.META) == ["report.md"]
    with pytest.raises(CampaignFolderError, match=r"is not a falsification folder \(it holds "
                                                  r"report\.md, and no falsify\.json\)"):
        store.refuse_foreign(out, "falsify.json", "falsification")
    (out / store.META).write_text("{}")
    assert store.foreign_files(out, store.META) == []  # a campaign's


def test_a_changed_file_is_named(tmp_path):
    old = {"/a/pcstsm.ssd": "1", "/a/ground.ssv": "2", "/b/Plant.fmu": "3"}
    store.check_files(tmp_path, {"files": old}, dict(old))
    store.check_files(tmp_path, {}, old)  # a folder from before files were recorded
    new = {**old, "/a/ground.ssv": "9", "/b/Plant.fmu": "missing"}
    with pytest.raises(CampaignFolderError) as e:
        store.check_files(tmp_path, {"files": old}, new)
    assert str(e.value) == (f"{tmp_path}: its runs were made before a change of "
                            "/a/ground.ssv, /b/Plant.fmu; resuming would mix old and new "
                            "runs: restore the file(s), or give another --out")
    with pytest.raises(CampaignFolderError, match="a change of /c/new.ssv;"):
        store.check_files(tmp_path, {"files": old}, {**old, "/c/new.ssv": "4"})


def _zip(path, members, date=(2020, 1, 1, 0, 0, 0)):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members:
            z.writestr(zipfile.ZipInfo(name, date), data)
    return path


def test_an_archive_is_fingerprinted_by_its_content_not_its_dates(tmp_path):
    a = _zip(tmp_path / "a.fmu", [("modelDescription.xml", b"<x/>"), ("bin.so", b"\x7fELF")])
    b = _zip(tmp_path / "b.fmu", [("modelDescription.xml", b"<x/>"), ("bin.so", b"\x7fELF")],
             date=(2024, 6, 1, 12, 0, 0))
    c = _zip(tmp_path / "c.fmu", [("modelDescription.xml", b"<x/>"), ("bin.so", b"\x7fELF!")])
    assert a.read_bytes() != b.read_bytes()
    assert digest(a) == digest(b) != digest(c)


def test_files_and_folders_are_fingerprinted_by_their_bytes(tmp_path):
    ssv = tmp_path / "ground.ssv"
    ssv.write_text('<ssv:Real value="0.0"/>')
    before = digest(ssv)
    ssv.write_text('<ssv:Real value="0.0001"/>')
    assert digest(ssv) != before
    folder = tmp_path / "unzipped"
    (folder / "binaries").mkdir(parents=True)
    (folder / "binaries" / "x.so").write_bytes(b"1")
    one = digest(folder)
    (folder / "binaries" / "x.so").write_bytes(b"2")
    assert digest(folder) != one
    assert digest(tmp_path / "nothing") == "missing"
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    assert len(digest(junk)) == 64  # its bytes
