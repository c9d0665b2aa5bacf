"""Results as a notebook shows them (issue 33): a text and an HTML repr with what made the run
and each signal's first, last, min and max; a KeyError that names the nearest columns; the
meta kept through write_csv/read_csv beside a plain CSV; DataFrames back to Results."""

from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.cosim import Results
from quadtrack.orchestration.cosim.results import UnknownSignal, did_you_mean, meta_path

META = {"system": "pcstsm", "source": "pcstsm", "parameters": ["heavy"],
        "start_values": {"QuadrotorPlant.z0": 1.2}, "start_time": 0.0, "stop_time": 0.3,
        "step": 1e-3, "output_interval": 0.1, "mode": "gauss-seidel", "stepper": "kernel",
        "units": {"rho": "m", "x": "m", "U2": "N.m"}, "versions": {"quadtrack": "0.1.0"}}


def results(meta=META) -> Results:
    t = np.array([0.0, 0.1, 0.2, 0.3])
    return Results(["time", "x", "rho", "U2"],
                   np.column_stack([t, 0.5 * t, 2.0 - 0.1 / (1 + t), np.sin(t)]), meta=meta)


def test_an_unknown_name_is_a_key_error_naming_the_nearest():
    res = results()
    with pytest.raises(KeyError) as err:
        res["rhoo"]
    assert isinstance(err.value, UnknownSignal) and isinstance(err.value, UsageError)
    assert str(err.value) == ("no signal 'rhoo' in these results (did you mean 'rho'?); "
                              "4 columns: time, x, rho, U2")
    # a name far from all of them: no guess, only the columns
    with pytest.raises(KeyError, match=r"^no signal 'speed' in these results; 4 columns"):
        res["speed"]
    assert did_you_mean("u2", res.names) == " (did you mean 'U2'?)"  # case is not a typo
    np.testing.assert_array_equal(res["rho"], res.data[:, 2])


def test_repr_says_what_made_the_run_and_the_headline_first():
    text = repr(results())
    lines = text.splitlines()
    assert lines[0] == "<Results: 3 signals over time>"
    assert "  system: pcstsm" in lines and "  parameter sets: heavy" in lines
    assert "  start values: QuadrotorPlant.z0 = 1.2" in lines
    assert "  grid: 0 … 0.3 s, 4 rows every 0.1 s, step 0.001 s" in lines
    assert "  engine: gauss-seidel, kernel" in lines
    body = [x.split() for x in lines if x.startswith("  rho") or x.startswith("  x ")
            or x.startswith("  U2")]
    # rho first (the headline), then x, then the torque; first, last, min, max and the unit
    assert [b[0] for b in body] == ["rho", "x", "U2"]
    rho = [float(v) for v in body[0][1:5]]
    assert rho == pytest.approx([1.9, 2.0 - 0.1 / 1.3, 1.9, 2.0 - 0.1 / 1.3], rel=1e-4)
    assert body[0][5] == "m" and body[2][5] == "N.m"


def test_html_repr_escapes_the_users_names():
    res = results({**META, "source": "my<system>.ssd"})
    page = res._repr_html_()
    assert page.startswith("<div><strong>Results</strong>: 3 signals over time")
    assert "my&lt;system&gt;.ssd" in page and "my<system>" not in page
    assert page.count("<tr>") == 5 + 1 + 3  # five lines, the signal header, three signals


def test_meta_goes_beside_a_plain_csv_and_comes_back(tmp_path):
    res = results()
    path = res.write_csv(tmp_path / "r.csv")
    with path.open() as f:
        assert next(csv.reader(f)) == ["time", "x", "rho", "U2"]  # the CSV itself is plain
    assert pd.read_csv(path).shape == (4, 4)
    side = meta_path(path)
    assert side == tmp_path / "r.meta.json"
    assert json.loads(side.read_text())["parameters"] == ["heavy"]
    back = Results.read_csv(path)
    assert np.array_equal(back.data, res.data)
    assert back.meta == {**META, "partial": False}
    # results that do not say what made them (a CLI run, a partial file) write no meta file
    Results(res.names, res.data).write_csv(tmp_path / "bare.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare.csv", "r.csv", "r.meta.json"]
    # the CSV written again without its meta (quadtrack simulate, say): the old meta is
    # another run's, and is not taken
    import os

    Results(res.names, res.data).write_csv(path)
    os.utime(side, ns=(path.stat().st_mtime_ns - 10**9,) * 2)
    assert Results.read_csv(path).meta == {"partial": False}
    os.utime(side, None)
    side.write_text("{not json")
    with pytest.raises(UsageError, match=r"r.meta.json: not the meta of a result file"):
        Results.read_csv(path)


def test_a_dataframe_comes_back_as_results_with_its_attrs():
    res = results()
    frame = res.to_pandas()
    back = Results.from_pandas(frame)
    assert back.names == res.names and np.array_equal(back.data, res.data)
    assert back.meta["parameters"] == ["heavy"]
    # time need not be first in a frame the user built
    moved = Results.from_pandas(frame[["rho", "time"]])
    assert moved.names == ("time", "rho") and np.array_equal(moved["rho"], res["rho"])
    with pytest.raises(UsageError, match=r"needs a 'time' column \(s\) \(did you mean "
                                         r"'Time'\?\); it has Time, rho"):
        Results.from_pandas(pd.DataFrame({"Time": [0.0], "rho": [1.0]}))
    with pytest.raises(UsageError, match="holds numbers only"):
        Results.from_pandas(pd.DataFrame({"time": [0.0], "who": ["a"]}))


def test_select_keeps_time_and_the_meta():
    res = results()
    sub = res.select(["U2", "rho", "time", "rho"])
    assert sub.names == ("time", "U2", "rho") and sub.meta == res.meta
    np.testing.assert_array_equal(sub["U2"], res["U2"])
    with pytest.raises(KeyError, match="did you mean 'rho'"):
        res.select(["roh"])
