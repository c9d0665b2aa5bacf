"""examples/notebook.ipynb runs as a user would run it (issue 33): every code cell in order, in
one namespace, in a fresh interpreter from another folder on the session's FMUs
(QUADTRACK_HOME). nbclient (a Jupyter kernel) is not a dependency of the project, so the
cells' code is executed directly, as a kernel would, with matplotlib's Agg backend; the
numbers the notebook shows are then checked against the metrics of the same runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tree import ROOT

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.cosim import Results

NOTEBOOK = ROOT / "examples" / "notebook.ipynb"

# runs the cells, then hands the notebook's objects back as files for the checks
RUNNER = """
import json, sys
import matplotlib
matplotlib.use("Agg")
import nbformat
nb = nbformat.read(sys.argv[1], as_version=4)
ns = {}
for i, cell in enumerate(nb.cells):
    if cell.cell_type == "code":
        exec(compile(cell.source, f"cell {i}", "exec"), ns)
for name in ("res", "heavy", "light_start", "smc2"):
    ns[name].write_csv(f"{name}.csv")
lines = [line.get_label() for ax in ns["figs"][0].axes for line in ax.get_lines()]
json.dump({"table": ns["table"].reset_index().values.tolist(), "lines": lines,
           "repr": repr(ns["res"]), "html": ns["res"]._repr_html_()}, open("out.json", "w"))
"""


@pytest.mark.slow  # four 5 s runs in a fresh interpreter: about 10 s
def test_the_notebook_runs_and_shows_the_physics(home, tmp_path):
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # shipped clean
    env = {**os.environ, "QUADTRACK_HOME": str(home), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", RUNNER, str(NOTEBOOK)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # the KeyError cell printed its sentence, not a traceback
    assert proc.stdout.startswith("no signal 'rhoo' in these results (did you mean 'rho'?)")
    got = json.loads((tmp_path / "out.json").read_text())
    runs = {n: Results.read_csv(tmp_path / f"{n}.csv") for n in
            ("res", "heavy", "light_start", "smc2")}
    # the meta came through the CSV round trip: what made each run
    assert runs["heavy"].meta["parameters"] == ["heavy"]
    assert runs["light_start"].meta["start_values"] == {"QuadrotorPlant.m": 0.4}
    assert all(r.meta["stop_time"] == 5.0 and r.meta["output_interval"] == 0.01
               for r in runs.values())
    assert runs["smc2"].meta["source"] == "smc2" and runs["light_start"]["z"][-1] != \
        runs["res"]["z"][-1]  # the start value changed the run
    # the notebook's settle times are the metric's interpolated crossing, rounded up to the
    # next 10 ms sample; PC&STSM settles before 2-SMC, as in the paper
    shown = {row[0]: row[1] for row in got["table"]}
    for label, name in (("PC&STSM", "res"), ("PC&STSM, heavy", "heavy"), ("2-SMC", "smc2")):
        settle = metrics.distance_convergence_time(runs[name])
        assert settle <= shown[label] <= settle + 0.015, (label, settle, shown[label])
    assert 1.0 < shown["PC&STSM"] < 2.0 < 3.0 < shown["2-SMC"] < 3.5
    final = {row[0]: row[2] for row in got["table"]}
    np.testing.assert_allclose(final["2-SMC"], metrics.distance(runs["smc2"])[-1], rtol=1e-12)
    assert abs(final["PC&STSM"] - 2.0) < 0.02
    # plot(df, signals=[...]) drew exactly those signals
    assert sorted(got["lines"]) == ["rho", "x", "y", "z"]
    assert got["repr"].splitlines()[1] == "  system: pcstsm"
    assert "<table>" in got["html"] and Path(tmp_path / "res.meta.json").is_file()
