"""``quadtrack.plot`` in a notebook (issue 33): a DataFrame as well as Results, ``signals=``
choosing the panels, and a clear error for anything else."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import quadtrack
from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.cosim import Results


def frame() -> pd.DataFrame:
    t = np.linspace(0.0, 2.0, 201)
    return pd.DataFrame({"time": t, "x": 0.5 * t, "y": 0 * t, "rho": 2.0 - np.exp(-t),
                         "phi": 0.1 * np.cos(t), "U2": 0.01 * np.sin(t)})


def curves(figs) -> dict[str, np.ndarray]:
    return {line.get_label(): line.get_ydata() for fig in figs for ax in fig.axes
            for line in ax.get_lines()}


def test_a_dataframe_plots_as_its_results_do(tmp_path):
    df = frame()
    from_frame = curves(quadtrack.plot(df))
    from_results = curves(quadtrack.plot(Results.from_pandas(df)))
    assert set(from_frame) == {"x", "y", "rho", "phi", "U2"}
    for name, y in from_frame.items():
        np.testing.assert_array_equal(y, from_results[name])
    np.testing.assert_array_equal(from_frame["rho"], df["rho"].to_numpy())
    paths = quadtrack.plot(df, tmp_path / "run.png")
    assert paths == [tmp_path / "run.png"] and paths[0].read_bytes()[:4] == b"\x89PNG"


def test_signals_choose_the_panels():
    figs = quadtrack.plot(frame(), signals=["rho", "x"])
    assert len(figs) == 1
    axes = figs[0].axes
    # the position panel (x) and the distance panel (rho), nothing else
    assert sorted(line.get_label() for ax in axes for line in ax.get_lines()) == ["rho", "x"]
    assert len(axes) == 2
    one = quadtrack.plot(frame(), signals="rho")
    assert [line.get_label() for ax in one[0].axes for line in ax.get_lines()] == ["rho"]
    with pytest.raises(KeyError, match=r"no signal 'rhoo' .*did you mean 'rho'"):
        quadtrack.plot(frame(), signals=["rhoo"])


def test_anything_else_is_refused_in_one_line():
    with pytest.raises(UsageError, match="plot takes Results .* not list"):
        quadtrack.plot([1, 2, 3])
    with pytest.raises(UsageError, match="needs a 'time' column"):
        quadtrack.plot(pd.DataFrame({"t": [0.0, 1.0], "rho": [1.0, 2.0]}))
