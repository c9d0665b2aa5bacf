"""Bounded memory of a campaign (issue 29): the runs are made as their chunks are submitted
(iter_tasks, iter_samples: the same runs as the lists, in the same order), the count of the
pending runs needs no Task, and the store's merges hold a bounded number of rows (a folder of
many runs keeps its merged parts), reading only the keys on resume."""

from __future__ import annotations

import itertools

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from quadtrack.orchestration.campaigns import engine, store
from quadtrack.orchestration.campaigns.sampling import iter_samples, samples
from quadtrack.orchestration.campaigns.spec import load_spec

SPEC = """name = "chunks"
stop_time = 1.0
step = 0.001
output_interval = 0.01
[sampling]
samples = 12
seed = 5
method = "sobol"
[[system]]
name = "pcstsm"
controller = "pcstsm"
[[system]]
name = "smc2"
controller = "smc2"
[parameters."PaperDisturbance.scale"]
uniform = [0.0, 2.0]
[parameters."QuadrotorPlant.phi0"]
uniform = [-0.4, 0.4]
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "chunks.toml"
    path.write_text(SPEC)
    return load_spec(path)


def test_lazy_tasks_are_the_list_in_order(spec):
    """iter_tasks gives tasks() one at a time: the same values, samples and systems."""
    assert list(itertools.islice(iter_samples(spec), 5)) == samples(spec)[:5]
    done = {(0, "pcstsm"), (3, "smc2"), (3, "pcstsm"), (10**9, "pcstsm"), (2, "other")}
    lazy = engine.iter_tasks(spec, done)
    assert iter(lazy) is lazy  # a generator: nothing made before it is asked
    want = engine.tasks(spec, done)
    assert list(lazy) == want
    assert [(t.sample, t.system.name) for t in want[:4]] == [
        (0, "smc2"), (1, "pcstsm"), (1, "smc2"), (2, "pcstsm")]
    # the keys outside the spec (a sample past its points, another system) are not counted
    assert engine.pending(spec, done) == len(want) == 2 * spec.points - 3


def test_chunks_of_a_lazy_stream_are_those_of_the_list(spec):
    todo = engine.tasks(spec)
    assert list(engine.chunks(iter(todo), 5)) == list(engine.chunks(todo, 5))
    assert all(len({t.system.name for t in c}) == 1 and len(c) <= 5
               for c in engine.chunks(iter(todo), 5))


def _rows(lo, hi):
    return [{"sample": i, "system": "A", "status": "ok", "error": None, "P.a": 0.5 * i,
             "wall_s": 0.1} for i in range(lo, hi)]


def test_merges_stay_bounded_and_keep_every_run(tmp_path, monkeypatch):
    """Past MERGE_BYTES a merge leaves the parts merged before alone and merges the rest;
    every run is read back once, in order; a new store (a resume) knows every key."""
    schema = store.runs_schema(["P.a"])
    folder = tmp_path / store.RUNS
    runs = store.PartStore(folder, schema)
    for k in range(4):
        runs.append(_rows(10 * k, 10 * k + 10))
    runs.compact()
    merged = sorted(folder.glob("part-*"))
    assert len(merged) == 1 and merged[0].name.endswith(f"-{store.COMPACTED}.parquet")
    monkeypatch.setattr(store, "MERGE_BYTES", 1)  # every folder is "large" now
    for k in range(4, 7):
        runs.append(_rows(10 * k, 10 * k + 10))
    runs.compact()
    parts = sorted(folder.glob("part-*"))
    assert merged[0] in parts and len(parts) == 2  # the old merge kept, the new parts merged
    assert pq.read_metadata(parts[1]).num_rows == 30
    runs.compact()  # nothing left to merge
    assert sorted(folder.glob("part-*")) == parts
    assert store.read_dataset(folder)["sample"].to_pylist() == list(range(70))
    again = store.PartStore(folder, schema)
    assert again.keys == {(i, "A") for i in range(70)}
    assert again.append(_rows(65, 72)) == 2


def test_a_part_of_other_types_is_set_aside_on_resume(tmp_path):
    """Only the keys are read on resume, but a part whose columns have other types than the
    campaign's is still set aside (a merge would refuse it)."""
    schema = store.runs_schema(["P.a"])
    folder = tmp_path / store.RUNS
    store.PartStore(folder, schema).append(_rows(0, 3))
    bad = folder / "part-0000009-bad.parquet"
    pq.write_table(pa.table({"sample": [7], "system": ["A"], "P.a": ["text"]}), bad)
    resumed = store.PartStore(folder, schema)
    assert resumed.keys == {(0, "A"), (1, "A"), (2, "A")}
    assert not bad.exists()
    assert (tmp_path / store.SET_ASIDE / store.RUNS / bad.name).is_file()



def test_keys_are_a_set_of_sample_system_pairs():
    """store.Keys answers as the set of tuples it replaces: membership, adding twice, the
    count, iteration, samples far apart and a negative one."""
    want = {(0, "A"), (7, "A"), (8, "A"), (1_000_003, "A"), (5, "B"), (-2, "B")}
    keys = store.Keys(want)
    keys.add((7, "A"))
    keys |= {(5, "B"), (9, "C")}
    want |= {(9, "C")}
    assert len(keys) == len(want) == 7 and keys == want and set(keys) == want
    for k in [*want, (1, "A"), (6, "A"), (1_000_002, "A"), (0, "B"), (2, "B"), (0, "D"),
              (10**9, "A")]:
        assert (k in keys) == (k in want), k


LOG_KEY = "distributed.admin.low-level-log-length"


