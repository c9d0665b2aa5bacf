"""A campaign's report reads its folder in bounded memory (issue 29: 10^6 samples, client
<= 1 GiB): duplicates are dropped in arrow (first stored kept), ρ(t) is read one part at a
time for the runs the envelopes use, and the envelopes take at most ENVELOPE_RUNS runs a
system, spread over the design (every k-th in sample order)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from quadtrack.orchestration.campaigns import report, store


def _rho_part(folder, name, rows):
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{"sample": s, "system": sy, "dt_s": 0.1, "rho_m": r}
                                  for s, sy, r in rows], schema=store.RHO_SCHEMA)
    pq.write_table(table, folder / name)


def test_read_dataset_keeps_the_first_stored_row_of_each_key(tmp_path):
    _rho_part(tmp_path, "part-0000001-a.parquet", [(3, "a", [1.0]), (1, "b", [2.0])])
    _rho_part(tmp_path, "part-0000002-b.parquet", [(3, "a", [9.0]), (2, "a", [3.0]),
                                                   (1, "b", [8.0])])
    t = store.read_dataset(tmp_path, store.RHO_SCHEMA)
    assert list(zip(t["sample"].to_pylist(), t["system"].to_pylist(), strict=True)) == [
        (1, "b"), (2, "a"), (3, "a")]
    assert t["rho_m"].to_pylist() == [[2.0], [3.0], [1.0]]


def test_iter_rho_gives_each_asked_run_once_first_stored_only_its_system(tmp_path):
    folder = tmp_path / store.RHO
    _rho_part(folder, "part-0000001-a.parquet", [(0, "a", [1.0, 2.0]), (0, "b", [5.0, 5.0]),
                                                 (4, "a", [3.0, 4.0])])
    _rho_part(folder, "part-0000002-b.parquet", [(0, "a", [7.0, 7.0]), (6, "a", [0.5, 0.25])])
    got = {s: (dt, r) for s, dt, r in store.iter_rho(tmp_path, "a", [0, 6, 99])}
    assert sorted(got) == [0, 6]
    np.testing.assert_array_equal(got[0][1], [1.0, 2.0])
    np.testing.assert_array_equal(got[6][1], [0.5, 0.25])
    assert got[6][0] == 0.1 and got[6][1].dtype == np.float64


def test_envelope_samples_are_every_kth_and_at_most_the_cap():
    ok = np.arange(0, 1001, dtype=np.int64)[::-1]  # any order in, sorted out
    np.testing.assert_array_equal(report.envelope_samples(ok, 2000), np.arange(1001))
    got = report.envelope_samples(ok, 100)
    assert got.size <= 100 and got.size >= 90
    assert set(np.diff(got)) == {11}  # the smallest k with ceil(1001 / k) <= 100
    assert got[0] == 0 and got[-1] >= 1001 - 11


def test_rho_matrix_draws_the_envelopes_from_the_capped_runs(tmp_path):
    rows = [(s, "a", [float(s), float(s) + 1.0, 2.0 * s]) for s in range(50)]
    _rho_part(tmp_path / store.RHO, "part-0000001-a.parquet", rows)
    c = {"sample": np.arange(50), "system": np.array(["a"] * 50, dtype=object),
         "status": np.array(["ok"] * 49 + ["failed"], dtype=object)}
    t, m, total = report.rho_matrix(tmp_path, c, "a", cap=10)
    assert total == 49 and m.shape == (10, 3)
    np.testing.assert_array_equal(t, [0.0, 0.1, 0.2])
    chosen = report.envelope_samples(np.arange(49), 10)
    np.testing.assert_array_equal(np.sort(m[:, 0]), chosen.astype(float))
    np.testing.assert_array_equal(np.percentile(m, 50, axis=0),
                                  np.percentile([[s, s + 1.0, 2.0 * s] for s in chosen], 50,
                                                axis=0))


def test_string_columns_are_the_values_of_to_pylist_one_str_per_value():
    col = pa.chunked_array([["ok", None, "failed: x"], ["ok", "ok", None]])
    got = report._strings(col)
    assert got.dtype == object and list(got) == col.to_pylist()
    assert got[0] is got[3]  # one str shared by the runs of a value, not one a run


def test_rho_matrix_cuts_every_row_to_the_shortest_run(tmp_path):
    _rho_part(tmp_path / store.RHO, "part-0000001-a.parquet",
              [(0, "a", [1.0, 2.0, 3.0]), (1, "a", [4.0, 5.0]), (2, "a", [6.0, 7.0, 8.0, 9.0])])
    c = {"sample": np.array([0.0, 1.0, 2.0]), "system": np.array(["a"] * 3, dtype=object),
         "status": np.array(["ok"] * 3, dtype=object)}
    t, m, total = report.rho_matrix(tmp_path, c, "a")
    np.testing.assert_array_equal(m, [[1.0, 2.0], [4.0, 5.0], [6.0, 7.0]])
    assert m.flags.c_contiguous and total == 3
    np.testing.assert_allclose(t, [0.0, 0.1])


def test_paired_section_pairs_the_last_run_of_each_set_on_both_systems():
    c = {"sample": np.array([0.0, 0.0, 1.0, 2.0, 2.0, 2.0]),
         "system": np.array(["a", "b", "a", "b", "a", "b"], dtype=object),
         "status": np.array(["ok"] * 6, dtype=object),
         "settle_time_s": np.array([1.0, 2.0, 9.0, 9.0, 1.0, 0.5]),
         "overshoot_m": np.zeros(6), "rms_error_m": np.zeros(6)}
    text = report.paired_section(c, ("a", "b"), {}, 1.5)
    assert "| parameter sets run on both | 2 |" in text  # sets 0 and 2; set 1 only on a
    assert "| both settle / only a / only b / neither | 2 / 0 / 0 / 0 |" in text
    assert "| P(settle < 1.5 s): a vs b | 100.0% vs 50.0% |" in text  # set 2's last b: 0.5


def test_iter_rho_reads_a_part_in_batches_with_the_same_runs(tmp_path, monkeypatch):
    folder = tmp_path / store.RHO
    _rho_part(folder, "part-0000001-a.parquet",
              [(i, "ab"[i % 2], [float(i), i + 0.5]) for i in range(9)])
    monkeypatch.setattr(store, "RHO_BATCH_ROWS", 2)  # rows asked for in several batches
    got = [(s, r.tolist()) for s, _, r in store.iter_rho(tmp_path, "a", [0, 2, 3, 8])]
    assert got == [(0, [0.0, 0.5]), (2, [2.0, 2.5]), (8, [8.0, 8.5])]
