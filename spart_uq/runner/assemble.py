"""samples.parquet: every chunk of a run as one parquet dataset, built while the run goes on.

``samples.parquet`` is a folder holding ``part-000000.parquet``, ... : chunk i's
file, hard-linked (copied where the file system has no hard links), so no chunk
is encoded twice and the folder costs no disk space of its own.  Parquet readers
take the folder as one table, its files in name order, which is run order::

    pandas.read_parquet("samples.parquet")          # or columns=[...]
    pyarrow.parquet.read_table("samples.parquet")
    pyarrow.dataset.dataset("samples.parquet")      # lazily, e.g. to filter

A column with no null is stored required (``store.required_columns``); a run
resumed over chunks of an earlier spart_uq may hold both kinds of file, which
these readers take as one table all the same (tests/test_required_columns.py).

Re-encoding every chunk into one file took ~45 ms of a 10^5-row chunk's ~180 ms
(docs/benchmarks.md).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import threading
from pathlib import Path

import pyarrow.parquet as pq

from .errors import ExecutionError
from .reading import chunk_paths
from .store import os_error_reason

#: Name of chunk i's file in the samples.parquet folder.
PART_NAME = "part-{:06d}.parquet"


class SamplesAssembler:
    """Builds the samples.parquet folder from the chunk files as each becomes ready.

    ``ready(i)`` says chunk i is complete on disk; its file is linked into a
    temporary folder at once (after its footer is read, to check that its
    columns are chunk 0's: the folder must read as one table).  On a clean exit
    of the ``with`` block, with every chunk linked, the folder replaces any
    earlier samples.parquet (file or folder); on an exception, or a chunk
    missing, the temporary folder is removed.  The folder does not depend on the
    order in which chunks became ready.
    """

    def __init__(self, folder, n_chunks):
        self.folder, self.n_chunks = Path(folder), n_chunks
        self.path = self.folder / "samples.parquet"
        self.tmp = self.folder / "samples.parquet.tmp"
        self._paths = chunk_paths(self.folder, n_chunks)
        self._linked, self._schema, self._error = set(), None, None
        self._lock = threading.Lock()

    def __enter__(self):
        try:
            _remove(self.tmp)
            self.tmp.mkdir(parents=True)
        except OSError as e:
            self._error = e
        return self

    def ready(self, i):
        """Link chunk ``i`` into the folder (errors are raised by the ``with`` block's end)."""
        with self._lock:
            if self._error is not None or i in self._linked:
                return
            try:
                self._link(i)
            except Exception as e:   # reported by __exit__, after the run
                self._error = e

    def _link(self, i):
        source = self._paths[i]
        schema = pq.read_schema(source)
        if self._schema is None:
            self._schema = schema
        elif not schema.equals(self._schema):
            raise ValueError(f"chunk {i}'s columns differ from the other chunks': {source}")
        target = self.tmp / PART_NAME.format(i)
        try:
            os.link(source, target)
        except OSError:                  # no hard links here: the bytes, not re-encoded
            shutil.copyfile(source, target)
        self._linked.add(i)

    def __exit__(self, exc_type, exc, tb):
        error = self._error
        if exc_type is None and error is None:
            missing = sorted(set(range(self.n_chunks)) - self._linked)
            if missing:
                error = ValueError(f"chunks {missing[:5]} were never ready")
            else:
                try:
                    _remove(self.path)
                    self.tmp.replace(self.path)
                    return False
                except OSError as e:
                    error = e
        with contextlib.suppress(OSError):
            _remove(self.tmp)
        if exc_type is not None:
            return False                          # the caller's own error goes on
        # a failed link or write, or a chunk file whose footer cannot be read
        why = os_error_reason(error) if isinstance(error, OSError) else error
        raise ExecutionError(f"cannot write {self.path}: {why}") from error


def _remove(path):
    """Remove a file or a folder at ``path``, if there is one."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
