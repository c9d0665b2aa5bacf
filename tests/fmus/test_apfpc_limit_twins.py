"""APF&PC's tilt and thrust limits (issue 31) in its FMUs: the Python FMUs (FMI 2.0 and 3.0)
and the native twins give the in-process model's outputs bit for bit, with the limits acting
on part of the run, and refuse out-of-range limits."""

from __future__ import annotations

import math

import pytest
from fmu_helpers import needs_gcc

from quadtrack.controllers.apfpc import APFPC
from quadtrack.fmus.build import fmu_filename
from quadtrack.fmus.reference import input_signal
from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance, LogBook

pytestmark = needs_gcc

NAME = "APFPCPositionController"
H = 1e-3
N = 400
LIMITS = {"tilt_max": 0.5, "U1_max": 4.45}  # in the cone U1 is 4.37..4.50 N; θd free to −0.77


@pytest.fixture(scope="module")
def controllers(fmu_dir, twins_dir):
    return {"python": fmu_dir / f"{NAME}.fmu", "native": twins_dir / f"{NAME}C.fmu",
            "python3": fmu_dir / fmu_filename(NAME, 3), "native3": twins_dir / f"{NAME}C3.fmu"}


def model_run(params):
    c = APFPC(**params)
    rows = []
    for k in range(N):
        u = input_signal(NAME, k * H)
        rows.append(c.outputs(k * H, u))
        c.advance(k * H, u, H)
    return rows, c.d_hat


def fmu_run(path, params):
    inst = FmuInstance("apfpc", FmuFile(path), LogBook())
    try:
        inst.initialize(0.0, params, inputs=input_signal(NAME, 0.0))
        rows = []
        for k in range(N):
            inst.set_inputs(input_signal(NAME, k * H), k * H)
            rows.append(inst.get_outputs(k * H))
            inst.do_step(k * H, H)
        return rows
    finally:
        inst.free()


def test_limited_controller_fmus_equal_the_model_bit_for_bit(controllers):
    ref, d_hat = model_run(LIMITS)
    free, d_free = model_run({})
    capped = sum(r[0] == LIMITS["U1_max"] or math.isclose(r[0], LIMITS["U1_max"], rel_tol=1e-15)
                 for r in ref)
    assert 0 < capped < N  # the thrust limit acts on part of the run
    assert all(abs(r[1]) <= 0.5 + 1e-12 and abs(r[2]) <= 0.5 + 1e-12 for r in ref)
    assert max(max(abs(r[1]), abs(r[2])) for r in free) > 0.7  # where the free one tilts more
    assert d_hat != d_free  # the adaptation was frozen part of the time
    for route, path in controllers.items():
        rows = fmu_run(path, LIMITS)
        bad = [(k, i, a, b) for k, (ra, rb) in enumerate(zip(ref, rows, strict=True))
               for i, (a, b) in enumerate(zip(ra, rb, strict=True)) if a != b]
        assert not bad, (route, bad[:3])


@pytest.mark.parametrize("name,bad", [("tilt_max", -0.1), ("tilt_max", math.pi / 2),
                                      ("U1_max", -2.0)])
def test_out_of_range_limits_are_refused_by_every_fmu(name, bad, controllers):
    for path in controllers.values():
        inst = FmuInstance("apfpc", FmuFile(path), LogBook())
        try:
            with pytest.raises(FmuError, match=name):
                inst.initialize(0.0, {name: bad}, inputs=input_signal(NAME, 0.0))
        finally:
            inst.free()
