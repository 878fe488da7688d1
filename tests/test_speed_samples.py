"""samples.parquet as a parquet dataset folder of the chunk files, hard-linked (no re-encoding)."""
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from spart_uq.runner import ExecutionError, chunk_paths
from spart_uq.runner.assemble import SamplesAssembler
from spart_uq.studies import run_study

STUDY = Path(__file__).parent / "studies" / "spart_mc_batch.toml"


@pytest.fixture(scope="module")
def mc_run(tmp_path_factory):
    return run_study(STUDY, out=tmp_path_factory.mktemp("mc") / "out", jobs=1, progress=False)


def test_samples_parquet_is_the_chunks_linked_not_encoded_again(mc_run):
    folder = mc_run.out_dir / "samples.parquet"
    parts = sorted(folder.iterdir())
    assert [p.name for p in parts] == [f"part-{i:06d}.parquet" for i in range(4)]
    for part, chunk in zip(parts, chunk_paths(mc_run.out_dir, 4)):
        assert os.path.samefile(part, chunk)    # the same file: no second encoding, no disk


def test_samples_parquet_reads_as_one_table_in_run_order(mc_run):
    folder = mc_run.out_dir / "samples.parquet"
    whole = pd.read_parquet(folder)
    chunks = pd.concat([pd.read_parquet(p) for p in chunk_paths(mc_run.out_dir, 4)],
                       ignore_index=True)
    pd.testing.assert_frame_equal(whole, chunks)
    np.testing.assert_array_equal(whole["run"].to_numpy(), np.arange(20000))
    assert pq.read_table(folder, columns=["G"]).num_rows == 20000
    assert ds.dataset(folder).count_rows() == 20000
    assert isinstance(whole["status"].dtype, pd.CategoricalDtype)


def test_a_rerun_rebuilds_it_and_replaces_an_old_single_file(mc_run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(mc_run.out_dir, out)
    shutil.rmtree(out / "samples.parquet")
    (out / "samples.parquet").write_bytes(b"an old single-file samples.parquet")
    again = run_study(STUDY, out=out, jobs=1, progress=False)
    assert again.runs["base"].reused == 4
    pd.testing.assert_frame_equal(pd.read_parquet(out / "samples.parquet"),
                                  pd.read_parquet(mc_run.out_dir / "samples.parquet"))
    assert not (out / "samples.parquet.tmp").exists()


def test_chunks_whose_columns_differ_are_refused_by_name(mc_run, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(mc_run.out_dir / "chunks", folder / "chunks")
    other = pd.read_parquet(chunk_paths(folder, 4)[2]).drop(columns=["G"])
    other.to_parquet(chunk_paths(folder, 4)[2], index=False)
    with pytest.raises(ExecutionError, match=r"samples\.parquet: chunk 2's columns differ"):
        with SamplesAssembler(folder, 4) as assembler:
            for i in range(4):
                assembler.ready(i)
    assert not (folder / "samples.parquet").exists()
    assert not (folder / "samples.parquet.tmp").exists()


def test_a_chunk_never_ready_leaves_no_folder(mc_run, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(mc_run.out_dir / "chunks", folder / "chunks")
    with pytest.raises(ExecutionError, match=r"chunks \[3\] were never ready"):
        with SamplesAssembler(folder, 4) as assembler:
            for i in range(3):
                assembler.ready(i)
    assert not (folder / "samples.parquet").exists()
    assert not (folder / "samples.parquet.tmp").exists()


def test_without_hard_links_the_files_are_copied(mc_run, tmp_path, monkeypatch):
    from spart_uq.runner import assemble
    folder = tmp_path / "run"
    shutil.copytree(mc_run.out_dir / "chunks", folder / "chunks")

    def no_links(*args):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(assemble.os, "link", no_links)
    with SamplesAssembler(folder, 4) as assembler:
        for i in (2, 0, 3, 1):
            assembler.ready(i)
    for part, chunk in zip(sorted((folder / "samples.parquet").iterdir()),
                           chunk_paths(folder, 4)):
        assert not os.path.samefile(part, chunk) and part.read_bytes() == chunk.read_bytes()


def test_workers_are_released_before_the_analysis_and_a_next_run_starts_new_ones(tmp_path):
    from joblib.externals.loky import reusable_executor

    from spart_uq.runner.pools import end_workers
    first = run_study(STUDY, out=tmp_path / "a", jobs=2, progress=False)
    assert first.runs["base"].backend == "loky"
    executor = reusable_executor._executor
    assert executor is None or not any(p.is_alive() for p in executor._processes.values())
    second = run_study(STUDY, out=tmp_path / "b", jobs=2, progress=False)
    assert second.runs["base"].computed == [0, 1, 2, 3]
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "a" / "samples.parquet"),
                                  pd.read_parquet(tmp_path / "b" / "samples.parquet"))
    end_workers()   # nothing left to end: no error
