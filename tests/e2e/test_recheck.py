"""A campaign folder whose recorded files changed, rechecked (issue 30): a sample of its stored
runs again with the current files, every value compared bit for bit; the folder goes on only
if all are equal, and is left as it was otherwise (refused, or stopped by a signal)."""

from __future__ import annotations

import json
import re
import shutil
import signal
import zipfile
from pathlib import Path

import pytest

from quadtrack.orchestration.campaigns import engine, store
from quadtrack.orchestration.campaigns.engine import run_campaign
from quadtrack.orchestration.campaigns.spec import load_spec
from quadtrack.orchestration.campaigns.store import CampaignFolderError
from quadtrack.orchestration.campaigns.worker import drop_all
from quadtrack.orchestration.cosim import Interrupted
from quadtrack.orchestration.cosim.ssp import ssv_text

#: the FMUs the two systems of the spec read (pcstsm and smc2 on the ground case)
BLOCKS = ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant", "APFPCPositionController",
          "STSMAttitudeController", "SMC2Controller")
#: the initial position the spec's own parameter set gives the pcstsm system (m)
X0 = 0.25


def _setup(tmp_path: Path, fmu_dir: Path) -> Path:
    """A private FMU folder (a test may change an FMU in it), a parameter set of the spec's
    own, and the spec: 4 sobol samples on two systems, 0.3 s each."""
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for f in fmu_dir.iterdir():
        if f.is_file() and f.name.split(".")[0].rstrip("3") in BLOCKS:
            shutil.copy2(f, fmus / f.name)
    (tmp_path / "start.ssv").write_text(ssv_text("start", {"QuadrotorPlant.x0": X0}))
    spec = tmp_path / "spec.toml"
    spec.write_text(f'name = "rc"\nstop_time = 0.3\nstep = 0.001\noutput_interval = 0.01\n'
                    '[sampling]\nsamples = 4\nseed = 11\nmethod = "sobol"\n'
                    f'[[system]]\ncontroller = "pcstsm"\nfmu_dir = "{fmus}"\n'
                    f'parameters = ["{tmp_path / "start.ssv"}"]\n'
                    f'[[system]]\ncontroller = "smc2"\nfmu_dir = "{fmus}"\n'
                    '[parameters."PaperDisturbance.scale"]\nuniform = [0.0, 2.0]\n'
                    '[[requirement]]\nname = "keeps_distance"\nstl = "always (rho >= rho_min)"\n')
    return spec


def _state(folder: Path) -> dict[str, bytes]:
    """Every file of ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _rebuilt(fmu: Path) -> None:
    """What an FMU build before reproducible builds did to an unchanged model: another
    generationDateAndTime in modelDescription.xml (and other member times): another file, the
    same FMU."""
    with zipfile.ZipFile(fmu) as z:
        members = [(i.filename, z.read(i.filename)) for i in z.infolist()]
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members:
            if name == "modelDescription.xml":
                data, n = re.subn(rb'generationDateAndTime="[^"]*"',
                                  b'generationDateAndTime="2026-12-25T04:38:00Z"', data)
                assert n == 1
            z.writestr(zipfile.ZipInfo(name, (2026, 12, 25, 4, 38, 0)), data)


@pytest.fixture
def folder(fmu_dir, tmp_path):
    """The spec's campaign, run serially: (spec path, folder)."""
    path = _setup(tmp_path, fmu_dir)
    out = tmp_path / "out"
    done = run_campaign(load_spec(path), out, workers=0)
    drop_all()
    assert (done.ok, done.failed) == (8, 0)
    return path, out


