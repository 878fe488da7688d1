"""runner.gather.ColumnGatherer: the analysis's columns gathered from each chunk as the run
stores it are the columns read back after it, and a chunk it cannot take falls back to
reading (studies/methods/_common.py).  The same for the figure sample and its ranks
(_common.EarlySample)."""
from __future__ import annotations

import random
import textwrap
import threading

import numpy as np
import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from spart_uq.runner import count_values, gather, read_chunks, store
from spart_uq.runner.gather import ColumnGatherer
from spart_uq.studies import run_study
from spart_uq.studies.methods import _common

STATUSES = ["ok", "no stop", "non-finite"]
ROWS, N_ROWS = 7, 30      # 5 chunks, the last of 2 rows


def chunk(i, rows=None, **replace):
    """Chunk i of a run of N_ROWS runs in chunks of ROWS: a float, an int and a status."""
    start = i * ROWS
    n = min(ROWS, N_ROWS - start) if rows is None else rows
    run = np.arange(start, start + n)
    status = np.select([run % 5 == 1, run % 11 == 3], STATUSES[1:], STATUSES[0])
    df = pd.DataFrame({"run": run, "L_tot": np.sin(run) * 100.0, "scenario": run % 3,
                       "status": pd.Categorical(status, categories=STATUSES)})
    for name, values in replace.items():
        df[name] = values
    return df


def stored(folder, chunks):
    store.chunks_dir(folder).mkdir(parents=True)
    for i, df in enumerate(chunks):
        store.store_chunk(folder, i, df)
    return folder


def gathered(folder, n_chunks, order=None, columns=("L_tot", "scenario")):
    g = ColumnGatherer(folder, n_chunks, ROWS, N_ROWS, columns, count="status")
    for i in order if order is not None else range(n_chunks):
        g.ready(i)
    return g


def test_the_gathered_columns_are_those_read_back_in_any_order(tmp_path):
    folder = stored(tmp_path / "run", [chunk(i) for i in range(5)])
    order = list(range(5))
    random.Random(1).shuffle(order)
    g = gathered(folder, 5, order + [order[0]])     # a chunk met twice is taken once
    assert g.complete()
    expected = read_chunks(folder, 5, columns=["L_tot", "scenario"])
    assert_frame_equal(g.frame(["L_tot", "scenario"]), expected, check_exact=True)
    assert_frame_equal(g.frame(["scenario"]), read_chunks(folder, 5, columns=["scenario"]),
                       check_exact=True)
    counts = g.counts()
    assert counts == count_values(folder, 5, "status")
    assert list(counts) == list(count_values(folder, 5, "status"))   # the same order
    assert sum(counts.values()) == N_ROWS and counts["ok"] > 0 and counts["no stop"] > 0
    assert g.frame(["L_tot", "run"]) is None          # a column not gathered


def test_every_column_and_no_count(tmp_path):
    folder = stored(tmp_path / "run", [chunk(i).drop(columns="status") for i in range(5)])
    g = ColumnGatherer(folder, 5, ROWS, N_ROWS, ["run", "L_tot", "scenario"])
    for i in range(5):
        g.ready(i)
    frame = g.frame(["run", "L_tot", "scenario"])
    assert_frame_equal(frame, read_chunks(folder, 5, columns=["run", "L_tot", "scenario"]),
                       check_exact=True)
    assert g.counts() is None
    assert np.shares_memory(frame["L_tot"].to_numpy(), g._arrays["L_tot"])   # not copied


def test_given_up_it_stays_so_and_reads_no_more(tmp_path, monkeypatch):
    chunks = [chunk(i) for i in range(5)]
    folder = stored(tmp_path / "run", chunks[:1] + [chunk(1, rows=2)] + chunks[2:])
    g = gathered(folder, 5, [0, 1])                 # chunk 1 too short: chunk 0's rows dropped
    store.store_chunk(folder, 1, chunks[1])          # chunk 1 computed again, as it should be
    opened = []
    original = gather.pq.ParquetFile
    monkeypatch.setattr(gather.pq, "ParquetFile", lambda path: opened.append(path) or
                        original(path))
    for i in range(1, 5):
        g.ready(i)
    assert opened == []
    assert not g.complete() and g.frame(["L_tot"]) is None and g.counts() is None


def test_an_unfinished_run_gives_nothing(tmp_path):
    folder = stored(tmp_path / "run", [chunk(i) for i in range(5)])
    g = gathered(folder, 5, [0, 1, 2, 4])
    assert not g.complete()
    assert g.frame(["L_tot"]) is None and g.counts() is None


@pytest.mark.parametrize("case", ["rows", "text", "null", "missing", "dtype", "file"])
def test_a_chunk_it_cannot_take_makes_it_give_up(tmp_path, case):
    chunks = [chunk(i) for i in range(5)]
    if case == "rows":
        chunks[1] = chunk(1, rows=ROWS - 1)
    elif case == "text":
        chunks[2] = chunk(2, scenario=["x"] * ROWS)
    elif case == "null":
        chunks[2] = chunk(2, L_tot=pd.array([1.0] * (ROWS - 1) + [None], dtype="Float64"))
    elif case == "missing":
        chunks[3] = chunk(3).drop(columns="scenario")
    elif case == "dtype":
        chunks[3] = chunk(3, scenario=np.arange(ROWS, dtype=float))
    folder = stored(tmp_path / "run", chunks[:4] if case == "file" else chunks)
    g = gathered(folder, 5)                         # case "file": chunk 4 was never stored
    assert not g.complete()
    assert g.frame(["L_tot"]) is None and g.counts() is None


