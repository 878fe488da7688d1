"""A chunk's null-free columns are stored required (store.required_columns): the same
values and DataFrame, less encoding and reading; folders that mix chunks written
before it (optional columns) still read as one table."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from spart_uq.runner import read_chunks, store

from test_chunk_table import evaluator


def frame():
    return pd.DataFrame({"run": np.arange(4, dtype=np.int64),
                         "x": [0.5, 1.0, 1.5, 2.0],
                         "y": [0.5, np.nan, 1.5, 2.0],
                         "label": ["a", "b", None, "c"]})


def test_null_free_columns_are_required_and_the_values_unchanged(tmp_path):
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 0, frame(), None)
    path = store.chunk_path(tmp_path, 0)
    schema = pq.read_schema(path)
    # from_pandas makes y's NaN a null, and label's None: both stay optional
    assert [schema.field(c).nullable for c in ("run", "x", "y", "label")] == \
        [False, False, True, True]
    parquet = pq.ParquetFile(path).schema
    assert [parquet.column(k).max_definition_level for k in range(4)] == [0, 0, 1, 1]
    pd.testing.assert_frame_equal(pd.read_parquet(path), frame())
    assert path.read_bytes() == store.encode_chunk(frame(), 0)


def test_a_nan_from_the_solvers_arrays_is_a_value_and_its_column_required():
    table = pa.table({"L": pa.array(np.array([1.0, np.nan]))})
    back = pq.read_table(pa.BufferReader(store.encode_chunk(table, 0)))
    assert not back.schema.field("L").nullable and back["L"].null_count == 0
    assert np.isnan(back["L"].to_numpy()[1])


def test_a_study_chunks_columns_are_all_required():
    ev = evaluator("sobol_gain.toml", 3000)
    table = ev.for_chunk(1).table(1)
    data = store.encode_chunk(table, 1)
    back = pq.read_table(pa.BufferReader(data))
    assert table.schema.names == back.schema.names
    assert not any(f.nullable for f in back.schema)
    assert back.schema.metadata == table.schema.metadata   # pandas' own, for the dtypes
    pd.testing.assert_frame_equal(back.to_pandas(), table.to_pandas())


def test_the_table_is_not_copied_and_kept_when_nothing_changes():
    table = pa.Table.from_pandas(frame(), preserve_index=False)
    required = store.required_columns(table)
    assert required.column("x").chunk(0).buffers()[1].address == \
        table.column("x").chunk(0).buffers()[1].address
    assert [f.nullable for f in required.schema] == [False, False, True, True]
    assert store.required_columns(required) is required
    assert required.schema.metadata == table.schema.metadata


def test_a_folder_mixing_optional_and_required_chunks_reads_as_one(tmp_path):
    # chunk 0 as a spart_uq before required columns wrote it, chunk 1 as now
    store.chunks_dir(tmp_path).mkdir()
    old = pa.BufferOutputStream()
    table = pa.Table.from_pandas(frame(), preserve_index=False)
    pq.write_table(table, old, **store.parquet_options(table.schema))
    store.write_chunk(tmp_path, 0, old.getvalue())
    assert pq.read_schema(store.chunk_path(tmp_path, 0)).field("x").nullable
    store.store_chunk(tmp_path, 1, frame())
    both = read_chunks(tmp_path, 2)
    expected = pd.concat([frame(), frame()], ignore_index=True)
    pd.testing.assert_frame_equal(both, expected)
    # as samples.parquet's dataset folder is read
    files = [str(store.chunk_path(tmp_path, i)) for i in (0, 1)]
    pd.testing.assert_frame_equal(pd.read_parquet(files), expected)


def test_pyarrow_reads_a_mixed_dataset_folder_as_one_table(tmp_path):
    folder = tmp_path / "samples.parquet"
    folder.mkdir()
    table = pa.Table.from_pandas(frame(), preserve_index=False)
    pq.write_table(table, folder / "part-000000.parquet")            # optional columns
    pq.write_table(store.required_columns(table), folder / "part-000001.parquet")
    expected = pd.concat([frame(), frame()], ignore_index=True)
    pd.testing.assert_frame_equal(pq.read_table(folder).to_pandas(), expected)
    import pyarrow.dataset as ds
    pd.testing.assert_frame_equal(ds.dataset(folder).to_table().to_pandas(), expected)
