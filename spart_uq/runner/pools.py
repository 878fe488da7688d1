"""Ways of evaluating chunks: in this process, or in a joblib/loky process pool.

A pool offers two methods, used by :mod:`spart_uq.runner.execute`:

``map_unordered(task, indices)``
    Generator of ``(i, data)`` pairs in completion order, ``data`` being the
    encoded chunk (:func:`~spart_uq.runner.store.encode_chunk`, dask), or None
    where the pool stored it itself (:func:`~spart_uq.runner.store.store_chunk`,
    this module's pools); chunks are submitted in the order of ``indices``. A
    worker process that dies ends the generator with :class:`WorkerDied` naming
    the chunks that may have been on it (loky cannot say which one killed it, so
    all chunks dispatched and not returned).
``run_isolated(task, i)``
    Chunk ``i`` (its data as above) computed alone in a worker process, so that a death can be
    blamed on it; raises :class:`WorkerDied` if that worker dies too.

An exception raised by the task itself propagates unchanged.
The dask pool lives in :mod:`spart_uq.runner.dask_pool`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
import contextlib
import os
import signal
import threading
import time
import warnings

import joblib
from joblib.externals.loky.process_executor import TerminatedWorkerError

from .. import forkserver
from .heap import keep_freed_memory, release_freed_memory
from .store import chunk_table, encode_chunk, store_chunk

__all__ = ["LokyPool", "SequentialPool", "WorkerDied", "compute_chunk", "end_workers",
           "prestart_workers"]

#: the warm-up tasks of :func:`prestart_workers`, until a pool or end_workers() drains them
_prestarted: list = []


def _fork_from_server() -> None:
    """Have loky start its workers from the forkserver of :mod:`spart_uq.forkserver`.

    loky's default start method runs a fresh interpreter per worker, which then
    imports numpy, pyarrow and numba and loads the kernels, each worker
    on its own, and on two cores that competes with the command's own work.  The
    forkserver does that once and forks each worker from itself (loky still
    watches the workers, so a dead one is detected as before).  The server is
    a fresh interpreter too (nothing of this process's threads or state is
    forked).  Left alone where a start method has been chosen already, or
    where the platform has no forkserver.
    """
    from joblib.externals.loky.backend import context

    if not forkserver.available() or context.get_start_method() is not None:
        return
    context.set_start_method("forkserver")
    context.get_context("forkserver").set_forkserver_preload(forkserver.PRELOAD)


@contextlib.contextmanager
def _closing_quietly(results) -> Iterator:
    """Close a joblib result generator, without joblib's warning about the tasks an
    early stop leaves unused (we stop early only to raise an error of our own)."""
    try:
        yield results
    finally:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r".*tasks .*(executed|processed)")
            results.close()


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Worker processes started in this block ignore SIGINT.

    Ctrl-C reaches the whole process group.  The parent turns it into one line
    and ends the workers itself; workers hit by it while starting up printed
    tracebacks of their own.  An ignored SIGINT is inherited through fork and
    exec (and Python then installs no KeyboardInterrupt handler), whereas a
    handler is not, so the parent ignores SIGINT while it starts them: a Ctrl-C
    in that fraction of a second is lost (press it again).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def end_workers() -> None:
    """End loky's worker processes now (they are kept for reuse between runs).

    Called when the command ends, and at once on Ctrl-C or SIGTERM: left alone,
    interpreter exit waits for each worker to shut down by itself (8 s after a
    study on this 2-core machine), and a killed parent leaves them running,
    holding its stderr open.  Killing them is safe: finished chunks are on
    disk, unfinished ones leave only temporary files.
    """
    from joblib.externals.loky import reusable_executor

    for job in _prestarted:
        job.abort.set()
    for _ in range(2):   # again after the warm-up's thread: it may have started workers meanwhile
        executor = getattr(reusable_executor, "_executor", None)
        if executor is not None:
            with contextlib.suppress(Exception), _quiet_manager_thread():
                executor.shutdown(wait=True, kill_workers=True)
        _drain_prestart(abort=True)
    forkserver.stop()   # its preloaded modules are not needed after the last pool


@contextlib.contextmanager
def _quiet_manager_thread() -> Iterator[None]:
    """Killed while tasks were still waiting to be handed to its workers (a
    prestarted pool's warm-up, when a trial run fails), loky's manager thread
    may die on a KeyError, and Python prints its traceback.  The pool is being
    ended on purpose: that one exception of that thread is not reported."""
    previous = threading.excepthook

    def hook(args):
        thread = getattr(args.thread, "name", "")
        if not (thread == "ExecutorManagerThread" and issubclass(args.exc_type, KeyError)):
            previous(args)

    threading.excepthook = hook
    try:
        yield
    finally:
        threading.excepthook = previous


def prestart_workers(workers: int, warm: Callable | None = None) -> None:
    """Start ``workers`` loky worker processes now, without waiting for them.

    A worker needs numpy, pyarrow, numba and the kernels before its first
    chunk; started here, that overlaps whatever the caller does next (the
    trial run, the design) instead of delaying the first chunk.  The pool of
    :class:`LokyPool` is loky's reusable executor, so the chunks then run on
    these workers.  ``warm()``, if given, runs once in the workers (e.g.
    loading the kernels a study will use); its errors are ignored, the chunks
    meet them again.  Does nothing for ``workers < 2`` or when already started.

    Where the workers come from the forkserver (:func:`_fork_from_server`), this
    only starts the server, which preloads the modules and the default kernels
    meanwhile, and ``warm`` is not run (a variant's other kernels load with its
    first chunk).  Otherwise the workers are asked for from a thread.  The
    forkserver and loky's resource tracker are started in this thread, so that
    they ignore SIGINT as the workers must.
    """
    if workers < 2 or _prestarted:
        return
    _fork_from_server()
    with _children_ignore_sigint():
        _start_servers()
    if forkserver.running():
        # the server preloads what a worker needs and forks one at once when asked, so
        # the first chunks ask for them; a thread asking now would wait behind this
        # one's hold on the interpreter (the design) and get them later, not sooner
        return
    job = _WarmUp(workers, warm, os.getpid())
    _prestarted.append(job)
    job.start()


def _start_servers() -> None:
    """Start loky's resource tracker and the forkserver (if that is the start
    method) now, in the calling thread (see :func:`prestart_workers`)."""
    from joblib.externals.loky.backend import context, resource_tracker

    resource_tracker.ensure_running()
    if context.get_start_method() == "forkserver":
        forkserver.start()


class _WarmUp(threading.Thread):
    """The warm-up tasks of :func:`prestart_workers`, submitted and waited for in
    a thread of their own (joblib wants its generator consumed where it was
    made); ``abort`` makes it stop waiting."""

    def __init__(self, workers, warm, parent):
        super().__init__(name="prestart-workers", daemon=True)
        self.args_, self.abort = (workers, warm, parent), threading.Event()

    def run(self):
        workers, warm, parent = self.args_
        with contextlib.suppress(Exception):   # the pool meets the error again
            results = joblib.Parallel(
                n_jobs=workers, backend="loky", max_nbytes=None,
                return_as="generator_unordered", batch_size=1)(
                joblib.delayed(_warm_up)(warm, parent) for _ in range(workers))
            with _closing_quietly(results):
                for _ in results:
                    if self.abort.is_set():
                        break


def _warm_up(warm, parent: int | None = None) -> None:
    _watch_parent(parent)
    from . import store  # noqa: F401  (what every chunk's worker needs)
    if warm is not None:
        with contextlib.suppress(Exception):
            warm()


def _drain_prestart(abort: bool = False) -> None:
    """Wait for the warm-up tasks of :func:`prestart_workers` (the pool starts
    once the workers are up), or with ``abort`` only for their thread to stop."""
    while _prestarted:
        job = _prestarted.pop()
        if abort:
            job.abort.set()
        job.join()


class WorkerDied(Exception):
    """Internal: the worker process computing some chunks died.

    Attributes
    ----------
    chunks : list of int
        Chunks that were on the dead worker (or, for loky, on any worker).
    """

    def __init__(self, chunks: Iterable[int]):
        self.chunks = sorted(chunks)
        super().__init__(f"worker died while computing chunks {self.chunks}")


def compute_chunk(task: Callable, i: int) -> tuple[int, bytes]:
    """Evaluate ``task(i)`` and encode it (runs in a dask worker, which sends the bytes back).

    Returns
    -------
    (int, bytes)
        The chunk index and the parquet bytes of its table.
    """
    keep_freed_memory()
    return i, encode_chunk(chunk_table(task, i), i)


_watched: list = []   # the parent pid this worker process watches (set once)


def _watch_parent(parent: int | None) -> None:
    """In a worker process: exit at once when ``parent`` is gone.

    A parent killed with SIGKILL cannot end its workers, and loky's would wait
    idle for their timeout, holding their memory (a prestarted pool exists from
    the command's start).  A daemon thread polls twice a second and ends the
    worker when ``parent`` no longer exists or the worker's own parent changes:
    a worker forked by the forkserver (:func:`_fork_from_server`) is the
    server's child, and the server exits when the command's end closes its
    pipe, even where the command lingers as a zombie.  Chunks are stored
    atomically, so a worker ended mid-chunk leaves only a temporary file.
    """
    if parent is None or _watched or os.getpid() == parent:
        return
    _watched.append(parent)
    spawner = os.getppid()

    def watch():
        while os.getppid() == spawner and _exists(parent):
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):   # gone, or its number reused by another user
        return False
    return True


def compute_and_store(task: Callable, i: int, out_dir, place=None,
                      parent: int | None = None) -> tuple[int, None]:
    """Evaluate, encode and store chunk ``i`` atomically from the worker itself
    (``place``: where it belongs, :class:`~spart_uq.runner.store.ChunkPlace`).

    Saves the parent the transfer, checksum and write of every chunk, which on
    a 2-core machine took CPU from the workers.  ``parent``: the pid of the
    process that started the pool, which the worker then watches
    (:func:`_watch_parent`).  Returns ``(i, None)``.
    """
    _watch_parent(parent)
    keep_freed_memory()
    store_chunk(out_dir, i, chunk_table(task, i), place)
    return i, None


class SequentialPool:
    """Chunks evaluated one after another in the calling process (``jobs=1``),
    each stored in ``store_in`` as it is computed.

    There is no fault isolation: a task that kills its process kills the run.
    """

    name = "sequential"
    workers = 1

    def __init__(self, store_in, place=None):
        self.store_in = store_in  # folder the chunks are stored in
        self.place = place        # where they belong (ChunkPlace), for their sidecars

    def map_unordered(self, task: Callable, indices: list[int]) -> Iterator[tuple[int, None]]:
        """Yield ``(i, None)`` for each index in order, once the chunk is stored."""
        try:
            for i in indices:
                yield compute_and_store(task, i, self.store_in, self.place)
        finally:   # the analysis after the chunks, in this process, frees its memory
            release_freed_memory()

    def run_isolated(self, task: Callable, i: int) -> None:  # pragma: no cover
        """Not reachable: a sequential run never sees a worker die."""
        return compute_and_store(task, i, self.store_in, self.place)[1]


class LokyPool:
    """Chunks evaluated by ``joblib.Parallel`` on the loky backend.

    Parameters
    ----------
    workers : int
        Number of worker processes, >= 2 (with 1, joblib would run in-process).
    store_in : path
        Folder the workers store their chunks in themselves.
    place : ChunkPlace, optional
        Where the chunks belong (written into their sidecars).
    """

    name = "loky"

    def __init__(self, workers: int, store_in, place=None):
        self.workers = max(int(workers), 2)
        self.store_in = store_in
        self.place = place

    def _call(self, task, i):
        # a task may hand each chunk only what it reads (Evaluator.for_chunk): the
        # rows of a large design, not all of it, travel with the chunk
        part = task.for_chunk(i) if hasattr(task, "for_chunk") else task
        return joblib.delayed(compute_and_store)(part, i, self.store_in, self.place,
                                                 os.getpid())

    def map_unordered(self, task: Callable, indices: list[int]) -> Iterator[tuple[int, None]]:
        """Yield ``(i, None)`` as chunks are stored; see the module docstring."""
        dispatched: list[int] = []
        returned: set[int] = set()

        def calls():
            for i in indices:
                dispatched.append(i)
                yield self._call(task, i)

        # One chunk per batch and one more queued per worker: a worker that finishes
        # starts its next chunk at once instead of waiting for the parent to write
        # the last one (with pre_dispatch="n_jobs" the workers sat idle in turn:
        # docs/benchmarks.md, "Batch runs").  A dead worker is blamed on the running and queued chunks;
        # each is then retried alone, which finds the culprit.
        _drain_prestart()
        _fork_from_server()
        with _children_ignore_sigint():  # the pool's workers start here
            results = self._parallel(pre_dispatch="2*n_jobs")(calls())
        try:
            with _closing_quietly(results):
                for i, data in results:
                    returned.add(i)
                    yield i, data
        except TerminatedWorkerError as exc:
            raise WorkerDied(i for i in dispatched if i not in returned) from exc

    def run_isolated(self, task: Callable, i: int) -> None:
        """Chunk ``i``, computed and stored alone in a worker process."""
        _drain_prestart()
        _fork_from_server()
        try:
            with _children_ignore_sigint():  # a replacement worker may start here
                results = self._parallel()([self._call(task, i)])
            ((_, data),) = results
        except TerminatedWorkerError as exc:
            raise WorkerDied([i]) from exc
        return data

    def _parallel(self, **options) -> joblib.Parallel:
        """A ``joblib.Parallel`` yielding results as they complete."""
        # max_nbytes=None: arrays travel pickled with their task, not through
        # joblib's memory-mapped files, whose reference counts loky's resource
        # tracker cannot follow in workers forked by the forkserver
        return joblib.Parallel(
            n_jobs=self.workers,
            backend="loky",
            return_as="generator_unordered",
            batch_size=1,
            max_nbytes=None,
            **options,
        )
