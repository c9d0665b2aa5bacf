"""Numbers read as numbers and Results that say what they hold (issue 28): a digit
separator (``4_9``, which Python's float() reads as 49) is refused in an input file and on
the command line; ``Results`` refuses names that do not match its columns, and
``Results.read_csv`` a file that is not a results file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack import UsageError
from quadtrack.orchestration.cli import _finite, _positive
from quadtrack.orchestration.cosim.inputs import InputFileError, read_table
from quadtrack.orchestration.cosim.results import Results
from quadtrack.orchestration.cosim.validate import parse_number


@pytest.mark.parametrize(("text", "value"), [
    ("49", 49.0), (" -4.9e1 ", -49.0), ("+.5", 0.5), ("5.", 5.0), ("1E-3", 1e-3),
    ("inf", math.inf), ("-Infinity", -math.inf),
])
def test_a_number_written_as_text(text, value):
    assert parse_number(text) == value


@pytest.mark.parametrize("text", ["4_9", "1_000.5", "0x10", "1e5_0", "", " ", "4 9", "١٢",
                                  "1e", "--1", "nan1", "4,9"])
def test_text_that_float_might_take_is_no_number(text):
    with pytest.raises(ValueError):
        parse_number(text)


def test_an_input_file_with_a_digit_separator_is_refused(tmp_path):
    path = tmp_path / "in.csv"
    path.write_text("time,QuadrotorPlant.m\n0,4.9\n1,4_9\n")
    with pytest.raises(InputFileError, match=r"line 3, column QuadrotorPlant\.m: '4_9' is "
                                             r"not a number$"):
        read_table(path)
    path.write_text("time,u\n0,4.9\n1, 49 \n")  # blanks around a number stay fine
    names, data = read_table(path)
    assert names == ["time", "u"] and data.tolist() == [[0.0, 4.9], [1.0, 49.0]]


def test_the_cli_options_read_numbers_the_same_way():
    import argparse

    assert _positive("1e-3") == 1e-3 and _finite("-2") == -2.0
    for bad in ("4_9", "0x1", "0", "nan"):
        with pytest.raises(argparse.ArgumentTypeError, match="is not a positive number"):
            _positive(bad)
    with pytest.raises(argparse.ArgumentTypeError, match="'1_0' is not a finite number"):
        _finite("1_0")


@pytest.mark.parametrize(("names", "data", "words"), [
    (["time", "a"], np.zeros((3, 3)), r"2 names for data of shape \(3, 3\)"),
    (["time", "a", "b"], np.zeros((3, 2)), r"3 names for data of shape \(3, 2\)"),
    (["time", "a"], np.zeros(4), r"2 names for data of shape \(4,\)"),
    ("time", np.zeros((3, 4)), "names must be a list of column names, not the str 'time'"),
    (["time", "time"], np.zeros((1, 2)), "the column name 'time' appears twice"),
    (["time", ""], np.zeros((1, 2)), "every column needs a name"),
    (["time", 3], np.zeros((1, 2)), "every column needs a name"),
    ([], np.zeros((1, 0)), "no column names"),
])
def test_results_refuse_names_that_do_not_match_the_columns(names, data, words):
    with pytest.raises(UsageError, match=words):
        Results(names, data)


def test_results_without_samples_keep_their_columns():
    res = Results(["time", "a"], [])
    assert res.data.shape == (0, 2) and len(res) == 0


def test_results_read_back_bit_for_bit(tmp_path):
    t = np.arange(7) * 0.1
    res = Results(["time", "rho"], np.column_stack([t, np.sqrt(2.0) * t - 1e-300]))
    back = Results.read_csv(res.write_csv(tmp_path / "r.csv"))
    assert back.names == res.names and np.array_equal(back.data, res.data)
    assert back.meta == {"partial": False}


@pytest.mark.parametrize(("text", "words"), [
    ("hello world\n", r"its first line must name the columns, 'time' first \(found "
                      r"\['hello world'\]\)"),
    ("", r"found nothing"),
    (b"\xff\xfe\x00t", r"found nothing"),
    ("x,y\n1,2\n", r"found \['x', 'y'\]"),
    ("time\n1\n", r"'time' first"),
    ("time,a\n1,4_9\n", r"could not convert string '4_9'"),
    ("time,a\n1,2,3\n", r"3 values a row for 2 columns|could not convert|number of columns"),
])
def test_read_csv_refuses_a_file_that_is_not_a_results_file(tmp_path, text, words):
    path = tmp_path / "x.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(UsageError, match=rf"^{tmp_path}/x\.csv is not a results file: .*"
                                         rf"({words})"):
        Results.read_csv(path)


@pytest.mark.parametrize(("value", "kind"), [("4_9", "Real"), ("1_0", "Integer"),
                                             ("١", "Integer"), ("0x1", "Real")])
def test_a_parameter_set_with_a_digit_separator_is_refused(tmp_path, value, kind):
    from quadtrack.orchestration.cosim.ssp import SystemFileError, read_ssv, ssv_text

    path = tmp_path / "p.ssv"
    text = ssv_text("p", {"QuadrotorPlant.m": 0.65, "QuadrotorPlant.d2_mode": 1})
    assert read_ssv_values(path, text) == {"QuadrotorPlant.m": 0.65,
                                           "QuadrotorPlant.d2_mode": 1}
    shown = "0.65" if kind == "Real" else '"1"'
    path.write_text(text.replace(shown, value if kind == "Real" else f'"{value}"', 1))
    with pytest.raises(SystemFileError, match=rf"has a non-numeric value '{value}'"):
        read_ssv(path)


def read_ssv_values(path, text):
    from quadtrack.orchestration.cosim.ssp import read_ssv

    path.write_text(text)
    return read_ssv(path)
