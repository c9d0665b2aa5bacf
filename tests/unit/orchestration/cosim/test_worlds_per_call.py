"""batch.worlds_per_call: the C calls of a batch hold at most CHUNK worlds and CHUNK_BYTES of
records, are of equal size, and whole lane groups where that fits (a chunk of 256 worlds of
8 s at 1 ms, 801 rows of 41 columns, was a call of 255 worlds and one of a lone world)."""

from __future__ import annotations

from quadtrack.orchestration.cosim import batch

ROW = 801 * 41 * 8  # bytes of one world's records: 8 s every 10 ms, 41 columns


def calls(worlds: int, record_bytes: int) -> list[int]:
    per = batch.worlds_per_call(worlds, record_bytes)
    return [min(per, worlds - lo) for lo in range(0, worlds, per)]


def test_a_campaign_chunk_is_two_equal_calls_of_whole_lane_groups():
    assert calls(256, ROW) == [128, 128]
    assert all(n % batch.LANES == 0 for n in calls(256, ROW))


def test_every_call_stays_within_both_bounds_and_every_world_runs_once():
    for worlds in (1, 3, 4, 255, 256, 257, 1000, 4099):
        for record in (8, 41 * 8, ROW, 10 * ROW, batch.CHUNK_BYTES, 2 * batch.CHUNK_BYTES):
            got = calls(worlds, record)
            assert sum(got) == worlds
            assert max(got) <= max(1, min(batch.CHUNK, batch.CHUNK_BYTES // record))
            assert all(n == got[0] for n in got[:-1]) and got[-1] <= got[0], got
            assert got[0] - got[-1] < batch.LANES * len(got), got  # no lone world at the end


def test_few_small_worlds_are_one_call():
    assert calls(3, ROW) == [3]
    assert calls(200, 41 * 8) == [200]
