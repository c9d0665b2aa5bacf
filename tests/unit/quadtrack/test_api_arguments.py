"""The Python API's arguments through the validation layer (issue 28): a wrong type, a str
where a list is meant, a negative worker count are each a UsageError in the CLI's words,
raised before anything loads (no FMU is built or opened here)."""

from __future__ import annotations

import pytest

import quadtrack
from quadtrack import UsageError
from quadtrack.orchestration.cosim.validate import Limits, names


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"stop_time": "0.1"}, "stop_time: '0.1' is not a number (a str)"),
    ({"stop_time": None}, "stop_time: None is not a number"),
    ({"stop_time": 0.0}, "stop_time: 0.0 is not a positive number"),
    ({"stop_time": float("nan")}, "stop_time: nan is not a positive number"),
    ({"step": None}, "step: None is not a number"),
    ({"step": True}, "step: True is not a number"),
    ({"start_time": float("inf")}, "start_time: inf is not a finite number"),
    ({"output_interval": -1e-3}, "output_interval: -0.001 is not a positive number"),
    ({"max_retries": "a"}, "max_retries: 'a' is not a number"),
    ({"max_retries": -1}, "max_retries: -1 is not a whole number >= 0"),
    ({"max_retries": 1.5}, "max_retries: 1.5 is not a whole number >= 0"),
    ({"limits": "steps=1"}, "limits: expected a dict such as {'steps': 1e8}, not str"),
    ({"limits": {"steps": "4_9"}}, "limit steps='4_9': expected a positive number"),
    ({"start_values": [("QuadrotorPlant.m", 1.0)]},
     "start_values: expected a dict such as {'QuadrotorPlant.m': 0.65}, not list"),
    ({"start_values": {1: 2.0}}, "start_values: the key 1 is not a name (str)"),
    ({"parameters": 7}, "parameters: expected a name or a list of names, not int"),
    ({"parameters": [b"heavy"]}, "parameters: expected names (str), found b'heavy'"),
    ({"output_variables": {"rho": 1}}, "output_variables: expected a name or a list of names"),
    ({"qualified_names": "no"}, "qualified_names: expected True or False, not 'no'"),
])
def test_simulate_refuses_a_bad_argument_in_one_line(kwargs, words):
    with pytest.raises(UsageError) as info:
        quadtrack.simulate("pcstsm", **{"stop_time": 0.1, **kwargs})
    assert str(info.value).startswith(words), str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("system", [123, None, 1.5, ["pcstsm"]])
def test_simulate_and_load_refuse_a_system_that_is_no_name(system):
    for call in (lambda: quadtrack.simulate(system, stop_time=0.1), lambda: quadtrack.load(system)):
        with pytest.raises(UsageError, match=r"^system: expected a shipped system's name"):
            call()


def test_a_str_is_one_name_never_its_letters():
    assert names("heavy", "parameters") == ("heavy",)
    assert names(("heavy", "light"), "parameters") == ("heavy", "light")
    assert names([], "parameters") == ()
    # the letters 'h', 'e', ... were looked up one by one before
    with pytest.raises(UsageError, match=r"^'nope' is neither a shipped parameter set"):
        quadtrack.load("pcstsm", parameters="nope")


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"workers": -1}, "workers -1: expected 0 (serial) or more"),
    ({"workers": "2"}, "workers '2': expected a whole number, 0 (serial) or more"),
    ({"workers": 1.0}, "workers 1.0: expected a whole number"),
    ({"samples": 0}, "samples: 0 is not a whole number >= 1"),
    ({"samples": "2"}, "samples: '2' is not a number"),
    ({"stop_time": -1.0}, "stop_time: -1.0 is not a positive number"),
    ({"save_traces": "yes"}, "save_traces: expected True or False"),
])
def test_campaign_refuses_a_bad_argument_before_it_starts(kwargs, words, tmp_path):
    # workers=-1 hung before (a LocalCluster of -1 workers); the CLI's rule is Limits.workers
    with pytest.raises(UsageError) as info:
        quadtrack.campaign("robustness", tmp_path / "c", **kwargs)
    assert str(info.value).startswith(words), str(info.value)
    assert not (tmp_path / "c").exists()


def test_campaign_refuses_a_spec_that_is_no_name(tmp_path):
    with pytest.raises(UsageError, match=r"^spec: expected a shipped spec's name"):
        quadtrack.campaign(42, tmp_path)


def test_the_cli_and_the_api_share_the_workers_rule():
    said = []
    assert Limits().workers(0, "--workers", said.append) == 0
    assert Limits({"workers": 2}).workers(5, "workers", said.append) == 2
    assert said == ["workers 5: capped at 2 worker processes (the limit `workers`, one per "
                    "core; --limit workers=N raises it)"]
    with pytest.raises(UsageError, match=r"^--workers -1: expected 0 \(serial\) or more$"):
        Limits().workers(-1, "--workers", said.append)
