"""On-disk layout of a chunked run: chunk files, checksums, manifest, folder lock.

Layout under ``out_dir``::

    chunks/manifest.json            {"format": 1, "fingerprint": {...}}
    chunks/chunk-000000.parquet     one chunk's table (index not stored)
    chunks/chunk-000000.sha256      "<sha256 hex>  chunk-000000.parquet" (sha256sum format),
                                    then "# place: ..." (the chunk's place, :class:`ChunkPlace`)

Every file is written atomically (temporary file in the same folder, then
``os.replace``; no fsync, see :func:`_atomic_write`), and the checksum only after
its parquet file, so a run killed at any instant never leaves a chunk that counts
as done (:func:`chunk_state`) without being complete. Leftover temporary files are
removed by the next run, which holds the folder lock while doing so.

Local loky workers, and a run in one process, encode each chunk straight into
its file (:func:`store_chunk`); dask workers hand the encoded bytes
(:func:`encode_chunk`) to the parent, which writes them (:func:`write_chunk`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import secrets
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.parquet as pq

from .errors import ExecutionError, StaleRunError

if TYPE_CHECKING:   # only for a task that returns a DataFrame; the workers never import it
    import pandas as pd

try:  # POSIX only; on other systems runs are not protected against a second writer
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = [
    "CHUNKS_DIR",
    "MANIFEST_NAME",
    "ChunkPlace",
    "checksum_path",
    "chunk_path",
    "chunk_state",
    "chunks_dir",
    "completed_chunks",
    "chunk_table",
    "encode_chunk",
    "file_sha256",
    "folder_lock",
    "prepare_folder",
    "store_chunk",
    "write_chunk",
]

CHUNKS_DIR = "chunks"
MANIFEST_NAME = "manifest.json"
_FORMAT = 1
_TMP_MARK = ".tmp-"
_HASH_BLOCK = 1 << 20  # bytes read at a time when hashing a file
_SIDECAR_MAX = 4096    # bytes: a larger .sha256 file is not ours (never read whole)


def chunks_dir(out_dir: str | os.PathLike) -> Path:
    """Folder holding the chunk files of the run in ``out_dir``."""
    return Path(out_dir) / CHUNKS_DIR


def chunk_path(out_dir: str | os.PathLike, i: int) -> Path:
    """Parquet file of chunk ``i`` (``chunks/chunk-{i:06d}.parquet``)."""
    return chunks_dir(out_dir) / f"chunk-{i:06d}.parquet"


def checksum_path(parquet: Path) -> Path:
    """Checksum sidecar (``.sha256``) belonging to a chunk's parquet file."""
    return parquet.with_suffix(".sha256")


@dataclass(frozen=True)
class ChunkPlace:
    """Where a chunk belongs: its run (the manifest's fingerprint), index and rows.

    Its line in the checksum sidecar binds the chunk's bytes to their place, so a
    chunk file copied from another index or another run (or two chunks swapped)
    fails the check and is recomputed, though its own checksum matches (GH issue 20).

    Parameters
    ----------
    run_sha256 : str
        SHA-256 of the run's fingerprint, as stored in the manifest (sorted JSON).
    rows_per_chunk : int or None
        Rows per chunk; with it the sidecar names the chunk's row range.
    n_rows : int or None
        Rows of the whole run (the fingerprint's ``n_runs``), which ends the last range.
    """

    run_sha256: str
    rows_per_chunk: int | None = None
    n_rows: int | None = None

    @classmethod
    def of(cls, fingerprint: dict, rows_per_chunk: int | None = None) -> "ChunkPlace":
        """The place of a run's chunks, from its fingerprint."""
        text = json.dumps(json.loads(json.dumps(fingerprint)), sort_keys=True)
        n = fingerprint.get("n_runs")
        n = n if isinstance(n, int) and not isinstance(n, bool) else None
        return cls(hashlib.sha256(text.encode()).hexdigest(), rows_per_chunk, n)

    def line(self, i: int) -> str:
        """The sidecar's second line for chunk ``i``."""
        rows = ""
        if self.rows_per_chunk:
            start = i * self.rows_per_chunk
            stop = start + self.rows_per_chunk
            stop = min(stop, self.n_rows) if self.n_rows is not None else stop
            rows = f" rows {start}-{stop}"
        return f"# place: chunk {i}{rows} of run {self.run_sha256}"


def _sidecar(digest: str, path: Path, i: int, place: ChunkPlace | None) -> bytes:
    """Text of a chunk's checksum file: sha256sum's line, then the place line."""
    text = f"{digest}  {path.name}\n"
    if place is not None:
        text += place.line(i) + "\n"
    return text.encode()


