"""Multi-rate schedules (issue 32), the pure part: a rate as a whole multiple of the base
step, which components take part in a base step, the ``--rate`` words, and the rate
annotation of a component in a system file, written and read back."""

from __future__ import annotations

import math

import pytest

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.cosim.errors import GridError
from quadtrack.orchestration.cosim.schedule import is_active, parse_rates, rate_multiples
from quadtrack.orchestration.cosim.ssp import (
    RATE_ANNOTATION,
    SystemFileError,
    read_ssd,
    relocated_ssd_text,
    ssd_text,
)

NAMES = ("QuadrotorPlant", "APFPCPositionController", "STSMAttitudeController")
H = 1e-3


@pytest.mark.parametrize(("hz", "m"), [(1000, 1), (500, 2), (250, 4), (100, 10), (50, 20),
                                       (20, 50), (1, 1000), (0.5, 2000), (1 / 3, 3000)])
def test_a_rate_is_its_step_in_base_steps(hz, m):
    # 1/Hz is rarely a float multiple of 1e-3 exactly (1/100 / 1e-3 = 10.000000000000002)
    assert rate_multiples({"STSMAttitudeController": hz}, H, NAMES) == {
        "STSMAttitudeController": m}


def test_every_rate_of_a_system_at_once_and_the_base_step_of_others():
    got = rate_multiples({"APFPCPositionController": 100, "STSMAttitudeController": "500"},
                         2e-3, NAMES)
    assert got == {"APFPCPositionController": 5, "STSMAttitudeController": 1}
    assert rate_multiples({}, H, NAMES) == {} and rate_multiples(None, H, NAMES) == {}


@pytest.mark.parametrize(("hz", "says"), [
    (300, r"STSMAttitudeController's step at 300 Hz \(0.00333333 s\) is not a whole multiple "
          r"of the base step 0.001 s \(3.33333 steps\); choose e.g. 333.333 or 250 Hz"),
    (0, "the rate of STSMAttitudeController must be a positive number of Hz, got 0"),
    (-100, "must be a positive number of Hz, got -100"),
    (math.nan, "must be a positive number of Hz, got nan"),
    (math.inf, "must be a positive number of Hz, got inf"),
    (True, "must be a positive number of Hz, got True"),
    ("fast", "must be a positive number of Hz, got 'fast'"),
    (None, "must be a positive number of Hz, got None"),
    (2000, "at 2000 Hz would step faster than the base step of 0.001 s \\(1000 Hz\\); give it "
           "at most 1000 Hz"),
    (1500, "faster than the base step"),
    (1000.5, "faster than the base step"),
    (999, "is not a whole multiple"),  # 1.001 base steps
])
def test_bad_rates_are_refused_with_what_would_do(hz, says):
    with pytest.raises(GridError, match=says) as err:
        rate_multiples({"STSMAttitudeController": hz}, H, NAMES, where="--rate")
    assert isinstance(err.value, UsageError)
    assert str(err.value).startswith("--rate: ") and "\n" not in str(err.value)


def test_a_rate_of_an_unknown_component_lists_the_components():
    with pytest.raises(GridError, match="rates: no component 'Attitude'; the components: "
                                        "QuadrotorPlant, APFPCPositionController, "
                                        "STSMAttitudeController"):
        rate_multiples({"Attitude": 100}, H, NAMES)


def test_a_component_takes_part_at_the_base_steps_its_multiple_divides():
    assert [k for k in range(25) if is_active(k, 10)] == [0, 10, 20]
    assert all(is_active(k, 1) for k in range(25))
    # counted from the start of the run: a resumed run keeps the phase
    assert [k for k in range(1000, 1031) if is_active(k, 15)] == [1005, 1020]


