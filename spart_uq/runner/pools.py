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
from concurrent import futures
import contextlib
import itertools
import os
import signal
import threading
import time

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
    forked).  Left alone where a start method has been chosen already, where
    the platform has no forkserver, or where the program's main module may not be
    imported again in a worker (a script without the ``__main__`` guard,
    :func:`~spart_uq.forkserver.main_is_guarded`): loky's own start method serves
    there.
    """
    from joblib.externals.loky.backend import context

    if not forkserver.available() or context.get_start_method() is not None or \
            not forkserver.main_is_guarded():
        return
    context.set_start_method("forkserver")
    context.get_context("forkserver").set_forkserver_preload(forkserver.PRELOAD)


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

    _drain_prestart(abort=True)
    executor = getattr(reusable_executor, "_executor", None)
    if executor is not None:
        _kill(executor)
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
    first chunk).  Otherwise the warm-up tasks are submitted, one per worker,
    and not waited for.  The forkserver (or loky's resource tracker, which
    loky's own start method needs) and the workers are started in this thread,
    so that they ignore SIGINT as the workers must.
    """
    if workers < 2 or _prestarted:
        return
    _fork_from_server()
    with _children_ignore_sigint():
        _start_servers()
        if forkserver.running():
            # the server preloads what a worker needs and forks one at once when asked,
            # so the first chunks ask for them
            return
        executor = _loky_executor(workers)
        _prestarted.extend(executor.submit(_warm_up, warm, os.getpid())
                           for _ in range(workers))


def _start_servers() -> None:
    """Start the forkserver, if that is the start method, or else loky's resource
    tracker (its own start method's workers report to it) now, in the calling
    thread (see :func:`prestart_workers`)."""
    from joblib.externals.loky.backend import context, resource_tracker

    if context.get_start_method() == "forkserver":
        forkserver.start()
    else:
        resource_tracker.ensure_running()


def _warm_up(warm, parent: int | None = None) -> None:
    _watch_parent(parent)
    from . import store  # noqa: F401  (what every chunk's worker needs)
    if warm is not None:
        with contextlib.suppress(Exception):
            warm()


def _drain_prestart(abort: bool = False) -> None:
    """Wait for the warm-up tasks of :func:`prestart_workers` (the chunks follow
    them on the same workers), or with ``abort`` forget them."""
    jobs = _prestarted[:]
    _prestarted.clear()
    if not abort:
        futures.wait(jobs)   # their errors are ignored: the chunks meet them again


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
    """Chunks evaluated by loky's reusable process executor (joblib's).

    Parameters
    ----------
    workers : int
        Number of worker processes, >= 2 (one runs in-process: :class:`SequentialPool`).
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

    def map_unordered(self, task: Callable, indices: list[int]) -> Iterator[tuple[int, None]]:
        """Yield ``(i, None)`` as chunks are stored; see the module docstring."""
        # One chunk per task and one more queued per worker: a worker that finishes
        # starts its next chunk at once instead of waiting for the parent to write
        # the last one (with one in flight per worker the workers sat idle in turn:
        # docs/benchmarks.md, "Batch runs").  A dead worker is blamed on the running
        # and queued chunks; each is then retried alone, which finds the culprit.
        _drain_prestart()
        _fork_from_server()
        todo, running = iter(indices), {}
        dispatched, returned = [], set()
        executor = _loky_executor(self.workers)
        try:
            while True:
                with _children_ignore_sigint():   # a worker may start with a submission
                    for i in itertools.islice(todo, 2 * self.workers - len(running)):
                        dispatched.append(i)
                        running[self._submit(executor, task, i)] = i
                if not running:
                    return
                done, _ = futures.wait(running, return_when=futures.FIRST_COMPLETED)
                for future in sorted(done, key=running.get):
                    i = running.pop(future)
                    try:
                        stored = future.result()
                    except TerminatedWorkerError as exc:
                        raise WorkerDied(j for j in dispatched if j not in returned) from exc
                    returned.add(i)
                    yield stored
        finally:
            if running:   # stopped early (an error, Ctrl-C): no chunk may land after it
                _kill(executor)

    def run_isolated(self, task: Callable, i: int) -> None:
        """Chunk ``i``, computed and stored alone in a worker process."""
        _drain_prestart()
        _fork_from_server()
        executor = _loky_executor(self.workers)
        with _children_ignore_sigint():  # a replacement worker starts here
            future = self._submit(executor, task, i)
        try:
            return future.result()[1]
        except TerminatedWorkerError as exc:
            raise WorkerDied([i]) from exc

    def _submit(self, executor, task, i):
        # a task may hand each chunk only what it reads (Evaluator.for_chunk): the
        # rows of a large design, not all of it, travel with the chunk
        part = task.for_chunk(i) if hasattr(task, "for_chunk") else task
        return executor.submit(compute_and_store, part, i, self.store_in, self.place,
                               os.getpid())


#: seconds an idle worker waits for the next chunk before it exits (joblib's default)
_IDLE_SECONDS = 300


def _loky_executor(workers: int):
    """loky's reusable executor with ``workers`` workers (a new one after a death).

    loky's, without ``joblib.Parallel`` around it: joblib's temporary-folder
    manager starts loky's resource tracker, an interpreter of its own that
    workers forked from the forkserver, sharing nothing through files, do not
    need.  The warm-up of :func:`prestart_workers` and the pools take the same
    executor (the same arguments), so the chunks run on the warmed workers.
    Workers it starts (a new executor's, or a resized one's) ignore SIGINT
    (:func:`_children_ignore_sigint`).
    """
    from joblib.externals.loky import get_reusable_executor
    with _children_ignore_sigint():
        return get_reusable_executor(max_workers=workers, timeout=_IDLE_SECONDS)


def _kill(executor) -> None:
    """End ``executor``'s workers now, their running chunks unfinished."""
    with contextlib.suppress(Exception), _quiet_manager_thread():
        executor.shutdown(wait=True, kill_workers=True)
