"""Execution layer: chunked, resumable, parallel Monte Carlo runs.

A run is ``n_chunks`` independent chunks, chunk ``i`` being the table returned by a
deterministic ``task(i)``. :func:`run_chunks` computes the chunks missing in an output
folder (in this process, a joblib/loky pool, or a dask cluster) and stores each one
atomically with a checksum as soon as it finishes, so an interrupted run resumes
where it stopped and gives the same numbers as an uninterrupted one, for any number
of workers. :func:`read_chunks` and :func:`iter_chunks` read the results back.

This layer imports nothing else from :mod:`spart_uq`; studies and the command line
build on it.
"""

from .errors import ExecutionError, StaleRunError
from .execute import BACKENDS, RunStats, check_pool_options, run_chunks
from .reading import chunk_paths, count_values, iter_chunks, read_chunks
from .store import completed_chunks

__all__ = [
    "BACKENDS",
    "ExecutionError",
    "RunStats",
    "StaleRunError",
    "check_pool_options",
    "chunk_paths",
    "completed_chunks",
    "count_values",
    "iter_chunks",
    "read_chunks",
    "run_chunks",
]