def encode_chunk(table: pd.DataFrame | pa.Table, i: int) -> pa.Buffer:
    """Serialise one chunk to parquet bytes (runs in a dask worker, which sends them back).

    Returns the bytes as a ``pyarrow.Buffer`` (bytes-like: hashlib, file writes
    and pickle take it), saving a copy of every chunk.  They are the bytes
    :func:`store_chunk` writes.

    Parameters
    ----------
    table : pandas.DataFrame or pyarrow.Table (rows, columns)
        What ``task(i)`` returned (:func:`chunk_table`). A DataFrame's index is not
        stored: keep run identifiers in a column.
    i : int
        Chunk index, only used in the error message.

    Raises
    ------
    TypeError
        If ``table`` is neither a DataFrame nor a pyarrow Table.
    """
    arrow = _arrow_table(table, i)
    sink = pa.BufferOutputStream()
    pq.write_table(arrow, sink, **parquet_options(arrow.schema))
    return sink.getvalue()


def store_chunk(out_dir: str | os.PathLike, i: int, table: pd.DataFrame | pa.Table,
                place: ChunkPlace | None = None) -> None:
    """Encode chunk ``i`` straight into its file, then write its SHA-256 sidecar.

    Used where the chunk is computed on this machine (loky workers, a run in
    one process).  The bytes are those of :func:`encode_chunk`, hashed as they
    are written: no in-memory copy of the file, because a buffer that grows to
    the file's size page-faults its way there on every chunk, about as long as
    the encoding itself (docs/benchmarks.md, "Chunk storage").
    Atomic and with the same errors as :func:`write_chunk`; TypeError as
    :func:`encode_chunk`.  ``place``: where the chunk belongs (written into the
    sidecar; see :class:`ChunkPlace`).
    """
    arrow = _arrow_table(table, i)
    path = chunk_path(out_dir, i)
    digest = hashlib.sha256()

    def encode_into(fh):
        pq.write_table(arrow, _HashingWriter(fh, digest), **parquet_options(arrow.schema))

    _write_file(path, encode_into)
    _write_file(checksum_path(path), _sidecar(digest.hexdigest(), path, i, place))


class _HashingWriter(io.RawIOBase):
    """A binary file that feeds what is written to a hash on the way through."""

    def __init__(self, fh, digest):
        super().__init__()
        self._fh, self._digest = fh, digest

    def writable(self):
        return True

    def write(self, data):
        self._digest.update(data)
        return self._fh.write(data)


def chunk_table(task, i: int):
    """Chunk ``i`` of ``task``: ``task.table(i)`` where the task has that method (a
    pyarrow Table, as a study's :class:`~spart_uq.studies.evaluate.Evaluator` makes it
    from its arrays), else ``task(i)``."""
    table = getattr(task, "table", None)
    return table(i) if callable(table) else task(i)


def _arrow_table(table, i):
    pd = sys.modules.get("pandas")   # a DataFrame's maker imported it
    if pd is not None and isinstance(table, pd.DataFrame):
        table = pa.Table.from_pandas(table, preserve_index=False)
    elif not isinstance(table, pa.Table):
        raise TypeError(f"task({i}) returned {type(table).__name__}; expected a "
                        "pandas.DataFrame or a pyarrow.Table")
    return required_columns(table)


def required_columns(table: pa.Table) -> pa.Table:
    """``table`` with each column that holds no null marked required (``not null``).

    Parquet stores a definition level beside every value of an optional column,
    and a reader decodes them all: for a chunk's float columns, which never hold
    a null (the solver's NaN is a value; ``from_pandas`` makes it a null, and such a
    column stays optional), that is a large share of their encoding and of
    reading them back (docs/benchmarks.md, "Required columns").  The values, and the
    DataFrame pandas reads, are unchanged; no data is copied.
    """
    loose = [f.nullable and column.null_count == 0
             for f, column in zip(table.schema, table.columns)]
    if not any(loose):
        return table
    fields = [f.with_nullable(False) if free else f for f, free in zip(table.schema, loose)]
    return pa.Table.from_arrays(table.columns,
                                schema=pa.schema(fields, metadata=table.schema.metadata))


