"""glibc's malloc told to keep, for the next chunk, the memory that a chunk frees.

A chunk's model runs allocate and free many arrays of one column (100,000 rows
of float64: 800 KB).  glibc's malloc gives such a block back to the kernel when
it is freed (an ``mmap`` above its threshold, or the top of the heap above its
trim threshold), so each chunk's arrays were page-faulted and zero-filled by the
kernel again, in system time the chunk waits for (docs/benchmarks.md, "The heap
a chunk frees, kept").  While a process computes chunks, both
thresholds are raised above a chunk's largest array, so the freed blocks stay in
the heap and are reused.  Nothing changes where the C library is not glibc.
"""
from __future__ import annotations

import ctypes
import sys

__all__ = ["keep_freed_memory", "release_freed_memory"]

# mallopt's parameters (glibc's malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: blocks below this are taken from the heap, not mapped apart: glibc's upper
#: limit for it on 64-bit systems, above a chunk's largest array (a few MB)
MMAP_THRESHOLD = 32 * 2**20
#: free memory at the top of the heap kept rather than returned to the kernel
TRIM_THRESHOLD = 128 * 2**20
#: glibc's default trim threshold, set back by :func:`release_freed_memory`
DEFAULT_TRIM_THRESHOLD = 128 * 2**10

_kept: list = []   # [True] while this process keeps freed memory


def _libc():
    """This process's C library if it has glibc's ``mallopt`` and ``malloc_trim``, else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        mallopt, trim = libc.mallopt, libc.malloc_trim   # glibc: both; musl: neither
    except (OSError, AttributeError):
        return None
    # declared, so that a wrong call is a TypeError here, not a garbage argument in C
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    trim.argtypes, trim.restype = (ctypes.c_size_t,), ctypes.c_int
    return libc


def keep_freed_memory() -> bool:
    """Have this process's malloc keep the blocks it frees for reuse (see the module).

    Returns whether it does.  Called by every process that computes chunks,
    before each chunk; only the first call changes anything.
    """
    if not _kept:
        libc = _libc()
        _kept.append(libc is not None
                     and libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                     and libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1)
    return _kept[0]


def release_freed_memory() -> None:
    """Return this process's free heap to the kernel, now and as it is freed from
    then on (glibc's default trim threshold): for the command's own process after
    it computed the chunks (``--jobs 1``), whose analysis comes next.

    The mmap threshold stays where :func:`keep_freed_memory` put it, where glibc's
    own adjustment takes it after a large block is freed (up to the same limit);
    freed blocks below it are given back with the heap's top.  Does nothing
    unless :func:`keep_freed_memory` took effect.
    """
    if _kept and _kept.pop():
        libc = _libc()
        libc.mallopt(_M_TRIM_THRESHOLD, DEFAULT_TRIM_THRESHOLD)
        libc.malloc_trim(0)
