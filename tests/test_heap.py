"""The chunk processes' malloc keeps the memory a chunk frees (runner.heap, issue 18)."""
from __future__ import annotations

import subprocess
import sys

import pytest

import _runner_tasks as tasks
from spart_uq.runner import heap, read_chunks, run_chunks

pytestmark = pytest.mark.skipif(heap._libc() is None, reason="needs glibc's mallopt")

# A chunk's work as malloc sees it: 20 column arrays (800 KB each) alive at once,
# then all freed; 20 such chunks, and the minor page faults of them.  Each 800 KB
# faulted in anew is about 200 faults, 4,000 a chunk.  Then the resident memory
# that 64 such arrays (51 MB; kept, 35 MB beyond the chunks' 16 MB) leave behind
# when freed, and in "released" after release_freed_memory() and after 64 more.
FAULTS = """
import os, resource, sys
import numpy as np
from spart_uq.runner import heap
mode = sys.argv[1]
def chunk(k=20):
    columns = [np.ones(100_000) for _ in range(k)]
    return sum(c.sum() for c in columns)
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
print(heap.keep_freed_memory() if mode != "default" else None)
chunk()                                  # the first chunk's pages, before the counts
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    chunk()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
base = rss()
chunk(64)
print(rss() - base)
if mode == "released":
    heap.release_freed_memory()
    print(rss() - base)
    chunk(64)
    print(rss() - base)
"""

MB = 2**20


def _run(mode):
    out = subprocess.run([sys.executable, "-c", FAULTS, mode], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    flag, *numbers = out.stdout.split()
    return flag, [int(n) for n in numbers]


def test_a_kept_heap_reuses_the_freed_arrays_instead_of_faulting_them_in_again():
    """By default glibc gives a chunk's freed arrays back to the kernel (16 MB at the
    heap's top, above its trim threshold) and the next chunk faults them in again;
    kept, they are reused from the heap and stay resident; released, the free heap
    goes back to the kernel at once and as it is freed afterwards."""
    heap._kept.clear()   # here too, so that mutmut ties this test to both functions
    assert heap.keep_freed_memory() is True and heap._kept == [True]
    heap.release_freed_memory()
    assert heap._kept == []
    heap.release_freed_memory()   # nothing kept: nothing to do
    flag, (faults, left) = _run("default")
    assert flag == "None" and faults > 20 * 3000 and left < 8 * MB
    flag, (faults, left) = _run("kept")
    assert flag == "True" and faults < 1000 and left > 25 * MB
    flag, (faults, left, released, again) = _run("released")
    assert flag == "True" and faults < 1000 and left > 25 * MB
    assert released < 8 * MB and again < 8 * MB


def test_the_thresholds_lie_above_a_chunks_columns_and_within_glibcs_limit():
    """The mmap threshold may not exceed glibc's 64-bit limit (32 MiB), or mallopt
    refuses it; it must exceed a chunk's column arrays (100,000 float64 rows)."""
    assert heap.MMAP_THRESHOLD == 32 * 2**20
    assert heap.TRIM_THRESHOLD == 128 * 2**20 and heap.DEFAULT_TRIM_THRESHOLD == 128 * 2**10
    assert 100_000 * 8 < heap.MMAP_THRESHOLD <= heap.TRIM_THRESHOLD


def test_a_sequential_run_keeps_the_heap_while_it_computes_and_releases_it_after(tmp_path):
    """jobs=1: the chunks run in this process with the heap kept; the analysis after
    them gets glibc's defaults back."""
    heap._kept.clear()
    run_chunks(tasks.heap_task, 3, out_dir=tmp_path / "run", fingerprint={"t": 1}, jobs=1,
               progress=False)
    assert list(read_chunks(tmp_path / "run", 3).kept) == [True, True, True]
    assert heap._kept == []


def test_the_workers_keep_the_heap(tmp_path):
    """jobs=2: each worker keeps its heap while it computes."""
    run_chunks(tasks.heap_task, 4, out_dir=tmp_path / "run", fingerprint={"t": 1}, jobs=2,
               progress=False)
    table = read_chunks(tmp_path / "run", 4)
    assert table.kept.all()