STUDY = textwrap.dedent("""
    [study]
    name = "gather"
    method = "montecarlo"
    seed = 5
    outputs = ["L_tot", "G"]
    [montecarlo]
    N = 300
    [run]
    chunk_rows = 70
    [scenario]
    rows = [1, 2]
    [inputs.B]
    dist = "uniform"
    low = 8.87
    high = 13.30
    [[variants]]
    name = "twin_same_law"
    gain.twin_drag = "same_law"
    """)


def _run(tmp_path, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(STUDY)
    return run_study(path, out=tmp_path / name, jobs=1, progress=False)


def test_the_analysis_reads_no_chunk_back_and_its_tables_are_the_read_ones(tmp_path,
                                                                           monkeypatch):
    read = []

    def counting(original):
        def wrapper(*args, **kwargs):
            read.append(original.__name__)
            return original(*args, **kwargs)
        return wrapper
    monkeypatch.setattr(_common, "read_chunks", counting(_common.read_chunks))
    monkeypatch.setattr(_common, "count_values", counting(_common.count_values))
    gathered_run = _run(tmp_path, "gathered")
    assert read == []                     # every table from the gathered columns

    class Deaf(ColumnGatherer):          # gathers nothing: the analysis reads the chunks
        def ready(self, i):
            pass
    monkeypatch.setattr(_common, "ColumnGatherer", Deaf)
    read_run = _run(tmp_path, "read")
    assert read.count("read_chunks") == 2 and read.count("count_values") == 2
    keys = ("summary", "band", "status_counts", "twin_same_law/summary",
            "twin_same_law/band", "twin_same_law/status_counts")
    assert set(keys) <= set(gathered_run.tables)
    for key in keys:
        assert_frame_equal(gathered_run.tables[key], read_run.tables[key], check_exact=True)
    assert not _common._gathered          # nothing left behind for the next study


def test_a_rerun_over_finished_chunks_gathers_them_too(tmp_path, monkeypatch):
    first = _run(tmp_path, "again")
    monkeypatch.setattr(_common, "read_chunks", None)    # called: a TypeError
    monkeypatch.setattr(_common, "count_values", None)
    again = _run(tmp_path, "again")
    assert again.runs["base"].reused == again.runs["base"].n_chunks
    for key in ("summary", "band", "status_counts"):
        assert_frame_equal(again.tables[key], first.tables[key], check_exact=True)


def test_the_early_sample_is_the_figure_sample_and_its_ranks_are_kept(tmp_path):
    from spart_uq.studies import findings
    folder = stored(tmp_path / "run", [chunk(i) for i in range(5)])
    early = _common.EarlySample(folder, 5, ROWS, ["L_tot", "run", "absent"], max_rows=10)
    for i in (1, 3, 4):           # chunk 0 not stored yet: nothing is read
        early.ready(i)
    assert early.thread is None
    early.ready(0)                # chunks 0 and 1 hold the first 10 runs
    got = early.result()
    assert_frame_equal(got, _common.figure_sample(folder, 5, max_rows=10), check_exact=True)
    assert len(got) == 10
    assert findings._ranked[0] is got and set(findings._ranked[1]) == {"L_tot", "run"}
    assert_frame_equal(findings.ranks_of(got, ["run", "L_tot"]), got[["run", "L_tot"]].rank(),
                       check_exact=True)


def test_an_early_sample_whose_chunks_did_not_all_come_or_cannot_be_read_is_none(tmp_path):
    folder = stored(tmp_path / "run", [chunk(i) for i in range(5)])
    partial = _common.EarlySample(folder, 5, ROWS, max_rows=10)
    partial.ready(1)
    assert partial.result() is None
    store.chunk_path(folder, 0).write_bytes(b"not parquet")
    broken = _common.EarlySample(folder, 5, ROWS, max_rows=10)
    broken.ready(0)
    broken.ready(1)
    assert broken.result() is None   # read again after the run, which reports the error


def test_a_montecarlo_run_takes_its_figure_sample_early_with_its_ranks(tmp_path, monkeypatch):
    from spart_uq.studies import findings
    reads = []
    whole = _common.figure_sample

    def figure_sample(folder, n_chunks, max_rows=_common.FIGURE_ROWS):
        reads.append((n_chunks, threading.current_thread().name))
        return whole(folder, n_chunks, max_rows)
    monkeypatch.setattr(_common, "figure_sample", figure_sample)
    res = _run(tmp_path, "early")
    n_chunks = res.runs["base"].n_chunks
    # 600 runs, all in the sample: read once, in its thread while the other variant ran
    assert n_chunks == 9 and reads == [(n_chunks, "figure-sample")]
    assert res.sample is findings._ranked[0]
    assert set(findings._ranked[1]) == {"B", "L_tot", "G"}
    assert_frame_equal(res.sample, whole(res.out_dir, n_chunks), check_exact=True)
