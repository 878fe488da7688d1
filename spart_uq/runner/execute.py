"""Run a chunked computation in parallel, resumably: :func:`run_chunks`."""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from ..cores import usable_cores
from .dask_pool import dask_pool, require_dask
from .errors import ExecutionError
from .pools import LokyPool, SequentialPool, WorkerDied
from .store import ChunkPlace, chunk_state, chunks_dir, folder_lock, prepare_folder, write_chunk

__all__ = ["BACKENDS", "RunStats", "check_pool_options", "run_chunks"]

BACKENDS = ("loky", "dask")
#: A dask scheduler's address: [protocol://]host:port (host a name, IPv4 or [IPv6])
_SCHEDULER = re.compile(r"((tcp|tls|ucx|ws|wss)://)?([A-Za-z0-9._-]+|\[[0-9A-Fa-f:.]+\]):\d{1,5}/?")


@dataclass
class RunStats:
    """What one call of :func:`run_chunks` did.

    Attributes
    ----------
    n_chunks : int
        Chunks of the run (done before or now).
    computed : list of int
        Chunks computed in this call, ascending (includes recomputed ones).
    reused : int
        Chunks found complete on disk and not recomputed.
    recomputed_corrupt : list of int
        Chunks found damaged or partial on disk and computed again, ascending.
    recomputed_foreign : list of int
        Chunks found intact but out of place (their sidecar names another chunk
        index, row range or run: copied or swapped files) and computed again.
    retried : list of int
        Chunks computed a second time, each alone, because a worker process died
        while they were on it (loky cannot tell which chunk killed a worker, so
        all chunks dispatched and unfinished at that moment are retried).
    seconds : float
        Wall-clock time of the call [s].
    backend : str
        ``"sequential"`` (``jobs=1``), ``"loky"`` or ``"dask"``; ``""`` if nothing ran.
    jobs : int
        Worker processes (dask: worker threads of the cluster); 0 if nothing ran.
    """

    n_chunks: int
    computed: list[int] = field(default_factory=list)
    reused: int = 0
    recomputed_corrupt: list[int] = field(default_factory=list)
    recomputed_foreign: list[int] = field(default_factory=list)
    retried: list[int] = field(default_factory=list)
    seconds: float = 0.0
    backend: str = ""
    jobs: int = 0


def run_chunks(
    task: Callable,
    n_chunks: int,
    *,
    out_dir: str | os.PathLike,
    fingerprint: dict,
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    fresh: bool = False,
    progress: bool = True,
    rows_per_chunk: int | None = None,
    desc: str = "chunks",
    on_chunk: Callable[[int], None] | None = None,
) -> RunStats:
    """Compute the chunks missing in ``out_dir`` and store each as it finishes.

    Parameters
    ----------
    task : callable, picklable
        ``task(i) -> pandas.DataFrame`` for ``0 <= i < n_chunks``, deterministic in
        ``i`` (so that any worker count gives the same tables).  A task with a
        ``table(i)`` method is asked for that instead: a pyarrow Table of the same
        chunk (:func:`~spart_uq.runner.store.chunk_table`).
    n_chunks : int
        Number of chunks, >= 1.
    out_dir : path, keyword-only
        Output folder; chunks go to ``out_dir/chunks`` (see :mod:`.store`).
    fingerprint : dict, keyword-only
        JSON-serialisable identity of the run (study hash, seed, n_chunks,
        rows_per_chunk, ...), kept in ``chunks/manifest.json``.
    jobs : int, optional
        Workers, >= 1. None: the CPUs this process may use
        (:func:`spart_uq.cores.usable_cores`). 1 with ``backend="loky"``: run in
        this process, without a pool.
    backend : {"loky", "dask"}
        joblib's loky process pool, or a dask.distributed cluster.
    scheduler : str, optional
        dask only: address of a running scheduler. Without it a LocalCluster of
        ``jobs`` processes is started and closed at the end.
    fresh : bool
        Delete existing chunks first.
    progress : bool
        Show a progress bar on stderr.
    rows_per_chunk : int, optional
        Rows (Monte Carlo runs) per chunk, >= 1; shows runs/s in the progress bar.
    desc : str
        Label of the progress bar.
    on_chunk : callable, optional
        ``on_chunk(i)``, called in this process once chunk ``i`` is complete on
        disk: first for each chunk found complete, in index order, then for each
        as it is stored (e.g. to assemble the chunks while the others run).

    Returns
    -------
    RunStats

    Raises
    ------
    StaleRunError
        ``out_dir`` holds chunks of another fingerprint (and not ``fresh``).
    ExecutionError
        Output not writable, a chunk's worker died twice, dask missing or its
        scheduler unreachable or lost. Finished chunks stay on disk.
    Exception
        Whatever ``task`` raises, unchanged (after storing the finished chunks).
    """
    _check_options(task, n_chunks, fingerprint, jobs, backend, scheduler, rows_per_chunk)
    start = time.perf_counter()
    workers = jobs if jobs is not None else usable_cores()
    place = ChunkPlace.of(fingerprint, rows_per_chunk)
    with folder_lock(out_dir):
        prepare_folder(out_dir, fingerprint, fresh=fresh)
        states = [chunk_state(out_dir, i, place) for i in range(n_chunks)]
        missing = [i for i, s in enumerate(states) if s != "done"]
        stats = RunStats(
            n_chunks=n_chunks,
            reused=n_chunks - len(missing),
            recomputed_corrupt=[i for i, s in enumerate(states) if s == "corrupt"],
            recomputed_foreign=[i for i, s in enumerate(states) if s == "foreign"],
        )
        if on_chunk is not None:
            for i, s in enumerate(states):
                if s == "done":
                    on_chunk(i)
        if missing:
            # here, not at the top: the worker processes import this module (through the
            # package) and never show a bar
            from tqdm import tqdm
            with _open_pool(backend, scheduler, min(workers, len(missing)), out_dir,
                            place) as pool:
                stats.backend, stats.jobs = pool.name, pool.workers
                with tqdm(
                    total=n_chunks, initial=stats.reused, desc=desc, unit="chunk",
                    disable=not progress, file=sys.stderr, dynamic_ncols=True,
                ) as bar:
                    recorder = _Recorder(out_dir, bar, rows_per_chunk, on_chunk, place)
                    stats.retried = _execute(pool, task, missing, recorder)
            stats.computed = sorted(recorder.done)
    stats.seconds = time.perf_counter() - start
    return stats


