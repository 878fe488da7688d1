"""Toy chunk tasks for tests/test_runner.py (module-level so loky and dask can pickle them)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pandas as pd


def toy_task(i: int, *, seed: int, rows: int) -> pd.DataFrame:
    """Chunk ``i`` of a toy Monte Carlo: ``rows`` runs from the child stream ``(seed, i)``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
    return pd.DataFrame(
        {
            "run": np.arange(i * rows, (i + 1) * rows, dtype=np.int64),
            "depth": rng.normal(1.5, 0.2, size=rows),
            "u": rng.random(rows),
        }
    )


def reference(seed: int, rows: int, n_chunks: int) -> pd.DataFrame:
    """All chunks computed directly, in order (what every run must give back)."""
    frames = [toy_task(i, seed=seed, rows=rows) for i in range(n_chunks)]
    return pd.concat(frames, ignore_index=True)


def slow_task(i: int, *, seed: int, rows: int, delay: float) -> pd.DataFrame:
    """:func:`toy_task` after sleeping ``delay`` seconds."""
    time.sleep(delay)
    return toy_task(i, seed=seed, rows=rows)


def failing_task(i: int, *, seed: int, rows: int, fail_on: int) -> pd.DataFrame:
    """:func:`toy_task`, but chunk ``fail_on`` raises ValueError (a bug in the task)."""
    if i == fail_on:
        raise ValueError(f"toy bug in chunk {i}")
    return toy_task(i, seed=seed, rows=rows)


def failing_or_slow_task(i: int, *, seed: int, rows: int, fail_on: int,
                         delay: float) -> pd.DataFrame:
    """Chunk ``fail_on`` raises ValueError at once; the others are :func:`slow_task`."""
    if i == fail_on:
        raise ValueError(f"toy bug in chunk {i}")
    return slow_task(i, seed=seed, rows=rows, delay=delay)


def dying_task(
    i: int, *, seed: int, rows: int, die_on: int, marker_dir: str, always: bool = False
) -> pd.DataFrame:
    """:func:`toy_task`, but chunk ``die_on`` kills its process with ``os._exit(1)``.

    The first attempt leaves a marker file in ``marker_dir`` (one per attempt); unless
    ``always``, later attempts (the marker exists) compute normally.
    """
    if i == die_on:
        attempts = sorted(Path(marker_dir).glob(f"died-{i}-*"))
        if always or not attempts:
            Path(marker_dir, f"died-{i}-{len(attempts)}-{os.getpid()}").touch()
            time.sleep(0.05)
            os._exit(1)
    return toy_task(i, seed=seed, rows=rows)


def not_a_frame(i: int) -> list:
    """A broken task returning a list."""
    return [i]


def disk_full_task(i: int, *, seed: int, rows: int, full_from: int) -> pd.DataFrame:
    """toy_task, but from chunk ``full_from`` on the disk of this (worker) process is full."""
    import errno

    from spart_uq.runner import store

    if i >= full_from:
        def full(path, data):
            raise OSError(errno.ENOSPC, "No space left on device")
        store._atomic_write = full
    return toy_task(i, seed=seed, rows=rows)


def worker_pid() -> int:
    """The pid of the process running it (a prestarted worker's warm-up)."""
    import os
    return os.getpid()


def record_pid(path) -> None:
    """Warm-up that leaves the worker's pid in ``path``/<pid>."""
    import os
    from pathlib import Path
    (Path(path) / str(os.getpid())).touch()


def pid_task(i: int) -> pd.DataFrame:
    """Chunk i: the pid of the worker that computed it."""
    import os
    return pd.DataFrame({"chunk": [i], "pid": [os.getpid()]})


def raising_warm_up() -> None:
    raise RuntimeError("a warm-up that fails")


def worker_state() -> tuple:
    """(parent pid, preload imported, machine code of the coast kernel loaded) in the
    process running it: what a worker started its first task with."""
    import os
    import sys
    from spart_uq.numerics import kernels
    coast = kernels._compiled.get("fixed_spin_coast")
    return (os.getppid(), "spart_uq.runner.worker_preload" in sys.modules,
            bool(coast is not None and coast.signatures))


def parent_task(i: int) -> pd.DataFrame:
    """Chunk i: the pid of the worker that computed it and of that worker's parent."""
    import os
    return pd.DataFrame({"chunk": [i], "pid": [os.getpid()], "parent": [os.getppid()]})


def heap_task(i: int) -> pd.DataFrame:
    """Chunk ``i``: whether its process keeps freed memory (runner.heap) while it computes."""
    from spart_uq.runner import heap
    return pd.DataFrame({"kept": [bool(heap._kept and heap._kept[0])], "pid": [os.getpid()]})
