"""quadtrack.process.keep_freed in a process of its own: the memory a campaign's chunk frees
is reused by the next without a page fault (glibc's default gives a freed block of a few MB
back to the kernel and faults it in again)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

glibc = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")

#: the child: freed blocks of 8 MiB allocated again 40 times, its minor faults per round
CHILD = """
import resource, sys
import numpy as np
from quadtrack import process
if sys.argv[1] == "keep":
    assert process.keep_freed()
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
a = np.ones(1 << 20); del a  # 8 MiB: above glibc's default mmap threshold
f0 = faults()
for _ in range(40):
    a = np.ones(1 << 20)  # every page written
    del a
print((faults() - f0) / 40)
"""


def _faults_per_round(mode: str) -> float:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True,
                         check=True, timeout=60)
    return float(out.stdout)


@glibc
def test_freed_blocks_are_reused_without_page_faults():
    """glibc's default maps a freed 8 MiB block back to the kernel and faults its 2048 pages
    in again (or a few huge pages); after keep_freed it is the same memory, no fault."""
    default, kept = _faults_per_round("default"), _faults_per_round("keep")
    assert kept < 8, kept
    assert default > 4 * max(kept, 1), (default, kept)