def parquet_options(schema):
    """Fast parquet settings: LZ4; min/max statistics only for non-float columns
    (run, scenario, status: the ones worth filtering on), dictionary encoding
    only for those of few distinct values (not for the 64-bit run ids).

    Random floats have no repeated values to share a dictionary, so encoding
    them with one costs several times the writing and saves nothing; nothing
    filters on their min/max, which are a large share of the encoding time.  Run
    ids are unique, so their dictionary is all cost too (docs/benchmarks.md,
    "Chunk storage").
    """
    keep = [f.name for f in schema if not pa.types.is_floating(f.type)]
    few = [f.name for f in schema
           if not pa.types.is_floating(f.type) and not pa.types.is_int64(f.type)]
    return {"compression": "lz4", "use_dictionary": few, "write_statistics": keep}


def write_chunk(out_dir: str | os.PathLike, i: int, data: bytes | pa.Buffer,
                place: ChunkPlace | None = None) -> None:
    """Store the encoded chunk ``i``, then its SHA-256 sidecar (with ``place``),
    both atomically.

    Raises
    ------
    ExecutionError
        If a file cannot be written (disk full, read-only folder, ...); the
        message names the file. Chunks written before stay on disk.
    """
    path = chunk_path(out_dir, i)
    _write_file(path, data)
    digest = hashlib.sha256(data).hexdigest()
    _write_file(checksum_path(path), _sidecar(digest, path, i, place))


def chunk_state(out_dir: str | os.PathLike, i: int, place: ChunkPlace | None = None) -> str:
    """State of chunk ``i`` on disk.

    Parameters
    ----------
    place : ChunkPlace, optional
        Where chunk ``i`` belongs; without it only the checksum is checked.

    Returns
    -------
    str
        ``"done"`` (parquet and sidecar present, checksum matches, and the sidecar
        names ``place``), ``"missing"`` (neither file present), ``"foreign"`` (intact,
        but the sidecar names another chunk or run, or none: copied or swapped
        files, or written by a spart_uq before sidecars had places) or
        ``"corrupt"`` (anything else: a lone file, a checksum mismatch, an
        unreadable file).
    """
    path = chunk_path(out_dir, i)
    sidecar = checksum_path(path)
    if not path.exists() and not sidecar.exists():
        return "missing"
    try:
        if sidecar.stat().st_size > _SIDECAR_MAX:
            return "corrupt"
        lines = sidecar.read_text(encoding="ascii").splitlines()
        expected = lines[0].split()[0]
        actual = file_sha256(path)
    except (OSError, IndexError, UnicodeDecodeError):
        return "corrupt"
    if actual != expected:
        return "corrupt"
    if place is not None and lines[1:2] != [place.line(i)]:
        return "foreign"
    return "done"


def completed_chunks(out_dir: str | os.PathLike, n_chunks: int,
                     place: ChunkPlace | None = None) -> list[int]:
    """Indices ``0 <= i < n_chunks`` whose chunk is complete and intact on disk
    (and, given ``place``, in its place)."""
    return [i for i in range(n_chunks) if chunk_state(out_dir, i, place) == "done"]


