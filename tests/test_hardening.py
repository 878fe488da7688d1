"""Issue 20 (hardening): what a careless or hostile user could do to a run.

Each test here failed on the code before issue 20: a run deleted or overwrote
files it had not written, accepted chunk files out of their place, broke a
second run's files, allocated without limit, or called a non-finite depth "ok".
"""
from __future__ import annotations

import functools
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

import _runner_tasks as tasks
from spart_uq.runner import read_chunks, run_chunks, store

SEED, ROWS, N = 77, 40, 6
FP = {"study": "toy", "seed": SEED, "n_runs": ROWS * N, "chunk_rows": ROWS}
TINY = """\
[study]
name = "tiny"
method = "montecarlo"
seed = 5
outputs = ["L_tot", "G"]

[montecarlo]
N = 200

[scenario]
row = 2

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0

[run]
chunk_rows = 50
"""


def toy_run(out_dir, **options):
    task = functools.partial(tasks.toy_task, seed=SEED, rows=ROWS)
    return run_chunks(task, N, out_dir=out_dir, fingerprint=FP, jobs=1, progress=False,
                      rows_per_chunk=ROWS, **options)


def copy_chunk(out_dir, src, dst):
    for path in (store.chunk_path(out_dir, src), store.checksum_path(store.chunk_path(out_dir, src))):
        shutil.copyfile(path, path.with_name(path.name.replace(f"{src:06d}", f"{dst:06d}")))


# --- 4. a chunk's checksum binds it to its place ------------------------------------------

def test_sidecar_names_the_chunk_its_rows_and_its_run(tmp_path):
    toy_run(tmp_path)
    text = store.checksum_path(store.chunk_path(tmp_path, 5)).read_text().splitlines()
    assert text[0].split()[1] == "chunk-000005.parquet"
    run_sha = store.ChunkPlace.of(FP).run_sha256
    assert text[1] == f"# place: chunk 5 rows 200-240 of run {run_sha}"


def test_a_chunk_copied_over_another_index_is_recomputed(tmp_path):
    toy_run(tmp_path)
    expected = read_chunks(tmp_path, N)
    copy_chunk(tmp_path, 0, 4)   # intact bytes, own checksum matches: the place does not
    stats = toy_run(tmp_path)
    assert stats.recomputed_foreign == [4] and stats.computed == [4]
    assert stats.recomputed_corrupt == []
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)


def test_two_swapped_chunks_are_both_recomputed(tmp_path):
    toy_run(tmp_path)
    expected = read_chunks(tmp_path, N)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    a, b = store.chunk_path(tmp_path, 1), store.chunk_path(tmp_path, 2)
    for p in (a, store.checksum_path(a)):
        shutil.move(p, scratch / p.name)
    copy_chunk(tmp_path, 2, 1)
    for p in (scratch / a.name, scratch / store.checksum_path(a).name):
        shutil.copyfile(p, tmp_path / "chunks" / p.name.replace("000001", "000002"))
    assert toy_run(tmp_path).recomputed_foreign == [1, 2]
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)


def test_a_chunk_of_another_run_is_recomputed(tmp_path):
    other = tmp_path / "other"
    task = functools.partial(tasks.toy_task, seed=SEED + 1, rows=ROWS)
    run_chunks(task, N, out_dir=other, fingerprint=dict(FP, seed=SEED + 1), jobs=1,
               progress=False, rows_per_chunk=ROWS)
    mine = tmp_path / "mine"
    toy_run(mine)
    expected = read_chunks(mine, N)
    for p in (store.chunk_path(other, 3), store.checksum_path(store.chunk_path(other, 3))):
        shutil.copyfile(p, mine / "chunks" / p.name)
    assert toy_run(mine).recomputed_foreign == [3]
    assert_frame_equal(read_chunks(mine, N), expected, check_exact=True)


def test_study_run_warns_of_a_foreign_chunk_and_keeps_its_numbers(tmp_path, capsys):
    from spart_uq.terminal import main
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    assert main(["run", str(study), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    before = pd.read_parquet(out / "samples.parquet")
    summary = (out / "summary.csv").read_text()
    capsys.readouterr()
    copy_chunk(out, 0, 3)
    assert main(["run", str(study), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert "[3]" in err and "another chunk or run" in err, err
    after = pd.read_parquet(out / "samples.parquet")
    assert after["run"].is_unique
    assert_frame_equal(after, before, check_exact=True)
    assert (out / "summary.csv").read_text() == summary
