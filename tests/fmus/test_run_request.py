"""One run request (orchestration/cosim/request.py) for the CLI and the API: both build it from
the same words and get the same run, bit for bit, with the same columns, units, qualified
names and warnings."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import quadtrack
from quadtrack.orchestration.catalog import system_file
from quadtrack.orchestration.cosim import Results, RunRequest, System


def test_the_cli_and_the_api_give_the_same_run(home, fmu_dir, tmp_path, monkeypatch):
    out = tmp_path / "cli.csv"
    cmd = [sys.executable, "-m", "quadtrack.orchestration.cli", "simulate", "pcstsm",
           "--stop-time", "0.05", "--output-variables", "rho", "QuadrotorPlant.z",
           "--qualified-names", "--output-file", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path,
                          env={**os.environ, "QUADTRACK_HOME": str(home)})
    assert proc.returncode == 0, proc.stderr
    monkeypatch.setattr("quadtrack.orchestration.catalog.systems.BUILD_DIR", fmu_dir)
    api = quadtrack.simulate(system_file("pcstsm", "ground"), stop_time=0.05,
                             output_variables=["rho", "QuadrotorPlant.z"],
                             qualified_names=True)
    cli = Results.read_csv(out)
    assert list(cli.names) == list(api.names) == ["time", "APFPCPositionController.rho",
                                                  "QuadrotorPlant.z"]
    np.testing.assert_array_equal(cli.data, api.data)
    assert api.meta["units"]["QuadrotorPlant.z"] == "m"


def test_a_request_names_its_columns_and_refuses_unknown_ones(fmu_dir):
    system = System.load(system_file("pcstsm", "ground"), fmu_dir=fmu_dir)
    req = RunRequest.of(system, 0.01, output_variables=["rho"])
    assert req.outputs == ["rho"] and req.unbound_warning() is None
    res = req.run()
    assert list(res.names) == ["time", "rho"] and res.meta["units"]["rho"] == "m"
    assert req.named(res) is res  # contract names unless asked
    with pytest.raises(quadtrack.UsageError, match="rhoo"):
        RunRequest.of(system, 0.01, output_variables=["rhoo"])


def test_an_input_table_drives_an_unconnected_input_as_an_input_file_does(fmu_dir, tmp_path):
    table = pd.DataFrame({"time": [0.0, 0.01], "U1": [6.0, 6.0]})
    table.to_csv(tmp_path / "u.csv", index=False)
    system = System.single_fmu(fmu_dir / "QuadrotorPlant.fmu")
    by_table = RunRequest.of(system, 0.01, input_table=(list(table.columns),
                                                       table.to_numpy(dtype=float)))
    by_file = RunRequest.of(system, 0.01, input_file=tmp_path / "u.csv")
    assert by_table.inputs.targets == by_file.inputs.targets == [("QuadrotorPlant", "U1")]
    np.testing.assert_array_equal(by_table.run().data, by_file.run().data)
    assert by_table.unbound_warning() is None  # one FMU alone: its start values, as in fmpy
