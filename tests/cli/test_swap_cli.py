"""``quadtrack check`` and ``quadtrack swap`` (issue 33): exit 0 with the table when an FMU fits,
2 with the table on stdout and one error line on stderr when it does not, nothing written;
``--map`` renames the connections."""

from __future__ import annotations

import zipfile

from quadtrack.orchestration import cli
from quadtrack.orchestration.catalog import system_file
from quadtrack.orchestration.commands import swap as swap_command

BLOCK = "STSMAttitudeController"


def renamed(fmu, out, old: str, new: str):
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(f'name="{old}"'.encode(), f'name="{new}"'.encode())
            dst.writestr(item, data)
    return out


def test_check_says_fits_or_what_is_missing(fmu_dir, tmp_path, capsys):
    assert swap_command.cmd_check.__doc__  # the subcommand's body, run through the parser
    assert cli.main(["check", str(fmu_dir / f"{BLOCK}.fmu"), "--as", BLOCK]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["signal", "role", "unit", "FMU", "variable", "verdict"]
    assert out[-1] == f"{BLOCK}.fmu fits {BLOCK}"
    foreign = renamed(fmu_dir / f"{BLOCK}.fmu", tmp_path / "F.fmu", "U3", "tau_pitch")
    assert cli.main(["check", str(foreign), "--as", BLOCK]) == 2
    got = capsys.readouterr()
    assert "U3         output  N.m    -             missing" in got.out
    assert ("missing outputs: U3; the FMU's unmatched outputs: tau_pitch (map them with "
            "--map THEIRS=OURS, e.g. --map tau_pitch=U3)") in got.out
    assert got.err == "error: F.fmu does not fit STSMAttitudeController: 1 signal(s) U3 " \
                      "(missing)\n"
    assert cli.main(["check", str(foreign), "--as", BLOCK, "--map", "tau_pitch=U3"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == \
        "F.fmu fits STSMAttitudeController with 1 mapped name(s)"
    assert cli.main(["check", str(tmp_path / "none.fmu"), "--as", BLOCK]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'none.fmu'}: no such FMU file\n"


def test_swap_writes_only_what_fits(fmu_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("quadtrack.orchestration.catalog.systems.BUILD_DIR", fmu_dir)
    foreign = renamed(fmu_dir / f"{BLOCK}.fmu", tmp_path / "F.fmu", "U3", "tau_pitch")
    path = system_file("pcstsm")
    out = tmp_path / "mine.ssd"
    assert cli.main(["swap", str(path), BLOCK, str(foreign), "--out", str(out)]) == 2
    got = capsys.readouterr()
    assert "missing outputs: U3" in got.out and got.err.count("\n") == 1
    assert got.err.startswith("error: F.fmu does not fit STSMAttitudeController as "
                              "STSMAttitudeController of pcstsm.ssd: 1 connected signal(s) "
                              "U3 (missing)")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["F.fmu"]
    assert cli.main(["swap", str(path), "STSMAttitude", str(foreign), "--out", str(out)]) == 2
    assert "no component 'STSMAttitude' (did you mean 'STSMAttitudeController'?)" in \
        capsys.readouterr().err
    assert cli.main(["swap", str(path), BLOCK, str(foreign), "--map", "tau_pitch=U3",
                     "--out", str(out)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {out}: {path} with {BLOCK} running F.fmu (1 name(s) mapped)",
        f"run it: quadtrack simulate {out}"]
    assert 'startConnector="tau_pitch" endElement="QuadrotorPlant" endConnector="U3"' in \
        out.read_text()