def test_a_rebuilt_fmu_with_the_same_results_is_rechecked_and_the_folder_grows(folder):
    """An FMU archive changed (not its model): refused as before without the option; with it,
    every stored run is run again (4 per system, fewer than the 32), all equal, the new
    digest recorded with a history entry, and the folder grows from 4 to 8 samples."""
    path, out = folder
    fmu = Path(load_spec(path).system("pcstsm").fmu_dir) / "TargetTrajectory.fmu"
    old = store.read_meta(out)["files"][str(fmu)]
    _rebuilt(fmu)
    bigger = load_spec(path, samples=8)
    assert store.changed_files(store.read_meta(out)["files"], bigger.files) == [str(fmu)]
    with pytest.raises(CampaignFolderError, match="--recheck-files re-runs a sample"):
        run_campaign(bigger, out, workers=0)
    done = run_campaign(bigger, out, workers=0, recheck_files=True)
    drop_all()
    assert (done.skipped, done.ok, done.total) == (8, 8, 16)
    meta = store.read_meta(out)
    assert meta["files"] == bigger.files and meta["grown_from"] == [4]
    (entry,) = meta["rechecks"]
    assert entry["files"] == {str(fmu): {"was": old, "now": bigger.files[str(fmu)]}}
    assert entry["runs"] == {"pcstsm": 4, "smc2": 4} and entry["total_runs"] == 8
    assert done.rechecked == entry
    # the same files now: the next run checks nothing again, and keeps the history
    again = run_campaign(bigger, out, workers=0, recheck_files=True)
    assert again.rechecked is None and (again.skipped, again.ok) == (16, 0)
    assert store.read_meta(out)["rechecks"] == [entry]


def test_a_changed_parameter_value_is_caught_and_the_folder_is_untouched(folder, capsys):
    """The spec's .ssv moves the plant's start 1 cm: its runs' figures differ at the first
    stored sample, the CLI refuses in one line (exit 2) naming it, nothing is written."""
    from quadtrack.orchestration import cli

    path, out = folder
    ssv = path.parent / "start.ssv"
    ssv.write_text(ssv_text("start", {"QuadrotorPlant.x0": X0 + 0.01}))
    before = _state(out)
    code = cli.main(["campaign", str(path), "--out", str(out), "--workers", "0",
                     "--recheck-files"])
    drop_all()
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "recheck with the current files: sample 0 on pcstsm: final_band_m was " in err
    assert "do not hold for the changed file(s) start.ssv: restore them" in err
    assert "(the folder is unchanged)" in err
    assert _state(out) == before


def test_a_signal_during_the_recheck_leaves_the_folder_as_it_was(folder, monkeypatch):
    """Stopped in the recheck's second chunk: Interrupted, and not a byte of the folder
    changed (no digest recorded, no run stored); the same call then rechecks and goes on."""
    path, out = folder
    _rebuilt(Path(load_spec(path).system("smc2").fmu_dir) / "SMC2Controller.fmu")
    spec = load_spec(path, samples=8)
    before = _state(out)
    calls = []
    real = engine.run_chunk

    def stopped(chunk, watch=True):
        calls.append(len(chunk))
        if len(calls) == 2:
            raise Interrupted(signal.SIGINT, 0.1, None)
        return real(chunk, watch)

    monkeypatch.setattr(engine, "run_chunk", stopped)
    with pytest.raises(Interrupted):
        run_campaign(spec, out, workers=0, recheck_files=True)
    drop_all()
    assert _state(out) == before
    monkeypatch.setattr(engine, "run_chunk", real)
    done = run_campaign(spec, out, workers=0, recheck_files=True)
    drop_all()
    assert done.rechecked["total_runs"] == 8 and done.ok == 8


@pytest.mark.slow  # the report the campaign writes: 2.5 s
def test_through_the_cli_the_dry_run_says_what_it_would_recheck_and_the_run_says_it_held(
        folder, capsys):
    """``--dry-run --recheck-files`` names the changed FMU and touches nothing; the campaign
    then prints that its 8 stored runs held, and resumes (nothing left to run)."""
    from quadtrack.orchestration import cli

    path, out = folder
    _rebuilt(Path(load_spec(path).system("pcstsm").fmu_dir) / "QuadrotorPlant.fmu")
    before = _state(out)
    cmd = ["campaign", str(path), "--out", str(out), "--workers", "0", "--recheck-files"]
    assert cli.main([*cmd, "--dry-run"]) == 0
    assert ("  rechecks up to 32 stored runs of each system with the 1 changed file(s) "
            "first: QuadrotorPlant.fmu\n") in capsys.readouterr().out
    assert _state(out) == before
    assert cli.main(cmd) == 0
    drop_all()
    printed = capsys.readouterr().out
    assert ("rechecked 8 stored runs with the changed file(s) QuadrotorPlant.fmu: every value "
            "the same") in printed
    assert "0 runs in" in printed and "8 already stored; total 8" in printed


