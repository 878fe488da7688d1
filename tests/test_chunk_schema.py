"""A chunk described and converted to Arrow without pandas (studies.evaluate, issue 18).

The workers are forked without pandas; the chunk's schema (pandas metadata
included) and its Arrow arrays must still be those that ``from_pandas`` and
``pa.array`` give, to the byte, so that the stored chunks do not change.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

import spart_uq
from spart_uq.probability.gain import as_frame
from spart_uq.runner.store import chunk_table, encode_chunk
from spart_uq.studies import evaluate
from spart_uq.studies.config import load_study
from spart_uq.studies.methods import sobol
from spart_uq.studies.methods._common import evaluator


@pytest.fixture(autouse=True)
def _computed_afresh():
    """Each test makes the schemas, template and dictionaries itself, not a cache."""
    for cached in (evaluate._chunk_schema, evaluate.arrow_template, evaluate._status_dictionary):
        cached.cache_clear()


def from_pandas(columns):
    empty = {k: np.empty(0, dtype) for k, dtype in columns}
    return pa.Schema.from_pandas(as_frame(empty), preserve_index=False)


def same(a, b):
    return a.equals(b, check_metadata=True) and a.serialize() == b.serialize()


COLUMNS = (("run", "int64"), ("scenario", "int32"), ("u_F0", "float64"), ("F0", "float64"),
           ("twin_status", "int8"), ("L_tot", "float64"), ("flag", "bool"), ("code", "int8"),
           ("status", "int8"), ("event", "float64"))


@pytest.mark.parametrize("order", [1, -1])
def test_the_template_gives_from_pandas_schema_to_the_byte(order):
    columns = tuple((k, np.dtype(d)) for k, d in COLUMNS[::order])
    got = evaluate._chunk_schema(columns, evaluate.arrow_template())
    assert same(got, from_pandas(columns))
    assert pa.types.is_dictionary(got.field("status").type)
    assert got.field("run").type == pa.int64() and got.field("flag").type == pa.bool_()


def test_a_dtype_the_template_lacks_and_no_template_take_from_pandas():
    columns = (("run", np.dtype("int64")), ("x", np.dtype("float32")), ("n", np.dtype("uint16")))
    assert same(evaluate._chunk_schema(columns, evaluate.arrow_template()), from_pandas(columns))
    assert same(evaluate._chunk_schema(columns[:1], None), from_pandas(columns[:1]))


def test_the_arrays_are_those_pa_array_gives():
    rng = np.random.default_rng(2)
    values = {"f": rng.random(37), "i": np.arange(37), "b": rng.random(37) < 0.3,
              "s": rng.integers(0, 4, 37).astype(np.int8), "nan": np.full(37, np.nan)}
    status = pa.dictionary(pa.int8(), pa.large_string())
    for kind, v in [(pa.float64(), values["f"]), (pa.int64(), values["i"]),
                    (pa.bool_(), values["b"]), (pa.float64(), values["nan"]),
                    (pa.float64(), values["f"][::2])]:
        got, want = evaluate._arrow(kind, v), pa.array(v, kind)
        assert got.type == want.type and len(got) == len(want) and got.null_count == 0
        assert np.array_equal(got.to_numpy(zero_copy_only=False), v, equal_nan=True)
        assert got.equals(want) or np.isnan(v).all()   # NaN != NaN in Arrow's equals
    got = evaluate._arrow(status, values["s"])
    want = pa.DictionaryArray.from_arrays(pa.array(values["s"], pa.int8()),
                                          pa.array(evaluate.STATUS, pa.large_string()))
    assert got.equals(want)
    small = pa.dictionary(pa.int8(), pa.string())
    assert evaluate._arrow(small, values["s"]).dictionary.equals(pa.array(evaluate.STATUS))


def _old_table(ev, i):
    """A chunk as before: pa.array of each column, the schema from an empty DataFrame."""
    arrays = ev._arrays(i)
    schema = from_pandas(tuple((k, v.dtype) for k, v in arrays.items()))
    columns = []
    for k, v in arrays.items():
        kind = schema.field(k).type
        columns.append(pa.DictionaryArray.from_arrays(pa.array(v, kind.index_type),
                                                      pa.array(evaluate.STATUS, kind.value_type))
                       if pa.types.is_dictionary(kind) else pa.array(v, kind))
    return pa.Table.from_arrays(columns, schema=schema)


def _sobol_evaluator(rows=64):
    study = load_study("studies/sobol_gain.toml")
    u = sobol.design(study)
    name, mdl, gain = study.variants[0]
    return evaluator(study, mdl, gain, study.scenarios, u, u.shape[0], rows)


def test_a_study_chunk_is_stored_as_before_to_the_byte():
    ev = _sobol_evaluator()
    assert ev.arrow == evaluate.arrow_template()
    for i in (0, 5):
        assert bytes(encode_chunk(chunk_table(ev, i), i)) == bytes(encode_chunk(_old_table(ev, i), i))


WORKER = """
import pickle, sys
import spart_uq.runner.worker_preload
from spart_uq.runner.store import chunk_table, encode_chunk
ev = pickle.loads(open(sys.argv[1], "rb").read())
data = encode_chunk(chunk_table(ev, 1), 1)
open(sys.argv[2], "wb").write(data)
print("pandas" in sys.modules, "scipy.stats" in sys.modules)
"""


def test_a_worker_computes_and_encodes_a_chunk_without_importing_pandas(tmp_path):
    ev = _sobol_evaluator()
    here = bytes(encode_chunk(chunk_table(ev, 1), 1))   # this process has pandas
    (tmp_path / "task.pkl").write_bytes(pickle.dumps(ev))
    # the spart_uq under test, wherever this process found it (cwd is not on its path)
    env = {**os.environ, "PYTHONPATH": str(Path(spart_uq.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", WORKER, str(tmp_path / "task.pkl"),
                          str(tmp_path / "chunk.parquet")], capture_output=True, text=True,
                         check=True, cwd=tmp_path, env=env)
    assert out.stdout.split() == ["False", "False"]
    assert (tmp_path / "chunk.parquet").read_bytes() == here == bytes(encode_chunk(_old_table(ev, 1), 1))


def test_the_workers_warm_up_needs_no_pandas_either():
    """What a prestarted worker runs first (loky's own start method) and what the
    forkserver preloads: the arrays' functions, as a chunk calls them."""
    code = """
import sys
from spart_uq.studies.evaluate import warm_up
warm_up([({}, {}), ({"spin": "none"}, {"twin_drag": "same_law"})], needs_gain=True)
warm_up([({"engine": "matched"}, {})], needs_gain=False)
import spart_uq.runner.worker_preload
print("pandas" in sys.modules)
"""
    env = {**os.environ, "PYTHONPATH": str(Path(spart_uq.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False"]
