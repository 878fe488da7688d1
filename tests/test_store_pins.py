"""Pinned behaviour of spart_uq.runner.store: file names, sidecar text, manifest, states.

The runner's tests check that a run reads back what it wrote, which a consistent
change to the layout (another sidecar line, another manifest field) passes.  These
pin the layout itself to stored text, so that such a change, which makes existing
output folders unreadable or silently reused, fails here (docs/mutation.md, target
``store``).  All in-process and quick.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from pandas.testing import assert_frame_equal

from spart_uq.runner import ExecutionError, StaleRunError, store
from spart_uq.runner.store import ChunkPlace

FP = {"study": "toy", "seed": 7, "n_runs": 25, "rows_per_chunk": 10}
#: sha256 of json.dumps(FP, sort_keys=True), computed once and stored
FP_SHA = "682712c6544079c441d88029eea2c0c9d993f32e47576a69438400d5554a6cc2"


def table(n=4, start=0):
    return pd.DataFrame({"run": pd.array(range(start, start + n), dtype="int64"),
                         "scenario": ["a", "b"] * (n // 2),
                         "depth": [0.5 + k / 8 for k in range(n)]})


# --- names -----------------------------------------------------------------------------


def test_file_names(tmp_path):
    assert store.chunks_dir(tmp_path) == tmp_path / "chunks"
    assert store.chunk_path(tmp_path, 12) == tmp_path / "chunks" / "chunk-000012.parquet"
    assert store.chunk_path(str(tmp_path), 1234567).name == "chunk-1234567.parquet"
    assert store.checksum_path(tmp_path / "chunk-000003.parquet") == tmp_path / "chunk-000003.sha256"
    assert (store.CHUNKS_DIR, store.MANIFEST_NAME) == ("chunks", "manifest.json")


# --- the chunk's place -------------------------------------------------------------------


def test_place_of_a_fingerprint_is_the_sha256_of_its_sorted_json():
    place = ChunkPlace.of(FP, 10)
    text = '{"n_runs": 25, "rows_per_chunk": 10, "seed": 7, "study": "toy"}'
    assert place == ChunkPlace(hashlib.sha256(text.encode()).hexdigest(), 10, 25)
    assert place.run_sha256 == FP_SHA
    # tuples become lists, as in the manifest; key order does not matter
    assert ChunkPlace.of({"b": (1, 2), "a": 1}) == ChunkPlace.of({"a": 1, "b": [1, 2]})
    assert ChunkPlace.of({"a": 1}).rows_per_chunk is None


@pytest.mark.parametrize(("n_runs", "n_rows"), [(25, 25), (True, None), (2.5, None),
                                                ("25", None), (None, None)])
def test_place_takes_only_an_integer_n_runs(n_runs, n_rows):
    fp = dict(FP, n_runs=n_runs)
    assert ChunkPlace.of(fp, 10).n_rows == n_rows


def test_place_line_names_chunk_rows_and_run():
    place = ChunkPlace("abc", 10, 25)
    assert place.line(0) == "# place: chunk 0 rows 0-10 of run abc"
    assert place.line(1) == "# place: chunk 1 rows 10-20 of run abc"
    assert place.line(2) == "# place: chunk 2 rows 20-25 of run abc"   # the last, cut at n_rows
    assert ChunkPlace("abc", 10).line(3) == "# place: chunk 3 rows 30-40 of run abc"
    assert ChunkPlace("abc").line(3) == "# place: chunk 3 of run abc"
    assert ChunkPlace("abc", 0, 25).line(3) == "# place: chunk 3 of run abc"
    assert ChunkPlace("abc", 10, 35).line(2) == "# place: chunk 2 rows 20-30 of run abc"


# --- the stored files ---------------------------------------------------------------------


def test_sidecar_text_is_sha256sum_line_then_place(tmp_path):
    place = ChunkPlace("abc", 4, 10)
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 2, table(), place)
    path = store.chunk_path(tmp_path, 2)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert store.checksum_path(path).read_bytes() == (
        f"{digest}  chunk-000002.parquet\n# place: chunk 2 rows 8-10 of run abc\n".encode())
    store.store_chunk(tmp_path, 3, table())
    path = store.chunk_path(tmp_path, 3)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert store.checksum_path(path).read_bytes() == f"{digest}  chunk-000003.parquet\n".encode()


def test_write_chunk_stores_the_bytes_and_the_same_sidecar(tmp_path):
    place = ChunkPlace("abc", 4, 10)
    store.chunks_dir(tmp_path).mkdir()
    data = store.encode_chunk(table(), 1)
    store.write_chunk(tmp_path, 1, data, place)
    path = store.chunk_path(tmp_path, 1)
    assert path.read_bytes() == bytes(data)
    digest = hashlib.sha256(bytes(data)).hexdigest()
    assert store.checksum_path(path).read_text() == (
        f"{digest}  chunk-000001.parquet\n# place: chunk 1 rows 4-8 of run abc\n")
    store.write_chunk(tmp_path, 5, data)
    assert store.checksum_path(store.chunk_path(tmp_path, 5)).read_text() == (
        f"{digest}  chunk-000005.parquet\n")
    assert store.chunk_state(tmp_path, 1, place) == "done"


def test_encoded_chunk_settings(tmp_path):
    data = store.encode_chunk(table(), 0)
    assert isinstance(data, pa.Buffer)
    (tmp_path / "c.parquet").write_bytes(bytes(data))
    meta = pq.ParquetFile(tmp_path / "c.parquet").metadata
    assert meta.num_rows == 4 and meta.num_row_groups == 1
    cols = {meta.row_group(0).column(k).path_in_schema: meta.row_group(0).column(k)
            for k in range(meta.num_columns)}
    assert list(cols) == ["run", "scenario", "depth"]          # the index is not stored
    assert {c.compression for c in cols.values()} == {"LZ4"}
    assert [c.is_stats_set for c in cols.values()] == [True, True, False]
    dictionary = ["PLAIN_DICTIONARY" in c.encodings or "RLE_DICTIONARY" in c.encodings
                  for c in cols.values()]
    assert dictionary == [False, True, False]
    assert_frame_equal(pd.read_parquet(tmp_path / "c.parquet"), table(), check_exact=True)


def test_the_index_is_not_stored(tmp_path):
    shifted = table().set_axis(range(10, 14))
    labelled = table().set_axis(["w", "x", "y", "z"])
    for frame in (shifted, labelled):
        (tmp_path / "c.parquet").write_bytes(bytes(store.encode_chunk(frame, 0)))
        assert pq.read_schema(tmp_path / "c.parquet").names == ["run", "scenario", "depth"]
        assert_frame_equal(pd.read_parquet(tmp_path / "c.parquet"), table(), check_exact=True)


def test_parquet_options():
    schema = pa.schema([("run", pa.int64()), ("k", pa.int32()), ("s", pa.string()),
                        ("x", pa.float64()), ("y", pa.float32())])
    assert store.parquet_options(schema) == {"compression": "lz4", "use_dictionary": ["k", "s"],
                                             "write_statistics": ["run", "k", "s"]}


def test_a_non_frame_is_refused_by_name(tmp_path):
    with pytest.raises(TypeError, match=r"^task\(4\) returned dict; expected a "
                       r"pandas.DataFrame or a pyarrow.Table$"):
        store.encode_chunk({"a": [1]}, 4)
    with pytest.raises(TypeError, match=r"^task\(2\) returned list"):
        store.store_chunk(tmp_path, 2, [1])
    assert not store.chunks_dir(tmp_path).exists()


def test_file_sha256_reads_in_blocks(tmp_path):
    path = tmp_path / "big"
    data = bytes(range(256)) * (3 * 4096 + 7)    # over 3 blocks of 1 MiB, not a whole number
    path.write_bytes(data)
    assert store.file_sha256(path) == hashlib.sha256(data).hexdigest()
    (tmp_path / "empty").write_bytes(b"")
    assert store.file_sha256(tmp_path / "empty") == hashlib.sha256(b"").hexdigest()


# --- chunk states -------------------------------------------------------------------------


@pytest.fixture
def stored(tmp_path):
    """tmp_path with chunk 0 stored at ChunkPlace("abc", 4, 10)."""
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 0, table(), ChunkPlace("abc", 4, 10))
    return tmp_path


def sidecar(out, i=0):
    return store.checksum_path(store.chunk_path(out, i))


def test_states_done_foreign_missing(stored):
    assert store.chunk_state(stored, 0, ChunkPlace("abc", 4, 10)) == "done"
    assert store.chunk_state(stored, 0) == "done"                       # checksum only
    assert store.chunk_state(stored, 0, ChunkPlace("abd", 4, 10)) == "foreign"
    assert store.chunk_state(stored, 0, ChunkPlace("abc", 5, 10)) == "foreign"
    assert store.chunk_state(stored, 1) == "missing"
    assert store.completed_chunks(stored, 3) == [0]
    assert store.completed_chunks(stored, 3, ChunkPlace("abc", 4, 10)) == [0]
    assert store.completed_chunks(stored, 3, ChunkPlace("x")) == []
    assert store.completed_chunks(stored, 0) == []


def test_a_sidecar_without_place_line_is_foreign(stored):
    lines = sidecar(stored).read_text().splitlines()
    sidecar(stored).write_text(lines[0] + "\n")
    assert store.chunk_state(stored, 0) == "done"
    assert store.chunk_state(stored, 0, ChunkPlace("abc", 4, 10)) == "foreign"
    # a third line does not matter: only the second names the place
    sidecar(stored).write_text("\n".join(lines + ["# more"]) + "\n")
    assert store.chunk_state(stored, 0, ChunkPlace("abc", 4, 10)) == "done"


def test_a_sidecar_must_be_ascii(tmp_path):
    # the place line below is right, but not ASCII: the sidecar is not ours
    place = ChunkPlace("\u00e9")
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 0, table(), place)
    assert store.chunk_state(tmp_path, 0, place) == "corrupt"


def test_lone_files_are_corrupt(stored):
    sidecar(stored).unlink()
    assert store.chunk_state(stored, 0) == "corrupt"
    store.store_chunk(stored, 1, table())
    store.chunk_path(stored, 1).unlink()
    assert store.chunk_state(stored, 1) == "corrupt"


@pytest.mark.parametrize("text", [b"", b"\n", "\u00e9  chunk\n".encode(), b"0" * 64 + b"  x\n"])
def test_unreadable_or_wrong_sidecars_are_corrupt(stored, text):
    sidecar(stored).write_bytes(text)
    assert store.chunk_state(stored, 0) == "corrupt"


def test_a_changed_byte_is_corrupt(stored):
    path = store.chunk_path(stored, 0)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 1
    path.write_bytes(bytes(data))
    assert store.chunk_state(stored, 0) == "corrupt"


def test_sidecar_size_limit_is_4096_bytes(stored):
    text = sidecar(stored).read_text()
    padded = text + "#" * (4096 - len(text) - 1) + "\n"
    assert len(padded) == 4096
    sidecar(stored).write_text(padded)
    assert store.chunk_state(stored, 0) == "done"
    sidecar(stored).write_text(padded + "#")
    assert store.chunk_state(stored, 0) == "corrupt"


# --- manifest and folder -------------------------------------------------------------------


def test_manifest_text(tmp_path):
    store.prepare_folder(tmp_path, {"seed": 3, "a": (1, 2)}, fresh=False)
    text = (tmp_path / "chunks" / "manifest.json").read_text()
    assert text == ('{\n  "format": 1,\n  "fingerprint": {\n    "a": [\n      1,\n      2\n'
                    '    ],\n    "seed": 3\n  }\n}')
    store.prepare_folder(tmp_path, {"a": [1, 2], "seed": 3}, fresh=False)  # the same run


def test_prepare_removes_temporaries_and_keeps_chunks(tmp_path):
    store.prepare_folder(tmp_path, FP, fresh=False)
    folder = store.chunks_dir(tmp_path)
    store.store_chunk(tmp_path, 0, table())
    for name in (".chunk-000001.parquet.tmp-12-ab", ".manifest.json.tmp-1-00"):
        (folder / name).write_bytes(b"x")
    (folder / "keep.tmp-1").write_bytes(b"y")          # not hidden: not ours
    (folder / ".d.tmp-3-cd").mkdir()                   # cannot be unlinked: left, no error
    store.prepare_folder(tmp_path, FP, fresh=False)
    assert sorted(p.name for p in folder.iterdir()) == [
        ".d.tmp-3-cd", "chunk-000000.parquet", "chunk-000000.sha256", "keep.tmp-1",
        "manifest.json"]


def test_fresh_deletes_the_chunks_folder(tmp_path):
    store.prepare_folder(tmp_path, FP, fresh=False)
    store.store_chunk(tmp_path, 0, table())
    (tmp_path / "other.txt").write_text("kept")
    store.prepare_folder(tmp_path, dict(FP, seed=8), fresh=True)
    assert sorted(p.name for p in store.chunks_dir(tmp_path).iterdir()) == ["manifest.json"]
    assert (tmp_path / "other.txt").read_text() == "kept"
    store.prepare_folder(tmp_path / "new", FP, fresh=True)   # nothing to delete
    assert (tmp_path / "new" / "chunks" / "manifest.json").exists()


def test_a_chunks_folder_that_cannot_be_deleted_is_named(tmp_path, monkeypatch):
    store.prepare_folder(tmp_path, FP, fresh=False)

    def refuse(path, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(store.shutil, "rmtree", refuse)
    with pytest.raises(ExecutionError) as info:
        store.prepare_folder(tmp_path, FP, fresh=True)
    assert str(info.value) == (f"cannot write {store.chunks_dir(tmp_path)}: the folder is "
                               "read-only or not writable (use another --out)")


def test_another_run_is_stale_naming_the_fields(tmp_path):
    store.prepare_folder(tmp_path, FP, fresh=False)
    folder = store.chunks_dir(tmp_path)
    with pytest.raises(StaleRunError) as info:
        store.prepare_folder(tmp_path, dict(FP, seed=8, extra="x"), fresh=False)
    assert str(info.value) == (
        f"{folder} holds chunks of a different run (extra: missing on disk, 'x' now; "
        "seed: 7 on disk, 8 now); use --fresh to start over or another --out")
    # four differences: the first three, then "; ..."
    with pytest.raises(StaleRunError, match=r"\(a: 1 on disk, missing now; n_runs: 25 on disk, "
                                            r"26 now; rows_per_chunk: 10 on disk, 11 now; \.\.\.\)"):
        _prepare_after(tmp_path, {"a": 1, **FP},
                       {"n_runs": 26, "rows_per_chunk": 11, "seed": 8, "study": "toy"})


def _prepare_after(tmp_path, first, second):
    out = tmp_path / "other"
    store.prepare_folder(out, first, fresh=False)
    store.prepare_folder(out, second, fresh=False)


def test_three_differences_are_shown_without_ellipsis(tmp_path):
    with pytest.raises(StaleRunError) as info:
        _prepare_after(tmp_path, {"a": 1, "b": 2, "c": 3}, {"a": 0, "b": 0, "c": 0})
    assert "(a: 1 on disk, 0 now; b: 2 on disk, 0 now; c: 3 on disk, 0 now);" in str(info.value)
    assert store._describe_difference([1], {}) == "manifest fingerprint is not a mapping"


def test_chunks_without_manifest_and_bad_manifests(tmp_path):
    folder = store.chunks_dir(tmp_path)
    folder.mkdir()
    (folder / "chunk-000000.sha256").write_text("x")
    with pytest.raises(StaleRunError) as info:
        store.prepare_folder(tmp_path, FP, fresh=False)
    assert str(info.value) == (f"{folder} holds chunk files but no manifest.json; "
                               "use --fresh to start over or another --out")
    assert not (folder / "manifest.json").exists()
    for text in ("{not json", '{"format": 1}', "[1]", "\udcff"):
        (folder / "manifest.json").write_text(text, errors="surrogateescape")
        with pytest.raises(StaleRunError) as info:
            store.prepare_folder(tmp_path, FP, fresh=False)
        assert str(info.value) == (f"{folder / 'manifest.json'} is unreadable; "
                                   "use --fresh to start over or another --out")
    (folder / "manifest.json").write_text('{"fingerprint": [1]}')
    with pytest.raises(StaleRunError, match=r"\(manifest fingerprint is not a mapping\)"):
        store.prepare_folder(tmp_path, FP, fresh=False)
    store.prepare_folder(tmp_path, FP, fresh=True)
    assert json.loads((folder / "manifest.json").read_text()) == {"format": 1, "fingerprint": FP}


def test_a_folder_that_cannot_be_made_is_an_execution_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ExecutionError, match=r"^cannot write .*file/chunks: Not a directory$"):
        store.prepare_folder(tmp_path / "file", FP, fresh=False)
    with pytest.raises(ExecutionError, match=r"^cannot write .*file/sub: Not a directory$"):
        with store.folder_lock(tmp_path / "file" / "sub"):
            pass


# --- the lock ------------------------------------------------------------------------------


def test_lock_refuses_a_second_holder_until_released(tmp_path):
    with store.folder_lock(tmp_path / "out"):
        assert (tmp_path / "out").is_dir()
        with pytest.raises(ExecutionError) as info:
            with store.folder_lock(tmp_path / "out"):
                pass
        assert str(info.value) == (f"another run is writing to {tmp_path / 'out'}; "
                                   "wait for it or use another --out")
    with store.folder_lock(tmp_path / "out"):   # released
        pass
    assert store._HELD == {}


def test_held_lock_lets_the_same_process_in_and_counts(tmp_path):
    key = (os.stat(tmp_path).st_dev, os.stat(tmp_path).st_ino)
    with store.folder_lock(tmp_path, hold=True):
        assert store._HELD == {key: 1}
        with store.folder_lock(tmp_path):
            assert store._HELD == {key: 2}
            with store.folder_lock(tmp_path, hold=True):
                assert store._HELD == {key: 3}
        assert store._HELD == {key: 1}
    assert store._HELD == {}
    with store.folder_lock(tmp_path):               # without hold: not counted
        assert store._HELD == {}
        with pytest.raises(ExecutionError, match="another run"):
            with store.folder_lock(tmp_path):
                pass


# --- writes and errors ------------------------------------------------------------------------


def test_atomic_write_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "f.bin"
    store._atomic_write(path, b"abc")
    store._atomic_write(path, lambda fh: fh.write(b"de"))
    assert path.read_bytes() == b"de" and [p.name for p in tmp_path.iterdir()] == ["f.bin"]
    seen = []

    def failing(fh):
        seen.append(os.path.basename(fh.name))
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        store._atomic_write(path, failing)
    assert path.read_bytes() == b"de" and [p.name for p in tmp_path.iterdir()] == ["f.bin"]
    name = seen[0]
    assert name.startswith(f".f.bin.tmp-{os.getpid()}-") and len(name) == len(
        f".f.bin.tmp-{os.getpid()}-") + 8


def test_write_into_a_missing_folder_names_the_file(tmp_path):
    # the temporary file was never made: its removal fails too, and must not hide the error
    path = tmp_path / "absent" / "f.bin"
    with pytest.raises(ExecutionError) as info:
        store._write_file(path, b"abc")
    assert str(info.value) == f"cannot write {path}: No such file or directory"


@pytest.mark.parametrize(("code", "exc", "text"), [
    (errno.ENOSPC, OSError, "no space left on the device (finished chunks are kept; free space "
                            "and rerun)"),
    (errno.EDQUOT, OSError, "disk quota exceeded (finished chunks are kept; free space and rerun)"),
    (errno.EROFS, OSError, "the folder is read-only or not writable (use another --out)"),
    (errno.EACCES, OSError, "the folder is read-only or not writable (use another --out)"),
    (errno.EPERM, OSError, "the folder is read-only or not writable (use another --out)"),
    (None, PermissionError, "the folder is read-only or not writable (use another --out)"),
    (errno.EIO, OSError, "Input/output error"),
])
def test_os_error_reasons(code, exc, text):
    err = exc(code, os.strerror(code)) if code is not None else exc("denied")
    assert store.os_error_reason(err) == text
    assert store.os_error_reason(OSError("bare")) == "bare"


def test_guard_turns_os_errors_into_one_line(tmp_path):
    def boom():
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(ExecutionError) as info:
        store._guard_os(tmp_path / "x", boom)
    assert str(info.value) == (f"cannot write {tmp_path / 'x'}: no space left on the device "
                               "(finished chunks are kept; free space and rerun)")
    assert isinstance(info.value.__cause__, OSError)
    assert store._guard_os(tmp_path, lambda a, b=0: a + b, 1, b=2) == 3