def test_a_runners_cluster_keeps_few_of_dasks_debugging_messages(monkeypatch):
    """distributed's comms keep their last low-level-log-length batches sent (the
    scheduler's compute-task messages, each chunk's Tasks in them): a Runner makes its
    cluster and client, and closes them, with DASK_LOG_LENGTH of them (16, not dask's 1000),
    and dask's own setting is back afterwards, also when the cluster fails to start."""
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    seen = []

    class Cluster:
        fail = False

        def __init__(self, **kw):
            seen.append(("cluster", dask.config.get(LOG_KEY)))
            if Cluster.fail:
                raise OSError("no port")

        def close(self, timeout=None):
            seen.append(("cluster closed", dask.config.get(LOG_KEY)))

    class Client:
        def __init__(self, cluster, **kw):
            seen.append(("client", dask.config.get(LOG_KEY)))

        def close(self, timeout=None):
            seen.append(("client closed", dask.config.get(LOG_KEY)))

    monkeypatch.setattr(distributed, "LocalCluster", Cluster)
    monkeypatch.setattr(distributed, "Client", Client)
    before = dask.config.get(LOG_KEY)
    with engine.Runner(workers=2):
        assert dask.config.get(LOG_KEY) == engine.DASK_LOG_LENGTH == 16
    assert seen == [("cluster", 16), ("client", 16), ("client closed", 16),
                    ("cluster closed", 16)]
    assert dask.config.get(LOG_KEY) == before == 1000
    Cluster.fail = True
    with pytest.raises(OSError, match="no port"):
        engine.Runner(workers=2).__enter__()
    assert dask.config.get(LOG_KEY) == 1000


def test_dasks_batched_comms_read_that_setting():
    """The setting the Runner lowers is the one distributed's BatchedSend sizes its log of
    sent messages by (a distributed that renamed it would keep 1000 again)."""
    dask = pytest.importorskip("dask")
    batched = pytest.importorskip("distributed.batched")
    with dask.config.set(engine.DASK_CONFIG):
        assert batched.BatchedSend("5ms", loop=object()).recent_message_log.maxlen == 16
    assert batched.BatchedSend("5ms", loop=object()).recent_message_log.maxlen == 1000


def test_reading_keeps_the_first_row_of_each_key_across_parts(tmp_path):
    """A (sample, system) stored twice (a crash between a part's write and the next merge)
    reads once, the first part's row, whatever the parts' order of samples (negative ones
    too), sorted by (sample, system)."""
    folder = tmp_path / store.RUNS
    folder.mkdir()
    schema = store.runs_schema(["P.a"])
    first = [(3, "B", 1.0), (1, "A", 2.0), (3, "B", 3.0), (-2, "A", 4.0)]
    second = [(1, "A", 5.0), (1, "B", 6.0), (-2, "A", 7.0)]
    for k, rows in enumerate((first, second)):
        pq.write_table(pa.Table.from_pylist(
            [{"sample": i, "system": s, "status": "ok", "error": None, "P.a": a, "wall_s": 0.1}
             for i, s, a in rows], schema=schema), folder / f"part-{k + 1:07d}-x.parquet")
    t = store.read_dataset(folder, schema)
    assert list(zip(t["sample"].to_pylist(), t["system"].to_pylist(), t["P.a"].to_pylist(),
                    strict=True)) == [(-2, "A", 4.0), (1, "A", 2.0), (1, "B", 6.0),
                                      (3, "B", 1.0)]


def test_the_clusters_intervals_are_distributeds_own_settings():
    """Each interval the Runner lengthens is a setting distributed has (a renamed one would
    be ignored silently), longer than its default, and under the tick's own warning limit."""
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    from dask.utils import parse_timedelta

    for key, value in engine.DASK_INTERVALS.items():
        default = dask.config.get(key)  # KeyError for a setting distributed does not have
        assert parse_timedelta(value) > parse_timedelta(default), key
    assert parse_timedelta(engine.DASK_INTERVALS["distributed.admin.tick.interval"]) < \
        parse_timedelta(dask.config.get("distributed.admin.tick.limit"))
    assert engine.DASK_INTERVALS.items() <= engine.DASK_CONFIG.items()


def test_a_part_dictionary_encodes_its_strings_only_and_reads_back_every_value(tmp_path):
    """A part's float columns (ρ(t) lists included) are written plainly, its strings as
    dictionaries; every value reads back bit for bit (NaN, -0.0, subnormals, inf)."""
    import numpy as np

    floats = [0.1, -0.0, 5e-324, float("inf"), float("nan"), 1 / 3]
    runs = store.PartStore(tmp_path / store.RUNS, store.runs_schema(["P.a"]))
    rho = store.PartStore(tmp_path / store.RHO, store.RHO_SCHEMA)
    rows = [{"sample": i, "system": "pcstsm", "status": "ok", "error": None, "P.a": a,
             "wall_s": 0.1} for i, a in enumerate(floats)]
    runs.append(rows)
    rho.append([{"sample": i, "system": "pcstsm", "dt_s": 0.05, "rho_m": floats[i:]}
                for i in range(len(floats))])
    for folder in (tmp_path / store.RUNS, tmp_path / store.RHO):
        (part,) = folder.glob("part-*.parquet")
        md = pq.read_metadata(part).row_group(0)
        for j in range(md.num_columns):
            col = md.column(j)
            dictionary = any("DICTIONARY" in e for e in col.encodings)
            assert dictionary == (col.physical_type == "BYTE_ARRAY"), col.path_in_schema
    got = store.read_dataset(tmp_path / store.RUNS)["P.a"].to_numpy()
    assert got.tobytes() == np.array(floats).tobytes()
    lists = store.read_rho(tmp_path)["rho_m"].to_pylist()
    assert [np.array(v).tobytes() for v in lists] == [np.array(floats[i:]).tobytes()
                                                      for i in range(len(floats))]
