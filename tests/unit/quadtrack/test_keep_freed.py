"""quadtrack.process.keep_freed: its bound, and a no-op where there is no glibc (the page
faults it saves: tests/e2e/test_process_memory.py)."""

from __future__ import annotations

import ctypes
import platform

import pytest

from quadtrack import process


def test_the_bound_holds_a_chunks_records_and_stays_under_a_workers_goal():
    """A chunk's records (the batched runner's CHUNK_BYTES) are below the mmap threshold,
    so they are reused too; what is kept is bounded well under a worker's 1 GiB goal."""
    from quadtrack.orchestration.cosim import batch

    assert batch.CHUNK_BYTES < process.MMAP_ABOVE <= process.KEEP_FREED
    assert process.KEEP_FREED <= (1 << 30) // 4


@pytest.mark.skipif(platform.libc_ver()[0] == "glibc", reason="a no-op only without glibc")
def test_keep_freed_is_a_no_op_without_glibc():
    assert process.keep_freed() is False


def test_keep_freed_without_mallopt_does_nothing(monkeypatch):
    """Where the C library has no mallopt (macOS, Windows) the call does nothing, False."""
    class NoMallopt:
        def __init__(self, name):
            pass

    monkeypatch.setattr(ctypes, "CDLL", NoMallopt)
    assert process.keep_freed() is False
