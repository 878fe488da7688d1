"""Exceptions raised by the execution layer.

Both carry a one-line message written for the person running a study: the command
line prints ``str(exc)`` and exits with status 2, without a traceback.
"""

from __future__ import annotations

__all__ = ["ExecutionError", "StaleRunError"]


class ExecutionError(RuntimeError):
    """A run could not be carried out for a reason outside the computation itself.

    Examples: the output folder cannot be written (read-only, disk full), a worker
    process died twice on the same chunk, the dask scheduler is unreachable.
    Exceptions raised by the task itself are *not* wrapped in this class; they are
    bugs and propagate unchanged.
    """


class StaleRunError(ExecutionError):
    """The output folder holds chunks of a different study, seed or chunking."""
