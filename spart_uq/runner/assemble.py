"""samples.parquet: every chunk of a run in one parquet file, written while the run goes on."""
from __future__ import annotations

import contextlib
import threading
from pathlib import Path

import pyarrow.parquet as pq

from .errors import ExecutionError
from .reading import chunk_paths
from .store import os_error_reason, parquet_options


class SamplesAssembler:
    """Writes samples.parquet from the chunk files, in index order, in a thread.

    ``ready(i)`` says chunk i is complete on disk; the thread appends chunk
    after chunk as each becomes ready, holding one chunk at a time.  On a clean
    exit of the ``with`` block the thread finishes the file and it is renamed
    into place; on an exception it is stopped and its temporary file removed.
    The file's bytes do not depend on the order in which chunks became ready.
    """

    def __init__(self, folder, n_chunks):
        self.folder, self.n_chunks = Path(folder), n_chunks
        self.path = self.folder / "samples.parquet"
        self.tmp = self.folder / "samples.parquet.tmp"
        self._ready, self._stop, self._error = set(), False, None
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="samples.parquet", daemon=True)

    def ready(self, i):
        with self._cond:
            self._ready.add(i)
            self._cond.notify()

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            with self._cond:
                self._stop = True
                self._cond.notify()
        self._thread.join()
        error = self._error
        if exc_type is None and error is None:
            try:
                self.tmp.replace(self.path)
                return False
            except OSError as e:
                error = e
        with contextlib.suppress(OSError):
            self.tmp.unlink()
        if exc_type is not None:
            return False                          # the caller's own error goes on
        # a failed write, or a chunk file that pyarrow cannot read back
        why = os_error_reason(error) if isinstance(error, OSError) else error
        raise ExecutionError(f"cannot write {self.path}: {why}") from error

    def _run(self):
        writer = None
        try:
            for i, chunk in enumerate(chunk_paths(self.folder, self.n_chunks)):
                with self._cond:
                    self._cond.wait_for(lambda: i in self._ready or self._stop)
                    if self._stop:
                        return
                table = pq.read_table(chunk)
                if writer is None:
                    writer = pq.ParquetWriter(self.tmp, table.schema,
                                              **parquet_options(table.schema))
                writer.write_table(table)
        except BaseException as e:  # reported by __exit__, in the caller's thread
            self._error = e
        finally:
            if writer is not None:
                try:
                    writer.close()
                except OSError as e:
                    self._error = self._error or e
