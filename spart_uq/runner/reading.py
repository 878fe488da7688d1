"""Reading the chunks of a finished run back, whole or one chunk at a time."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .errors import ExecutionError
from .store import checksum_path, chunk_path

if TYPE_CHECKING:   # pyarrow's to_pandas imports it; the workers never do (worker_preload.py)
    import pandas as pd

__all__ = ["chunk_paths", "count_values", "iter_chunks", "read_chunks"]

_SHOWN = 5  # missing chunk indices named in an error message


def chunk_paths(out_dir: str | os.PathLike, n_chunks: int) -> list[Path]:
    """Parquet files of chunks ``0 .. n_chunks-1`` in order (whether or not they exist).

    Parameters
    ----------
    out_dir : path
        Output folder given to :func:`~spart_uq.runner.run_chunks`.
    n_chunks : int
        Number of chunks of the run, >= 1.
    """
    _check_n_chunks(n_chunks)
    return [chunk_path(out_dir, i) for i in range(n_chunks)]


def iter_chunks(
    out_dir: str | os.PathLike,
    n_chunks: int,
    columns: Sequence[str] | None = None,
    *,
    verify: bool = True,
) -> Iterator[pd.DataFrame]:
    """Yield one DataFrame per chunk, in chunk order, holding one chunk in memory.

    Parameters
    ----------
    out_dir : path
        Output folder of the run.
    n_chunks : int
        Number of chunks of the run, >= 1.
    columns : sequence of str, optional
        Columns to read (default: all), in this order.
    verify : bool, keyword-only
        Check each file against its SHA-256 sidecar (reads the whole file even when
        few columns are asked for). Default True.

    Returns
    -------
    iterator of pandas.DataFrame (rows_in_chunk, len(columns))
        One per chunk, each with a fresh RangeIndex.

    Raises
    ------
    ExecutionError
        If a chunk is missing (checked for all chunks before the first is read) or
        fails its checksum.
    ValueError
        If a requested column is not in the chunk files.
    """
    paths = _complete_paths(out_dir, n_chunks)
    wanted = _check_columns(columns)
    return (_read_table(path, wanted, verify=verify).to_pandas() for path in paths)


def read_chunks(
    out_dir: str | os.PathLike,
    n_chunks: int,
    columns: Sequence[str] | None = None,
    *,
    verify: bool = True,
) -> pd.DataFrame:
    """All chunks concatenated in chunk order (see :func:`iter_chunks` for arguments).

    Returns
    -------
    pandas.DataFrame (total_rows, len(columns))
        With a RangeIndex 0 .. total_rows-1.
    """
    paths = _complete_paths(out_dir, n_chunks)
    wanted = _check_columns(columns)
    tables = [_read_table(path, wanted, verify=verify) for path in paths]
    # a folder resumed across versions may mix chunks whose columns are optional
    # with chunks whose columns are required (store.required_columns): unify them
    return pa.concat_tables(tables, promote_options="default").to_pandas()


def count_values(
    out_dir: str | os.PathLike,
    n_chunks: int,
    column: str,
    *,
    verify: bool = True,
) -> dict:
    """How often each value of ``column`` occurs over all chunks: {value: count},
    values that occur only, in the order they first appear in the chunks'
    dictionaries (a category column's order) or their values.

    Counted on the Arrow arrays, one chunk at a time: a status column's
    dictionary indices by :func:`numpy.bincount`, without building a pandas
    Categorical per chunk (which took most of a 10^7-run study's count).
    Arguments and errors as :func:`iter_chunks`.
    """
    counts: dict = {}
    for path in _complete_paths(out_dir, n_chunks):
        add_counts(counts, value_counts(_read_table(path, [column], verify=verify).column(0)))
    return counts


def value_counts(column: pa.ChunkedArray) -> list[tuple]:
    """(value, count) pairs of one chunk's column, each value that occurs, in the
    order :func:`count_values` meets them (a dictionary's order, or the values')."""
    import pyarrow.compute as pc   # for a column without a dictionary only

    out = []
    for part in column.chunks:
        if pa.types.is_dictionary(part.type):
            n = np.bincount(part.indices.drop_null().to_numpy(), minlength=len(part.dictionary))
            pairs = zip(part.dictionary.to_pylist(), n.tolist())
        else:
            pairs = ((d["values"], d["counts"]) for d in pc.value_counts(part).to_pylist())
        out += [(value, int(k)) for value, k in pairs if k and value is not None]
    return out


def add_counts(counts: dict, pairs: list[tuple]) -> dict:
    """Add :func:`value_counts` pairs into ``counts`` ({value: count}); returns it."""
    for value, k in pairs:
        counts[value] = counts.get(value, 0) + k
    return counts


def _complete_paths(out_dir: str | os.PathLike, n_chunks: int) -> list[Path]:
    """Chunk paths, after checking that every chunk and sidecar exists."""
    paths = chunk_paths(out_dir, n_chunks)
    missing = [i for i, p in enumerate(paths) if not (p.exists() and checksum_path(p).exists())]
    if missing:
        shown = ", ".join(map(str, missing[:_SHOWN])) + (", ..." if len(missing) > _SHOWN else "")
        raise ExecutionError(
            f"{len(missing)} of {n_chunks} chunks missing in {paths[0].parent} "
            f"(chunk {shown}); run the study again to complete it"
        )
    return paths


def _read_table(path: Path, columns: list[str] | None, *, verify: bool) -> pa.Table:
    """One chunk as an Arrow table, optionally checked against its checksum."""
    try:
        if verify:
            data = path.read_bytes()
            expected = checksum_path(path).read_text(encoding="ascii").split()[0]
            if hashlib.sha256(data).hexdigest() != expected:
                raise ExecutionError(
                    f"{path} does not match its checksum; run the study again to recompute it"
                )
        parquet = pq.ParquetFile(pa.BufferReader(data) if verify else path)
        _require_columns(parquet.schema_arrow.names, columns, path)
        return parquet.read(columns=columns, use_pandas_metadata=False)
    except (OSError, IndexError, UnicodeDecodeError, pa.ArrowException) as exc:
        raise ExecutionError(f"cannot read {path}: {exc}") from exc


def _check_columns(columns: Sequence[str] | None) -> list[str] | None:
    """Validate the ``columns`` argument; None means all columns."""
    if columns is None:
        return None
    if isinstance(columns, str) or not all(isinstance(c, str) for c in columns):
        raise TypeError(f"columns must be a list of column names, got {columns!r}")
    return list(columns)


def _require_columns(available: list[str], columns: list[str] | None, path: Path) -> None:
    """Raise ValueError naming the requested columns that ``path`` lacks."""
    absent = [c for c in columns or () if c not in available]
    if absent:
        raise ValueError(
            f"columns {absent} not in {path.name} (available: {', '.join(available)})"
        )


def _check_n_chunks(n_chunks: int) -> None:
    """Validate a chunk count (int >= 1)."""
    if isinstance(n_chunks, bool) or not isinstance(n_chunks, int):
        raise TypeError(f"n_chunks must be an int, got {type(n_chunks).__name__}")
    if n_chunks < 1:
        raise ValueError(f"n_chunks must be >= 1, got {n_chunks}")
