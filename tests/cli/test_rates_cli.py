"""``quadtrack simulate --rate Component=Hz`` (issue 32): a component at its own rate from the
command line, the same run as the API's ``rates=``, and every bad rate refused with one line
and exit 2 before anything runs."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from tree import ROOT

from quadtrack.orchestration.cosim import Results, System, simulate


def quadtrack(*args) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "simulate",
                           *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode >= 0 and "Traceback" not in proc.stderr, proc.stderr
    return proc


def test_rate_flags_run_as_the_apis_rates(systems, tmp_path):
    out = tmp_path / "r.csv"
    proc = quadtrack(systems / "pcstsm.ssd", "--stop-time", 0.2, "--rate",
                     "STSMAttitudeController=100", "--rate", "APFPCPositionController=50",
                     "--output-file", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0].endswith(
        "; at their own rates: APFPCPositionController 50 Hz, STSMAttitudeController 100 Hz")
    got = Results.read_csv(out)
    want = simulate(System.load(systems / "pcstsm.ssd"), 0.2, 1e-3,
                    rates={"STSMAttitudeController": 100.0, "APFPCPositionController": 50.0})
    assert got.names == want.names
    # the CSV holds each value to its last bit (repr): the same run
    assert np.array_equal(got.data, want.data)
    u2 = got["U2"]
    assert np.all(u2[1:10] == u2[0]) and u2[10] != u2[0]


@pytest.mark.parametrize(("rate", "says"), [
    ("STSMAttitudeController=300", "error: --rate: STSMAttitudeController's step at 300 Hz "
                                   "(0.00333333 s) is not a whole multiple of the base step "
                                   "0.001 s (3.33333 steps); choose e.g. 333.333 or 250 Hz"),
    ("STSMAttitudeController=0", "error: --rate: the rate of STSMAttitudeController must be a "
                                 "positive number of Hz, got 0.0"),
    ("STSMAttitudeController=-100", "must be a positive number of Hz, got -100.0"),
    ("STSMAttitudeController=5000", "would step faster than the base step of 0.001 s "
                                    "(1000 Hz); give it at most 1000 Hz"),
    ("Attitude=100", "error: --rate: no component 'Attitude'; the components: "
                     "TargetTrajectory, PaperDisturbance, QuadrotorPlant, "
                     "APFPCPositionController, STSMAttitudeController"),
    ("STSMAttitudeController", "error: --rate 'STSMAttitudeController': expected "
                               "Component=Hz, e.g. STSMAttitudeController=100"),
    ("STSMAttitudeController=fast", "the rate 'fast' is not a number of Hz"),
])
def test_bad_rates_exit_2_with_one_line(systems, tmp_path, rate, says):
    out = tmp_path / "r.csv"
    proc = quadtrack(systems / "pcstsm.ssd", "--stop-time", 0.2, "--rate", rate,
                     "--output-file", out, "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert says in proc.stderr
    assert not out.exists()


def test_export_ssp_carries_rates_into_the_package(systems, tmp_path):
    """``export-ssp --rate``: the package's components carry their rates; ``simulate`` of
    the package runs them (the summary names them)."""
    pkg = tmp_path / "rates.ssp"
    proc = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "export-ssp",
                           str(systems / "pcstsm.ssd"), str(pkg), "--rate",
                           "STSMAttitudeController=250"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert System.load(pkg).rates() == {"STSMAttitudeController": 250.0}
    run = quadtrack(pkg, "--stop-time", 0.1, "--output-file", tmp_path / "r.csv", "--quiet")
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].endswith("; at their own rates: "
                                               "STSMAttitudeController 250 Hz")
    bad = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "export-ssp",
                          str(systems / "pcstsm.ssd"), str(tmp_path / "bad.ssp"), "--rate",
                          "Attitude=250"], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and bad.stderr.startswith("error: --rate: no component "
                                                         "'Attitude'")
    assert not (tmp_path / "bad.ssp").exists()
