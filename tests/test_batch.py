"""Batch runs of SPART studies through the real pipeline (run_study and the command line).

Property tests: the same study gives bitwise the same samples.parquet, summary
and indices for any worker count, chunk size and backend (loky, dask); a run of
the command line killed with SIGKILL and started again finishes with the same
numbers and without recomputing what was on disk; a damaged chunk is found and
recomputed; a folder of another study is refused; rows whose model run fails are
kept with their status and do not stop the batch.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from spart_uq import model
from spart_uq.studies import run_study
from spart_uq.terminal import main

TESTS = Path(__file__).resolve().parent
STUDIES = TESTS / "studies"
MC = STUDIES / "spart_mc_batch.toml"          # 20000 runs, 4 chunks of 5000
SOBOL = STUDIES / "spart_sobol_batch.toml"    # 512 runs, 6 chunks of 100
RESUME = STUDIES / "spart_mc_resume.toml"     # 4000 runs, 100 chunks of 40
NOSTOP = STUDIES / "spart_mc_nostop.toml"     # 2000 runs, some never stop
CLI = [sys.executable, "-m", "spart_uq.terminal"]


def run(path, out, **options):
    return run_study(path, out=out, progress=False, **options)


def samples(result_or_dir):
    folder = getattr(result_or_dir, "out_dir", result_or_dir)
    return pd.read_parquet(Path(folder) / "samples.parquet")


def chunk_mtimes(folder):
    return {p.name: p.stat().st_mtime_ns for p in (Path(folder) / "chunks").glob("chunk-*")}


def run_cli(*args):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=600)


# -- same numbers for any worker count, chunk size and backend --------------------------

#: name -> (run_study options, expected number of chunks)
MC_RUNS = {
    "jobs2": (dict(jobs=2), 4),
    "rows3000": (dict(jobs=1, chunk_rows=3000), 7),
    "rows7000": (dict(jobs=2, chunk_rows=7000), 3),
    "dask": (dict(jobs=2, backend="dask"), 4),
}


@pytest.fixture(scope="module")
def mc_reference(tmp_path_factory):
    """The Monte Carlo study with one process and the file's 5000-row chunks."""
    return run(MC, tmp_path_factory.mktemp("mc_jobs1"), jobs=1)


def test_mc_reference_run(mc_reference):
    s = samples(mc_reference)
    assert len(s) == 20000
    np.testing.assert_array_equal(s.run.to_numpy(), np.arange(20000))
    assert {"F0", "B", "L_tot", "G", "status"} <= set(s.columns)
    # Plain Monte Carlo points are a function of the seed alone: no u_ columns stored.
    assert not any(c.startswith("u_") for c in s.columns)
    stats = mc_reference.runs["base"]
    assert (stats.n_chunks, stats.backend, stats.jobs) == (4, "sequential", 1)
    assert stats.computed == [0, 1, 2, 3] and stats.reused == 0


@pytest.mark.parametrize("name", list(MC_RUNS))
def test_mc_identical_for_any_workers_chunks_backend(mc_reference, tmp_path, name):
    options, n_chunks = MC_RUNS[name]
    if options.get("backend") == "dask":
        pytest.importorskip("distributed")
    res = run(MC, tmp_path / name, **options)
    stats = res.runs["base"]
    assert stats.n_chunks == n_chunks and stats.computed == list(range(n_chunks))
    assert stats.backend == {"jobs2": "loky", "rows7000": "loky", "dask": "dask"}.get(
        name, "sequential")
    assert_frame_equal(samples(res), samples(mc_reference), check_exact=True)
    for table in ("summary.csv", "status_counts.csv"):
        assert (res.out_dir / table).read_bytes() == \
            (mc_reference.out_dir / table).read_bytes(), table


