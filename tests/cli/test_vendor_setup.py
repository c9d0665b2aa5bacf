"""The two shipped systems with third-party FMUs (pcstsm-pid, pcstsm-gust) name their own
set-up step when their FMUs are not there (issue 33), not `make fmus`, which does not make
them; the README's list marks them the same way."""

from __future__ import annotations

import pytest
from tree import ROOT

import quadtrack
from quadtrack.contract.errors import UsageError
from quadtrack.orchestration import cli
from quadtrack.orchestration.catalog import systems as catalog

STEP = "`python -m quadtrack.orchestration.thirdparty vendor-fmus`"


@pytest.fixture
def folder_without_vendor_fmus(fmu_dir, tmp_path, monkeypatch):
    """An FMU folder as `make fmus` leaves it: every block FMU, no third-party one."""
    folder = tmp_path / "fmus"
    folder.mkdir()
    for f in fmu_dir.iterdir():
        if f.name not in catalog.vendor_fmus():
            (folder / f.name).symlink_to(f)
    monkeypatch.setattr("quadtrack.orchestration.catalog.systems.BUILD_DIR", folder)
    monkeypatch.setattr("quadtrack.orchestration.commands.simulate.ensure_fmus", lambda: None)
    monkeypatch.setattr("quadtrack.orchestration.build.ensure_fmus", lambda: None)
    return folder


@pytest.mark.parametrize("system, missing", [
    ("pcstsm-pid", "PIDPitch.fmu, PIDRoll.fmu, PIDYaw.fmu"), ("pcstsm-gust", "ramp.fmu")])
def test_the_error_names_the_set_up_step(folder_without_vendor_fmus, system, missing, capsys,
                                         tmp_path):
    out = tmp_path / "r.csv"
    assert cli.main(["simulate", system, "--stop-time", "0.1", "--output-file", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {system} runs third-party FMUs that `make fmus` does not build "
                   f"({missing} not in {folder_without_vendor_fmus}): set them up once with "
                   f"{STEP} (a separate venv with qfmu and gemseo-fmu from PyPI, and gcc; "
                   "docs/thirdparty.md)\n")
    assert "run `make fmus`?" not in err and not out.exists()
    with pytest.raises(UsageError, match="set them up once with"):
        quadtrack.simulate(system, stop_time=0.1)
    # the other shipped systems need nothing of it
    assert cli.main(["simulate", "pcstsm", "--stop-time", "0.01", "--output-file",
                     str(out)]) == 0


def test_the_readme_marks_them():
    text = (ROOT / "README.md").read_text()
    for system in ("pcstsm-pid", "pcstsm-gust"):
        line = next(x for x in text.splitlines() if x.startswith(f"| `{system}` |"))
        assert f"set up once with {STEP}" in line, line
