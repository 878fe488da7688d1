"""How many CPUs a command may use: the default of ``--jobs`` and of every pool; and
the one BLAS thread of the command line (:func:`one_blas_thread`).

``os.cpu_count()`` counts the machine's CPUs, not those this process may run on:
under ``taskset``, in a batch job bound to some cores (SLURM's cpusets) or in a
container with a cpuset or a CPU quota, a default of ``os.cpu_count()`` workers
would start more processes than there are cores for them, each with its memory.
"""
from __future__ import annotations

import os

__all__ = ["BLAS_THREADS", "affinity_cores", "one_blas_thread", "usable_cores"]


def usable_cores() -> int:
    """The CPUs this process may use, >= 1: ``joblib.cpu_count()`` (the CPUs of its
    affinity mask, within a container's CPU quota; ``LOKY_MAX_CPU_COUNT`` lowers it)."""
    from joblib import cpu_count
    return max(1, int(cpu_count()))


def affinity_cores() -> int:
    """The CPUs of this process's affinity mask (``os.cpu_count()`` where the platform
    has none), >= 1, without importing joblib: for the command line's first decision,
    before its imports (:func:`spart_uq.terminal.main`)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):   # macOS, Windows
        return max(1, os.cpu_count() or 1)


#: The environment variables that set the BLAS libraries' threads (OpenBLAS, as in
#: numpy's and scipy's wheels; MKL; Apple's Accelerate), read when a library loads.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def one_blas_thread(environ=None) -> None:
    """One BLAS thread for the command and every process it starts, where the user
    has not chosen a number (``environ``: default ``os.environ``; before numpy loads).

    The command spreads its work over processes, not BLAS threads. With one BLAS
    thread per core, OpenBLAS splits a long dot product's sum over its threads, so a
    study's last digits would change with the cores it runs on (docs/benchmarks.md,
    "One BLAS thread"); and its idle threads spin after each call, on cores the
    workers need.
    """
    environ = os.environ if environ is None else environ
    for name in BLAS_THREADS:
        environ.setdefault(name, "1")