def test_sobol_identical_for_any_workers_and_chunks(tmp_path):
    ref = run(SOBOL, tmp_path / "jobs1", jobs=1)
    assert ref.runs["base"].n_chunks == 6
    for name, options in {"jobs2": dict(jobs=2), "rows37": dict(jobs=1, chunk_rows=37)}.items():
        res = run(SOBOL, tmp_path / name, **options)
        for table in ("indices.csv", "summary.csv"):
            assert (res.out_dir / table).read_bytes() == \
                (ref.out_dir / table).read_bytes(), (name, table)
        assert_frame_equal(samples(res), samples(ref), check_exact=True)


# -- interrupted, damaged and foreign runs ---------------------------------------------

def test_cli_killed_midway_resumes_to_the_same_numbers(tmp_path):
    killed = tmp_path / "killed"
    cmd = [*CLI, "run", str(RESUME), "--out", str(killed), "--jobs", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    chunks, deadline = killed / "chunks", time.monotonic() + 60
    try:
        # a chunk is done once its sidecar is written, after its parquet file: waiting
        # for 10 parquet files raced with the 10th sidecar (9 done at the kill)
        while len(list(chunks.glob("chunk-*.sha256"))) < 10:
            assert proc.poll() is None, f"finished before it was killed: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no chunk files after 60 s"
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # its own session: the run and any worker
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    # Done on disk = parquet and checksum sidecar (written after the parquet file).
    done = {name: mtime for name, mtime in chunk_mtimes(killed).items()
            if name.endswith(".parquet") and (chunks / name).with_suffix(".sha256").exists()}
    assert 10 <= len(done) < 100, len(done)
    assert not (killed / "samples.parquet").exists()

    time.sleep(0.01)  # a recomputed chunk would get a later mtime
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert again.stdout.startswith("report: ")
    after = chunk_mtimes(killed)
    assert {n: after[n] for n in done} == done, "a chunk on disk was computed again"
    report = (killed / "report.md").read_text(encoding="utf-8")
    m = re.search(r"runs \(base\): 100 chunks, (\d+) computed, (\d+) reused", report)
    assert m and int(m[2]) == len(done) and int(m[1]) == 100 - len(done), m

    whole = run(RESUME, tmp_path / "whole", jobs=1)
    assert_frame_equal(samples(killed), samples(whole), check_exact=True)
    assert (killed / "summary.csv").read_bytes() == (whole.out_dir / "summary.csv").read_bytes()


def test_finished_run_again_computes_nothing(mc_reference, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    before = chunk_mtimes(folder)
    res = run(MC, folder, jobs=2)
    stats = res.runs["base"]
    assert stats.computed == [] and stats.reused == 4 and stats.recomputed_corrupt == []
    assert chunk_mtimes(folder) == before
    assert_frame_equal(samples(res), samples(mc_reference), check_exact=True)
    assert (folder / "summary.csv").read_bytes() == \
        (mc_reference.out_dir / "summary.csv").read_bytes()


def corrupt_middle(path):
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 16] = bytes(b ^ 0xFF for b in data[mid:mid + 16])
    path.write_bytes(bytes(data))


def drop_sidecar(path):
    """As if killed between writing the parquet file and its checksum."""
    path.with_suffix(".sha256").unlink()


@pytest.mark.parametrize("damage", [corrupt_middle, drop_sidecar])
def test_damaged_chunk_is_recomputed(mc_reference, tmp_path, damage):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    bad = folder / "chunks" / "chunk-000001.parquet"
    damage(bad)
    before = chunk_mtimes(folder)
    time.sleep(0.01)
    res = run(MC, folder, jobs=1)
    stats = res.runs["base"]
    assert stats.recomputed_corrupt == [1] and stats.computed == [1] and stats.reused == 3
    after = chunk_mtimes(folder)
    assert after[bad.name] != before[bad.name]
    assert {n: t for n, t in after.items() if "000001" not in n} == \
        {n: t for n, t in before.items() if "000001" not in n}
    assert_frame_equal(samples(res), samples(mc_reference), check_exact=True)
    assert (bad.with_suffix(".sha256")).exists()


@pytest.fixture
def reseeded(tmp_path):
    """The Monte Carlo study file with another seed."""
    text = MC.read_text(encoding="utf-8")
    assert text.count("seed = 20240611") == 1
    path = tmp_path / "reseeded.toml"
    path.write_text(text.replace("seed = 20240611", "seed = 20240612"), encoding="utf-8")
    return path


def test_other_study_in_the_folder_needs_fresh(mc_reference, tmp_path, reseeded, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    before = chunk_mtimes(folder)
    proc = run_cli("run", reseeded, "--out", folder, "--jobs", "1", "--quiet")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "--fresh" in lines[0] and "seed" in lines[0], proc.stderr
    assert chunk_mtimes(folder) == before
    assert_frame_equal(samples(folder), samples(mc_reference), check_exact=True)

    # the same command with --fresh, in this process (main() is the console script)
    assert main(["run", str(reseeded), "--out", str(folder), "--jobs", "1", "--quiet",
                 "--fresh"]) == 0
    assert capsys.readouterr().out.strip() == f"report: {folder / 'report.md'}"
    new = samples(folder)
    assert len(new) == 20000 and not np.array_equal(new.F0, samples(mc_reference).F0)
    assert '"seed": 20240612' in (folder / "chunks" / "manifest.json").read_text()
    assert (folder / "study.toml").read_bytes() == reseeded.read_bytes()


def test_refused_study_leaves_the_folder_untouched(mc_reference, tmp_path, reseeded):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert main(["run", str(reseeded), "--out", str(folder), "--quiet"]) == 2
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_table_study_in_a_monte_carlo_folder_is_refused(mc_reference, tmp_path, capsys):
    """The deterministic table writes no chunks: its study.toml check refuses the folder."""
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    table1 = TESTS.parent / "studies" / "table1.toml"
    assert main(["run", str(table1), "--out", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "spart_mc_batch" in err and "--fresh" in err and len(err.splitlines()) == 1, err
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_edited_study_file_is_refused_as_an_earlier_version(mc_reference, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    edited = tmp_path / "edited.toml"
    text = MC.read_text(encoding="utf-8")
    for old, new in (("high = 33000.0", "high = 33000.5"),      # an input's range
                     ("seed = 20240611", "seed = 20240612"),    # the seed
                     ("N = 20000", "N = 20001"),                # the design
                     ("row = 2", "row = 3"),                    # the scenario
                     ('outputs = ["L_tot", "G"]', 'outputs = ["L_tot"]')):  # no twin
        edited.write_text(text.replace(old, new), encoding="utf-8")
        assert main(["run", str(edited), "--out", str(folder), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "--fresh" in err, (new, err)
        if "seed" not in new:
            assert f"an earlier version of {edited}" in err, (new, err)
    assert (folder / "study.toml").read_text(encoding="utf-8") == text  # the refused keep theirs


def test_edit_that_leaves_the_runs_alone_reuses_them(mc_reference, tmp_path):
    # Comments, the description, analysis settings and an output other than G do
    # not change a single run (helper-12: each forced --fresh and a full rerun).
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    edited = tmp_path / "edited.toml"
    text = MC.read_text(encoding="utf-8").replace(
        'outputs = ["L_tot", "G"]', 'outputs = ["L_tot", "G", "L_v0"]\ndescription = "edited"')
    edited.write_text(text.replace('sampling = "random"', 'sampling = "random"\nconf_level = 0.9')
                      + "\n# a comment\n", encoding="utf-8")
    res = run(edited, folder, jobs=1)
    stats = res.runs["base"]
    assert stats.computed == [] and stats.reused == 4
    assert (folder / "study.toml").read_text(encoding="utf-8") == edited.read_text(encoding="utf-8")
    pd.testing.assert_frame_equal(samples(res), samples(mc_reference))
    assert "L_v0" in set(res.tables["summary"].output)


def test_report_says_what_the_figures_cover_and_what_a_rerun_did(tmp_path, monkeypatch):
    from spart_uq.studies.methods import _common
    whole = _common.figure_sample
    monkeypatch.setattr(_common, "figure_sample",
                        lambda f, n, max_rows=None: whole(f, n, max_rows=100))
    res = run(SOBOL, tmp_path / "s", jobs=1)
    text = res.report.read_text(encoding="utf-8")
    assert "shaded (the first 100 of the 512 runs)." in text
    assert "G is a ratio (0.024 is a gain of 2.4 %)" in text
    assert "backend sequential, jobs 1" in text
    again = run(SOBOL, tmp_path / "s", jobs=1).report.read_text(encoding="utf-8")
    assert "6 chunks, 0 computed, 6 reused from disk" in again and "nothing to compute" in again


def test_fresh_with_dask_missing_deletes_nothing(mc_reference, tmp_path, monkeypatch, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["run", str(MC), "--out", str(folder), "--quiet", "--fresh",
                 "--backend", "dask"]) == 2
    assert "pip install 'spart_uq[dask]'" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_fresh_removes_the_earlier_study_s_files_only(mc_reference, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir, folder)
    (folder / "notes.txt").write_text("mine")
    old = {p.name for p in folder.iterdir()}
    assert {"chunks", "samples.parquet", "summary.csv", "report.md"} <= old
    table1 = TESTS.parent / "studies" / "table1.toml"
    assert main(["run", str(table1), "--out", str(folder), "--quiet", "--fresh"]) == 0
    new = {p.name for p in folder.iterdir()}
    # spart-run.json: the list of the run's own files, which a later --fresh removes (issue 20)
    assert new == {"notes.txt", "table1.csv", "fig1.png", "fig2.png", "table1_deviation.png",
                   "report.md", "report.html", "study.toml", "spart-run.json"}
    assert (folder / "study.toml").read_bytes() == table1.read_bytes()


# -- failing model rows -----------------------------------------------------------------

def test_rows_that_never_stop_are_kept_with_their_status(tmp_path):
    res = run(NOSTOP, tmp_path / "nostop", jobs=1)
    stats = res.runs["base"]
    assert stats.computed == [0, 1, 2, 3]
    s = samples(res)
    assert len(s) == 2000
    np.testing.assert_array_equal(s.run.to_numpy(), np.arange(2000))
    ok = s.status == "ok"
    stuck = s.status.str.startswith("no stop")
    assert (ok | stuck).all() and 50 < stuck.sum() < 1950, s.status.value_counts()
    assert s.loc[stuck, ["L_tot", "G"]].isna().all().all()
    assert np.isfinite(s.loc[ok, ["L_tot", "G"]].to_numpy()).all()
    # With spin the drag at rest is F0 Delta / c <= F0 (c = Delta + b a omega0 >= Delta),
    # so a penetrator whose burnt-out weight exceeds F0 cannot stop (theta = 90 deg).
    heavy = (s.M0 - s.M_ch) * model.G_EARTH > s.F0
    assert heavy.any() and stuck[heavy].all()

    counts = pd.read_csv(res.out_dir / "status_counts.csv").set_index("status")["count"]
    observed = s.status.astype(str).value_counts()
    assert counts.to_dict() == observed.to_dict()  # statuses that occur, with their counts
    summary = pd.read_csv(res.out_dir / "summary.csv").set_index(["output", "statistic"])
    assert summary.loc[("L_tot", "n_runs"), "value"] == 2000
    assert summary.loc[("L_tot", "n_ok"), "value"] == ok.sum()
    assert summary.loc[("L_tot", "mean"), "value"] == pytest.approx(s.L_tot[ok].mean())


# -- samples.parquet assembled while the chunks run -----------------------------------

@pytest.fixture
def chunk_folder(mc_reference, tmp_path):
    """A folder holding a copy of the reference run's 4 chunks."""
    folder = tmp_path / "copy"
    shutil.copytree(mc_reference.out_dir / "chunks", folder / "chunks")
    return folder


def _folder_bytes(folder):
    """{file name: bytes} of a samples.parquet folder."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_samples_assembled_in_any_ready_order_are_the_same_bytes(mc_reference, chunk_folder):
    from spart_uq.runner.assemble import SamplesAssembler
    want = _folder_bytes(mc_reference.out_dir / "samples.parquet")
    assert len(want) == 4
    for order in ([3, 1, 0, 2], [0, 1, 2, 3], [2, 3, 1, 0]):
        with SamplesAssembler(chunk_folder, 4) as assembler:
            for i in order:
                time.sleep(0.01)
                assembler.ready(i)
        assert _folder_bytes(chunk_folder / "samples.parquet") == want, order
        assert not (chunk_folder / "samples.parquet.tmp").exists()


def test_samples_assembly_stops_cleanly_on_an_error(chunk_folder):
    from spart_uq.runner import ExecutionError
    from spart_uq.runner.assemble import SamplesAssembler
    # the run fails after two chunks: no samples.parquet, no temporary file, the error is the run's
    with pytest.raises(RuntimeError, match="chunk 2 failed"):
        with SamplesAssembler(chunk_folder, 4) as assembler:
            assembler.ready(0)
            assembler.ready(1)
            raise RuntimeError("chunk 2 failed")
    assert not (chunk_folder / "samples.parquet").exists()
    assert not (chunk_folder / "samples.parquet.tmp").exists()
    # a chunk file that cannot be read: one ExecutionError naming samples.parquet, after the run
    (chunk_folder / "chunks" / "chunk-000001.parquet").write_bytes(b"not parquet")
    with pytest.raises(ExecutionError, match="samples.parquet"):
        with SamplesAssembler(chunk_folder, 4) as assembler:
            for i in range(4):
                assembler.ready(i)
    assert not (chunk_folder / "samples.parquet").exists()
    assert not (chunk_folder / "samples.parquet.tmp").exists()


def test_samples_assembly_that_cannot_write_names_the_file(chunk_folder, monkeypatch):
    import errno
    import shutil as shutil_module

    from spart_uq.runner import ExecutionError
    from spart_uq.runner import assemble
    from spart_uq.runner.assemble import SamplesAssembler

    def full(*args):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(assemble.os, "link", full)          # the part files cannot be made
    monkeypatch.setattr(shutil_module, "copyfile", full)
    with pytest.raises(ExecutionError, match=r"cannot write .*samples\.parquet: "):
        with SamplesAssembler(chunk_folder, 4) as assembler:
            for i in range(4):
                assembler.ready(i)
    assert not (chunk_folder / "samples.parquet").exists()
    assert len(list((chunk_folder / "chunks").glob("chunk-*.parquet"))) == 4   # the chunks stay


def test_edited_variant_is_refused_in_its_own_folder(tmp_path, capsys):
    study = tmp_path / "v.toml"
    text = (MC.read_text(encoding="utf-8").replace("N = 20000", "N = 2000")
            .replace("chunk_rows = 5000", "chunk_rows = 1000")
            + '\n[[variants]]\nname = "dyn"\nmodel.spin = "dynamic"\n')
    study.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    run(study, out, jobs=1)
    study.write_text(text.replace('model.spin = "dynamic"', 'model.spin = "routh"'),
                     encoding="utf-8")
    assert main(["run", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "variants/dyn" in err and "'routh'" in err and "--fresh" in err, err
    study.write_text(text.replace('outputs = ["L_tot", "G"]', 'outputs = ["L_tot", "G", "T_ps"]'),
                     encoding="utf-8")
    res = run(study, out, jobs=1)
    assert all(s.computed == [] and s.reused == 2 for s in res.runs.values())
