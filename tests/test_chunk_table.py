"""A study's chunk as Arrow straight from the solver's arrays (Evaluator.table) is the
chunk that the DataFrame path gives, to the parquet byte, and the pools ask for it."""
from __future__ import annotations

import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

import spart_uq.studies.methods  # noqa: F401  (each method's module, for its design)
from spart_uq.numerics.mission import STATUS
from spart_uq.runner import store
from spart_uq.studies import config, parse_study
from spart_uq.studies.methods import _common

from conftest import REPO

#: (study, rows per chunk): a Sobol' design (u_ columns; the base variant), random rows
#: drawn on demand, scenarios over M_ch on an LHS design of 20,000 rows (chunks of 3000
#: span two scenarios), events' columns, a Morris design
CASES = [("sobol_gain.toml", 3000), ("mc_scale.toml", 4000), ("band_mch.toml", 3000),
         ("mc_gain.toml", 2500), ("reliability_depth.toml", 3000),
         ("morris_screening.toml", 700)]


def evaluator(name, chunk_rows, n_design=None):
    study = config.load_study(REPO / "studies" / name)
    method = sys.modules[f"spart_uq.studies.methods.{study.method}"]
    design = method.design(study) if hasattr(method, "design") else None
    n = (design.shape[0] if design is not None else
         n_design or min(study.settings.get("N", 10_000), 10_000))
    return _common.evaluator(study, study.model, study.gain, study.scenarios, design, n,
                             chunk_rows)


@pytest.mark.parametrize("name, chunk_rows", CASES)
def test_the_arrow_chunk_is_the_frames_to_the_byte(name, chunk_rows):
    ev = evaluator(name, chunk_rows)
    for i in sorted({0, ev.n_chunks // 2, ev.n_chunks - 1}):
        part = ev.for_chunk(i)
        frame, table = part(i), part.table(i)
        assert table.schema.equals(pa.Table.from_pandas(frame, preserve_index=False).schema,
                                   check_metadata=True)
        assert store.encode_chunk(table, i) == store.encode_chunk(frame, i)
        pd.testing.assert_frame_equal(table.to_pandas(), frame)


def test_a_chunk_spanning_two_scenarios_holds_both_in_order():
    ev = evaluator("band_mch.toml", 3000)
    n_design = ev.n_design
    i = 6   # runs 18,000-20,999 of scenarios 0 and 1 (20,000 design rows each)
    table = ev.for_chunk(i).table(i)
    runs, scen = table["run"].to_numpy(), table["scenario"].to_numpy()
    np.testing.assert_array_equal(runs, np.arange(18_000, 21_000))
    np.testing.assert_array_equal(scen, runs // n_design)
    assert len(set(scen)) == 2
    m_ch = table["M_ch"].to_numpy()
    assert all(len(set(m_ch[scen == s])) == 1 for s in set(scen))
    assert m_ch[scen == scen[0]][0] != m_ch[scen == scen[-1]][0]


def test_statuses_are_the_solvers_codes_as_a_dictionary():
    ev = evaluator("mc_scale.toml", 3000)
    table = ev.table(0)
    for col in ("status", "twin_status"):
        kind = table.schema.field(col).type
        assert pa.types.is_dictionary(kind) and kind.index_type == pa.int8()
        assert table[col].combine_chunks().dictionary.to_pylist() == list(STATUS)
    assert set(table["status"].to_pandas()) <= set(STATUS)


def test_the_test_model_and_column_chunks_take_the_frames_path():
    text = (REPO / "tests" / "studies" / "ishigami_sobol.toml").read_text()
    study = parse_study(text.replace("N = 8192", "N = 64"))
    design = sys.modules["spart_uq.studies.methods.sobol"].design(study)
    ev = _common.evaluator(study, study.model, study.gain, study.scenarios, design,
                           design.shape[0], 100)
    table = ev.table(1)
    assert table.equals(pa.Table.from_pandas(ev(1), preserve_index=False))
    assert table["status"].type == pa.large_string()   # the test model's own column
    cols = _common.evaluator(study, study.model, study.gain, study.scenarios, design,
                             design.shape[0], 100, columns=("scenario", "Y", "status"))
    assert cols.table(0).column_names == ["scenario", "Y", "status"]
    assert store.encode_chunk(cols.table(0), 0) == store.encode_chunk(cols(0), 0)


class _FrameTask:
    def __call__(self, i):
        return pd.DataFrame({"run": [i], "x": [0.5 * i]})


class _TableTask(_FrameTask):
    def table(self, i):
        return pa.table({"run": [i], "x": [-1.0]})


def test_chunk_table_asks_a_task_for_its_table_where_it_has_one(tmp_path):
    assert store.chunk_table(_FrameTask(), 3).equals(_FrameTask()(3))
    assert store.chunk_table(_TableTask(), 3).equals(pa.table({"run": [3], "x": [-1.0]}))
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 3, store.chunk_table(_TableTask(), 3))
    back = pd.read_parquet(store.chunk_path(tmp_path, 3))
    assert back.to_dict("list") == {"run": [3], "x": [-1.0]}
