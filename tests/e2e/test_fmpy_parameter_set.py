"""``export-ssp`` tells the truth about fmpy (issue 33): fmpy's ``simulate_ssp`` (0.3.32) reads no
parameter binding of a package, so the command's last line says so and prints the call that
applies them; with ``quadtrack.fmpy_parameter_set`` fmpy runs the exported scenario (the heavy
plant under the paper's disturbances), without it another one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadtrack

FMPY = """
import json, sys
import numpy as np
from fmpy.ssp.simulation import simulate_ssp
import quadtrack
path, out = sys.argv[1], {}
for label, ps in (("with", quadtrack.fmpy_parameter_set(path)), ("without", None)):
    r = simulate_ssp(path, stop_time=3.0, step_size=1e-3, parameter_set=ps)
    d = np.sqrt(sum((r[f"QuadrotorPlant.{q}"] - r[f"TargetTrajectory.target_{q}"]) ** 2
                    for q in "xyz"))
    out[label] = {"t": r["time"].tolist(), "d": d.tolist()}
print(json.dumps(out))
"""


@pytest.mark.slow  # two fmpy runs of 3 s and one of ours, in fresh interpreters
def test_export_says_how_fmpy_applies_the_parameters(home, tmp_path):
    env = {**os.environ, "QUADTRACK_HOME": str(home)}
    exe = Path(sys.executable).parent / "quadtrack"
    pkg = tmp_path / "heavy.ssp"
    proc = subprocess.run([str(exe), "export-ssp", "pcstsm", str(pkg), "--parameters", "heavy",
                           "disturbed"], capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.splitlines()[-1]
    assert last == (f"note: fmpy's simulate_ssp ignores these parameter values (it reads no "
                    f"binding of the file); apply them with simulate_ssp('{pkg}', "
                    f"parameter_set=quadtrack.fmpy_parameter_set('{pkg}'))")
    values = {p.name: p.value for p in quadtrack.fmpy_parameter_set(pkg).parameters}
    assert float(values["QuadrotorPlant.m"]) == 0.65  # fmpy keeps the text of the value
    assert float(values["PaperDisturbance.scale"]) == 1.0

    proc = subprocess.run([sys.executable, "-c", FMPY, str(pkg)], capture_output=True,
                          text=True, timeout=600, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    runs = json.loads(proc.stdout.strip().splitlines()[-1])
    ours = quadtrack.simulate(pkg, stop_time=3.0, mode="jacobi")  # the package, our master
    d_ours = np.sqrt(sum((ours[q] - ours[f"target_{q}"]) ** 2 for q in "xyz"))
    gap = {}
    for label, run in runs.items():
        t, d = np.array(run["t"]), np.array(run["d"])
        gap[label] = np.abs(d - np.interp(t, ours.time, d_ours))
    # fmpy's Jacobi loop starts every input at 0 and records after each step, so its run is
    # not ours bit for bit; with the parameter set it follows ours within 2 cm all along and
    # ends within 1 mm; without it is another run (the nominal, undisturbed plant)
    assert gap["with"].max() < 0.02 and gap["with"][-1] < 1e-3
    assert gap["without"].max() > 3 * gap["with"].max()
    assert gap["without"][-1] > 1e-3