@pytest.mark.slow  # two searches and three rechecks: 2.2 s
def test_a_falsification_folder_is_rechecked_the_same_way(fmu_dir, tmp_path):
    """A search of 6 evaluations per method: a rebuilt FMU is refused without the option;
    with it, every stored evaluation (6 per method) runs again, all equal, and the search
    resumes from what is stored (no simulation); then a changed .ssv is caught at the first
    evaluation, the folder untouched."""
    from quadtrack.orchestration.campaigns import falsify as fz

    spec_path = _setup(tmp_path, fmu_dir)
    out = tmp_path / "fz"

    def search(recheck_files=False):
        got = fz.falsify(load_spec(spec_path), "keeps_distance", out, budget=6, system="pcstsm",
                         seed=11, workers=0, validate=False, recheck_files=recheck_files)
        drop_all()
        return got

    assert search().simulated == 12
    meta = json.loads((out / fz.META).read_text())
    assert meta["rechecks"] == []
    _rebuilt(Path(load_spec(spec_path).system("pcstsm").fmu_dir) / "STSMAttitudeController.fmu")
    with pytest.raises(CampaignFolderError, match="--recheck-files re-runs a sample"):
        search()
    again = search(recheck_files=True)
    assert again.simulated == 0
    meta = json.loads((out / fz.META).read_text())
    (entry,) = meta["rechecks"]
    assert entry["runs"] == {"de": 6, "random": 6} and list(entry["files"]) == [
        str(Path(load_spec(spec_path).system("pcstsm").fmu_dir) / "STSMAttitudeController.fmu")]
    assert meta["files"] == load_spec(spec_path).files
    (tmp_path / "start.ssv").write_text(ssv_text("start", {"QuadrotorPlant.x0": X0 + 0.01}))
    before = _state(out)
    with pytest.raises(CampaignFolderError, match="evaluation 0 of run de-00: ") as caught:
        search(recheck_files=True)
    drop_all()
    assert "changed file(s) start.ssv" in str(caught.value)
    assert _state(out) == before


@pytest.mark.slow  # two maps of 8 runs and their reports: about 4 s
def test_an_envelope_folder_is_rechecked_through_its_command(fmu_dir, tmp_path, capsys):
    """``quadtrack envelope`` refuses a map folder whose FMU was rebuilt with a hint it can
    follow (its own ``--recheck-files``), and with the option rechecks the 8 stored runs and
    goes on."""
    from quadtrack.orchestration import cli

    path = _setup(tmp_path, fmu_dir)
    path.write_text(path.read_text() + '[parameters."QuadrotorPlant.x0"]\nuniform = [0.2, 0.3]\n'
                    '[[envelope]]\nname = "scale-x0"\nx = "PaperDisturbance.scale"\n'
                    'y = "QuadrotorPlant.x0"\n')
    out = tmp_path / "map"
    cmd = ["envelope", str(path), "--out", str(out), "--points", "2", "--workers", "0"]
    assert cli.main(cmd) == 0
    drop_all()
    assert "scale-x0: 8 runs in" in capsys.readouterr().out
    _rebuilt(Path(load_spec(path).system("pcstsm").fmu_dir) / "QuadrotorPlant.fmu")
    before = _state(out)
    assert cli.main(cmd) == 2
    assert "--recheck-files re-runs a sample" in capsys.readouterr().err
    assert _state(out) == before
    assert cli.main([*cmd, "--recheck-files"]) == 0
    drop_all()
    printed = capsys.readouterr().out
    assert "rechecked 8 stored runs with the changed file(s) QuadrotorPlant.fmu" in printed
    assert "0 runs in" in printed and "8 already stored; total 8" in printed
