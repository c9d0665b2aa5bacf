"""The campaign engine on the batched runner (issue 29): ``engine="batch"`` steps chunks of
samples with one call of the batched runner each, and stores the same rows as the FMU path,
bit for bit (figures, requirement robustness, the decimated ρ), a diverging sample's failure
included; which engine ran each system is reported."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.campaigns import store
from quadtrack.orchestration.campaigns.engine import chunks, run_campaign, tasks
from quadtrack.orchestration.campaigns.spec import load_spec
from quadtrack.orchestration.campaigns.worker import drop_all, run_chunk, run_task

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc is not on PATH: the batched runner is C")

SPEC = """name = "b"
stop_time = 1.0
step = 0.001
output_interval = 0.01
[sampling]
samples = 5
seed = 29
method = "sobol"
[[system]]
controller = "pcstsm"
fmu_dir = "{d}"
[[system]]
controller = "smc2"
fmu_dir = "{d}"
[parameters."PaperDisturbance.scale"]
uniform = [0.0, 2.0]
[parameters."QuadrotorPlant.theta0"]
uniform = [-0.4, {hi}]
[tied.mass]
parameters = ["QuadrotorPlant.m", "QuadrotorPlant.Ixx", "QuadrotorPlant.Iyy", "QuadrotorPlant.Izz"]
relative = 0.3
[[requirement]]
name = "keeps_distance"
stl = "always (rho >= rho_min)"
[[requirement]]
name = "levels"
stl = "eventually[0,0.3] (att_error <= 0.5)"
"""


def spec_in(tmp: Path, fmu_dir: Path, hi: float = 0.4):
    path = tmp / "spec.toml"
    path.write_text(SPEC.format(d=fmu_dir, hi=hi))
    return load_spec(path)


def columns(directory) -> dict:
    t = store.read_runs(directory)
    return {n: t[n].to_pylist() for n in t.column_names if n != "wall_s"}


def test_batch_engine_stores_the_fmu_engines_rows(batch_library, fmu_dir, tmp_path):
    """The same campaign with either engine: the same rows, bit for bit (NaN where both
    are), the batch engine named for both systems (Python FMUs, run through their twins)."""
    spec = spec_in(tmp_path, fmu_dir)
    fmu = run_campaign(spec, tmp_path / "fmu", workers=0, engine="fmu")
    drop_all()
    got = run_campaign(spec, tmp_path / "batch", workers=0)
    assert fmu.engines == {"pcstsm": "fmu", "smc2": "fmu"}
    assert got.engines == {"pcstsm": "batch", "smc2": "batch"}
    assert (got.ok, got.failed, got.total) == (fmu.ok, fmu.failed, 10)
    a, b = columns(tmp_path / "fmu"), columns(tmp_path / "batch")
    assert a.keys() == b.keys()
    for n in a:
        if n in ("system", "status", "error"):
            assert a[n] == b[n], n
        else:
            assert np.array_equal(np.array(a[n], float), np.array(b[n], float),
                                  equal_nan=True), n
    ra, rb = store.read_rho(tmp_path / "fmu"), store.read_rho(tmp_path / "batch")
    assert ra.equals(rb)


def test_a_diverging_sample_in_a_chunk_is_the_fmu_paths_row(batch_library, fmu_dir, tmp_path):
    """A chunk with samples that diverge (attitudes up to 1.56 rad): each row, failed or
    not, is the one run_task gives, with its message."""
    spec = spec_in(tmp_path, fmu_dir, hi=1.56)
    todo = [t for t in tasks(spec) if t.system.name == "smc2"]
    todo[1] = dataclasses.replace(todo[1], values=(("QuadrotorPlant.theta0", 1.56),))
    rows = run_chunk(todo)
    want = [run_task(t) for t in todo]
    drop_all()
    assert [r["status"] for r in rows] == [r["status"] for r in want]
    assert "failed" in [r["status"] for r in rows]
    for r, w in zip(rows, want, strict=True):
        assert r["error"] == w["error"]
        for k in w:
            if k not in ("wall_s", "error", "status", "system", "_rho"):
                assert np.array_equal(np.float64(r[k]), np.float64(w[k]), equal_nan=True), k
        assert r.get("_rho") == w.get("_rho")


def test_chunks_and_engine_names(fmu_dir, tmp_path):
    """Chunks hold runs of one system, at most the chunk size, every run once; the fmu
    engine is one run per chunk; an unknown engine is a UsageError."""
    spec = spec_in(tmp_path, fmu_dir)
    todo = tasks(spec)
    got = list(chunks(todo, size=3))
    assert sorted((t.sample, t.system.name) for c in got for t in c) == \
        sorted((t.sample, t.system.name) for t in todo)
    assert all(len({t.system.name for t in c}) == 1 and len(c) <= 3 for c in got)
    assert all(len(c) == 1 for c in chunks(tasks(spec, engine="fmu")))
    with pytest.raises(UsageError, match="unknown engine"):
        tasks(spec, engine="gpu")


def test_a_chunks_rows_equal_each_runs_own_figures_bit_for_bit(batch_library, fmu_dir,
                                                               tmp_path):
    """run_chunk computes ρ, ρ − ρd and ‖Θ − Θd‖∞ once for a chunk (stacked over its worlds
    from the batched runner's records) for the figures, the requirements and the decimated
    ρ: every value equals the one computed from that run's own record alone (figures,
    decimated ρ; the requirements run by run), bit for bit, on 128 runs of both systems."""
    from quadtrack.orchestration.analysis import metrics
    from quadtrack.orchestration.campaigns import requirements
    from quadtrack.orchestration.campaigns.worker import _decimated_rho, step_chunk

    spec_in(tmp_path, fmu_dir)
    spec = load_spec(tmp_path / "spec.toml", samples=64)
    todo = tasks(spec)
    assert len(todo) == 128
    for chunk in chunks(todo, size=64):
        rows = run_chunk(chunk, watch=False)
        got = step_chunk(chunk, watch=False)
        assert requirements.Stacked(got.outcomes)._slabs is not None  # the one-copy path
        first = chunk[0]
        for t, res, row in zip(chunk, got.outcomes, rows, strict=True):
            assert row["status"] == "ok"
            want = metrics.figures(res, t.rho_d, t.band)
            alone, _ = requirements.evaluate_many(t.requirements, [res], t.rho_d, t.band,
                                                  t.output_interval)
            dt, rho = _decimated_rho(res)
            for k, v in {**want, **alone[0]}.items():
                assert np.float64(row[k]).tobytes() == np.float64(v).tobytes(), k
            assert row["_rho_dt"] == dt
            assert np.array(row["_rho"]).tobytes() == np.array(rho).tobytes()
        assert first.requirements
    drop_all()