class _Recorder:
    """Writes finished chunks and advances the progress bar."""

    def __init__(self, out_dir, bar, rows_per_chunk: int | None, on_chunk=None, place=None):
        self.out_dir = out_dir
        self.place = place
        self.bar = bar
        self.rows_per_chunk = rows_per_chunk
        self.on_chunk = on_chunk
        self.done: set[int] = set()
        self._start = time.perf_counter()

    def store(self, i: int, data: bytes | None) -> None:
        """Write chunk ``i`` (atomically; None: a worker stored it already) and count it."""
        if data is not None:
            write_chunk(self.out_dir, i, data, self.place)
        self.done.add(i)
        if self.on_chunk is not None:
            self.on_chunk(i)
        if self.rows_per_chunk:
            rate = len(self.done) * self.rows_per_chunk / (time.perf_counter() - self._start)
            self.bar.set_postfix_str(f"{self.bar.format_sizeof(rate)} runs/s", refresh=False)
        self.bar.update(1)


def _execute(pool, task: Callable, pending: list[int], recorder: _Recorder) -> list[int]:
    """Compute ``pending`` chunks on ``pool``, retrying those on dead workers once.

    Each chunk that was on a worker when it died is computed again, alone, so that
    a second death is blamed on the right chunk; then the rest continue in parallel.

    Returns
    -------
    list of int
        The chunks that were retried, in retry order.
    """
    retried: list[int] = []
    while pending:
        try:
            with contextlib.closing(pool.map_unordered(task, pending)) as results:
                for i, data in results:
                    recorder.store(i, data)
        except WorkerDied as died:
            for i in died.chunks:
                retried.append(i)
                recorder.store(i, _retry(pool, task, i, recorder.out_dir))
        pending = [i for i in pending if i not in recorder.done]
    return retried


def _retry(pool, task: Callable, i: int, out_dir) -> bytes | None:
    """Chunk ``i`` computed alone after its worker died; ExecutionError if it dies again."""
    try:
        return pool.run_isolated(task, i)
    except WorkerDied:
        raise ExecutionError(
            f"the worker process died twice while computing chunk {i} (killed by the "
            f"system, e.g. out of memory, or crashed); finished chunks are kept in "
            f"{chunks_dir(out_dir)}"
        ) from None


@contextlib.contextmanager
def _open_pool(backend: str, scheduler: str | None, workers: int, out_dir,
               place=None) -> Iterator:
    """The pool for ``backend`` with ``workers`` processes, closed on exit.

    Local loky workers share this machine's disk and store their chunks
    themselves, as does a run in this process; dask workers may be elsewhere
    and send the bytes back.
    """
    if backend == "dask":
        with dask_pool(scheduler=scheduler, workers=workers) as pool:
            yield pool
    elif workers == 1:
        yield SequentialPool(store_in=out_dir, place=place)
    else:
        yield LokyPool(workers, store_in=out_dir, place=place)


def check_pool_options(jobs, backend, scheduler) -> None:
    """Validate the pool arguments of :func:`run_chunks` (TypeError / ValueError), and
    that dask is installed for backend 'dask' (ExecutionError): before a run with
    ``fresh`` deletes anything."""
    if jobs is not None:
        _check_count("jobs", jobs)
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if scheduler is not None and backend != "dask":
        raise ValueError(f"scheduler is only used with backend='dask', got backend={backend!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise TypeError(f"scheduler must be an address string, got {type(scheduler).__name__}")
    if scheduler is not None and not _SCHEDULER.fullmatch(scheduler):
        # checked here: distributed would retry such an address until its timeout,
        # then print a traceback from Client.__del__ (GH issue 20)
        raise ValueError(f"--scheduler: {scheduler!r} is not a scheduler address; expected "
                         "[PROTOCOL://]HOST:PORT, e.g. tcp://10.0.0.5:8786")
    if backend == "dask":
        require_dask()


def _check_options(task, n_chunks, fingerprint, jobs, backend, scheduler, rows_per_chunk) -> None:
    """Validate the arguments of :func:`run_chunks` (TypeError / ValueError)."""
    if not callable(task):
        raise TypeError(f"task must be callable, got {type(task).__name__}")
    _check_count("n_chunks", n_chunks)
    if rows_per_chunk is not None:
        _check_count("rows_per_chunk", rows_per_chunk)
    check_pool_options(jobs, backend, scheduler)
    if not isinstance(fingerprint, dict):
        raise TypeError(f"fingerprint must be a dict, got {type(fingerprint).__name__}")
    try:
        json.dumps(fingerprint)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"fingerprint must be JSON-serialisable: {exc}") from None


def _check_count(name: str, value) -> None:
    """``value`` must be an int >= 1."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be >= 1, got {value}")
