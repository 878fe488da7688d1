"""The columns an analysis reads, gathered from each chunk's file as the run stores it.

After the last chunk, an analysis used to read its columns back from every chunk
file (the outputs of 10^7 runs: 100 files, 160 MB) and count the status column
in a second pass, while the cores had nothing else to do.  A
:class:`ColumnGatherer` reads them from each file as soon as it is stored, from
the page cache, while the other chunks are still being computed, into arrays of
all the runs; the analysis then finds them in memory.  The numbers are the same:
the same values, in run order (tests/test_gather.py).
"""
from __future__ import annotations

import threading

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .reading import add_counts, chunk_paths, value_counts

__all__ = ["ColumnGatherer"]


class ColumnGatherer:
    """Columns of every run, gathered chunk by chunk while the run goes on.

    Parameters
    ----------
    folder : path
        Output folder of the run (its ``chunks/``).
    n_chunks, rows_per_chunk, n_rows : int
        The run's chunks; chunk ``i`` holds runs ``i * rows_per_chunk`` on,
        ``rows_per_chunk`` of them but the last.
    columns : sequence of str
        Numeric columns to gather (floats or integers, no nulls).
    count : str, optional
        A column whose values are counted instead (the runs' status).

    ``ready(i)`` (an ``on_chunk`` of :func:`~.execute.run_chunks`) takes chunk
    ``i``, in any order.  Anything unexpected -- a chunk of another length, a
    column missing, of another type, not numeric or holding a null, a file that
    cannot be read -- makes it give up: :meth:`frame` and :meth:`counts` then
    return None, and the caller reads the chunks as before, meeting any error
    there with its message.
    """

    def __init__(self, folder, n_chunks, rows_per_chunk, n_rows, columns, count=None):
        self._paths = chunk_paths(folder, n_chunks)
        self.rows_per_chunk, self.n_rows = int(rows_per_chunk), int(n_rows)
        self.columns, self.count = list(columns), count
        self._arrays: dict = {}
        self._counts: dict = {}     # chunk -> value_counts pairs, merged in chunk order
        self._done: set = set()
        self._failed = False
        self._lock = threading.Lock()

    def ready(self, i):
        """Gather chunk ``i``'s columns (a chunk met twice is taken once)."""
        with self._lock:
            if self._failed or i in self._done:
                return
            try:
                self._gather(i)
            except Exception:   # any: the reading after the run meets it again, and says it
                self._give_up()

    def _gather(self, i):
        start = i * self.rows_per_chunk
        rows = min(self.rows_per_chunk, self.n_rows - start)
        wanted = self.columns + ([self.count] if self.count else [])
        parquet = pq.ParquetFile(self._paths[i])
        if not set(wanted) <= set(parquet.schema_arrow.names):
            return self._give_up()
        # one thread: the other cores are computing the run's next chunks
        table = parquet.read(columns=wanted, use_threads=False, use_pandas_metadata=False)
        if table.num_rows != rows:
            return self._give_up()
        for name in self.columns:
            column = table.column(name)
            kind = column.type
            if column.null_count or not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
                return self._give_up()
            values = column.to_numpy()
            target = self._arrays.get(name)
            if target is None:
                target = self._arrays[name] = np.empty(self.n_rows, values.dtype)
            elif target.dtype != values.dtype:
                return self._give_up()
            target[start:start + rows] = values
        if self.count:
            self._counts[i] = value_counts(table.column(self.count))
        self._done.add(i)

    def _give_up(self):
        self._failed = True
        self._arrays.clear()
        self._counts.clear()

    def complete(self) -> bool:
        """Whether every chunk was gathered."""
        return not self._failed and len(self._done) == len(self._paths)

    def frame(self, columns):
        """The runs' ``columns`` as a DataFrame in run order, as
        :func:`~.reading.read_chunks` gives them, or None if some chunk or
        column was not gathered.  The arrays are not copied."""
        if not self.complete() or not set(columns) <= set(self._arrays):
            return None
        import pandas as pd
        return pd.DataFrame({c: self._arrays[c] for c in columns}, copy=False)

    def counts(self):
        """{value: count} of the ``count`` column, as :func:`~.reading.count_values`
        gives it, or None if not every chunk was gathered."""
        if not self.complete() or not self.count:
            return None
        counts: dict = {}
        for i in range(len(self._paths)):
            add_counts(counts, self._counts[i])
        return counts
