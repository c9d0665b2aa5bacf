"""Parameter validation: every invalid value is rejected by the model class, naming it."""

from __future__ import annotations

import math
import re

import pytest

from quadtrack.contract import ParameterError
from quadtrack.controllers import APFPC, SMC2, STSM
from quadtrack.plant import Disturbance, Quadrotor, Target

CLASSES = (Quadrotor, APFPC, STSM, SMC2, Target, Disturbance)

# (class, parameter, invalid values)
INVALID = [
    *((Quadrotor, n, (0.0, -0.5)) for n in ("m", "g", "Ixx", "Iyy", "Izz", "l", "b1", "c1")),
    (Quadrotor, "phi0", (math.pi / 2, -math.pi / 2, 2.0)),
    (Quadrotor, "theta0", (math.pi / 2, -math.pi / 2, -3.0)),
    (Quadrotor, "psi0", (3.2, -3.2)),
    (Quadrotor, "d2_mode", (2, -1, 0.5, 3)),
    *((APFPC, n, (0.0, -1.0)) for n in ("m", "g", "a", "k", "c", "rho_d")),
    *((APFPC, n, (-1e-9, -1.0)) for n in ("alpha", "beta", "lam1", "rho_min")),
    (APFPC, "psi_ref", (3.5, -4.0)),
    *((STSM, n, (0.0, -0.004)) for n in ("Ixx", "Iyy", "Izz", "lam", "filter_wn", "filter_zeta")),
    *((STSM, n, (-1e-9, -1.0)) for n in ("k1", "k2", "k3", "k4")),
    *((SMC2, n, (0.0, -0.5)) for n in ("m", "g", "Ixx", "Iyy", "Izz", "rho_d")),
    *((SMC2, n, (-1e-9, -1.0)) for n in ("cz", "cpsi", "eps1", "eps2", "eps3", "eps4",
                                         "eta1", "eta2", "eta3", "eta4")),
    (SMC2, "variant", (2, -1, 0.5)),
    (Disturbance, "scale", (-0.1, -1.0)),
]


def _named(name: str) -> str:
    """Regex: the message names the parameter itself (``parameter NAME=``)."""
    return rf"parameter {re.escape(name)}="


@pytest.mark.parametrize(("cls", "name", "values"), INVALID,
                         ids=[f"{c.__name__}-{n}" for c, n, _ in INVALID])
def test_out_of_range_rejected_with_name(cls, name, values):
    assert name in cls.block.parameter_names
    for v in values:
        with pytest.raises(ParameterError, match=_named(name)):
            cls(**{name: v})


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected_for_every_parameter(cls, bad):
    for name in cls.block.parameter_names:
        with pytest.raises(ParameterError, match=_named(name) + r".*finite"):
            cls(**{name: bad})


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_unknown_and_non_numeric_rejected(cls):
    with pytest.raises(ParameterError, match="no parameter 'bogus'"):
        cls(bogus=1.0)
    with pytest.raises(ParameterError, match=re.escape(cls.block.name)):
        cls(Bogus_Name=1.0)
    name = cls.block.parameter_names[0]
    with pytest.raises(ParameterError, match=_named(name) + ".*not a number"):
        cls(**{name: "fast"})
    with pytest.raises(ParameterError, match=_named(name)):
        cls(**{name: None})


@pytest.mark.parametrize("rho_min", [2.0, 2.5, 4.9])
def test_rho_min_must_be_below_rho_d(rho_min):
    with pytest.raises(ParameterError, match=_named("rho_min") + r".*< rho_d"):
        APFPC(rho_min=rho_min)


@pytest.mark.parametrize(("rho_d", "rho_max"), [(5.0, 5.0), (6.0, 5.0), (2.0, 1.9), (2.0, -1.0)])
def test_rho_d_must_be_below_rho_max(rho_d, rho_max):
    with pytest.raises(ParameterError, match=_named("rho_d") + r".*< rho_max") as info:
        APFPC(rho_d=rho_d, rho_max=rho_max)
    assert "rho_max" in str(info.value)


def test_parameter_error_is_value_error():
    assert issubclass(ParameterError, ValueError)
    with pytest.raises(ValueError):
        Quadrotor(m=-1.0)


def test_valid_values_accepted_and_applied():
    """Boundaries that are allowed (closed bounds at 0, d2_mode 0/1) and overrides reach the
    models; every class builds with its defaults."""
    for cls in CLASSES:
        assert cls().params == cls.block.defaults()
    assert Quadrotor(d2_mode=1).params["d2_mode"] == 1
    assert Quadrotor(d2_mode=0.0).params["d2_mode"] == 0
    assert isinstance(Quadrotor(d2_mode=1.0).params["d2_mode"], int)
    assert APFPC(alpha=0.0, beta=0.0, lam1=0.0, rho_min=0.0).params["rho_min"] == 0.0
    assert STSM(k1=0.0, k2=0.0, k3=0.0, k4=0.0).params["k3"] == 0.0
    assert SMC2(variant=0).params["variant"] == 0
    assert Disturbance(scale=0.0).scale == 0.0
    assert Quadrotor(m=0.65, psi0=math.pi).params["m"] == 0.65
    assert APFPC(rho_min=1.0, rho_d=3.0, rho_max=6.0).params["rho_d"] == 3.0
    assert Target(x_rate=-2.0, z_amp=-1.0).outputs(1.0)[0] == -2.0


def test_apfpc_b_follows_its_parameters():
    """The calculated b = k·exp((ρd − ρmin)/c) uses the overrides, not the defaults."""
    c = APFPC(k=5.0, c=1.0, rho_d=3.0, rho_min=1.0)
    assert c.b == pytest.approx(5.0 * math.exp(2.0))
