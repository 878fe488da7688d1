"""Chunks evaluated on a dask.distributed cluster (optional dependency).

Why the distributed client API and not ``joblib.parallel_config(backend="dask")``:
with joblib 1.6 / distributed 2026.11, once a task ends in ``KilledWorker`` (its
worker died more often than ``distributed.scheduler.allowed-failures``),
``joblib.Parallel`` waits forever: joblib's dask backend only calls its completion
callback for tasks that return, so the error never reaches the caller. Submitting
futures ourselves keeps the same chunks, order and results, and lets a dead worker
or a lost scheduler turn into a clear error.

The pool offers the methods described in :mod:`spart_uq.runner.pools`. dask
attributes a death to the tasks that were on the dead worker, so only those are
retried. A cluster started here does not retry by itself
(``distributed.scheduler.allowed-failures = 0``); a cluster joined through
``scheduler`` uses its own setting (dask's default: 3 retries) before ours.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable, Iterator

from .errors import ExecutionError
from .pools import WorkerDied, compute_chunk

__all__ = ["CONNECT_TIMEOUT_S", "DaskPool", "dask_pool", "require_dask"]

CONNECT_TIMEOUT_S = 10.0  # [s] wait for a scheduler to answer, or for its first worker
_MISSING = "backend 'dask' needs the optional extra: pip install 'spart_uq[dask]'"
_IN_FLIGHT_PER_WORKER = 2  # chunks submitted ahead per worker thread


def require_dask() -> None:
    """Raise ExecutionError (how to install it) if dask.distributed is missing."""
    _import_distributed()


def _import_distributed():
    """The ``distributed`` module, or ExecutionError if dask is not installed."""
    try:
        import distributed
    except ImportError:
        raise ExecutionError(_MISSING) from None
    return distributed


@contextlib.contextmanager
def dask_pool(*, scheduler: str | None, workers: int) -> Iterator["DaskPool"]:
    """A :class:`DaskPool` on an existing cluster, or on a LocalCluster started here.

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler (``tcp://host:8786``). None: start a
        ``LocalCluster`` of ``workers`` single-threaded processes, closed on exit
        (also on error).
    workers : int
        Worker processes of the local cluster, >= 1 (ignored with ``scheduler``).

    Raises
    ------
    ExecutionError
        If dask is not installed, or the scheduler does not answer within
        :data:`CONNECT_TIMEOUT_S` or has no worker.
    """
    distributed = _import_distributed()
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            import dask

            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None,
                )
            stack.callback(cluster.close)
            address = cluster.scheduler_address
        else:
            address = scheduler
        client = _connect(distributed, address)
        stack.callback(client.close)
        yield DaskPool(client, address)


def _connect(distributed, address: str):
    """A client of ``address`` with at least one worker, or ExecutionError."""
    _resolve(address)
    try:
        client = distributed.Client(
            address, timeout=CONNECT_TIMEOUT_S, set_as_default=False
        )
    except (OSError, TimeoutError):
        raise ExecutionError(
            f"cannot reach the dask scheduler at {address} (no answer within "
            f"{CONNECT_TIMEOUT_S:g} s); check --scheduler or start the cluster"
        ) from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError):
        client.close()
        raise ExecutionError(
            f"the dask scheduler at {address} has no workers "
            f"(none joined within {CONNECT_TIMEOUT_S:g} s)"
        ) from None
    return client


def _resolve(address: str) -> None:
    """ExecutionError at once for a host name that does not resolve (distributed
    would retry it for the whole timeout)."""
    import socket

    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    try:
        socket.getaddrinfo(host, None)
    except (socket.gaierror, UnicodeError):
        raise ExecutionError(f"cannot reach the dask scheduler at {address}: unknown host "
                             f"{host!r}; check --scheduler") from None


class DaskPool:
    """Chunks evaluated as futures on a connected ``distributed.Client``."""

    name = "dask"

    def __init__(self, client, address: str):
        self.client = client
        self.address = address
        self.workers = max(sum(client.nthreads().values()), 1)
        self._token = uuid.uuid4().hex[:8]

    def map_unordered(self, task: Callable, indices: list[int]) -> Iterator[tuple[int, bytes]]:
        """Yield ``(i, data)`` as chunks finish; chunks on dead workers are
        collected and reported by one :class:`WorkerDied` at the end."""
        from distributed import as_completed

        pending = iter(indices)
        on_cluster: dict = {}  # future -> chunk index
        finished = as_completed(loop=self.client.loop)
        # The task goes with every chunk rather than being scattered once: scattered
        # data dies with the worker holding it, and would take every chunk with it.
        for _ in range(_IN_FLIGHT_PER_WORKER * self.workers):
            self._submit_next(task, pending, on_cluster, finished)
        died = []
        try:
            for future in finished:
                i = on_cluster.pop(future)
                worker_died = self._worker_died(future, i)
                self._submit_next(task, pending, on_cluster, finished)
                if worker_died:
                    died.append(i)
                else:
                    yield self._fetch(future, i)
        finally:
            if on_cluster and self.client.status == "running":
                self.client.cancel(list(on_cluster))
        if died:
            raise WorkerDied(died)

    def run_isolated(self, task: Callable, i: int) -> bytes:
        """Encoded chunk ``i``, computed alone (one future, waited for)."""
        from concurrent.futures import CancelledError

        from distributed import KilledWorker

        future = self.client.submit(compute_chunk, task, i, pure=False, key=self._key(i, "retry"))
        try:
            return future.result()[1]
        except KilledWorker:
            raise WorkerDied([i]) from None
        except CancelledError:
            raise self._lost(i) from None

    def _submit_next(self, task: Callable, pending, on_cluster: dict, finished) -> None:
        """Submit the next chunk of ``pending``, if any."""
        i = next(pending, None)
        if i is None:
            return
        future = self.client.submit(compute_chunk, task, i, pure=False, key=self._key(i))
        on_cluster[future] = i
        finished.add(future)

    def _worker_died(self, future, i: int) -> bool:
        """Whether finished ``future`` failed because its worker died.

        Raises the task's own exception (with its traceback) if it raised one, and
        ExecutionError if the scheduler dropped the future.
        """
        from distributed import KilledWorker

        if future.status in ("cancelled", "lost"):
            raise self._lost(i)
        if future.status == "error":
            if isinstance(future.exception(), KilledWorker):
                return True
            future.result()  # re-raises the task's exception
        return False

    def _fetch(self, future, i: int) -> tuple[int, bytes]:
        """Result of a finished future; a transport failure means the scheduler is lost."""
        from concurrent.futures import CancelledError

        try:
            return future.result()
        except (OSError, CancelledError, TimeoutError) as exc:
            raise self._lost(i) from exc

    def _lost(self, i: int) -> ExecutionError:
        """Error for a chunk the scheduler dropped (connection lost, or cancelled)."""
        return ExecutionError(
            f"lost the dask scheduler at {self.address} while chunk {i} was running "
            "(or it was cancelled there); finished chunks are kept, rerun to resume"
        )

    def _key(self, i: int, kind: str = "chunk") -> str:
        """Readable, unique dask key of a chunk's future."""
        return f"spart-{kind}-{i:06d}-{self._token}-{uuid.uuid4().hex[:8]}"
