"""docs/swap.md runs as written (issue 33): in an empty folder, with the session's FMUs
(QUADTRACK_HOME) and the venv's commands on PATH, the FMU file it shows is written, its shell
blocks run in order (each as one ``bash -e`` script; the one marked "exits with status 2"
must), then its Python blocks as one script. Nothing of quadtrack builds the foreign FMU
(pythonfmu's own command does) and no PYTHONPATH is set. The swapped run is then checked:
its torques are the vendor's PD law of the recorded angles, rates and references."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from tree import ROOT

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.cosim import Results

PAGE = ROOT / "docs" / "swap.md"
MAPPED = {"roll": "phi", "pitch": "theta", "yaw": "psi", "p_rate": "phi_dot",
          "q_rate": "theta_dot", "r_rate": "psi_dot", "roll_ref": "phi_d",
          "pitch_ref": "theta_d", "yaw_ref": "psi_d", "tau_roll": "U2", "tau_pitch": "U3",
          "tau_yaw": "U4"}


def pd_law(res: Results) -> np.ndarray:
    """The vendor FMU's torques (N·m) of the recorded inputs, its default gains."""
    j, kp, kd = (0.004, 0.004, 0.008), 400.0, 40.0
    out = []
    for axis, (angle, rate, ref) in enumerate((("phi", "phi_dot", "phi_d"),
                                               ("theta", "theta_dot", "theta_d"),
                                               ("psi", "psi_dot", "psi_d"))):
        e = res[ref] - res[angle]
        if axis == 2:
            e = np.arctan2(np.sin(e), np.cos(e))
        out.append(j[axis] * (kp * e - kd * res[rate]))
    return np.column_stack(out)


@pytest.mark.slow  # four 4 s runs and an FMU build, each command a fresh interpreter
def test_the_swap_tutorial_runs_as_written(home, tmp_path):
    text = PAGE.read_text()
    files = re.findall(r'```python title="(.+?)"\n(.*?)```', text, re.S)
    assert [name for name, _ in files] == ["VendorAttitude.py"]
    assert "import quadtrack" not in files[0][1]  # the foreign FMU knows nothing of us
    for name, body in files:
        (tmp_path / name).write_text(body)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(QUADTRACK_HOME=str(home), MPLBACKEND="Agg",
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    outputs = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        proc = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, capture_output=True,
                              text=True, timeout=600, env=env)
        expected = 2 if "exits with status 2" in block else 0
        assert proc.returncode == expected, (block, proc.stdout, proc.stderr)
        outputs.append(proc.stdout + proc.stderr)
    # the page shows the check's output as it comes, but for the rows it leaves out
    shown = re.search(r"```\n(signal .*?)```", text, re.S).group(1)
    for line in shown.splitlines():
        if "..." not in line:
            assert line in outputs[1].splitlines(), line
        else:
            assert any(x.startswith(line.split("...")[0]) for x in outputs[1].splitlines())

    # the swapped system: the component runs the vendor's FMU, its connections renamed
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    root = ET.parse(tmp_path / "mine.ssd").getroot()
    comp = next(c for c in root.iter(f"{{{ns['ssd']}}}Component")
                if c.get("name") == "STSMAttitudeController")
    assert comp.get("source") == str((tmp_path / "VendorAttitude.fmu").resolve())
    ends = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
             c.get("endConnector")) for c in root.iter(f"{{{ns['ssd']}}}Connection")}
    assert ("QuadrotorPlant", "phi", "STSMAttitudeController", "roll") in ends
    assert ("STSMAttitudeController", "tau_roll", "QuadrotorPlant", "U2") in ends
    ours_side = [ca if a == "STSMAttitudeController" else cb for a, ca, b, cb in ends
                 if "STSMAttitudeController" in (a, b)]
    assert sorted(ours_side) == sorted(MAPPED)  # all twelve, every one in the FMU's names

    mine, ours = (Results.read_csv(tmp_path / f"{n}.csv") for n in ("mine", "ours"))
    assert mine.time[-1] == 4.0 and len(mine) == 401
    # the torques are the vendor's law of the same instant's inputs: the FMU really ran,
    # with direct feedthrough, and every mapped connection carried its signal
    torques = np.column_stack([mine[n] for n in ("tau_roll", "tau_pitch", "tau_yaw")])
    np.testing.assert_allclose(torques, pd_law(mine), rtol=1e-12, atol=1e-15)
    assert not np.array_equal(ours["U2"], mine["tau_roll"])
    t_mine, t_ours = (metrics.distance_convergence_time(r) for r in (mine, ours))
    assert 1.0 < t_mine < 2.0 and 1.0 < t_ours < 2.0

    # the Python block: the same swap through quadtrack.swap(mapping=...), the same run
    code = "\n".join(re.findall(r"```python\n(.*?)```", text, re.S))
    code += "\nres.write_csv('api.csv', meta=False)\n"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr
    api = Results.read_csv(tmp_path / "api.csv")
    assert api.names == mine.names and np.array_equal(api.data, mine.data)  # bit for bit
    lines = dict(line.split(": rho settles in 2 cm at ") for line in proc.stdout.splitlines()
                 if "settles" in line)
    for label, t in (("STSM", t_ours), ("vendor PD", t_mine)):
        # the page's settle time is the first 10 ms sample inside: the metric, rounded up
        shown_t = float(lines[label].removesuffix(" s"))
        assert t - 0.006 <= shown_t <= t + 0.016, (label, t, shown_t)
    peak = float(proc.stdout.split("largest roll torque ")[1].split(" ")[0])
    assert math.isclose(peak, float(np.abs(mine["tau_roll"]).max()), abs_tol=5e-5)
    # the figures the page quotes are the ones its code prints
    assert f"({lines['STSM']} and\n{lines['vendor PD']} on the 10 ms grid)" in text