def test_rate_words():
    assert parse_rates(["STSMAttitudeController=100", " APFPCPositionController = 2.5e1 "]) \
        == {"STSMAttitudeController": 100.0, "APFPCPositionController": 25.0}
    assert parse_rates([]) == {} and parse_rates(None) == {}
    assert parse_rates(["A=1", "A=2"]) == {"A": 2.0}  # the last word wins, as --start-values
    for word, says in (("STSM", "expected Component=Hz"), ("=100", "expected Component=Hz"),
                       ("STSM=", "expected Component=Hz"),
                       ("STSM=fast", "the rate 'fast' is not a number of Hz")):
        with pytest.raises(UsageError, match=says):
            parse_rates([word])


# -- the rate annotation of a system file -------------------------------------------------------
def _ssd(tmp_path, rates, name="sys.ssd"):
    comps = [(n, f"{n}.fmu", {"u": ("input", "Real")}, {}) for n in NAMES]
    path = tmp_path / name
    path.write_text(ssd_text("sys", comps, [], rates=rates))
    return path


def test_rates_written_into_a_system_file_are_read_back(tmp_path):
    path = _ssd(tmp_path, {"STSMAttitudeController": 100.0, "APFPCPositionController": 1 / 3})
    text = path.read_text()
    assert text.count(f'type="{RATE_ANNOTATION}"') == 2
    desc = read_ssd(path)
    assert {c.name: c.rate for c in desc.components} == {
        "QuadrotorPlant": None, "APFPCPositionController": 1 / 3,
        "STSMAttitudeController": 100.0}  # repr: the float itself, no rounding


def test_relocating_a_system_file_sets_and_removes_rates(tmp_path):
    path = _ssd(tmp_path, {"STSMAttitudeController": 100.0})
    again = tmp_path / "again.ssd"
    again.write_text(relocated_ssd_text(path, rates={"STSMAttitudeController": None,
                                                     "QuadrotorPlant": 500.0}))
    assert {c.name: c.rate for c in read_ssd(again).components} == {
        "QuadrotorPlant": 500.0, "APFPCPositionController": None,
        "STSMAttitudeController": None}
    assert "Annotations" in again.read_text()  # the plant's; the controller's is gone
    with pytest.raises(SystemFileError, match="no component 'Nope'"):
        relocated_ssd_text(path, rates={"Nope": 10.0})


@pytest.mark.parametrize(("rate", "says"), [
    ('<qt:Rate hz="-5"/>', "rate '-5' Hz: expected a positive number"),
    ('<qt:Rate hz="fast"/>', "rate 'fast' Hz: expected a positive number"),
    ('<qt:Rate hz="inf"/>', "rate 'inf' Hz: expected a positive number"),
    ("<qt:Rate/>", "needs one <qt:Rate hz=...>"),
    ("", "needs one <qt:Rate hz=...>"),
    ('<qt:Rate hz="100"/></ssc:Annotation><ssc:Annotation type="org.quadtrack.rate">'
     '<qt:Rate hz="50"/>', "a component one such annotation"),
])
def test_a_bad_rate_annotation_names_the_file_and_component(tmp_path, rate, says):
    path = _ssd(tmp_path, {"STSMAttitudeController": 100.0})
    text = path.read_text()
    start = text.index("<ssc:Annotation ")
    end = text.index("</ssc:Annotation>") + len("</ssc:Annotation>")
    path.write_text(text[:start] + f'<ssc:Annotation type="{RATE_ANNOTATION}">{rate}'
                    "</ssc:Annotation>" + text[end:])
    with pytest.raises(SystemFileError, match=says) as err:
        read_ssd(path)
    assert f"{path} component STSMAttitudeController" in str(err.value)


def test_other_annotations_are_left_alone(tmp_path):
    path = _ssd(tmp_path, {})
    text = path.read_text().replace(
        "</ssd:Connectors>", '</ssd:Connectors><ssd:Annotations><ssc:Annotation '
        'type="com.example.layout"><x/></ssc:Annotation></ssd:Annotations>', 1)
    path.write_text(text)
    assert [c.rate for c in read_ssd(path).components] == [None, None, None]
