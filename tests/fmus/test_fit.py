"""A foreign FMU against the block it replaces (issue 33, orchestration/catalog/fit.py): our own
FMUs fit their blocks; a copy whose modelDescription renames a variable, changes its unit or
its causality is found out, row by row; the mapping renames the connections of a swap, which
then runs bit for bit as the original."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import quadtrack
from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.catalog import fit, swap, system_file
from quadtrack.orchestration.cosim import System, simulate

BLOCK = "STSMAttitudeController"


def altered(fmu: Path, out: Path, edit) -> Path:
    """A copy of ``fmu`` with its modelDescription.xml passed through ``edit(text)``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            dst.writestr(item, data)
    return out


def rename(text: str, old: str, new: str) -> str:
    return text.replace(f'name="{old}"', f'name="{new}"')


def test_our_fmus_fit_their_blocks(fmu_dir):
    got = fit.check(fmu_dir / f"{BLOCK}.fmu", BLOCK)
    assert got.ok and {r.verdict for r in got.rows} == {"ok"}
    assert [r.ours for r in got.rows][:3] == ["phi", "theta", "psi"] and got.unused == {}
    assert next(r for r in got.rows if r.ours == "U2").unit == "N.m"
    # another block's FMU does not: the table names what is missing and what is left over
    other = fit.check(fmu_dir / "APFPCPositionController.fmu", BLOCK)
    assert not other.ok
    assert {r.ours for r in other.problems()} >= {"phi_dot", "U2", "U3", "U4"}
    assert "missing outputs: U2, U3, U4; the FMU's unmatched outputs:" in other.table()


def test_renamed_unit_and_causality_are_found(fmu_dir, tmp_path):
    src = fmu_dir / f"{BLOCK}.fmu"

    def edit(text):
        text = rename(text, "U2", "tau_roll")
        # phi in degrees, phi_dot declared an output
        text = re.sub(r'(name="phi"[^>]*>\s*<Real[^>]*unit=")rad', r"\1deg", text)
        return re.sub(r'(name="phi_dot"[^>]*causality=")input', r"\1output", text)

    foreign = altered(src, tmp_path / "Foreign.fmu", edit)
    got = {r.ours: r for r in fit.check(foreign, BLOCK).rows}
    assert (got["U2"].verdict, got["U2"].theirs) == ("missing", None)
    assert got["phi"].verdict == "unit" and "the FMU's is deg, ours rad" in got["phi"].note
    assert got["phi_dot"].verdict == "causality"
    mapped = {r.ours: r for r in fit.check(foreign, BLOCK, {"tau_roll": "U2"}).rows}
    assert (mapped["U2"].verdict, mapped["U2"].theirs) == ("mapped", "tau_roll")
    with pytest.raises(UsageError, match=r"has no variable 'tau_rol' \(did you mean "
                                         r"'tau_roll'\?\)"):
        fit.check(foreign, BLOCK, {"tau_rol": "U2"})
    with pytest.raises(UsageError, match=r"has no input or output 'U22' \(did you mean "):
        fit.check(foreign, BLOCK, {"tau_roll": "U22"})
    with pytest.raises(UsageError, match=r"'tau_roll' and 'phi' both map to 'U2'"):
        fit.parse_map(["tau_roll=U2", "phi=U2"])
    with pytest.raises(UsageError, match=r"expected THEIRS=OURS"):
        fit.parse_map(["tau_roll"])
    with pytest.raises(UsageError, match=r"no block 'STSM'.*the blocks: QuadrotorPlant"):
        fit.check(foreign, "STSM")


def test_a_mapped_swap_runs_bit_for_bit_as_the_original(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setattr("quadtrack.orchestration.catalog.systems.BUILD_DIR", fmu_dir)
    src = fmu_dir / f"{BLOCK}.fmu"
    names = {"U2": "tau_roll", "phi": "roll", "psi_d": "yaw_ref"}

    def edit(text):
        for ours, theirs in names.items():
            text = rename(text, ours, theirs)
        return text

    foreign = altered(src, tmp_path / "Foreign.fmu", edit)
    path = system_file("pcstsm")
    with pytest.raises(fit.FitError) as err:
        swap(path, BLOCK, foreign, tmp_path / "bad.ssd")
    assert err.value.line.endswith("3 connected signal(s) phi (missing), psi_d (missing), "
                                   "U2 (missing)")
    assert not (tmp_path / "bad.ssd").exists()
    out = quadtrack.swap(path, BLOCK, foreign, tmp_path / "mine.ssd",
                         mapping={v: k for k, v in names.items()})
    text = out.read_text()
    assert 'startElement="STSMAttitudeController" startConnector="tau_roll" ' \
           'endElement="QuadrotorPlant" endConnector="U2"' in text
    assert 'endElement="STSMAttitudeController" endConnector="roll"' in text
    ref = simulate(System.load(path, fmu_dir=fmu_dir), 0.5, 1e-3, 0.01)
    res = simulate(System.load(out), 0.5, 1e-3, 0.01)
    # the same FMU under other names: the same numbers, its columns in its names
    assert res.names == tuple({"U2": "tau_roll"}.get(n, n) for n in ref.names)
    assert np.array_equal(res.data, ref.data)


def test_a_differing_unit_stops_the_swap_unless_accepted(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setattr("quadtrack.orchestration.catalog.systems.BUILD_DIR", fmu_dir)
    src = fmu_dir / f"{BLOCK}.fmu"
    foreign = altered(src, tmp_path / "Deg.fmu", lambda t: re.sub(
        r'(name="phi"[^>]*>\s*<Real[^>]*unit=")rad', r"\1deg", t))
    path = system_file("pcstsm")
    with pytest.raises(fit.FitError, match=r"phi \(unit\)"):
        swap(path, BLOCK, foreign, tmp_path / "deg.ssd")
    assert not (tmp_path / "deg.ssd").exists()
    out = swap(path, BLOCK, foreign, tmp_path / "deg.ssd", accept_units=True)
    assert out.is_file() and 'source="' + str(foreign.resolve()) in out.read_text()
