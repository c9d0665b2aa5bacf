"""quadtrack envelope and quadtrack verify refuse bad input with exit 2 before any run."""

import pytest

from quadtrack.orchestration import cli
from quadtrack.orchestration.commands import envelope as envelope_cmd
from quadtrack.orchestration.commands import verify as verify_cmd


def test_the_commands_are_wired():
    assert envelope_cmd.cmd_envelope.__doc__ and verify_cmd.cmd_verify.__doc__


@pytest.mark.parametrize("args,words", [
    (["envelope", "claim"], "no [[envelope]] map"),
    (["envelope", "aerial", "--map", "nowhere"], "no map 'nowhere'"),
    (["envelope", "aerial", "--out", "{tmp}/x"], "--out takes one map"),
    (["envelope", "aerial", "--map", "mass-radius", "--points", "1"], "at least 2 levels"),
    (["verify", "--samples", "0", "--out", "{tmp}/v"], "'0' is not a whole number"),
    (["verify", "--points", "1", "--out", "{tmp}/v"], "--points 1"),
])
def test_bad_input_stops_before_the_runs(args, words, tmp_path, capsys):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert cli.main(args) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "v").exists()


def test_verify_rechecks_its_folders_when_asked(tmp_path, monkeypatch):
    """``quadtrack verify --recheck-files`` reaches the campaigns it runs (a folder of its
    --out made with other files is rechecked there, not refused: tests/e2e/test_recheck.py)."""
    from quadtrack.orchestration.campaigns import verify

    asked, seen = [], []

    class Stop(Exception):
        pass

    def campaign(spec, folder, **options):
        seen.append(options["recheck_files"])
        raise Stop

    monkeypatch.setattr(verify_cmd, "ensure_fmus", lambda: None)
    monkeypatch.setattr(verify, "verify", lambda out, **options: asked.append(options) or [])
    assert cli.main(["verify", "--out", str(tmp_path / "v"), "--recheck-files"]) == 0
    assert cli.main(["verify", "--out", str(tmp_path / "v")]) == 0
    assert [a["recheck_files"] for a in asked] == [True, False]
    monkeypatch.undo()
    monkeypatch.setattr(verify, "run_campaign", campaign)
    monkeypatch.setattr(verify, "_ground_convergence", lambda: None)
    with pytest.raises(Stop):
        verify.verify(tmp_path / "v", recheck_files=True)
    assert seen == [True]