def file_sha256(path: Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_HASH_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def prepare_folder(out_dir: str | os.PathLike, fingerprint: dict, *, fresh: bool) -> None:
    """Create ``out_dir/chunks`` and check or write its manifest.

    Parameters
    ----------
    out_dir : path
        Output folder of the run (created if absent). Call under
        :func:`folder_lock`.
    fingerprint : dict
        JSON-serialisable description of the run (study hash, seed, chunking).
    fresh : bool
        Delete an existing ``chunks`` folder first.

    Raises
    ------
    StaleRunError
        If the folder holds chunks of a run with another fingerprint, chunks
        without a manifest, or an unreadable manifest (and ``fresh`` is False).
    ExecutionError
        If the folder cannot be created or written.
    """
    folder = chunks_dir(out_dir)
    if fresh and folder.exists():
        _guard_os(folder, shutil.rmtree, folder)
    _guard_os(folder, folder.mkdir, parents=True, exist_ok=True)
    wanted = json.loads(json.dumps(fingerprint, sort_keys=True))
    found = _read_manifest(folder)
    if found is None:
        if any(folder.glob("chunk-*")):
            raise StaleRunError(
                f"{folder} holds chunk files but no {MANIFEST_NAME}; "
                "use --fresh to start over or another --out"
            )
        manifest = {"format": _FORMAT, "fingerprint": wanted}
        _write_file(folder / MANIFEST_NAME, json.dumps(manifest, indent=2).encode())
    elif found != wanted:
        raise StaleRunError(
            f"{folder} holds chunks of a different run "
            f"({_describe_difference(found, wanted)}); "
            "use --fresh to start over or another --out"
        )
    _remove_temporaries(folder)


_HELD: dict = {}  # (st_dev, st_ino) of the folders a whole run holds here -> depth


@contextlib.contextmanager
def folder_lock(out_dir: str | os.PathLike, *, hold: bool = False) -> Iterator[None]:
    """Hold an exclusive lock on ``out_dir`` (created if absent) for one run.

    The lock is an ``flock`` on the folder itself, so no file is left behind and
    a killed run releases it.  A second holder is refused at once, before it
    reads or removes anything (it does not wait: a run can take hours).

    Parameters
    ----------
    hold : bool, keyword-only
        Hold it for a whole run: further ``folder_lock`` calls on the folder
        in this process pass through while it is held (a study run holds its
        folder from claiming it to its report; the chunk runs inside take it
        again).  Without it, a second lock in the same process is refused as
        another process's would be.

    Raises
    ------
    ExecutionError
        If another run holds the lock, or the folder cannot be created.
    """
    folder = Path(out_dir)
    _guard_os(folder, folder.mkdir, parents=True, exist_ok=True)
    if fcntl is None:  # pragma: no cover
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    st = os.fstat(fd)
    key = (st.st_dev, st.st_ino)
    try:
        if key not in _HELD:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ExecutionError(
                    f"another run is writing to {folder}; wait for it or use another --out"
                ) from None
        if hold or key in _HELD:
            _HELD[key] = _HELD.get(key, 0) + 1
        try:
            yield
        finally:
            if key in _HELD:
                _HELD[key] -= 1
                if not _HELD[key]:
                    del _HELD[key]
    finally:
        os.close(fd)  # closing the descriptor that took it releases the lock


def _read_manifest(folder: Path) -> dict | None:
    """Fingerprint stored in ``folder``'s manifest, or None if there is none."""
    path = folder / MANIFEST_NAME
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
        return manifest["fingerprint"]
    except (OSError, ValueError, KeyError, TypeError):
        raise StaleRunError(
            f"{path} is unreadable; use --fresh to start over or another --out"
        ) from None


def _describe_difference(found: dict, wanted: dict) -> str:
    """Short text naming the fingerprint fields that differ."""
    if not isinstance(found, dict):
        return "manifest fingerprint is not a mapping"
    keys = sorted(k for k in found.keys() | wanted.keys() if found.get(k) != wanted.get(k))
    shown = "; ".join(
        f"{k}: {_shown(found, k)} on disk, {_shown(wanted, k)} now" for k in keys[:3]
    )
    return shown + ("; ..." if len(keys) > 3 else "")


def _shown(fingerprint: dict, key: str) -> str:
    """One fingerprint value for a message (``missing`` if absent)."""
    return repr(fingerprint[key]) if key in fingerprint else "missing"


def _remove_temporaries(folder: Path) -> None:
    """Delete temporary files left by a killed run (caller holds the lock)."""
    for tmp in folder.glob(f".*{_TMP_MARK}*"):
        with contextlib.suppress(OSError):
            tmp.unlink()


def _write_file(path: Path, data) -> None:
    """Atomically replace ``path`` with ``data``; OSError -> ExecutionError."""
    _guard_os(path, _atomic_write, path, data)


def _atomic_write(path: Path, data) -> None:
    """Write ``data`` to a temporary file next to ``path``, then rename it into place.

    ``data``: bytes-like, or a callable ``data(fh)`` that writes to the open file.

    No fsync: a killed process never loses what it wrote (the kernel still has
    it), and a file torn by an OS crash or power loss fails its SHA-256 check
    and is recomputed on the next run.  Syncing every 20 MB chunk cost ~10 % of
    a 10^7-run study on this machine's disk.
    """
    tmp = path.with_name(f".{path.name}{_TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}")
    try:
        with open(tmp, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _guard_os(path: Path, func, *args, **kwargs):
    """Call ``func``; turn an OSError into a one-line ExecutionError naming ``path``."""
    try:
        return func(*args, **kwargs)
    except OSError as exc:
        raise ExecutionError(f"cannot write {path}: {os_error_reason(exc)}") from exc


def os_error_reason(exc: OSError) -> str:
    """Plain-words cause of a failed write."""
    if exc.errno == errno.ENOSPC:
        return "no space left on the device (finished chunks are kept; free space and rerun)"
    if exc.errno == errno.EDQUOT:
        return "disk quota exceeded (finished chunks are kept; free space and rerun)"
    if isinstance(exc, PermissionError) or exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
        return "the folder is read-only or not writable (use another --out)"
    return exc.strerror or str(exc)
