"""The one writer (issue 28): a run's targets never fall on its inputs or on each other,
names from user text stay plain names, and every write keeps links, FIFOs and the umask."""

from __future__ import annotations

import os
import stat
import threading

import pytest

from quadtrack.orchestration.cosim import output


def test_a_target_that_is_an_input_or_another_target_is_refused(tmp_path):
    data = tmp_path / "X.partial.csv"
    data.write_text("time,U1\n0,1\n")
    out = tmp_path / "X.csv"
    partial = tmp_path / "X.partial.csv"
    assert output.clash_problem([("--output-file", out), ("its partial file", partial)],
                                [data]) == (f"its partial file {partial} is the input {data} "
                                            "of the same run")
    plot = tmp_path / "r.png"
    assert output.clash_problem([("--output-file", plot), ("--plot-file", plot)]) == (
        f"--plot-file {plot} is also --output-file of the same run")
    # the same file under another name: a symbolic link, a hard link, a path with '..'
    link = tmp_path / "link.csv"
    link.symlink_to(data)
    hard = tmp_path / "hard.csv"
    os.link(data, hard)
    for alias in (link, hard, tmp_path / "sub" / ".." / data.name):
        assert output.clash_problem([("--output-file", alias)], [data]) is not None, alias
    assert output.clash_problem([("--output-file", out), ("--plot-file", plot)], [data]) is None


def test_streams_may_take_several_outputs(tmp_path):
    null = "/dev/null"
    assert output.clash_problem([("--output-file", null), ("--plot-file", null)]) is None


def test_file_problem_may_allow_an_input_suffix(tmp_path):
    pkg = tmp_path / "p.ssp"
    assert "would overwrite an input (.ssp file)" in output.file_problem(pkg, "OUT")
    assert output.file_problem(pkg, "OUT", input_suffixes=()) is None
    pkg.write_bytes(b"PK")
    assert output.file_problem(pkg, "OUT", [pkg], input_suffixes=()) == (
        f"OUT {pkg} is the input {pkg}")


@pytest.mark.parametrize(("name", "words"), [
    ("../../../../tmp/x", "holds '/'"),
    ("", "is empty"),
    ("   ", "is empty"),
    ("..", "would name the folder above or itself"),
    (".", "would name the folder above or itself"),
    ("a\\b", "holds '\\\\'"),
    ("a\nb", "holds '\\n'"),
    ("é" * 101, "is 202 bytes long; a folder name takes at most 200"),
])
def test_names_from_user_text_must_be_plain_names(name, words):
    assert words in output.name_problem(name, "the spec's name")


@pytest.mark.parametrize("name", ["robustness", "pcstsm-sensed", "my study 2", "é" * 100,
                                  "..x", "a.b"])
def test_plain_names_pass(name):
    assert output.name_problem(name, "name") is None


def test_a_write_keeps_a_link_and_follows_the_umask(tmp_path):
    target = tmp_path / "real.txt"
    link = tmp_path / "link.txt"
    link.symlink_to(target.name)
    old = os.umask(0o027)
    try:
        output.write_text(link, "one")
    finally:
        os.umask(old)
    assert link.is_symlink() and target.read_text() == "one"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.txt", "real.txt"]


def test_a_write_goes_through_a_fifo_in_place(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    output.write(fifo, lambda f: f.write(b"\x00\x01 package bytes"), binary=True)
    reader.join(10)
    assert got == [b"\x00\x01 package bytes"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
