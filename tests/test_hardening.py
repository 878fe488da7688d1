"""Issue 20 (hardening): what a careless or hostile user could do to a run.

Each test here failed on the code before issue 20: a run deleted or overwrote
files it had not written, accepted chunk files out of their place, broke a
second run's files, allocated without limit, or called a non-finite depth "ok".
"""
from __future__ import annotations

import dataclasses
import functools
import json
import os
import shutil
import subprocess
import sys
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
    parquet = store.chunk_path(out_dir, src)
    for path in (parquet, store.checksum_path(parquet)):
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


# --- 1-3, 7. a run deletes only what it wrote, and writes only inside its folder ----------

def cli(*args):
    from spart_uq.terminal import main
    return main(["run", *map(str, args), "--quiet", "--jobs", "1"])


def files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in Path(folder).rglob("*") if p.is_file()}


def test_empty_out_is_refused_and_deletes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("study.toml").write_text(TINY)
    Path("mine.csv").write_text("a,b\n1,2\n")
    Path("mine.png").write_bytes(b"png")
    before = files(tmp_path)
    assert cli("study.toml", "--out", "", "--fresh") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and "empty" in err, err
    assert files(tmp_path) == before


def test_out_dot_beside_study_toml_runs_and_fresh_keeps_the_user_s_files(tmp_path,
                                                                         monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("study.toml").write_text(TINY)
    Path("mine.csv").write_text("a,b\n1,2\n")
    Path("mine.png").write_bytes(b"png")
    (tmp_path / "variants").mkdir()
    Path("variants/keep.txt").write_text("mine")
    assert cli("study.toml", "--out", ".") == 0, capsys.readouterr().err
    assert Path("report.md").is_file() and Path("summary.csv").is_file()
    listed = json.loads(Path("spart-run.json").read_text())["files"]
    assert "summary.csv" in listed and "report.md" in listed
    assert not {"mine.csv", "mine.png", "study.toml", "variants/keep.txt"} & set(listed)
    assert cli("study.toml", "--out", ".", "--fresh") == 0, capsys.readouterr().err
    assert Path("study.toml").read_text() == TINY
    assert Path("mine.csv").read_text() == "a,b\n1,2\n" and Path("mine.png").is_file()
    assert Path("variants/keep.txt").read_text() == "mine"
    assert Path("report.md").is_file() and Path("samples.parquet").exists()


def test_fresh_removes_the_earlier_run_s_files_and_nothing_else(tmp_path, capsys):
    out = tmp_path / "out"
    first = tmp_path / "first.toml"
    first.write_text(TINY + '\n[[variants]]\nname = "dyn"\nmodel = {spin = "routh"}\n')
    assert cli(first, "--out", out) == 0, capsys.readouterr().err
    assert (out / "variants" / "dyn" / "summary.csv").is_file()
    report = (out / "report.md").read_text()   # 12: a Monte Carlo study has no Sobol' design
    assert "variant" in report and "Sobol' design" not in report
    (out / "mine.csv").write_text("mine")
    (out / "chunks" / "notes.txt").write_text("mine")
    second = tmp_path / "second.toml"
    second.write_text(TINY.replace("seed = 5", "seed = 6"))
    assert cli(second, "--out", out) == 2          # another study's folder: refused
    assert "--fresh" in capsys.readouterr().err
    assert cli(second, "--out", out, "--fresh") == 0, capsys.readouterr().err
    assert not (out / "variants").exists()         # the old run's variant, all of it
    assert (out / "mine.csv").read_text() == "mine"
    assert (out / "chunks" / "notes.txt").read_text() == "mine"
    assert (out / "study.toml").read_text() == second.read_text()


def test_fresh_on_a_folder_without_a_file_list_removes_only_chunks_and_samples(tmp_path):
    from spart_uq.studies.folders import RUN_FILES
    out = tmp_path / "out"
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    assert cli(study, "--out", out) == 0
    (out / RUN_FILES).unlink()                     # as a run of an older spart_uq left it
    (out / "mine.csv").write_text("mine")
    assert cli(study, "--out", out, "--fresh") == 0
    assert (out / "mine.csv").read_text() == "mine"


@pytest.mark.parametrize("name", ["..", ".", ".hidden", "a/b", "x" * 300])
def test_study_and_variant_names_are_single_path_components(tmp_path, name):
    from spart_uq.studies import StudyError, check_study
    path = tmp_path / "s.toml"
    path.write_text(TINY.replace('name = "tiny"', f'name = "{name}"'))
    with pytest.raises(StudyError, match=r"s\.toml: study\.name: "):
        check_study(path)
    path.write_text(TINY + f'\n[[variants]]\nname = "{name}"\n')
    with pytest.raises(StudyError, match=r"s\.toml: variants\[0\]\.name: "):
        check_study(path)


def test_a_variant_folder_that_leads_outside_is_refused(tmp_path, capsys):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "variants").symlink_to(elsewhere)
    study = tmp_path / "v.toml"
    study.write_text(TINY + '\n[[variants]]\nname = "dyn"\nmodel = {spin = "routh"}\n')
    assert cli(study, "--out", out) == 2
    err = capsys.readouterr().err
    assert "variants: name 'dyn'" in err and "outside the output folder" in err, err
    assert list(elsewhere.iterdir()) == [] and sorted(p.name for p in out.iterdir()) == [
        "variants"]


def test_duplicate_outputs_are_refused(tmp_path):
    from spart_uq.studies import StudyError, check_study
    path = tmp_path / "s.toml"
    path.write_text(TINY.replace('["L_tot", "G"]', '["L_tot", "L_tot"]'))
    with pytest.raises(StudyError, match=r"study\.outputs: 'L_tot' named more than once"):
        check_study(path)


def _hold_lock(folder):
    """Another process holding the folder's lock (a first run in its model runs)."""
    code = ("import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDONLY); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", code, str(folder)],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "held"
    return child


@pytest.mark.parametrize("fresh", [False, True])
def test_a_second_run_is_refused_and_touches_nothing_of_the_first(tmp_path, capsys, fresh):
    out = tmp_path / "out"
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    assert cli(study, "--out", out) == 0
    (out / "samples.parquet.tmp").write_bytes(b"the first run's, being written")
    (out / "chunks" / ".chunk-000001.parquet.tmp-1-ab").write_bytes(b"also")
    before = files(out)
    capsys.readouterr()
    child = _hold_lock(out)
    try:
        assert cli(study, "--out", out, *(["--fresh"] if fresh else [])) == 2
    finally:
        child.kill()
        child.wait()
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "another run is writing to" in err, err
    assert files(out) == before


# --- 6, 9. the study file: regular, bounded, UTF-8 ------------------------------------------

def test_study_file_that_is_a_link_to_dev_zero_fails_at_once(tmp_path):
    from spart_uq.studies import StudyError, check_study
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(StudyError, match="zero.toml: not a regular file"):
        check_study(link)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)   # opening it must not wait for a writer
    with pytest.raises(StudyError, match="fifo.toml: not a regular file"):
        check_study(fifo)


def test_study_file_size_is_capped_and_not_utf8_names_the_file(tmp_path):
    from spart_uq.studies import StudyError, check_study
    big = tmp_path / "big.toml"
    big.write_text(TINY + "#" * (2 << 20))
    with pytest.raises(StudyError, match="big.toml: larger than 1 MiB"):
        check_study(big)
    latin = tmp_path / "latin.toml"
    latin.write_bytes(TINY.replace("tiny", "caf\xe9").encode("latin-1"))
    with pytest.raises(StudyError, match=r"latin.toml: not UTF-8 text \(byte 0xe9 on line 2\)"):
        check_study(latin)


# --- 11. non-finite results are a status, never "ok" --------------------------------------

def test_an_overflowing_depth_is_not_ok():
    from spart_uq import simulate
    from spart_uq.numerics.rows import NON_FINITE
    # B = 1e304: the true depth is about 1e-152 m; the closed form overflows to inf
    res = simulate({"B": [1e304, 3.0]}, spin="none")
    assert list(res.status) == [NON_FINITE, "ok"]
    assert np.isnan(res.L_tot[0]) and np.isfinite(res.L_tot[1])
    fast = simulate({"V_ent": [1e155]}, spin="constant")
    assert list(fast.status) == [NON_FINITE] and np.isnan(fast.L_tot[0])


def test_spin_gain_of_an_overflowing_twin_is_nan_not_minus_one():
    from spart_uq.numerics.rows import NON_FINITE
    from spart_uq.probability.gain import spin_gain
    g = spin_gain({"B": 1e304})
    assert np.isnan(g.G[0]) and g.twin_status[0] == NON_FINITE   # was G = -1, status ok
    g = spin_gain({"V_ent": 1e155})
    assert np.isnan(g.G[0]) and g.status[0] == NON_FINITE


def test_spin_gain_with_two_depths_but_no_finite_ratio_gets_the_status(monkeypatch):
    from spart_uq.numerics.rows import NON_FINITE
    from spart_uq.probability import gain
    real = gain.simulate_arrays

    def twin_at_zero(inputs, **options):   # a twin that stops at once: G = L/0
        out = real(inputs, **options)
        if options.get("spin") == "none":
            out["L_tot"] = np.zeros_like(out["L_tot"])
        return out

    monkeypatch.setattr(gain, "simulate_arrays", twin_at_zero)
    g = gain.spin_gain({"F0": [30000.0]})
    assert np.isnan(g.G[0]) and g.status[0] == NON_FINITE


def test_a_masked_input_is_refused_not_ignored():
    from spart_uq import simulate
    with pytest.raises(TypeError, match=r"'F0' is a masked array with 1 masked entries"):
        simulate({"F0": np.ma.array([30000.0, 31000.0], mask=[False, True])})
    # a mask that masks nothing changes nothing
    plain = simulate({"F0": [30000.0, 31000.0]})
    assert_frame_equal(simulate({"F0": np.ma.array([30000.0, 31000.0])}), plain)


# --- 5, 8. the trial run decides --------------------------------------------------------

@pytest.mark.parametrize("fixed", ["Delta = 0.0", "omega0 = 1e12"])
def test_check_refuses_a_scenario_whose_every_trial_run_fails(tmp_path, fixed):
    from spart_uq.studies import StudyError, check_study
    path = tmp_path / "s.toml"
    path.write_text(TINY.replace("[run]", f"[fixed]\n{fixed}\n\n[run]"))
    with pytest.raises(StudyError) as info:
        check_study(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: every trial run of variant 'base' (Table 1 row 2) gives "
                          "no finite L_tot: 16 of 16 end with status 'no stop"), msg
    assert fixed.split(" =")[0] in msg and "F0 ~ uniform(low=22000, high=33000)" in msg
    assert "\n" not in msg


# --- 6. limits before allocation ---------------------------------------------------------

SOBOL = """\
[study]
name = "big"
method = "sobol"
outputs = ["L_tot"]

[sobol]
N = {N}
num_resamples = {R}

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
"""


@pytest.mark.parametrize(("text", "key"), [
    (TINY.replace("N = 200", "N = 1099511627776"), "montecarlo.N"),          # 2**40
    (SOBOL.format(N=2 ** 40, R=1000), "sobol.N"),
    (SOBOL.format(N=1024, R=100_000_000_000), "sobol.num_resamples"),
])
def test_a_study_too_large_for_this_machine_is_refused_by_check(tmp_path, text, key):
    from spart_uq.studies import StudyError, check_study
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(StudyError, match=rf"s\.toml: {key}: a run needs about .* of memory, "
                                         r"more than this machine's .* available"):
        check_study(path)


def test_run_refuses_what_does_not_fit_the_disk_before_writing(tmp_path, monkeypatch, capsys):
    from spart_uq.studies import checks
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    monkeypatch.setattr(checks, "free_space", lambda folder: 10_000)   # 10 kB free
    assert cli(study, "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err.strip()
    assert "montecarlo.N: 200 runs need about" in err and "of disk" in err, err
    assert not (tmp_path / "out").exists()


def test_estimates_follow_n_and_chunk_size():
    from spart_uq.studies import checks
    from spart_uq.studies.config import parse_study
    small = parse_study(TINY, path="t.toml")
    big = parse_study(TINY.replace("N = 200", "N = 2000000"), path="t.toml")
    (mem_s, _), (disk_s, _) = checks.needs(small, 200, jobs=2)[0][0], checks.needs(small, 200)[1]
    (mem_b, key), (disk_b, _) = checks.needs(big, 200, jobs=2)[0][0], checks.needs(big, 200)[1]
    assert key == "montecarlo.N" and mem_b == 10_000 * mem_s and disk_b == 10_000 * disk_s
    assert disk_s == 200 * 200       # the chunks (samples.parquet hard-links them)
    chunk = checks.needs(big, 200, jobs=2)[0][-1]
    assert chunk == (50 * checks.CHUNK_BYTES_PER_RUN * 2, "run.chunk_rows")


# --- 9. errors that say where --------------------------------------------------------------

@pytest.mark.parametrize("address", ["notaurl", "tcp://no host:1", "tcp://x"])
def test_a_scheduler_that_is_no_address_fails_at_once(address):
    from spart_uq.runner import check_pool_options
    with pytest.raises(ValueError, match=r"--scheduler: .* is not a scheduler address"):
        check_pool_options(None, "dask", address)


def test_a_scheduler_host_that_does_not_resolve_fails_at_once():
    from spart_uq.runner import ExecutionError, dask_pool
    with pytest.raises(ExecutionError, match="unknown host 'no-such-host.invalid'"):
        dask_pool._resolve("tcp://no-such-host.invalid:8786")


# --- 10. SIGTERM: one line, workers ended, a resumable folder --------------------------------

RESUME = Path(__file__).resolve().parent / "studies" / "spart_mc_resume.toml"  # 100 chunks


def _session_processes(sid):
    out = subprocess.run(["ps", "-e", "-o", "pid=,sid="], capture_output=True, text=True).stdout
    return [int(p) for p, s in (line.split() for line in out.splitlines()) if int(s) == sid]


@pytest.mark.parametrize("group", [False, True])
def test_sigterm_stops_in_a_second_ends_the_workers_and_resumes(tmp_path, group):
    import signal
    import time
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "spart_uq.terminal", "run", str(RESUME), "--out", str(out),
           "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob("chunks/*.sha256"))) < 3:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    (os.killpg if group else os.kill)(proc.pid, signal.SIGTERM)
    sent = time.monotonic()
    line = proc.stderr.readline()      # the message comes before the exit
    said = time.monotonic() - sent
    rc = proc.wait(timeout=60)
    err = line + proc.stderr.read()
    if rc == 0:
        pytest.skip("the run finished before the signal")
    assert rc == 143 and err == ("spart-uq: terminated (SIGTERM); finished chunks are kept, "
                                 "run again to resume\n"), err
    assert said < 1.5, said            # 1 s, and a margin for this loaded machine
    # no worker or resource tracker left (they were left for over 90 s before);
    # killed ones may take a moment to be reaped on this loaded machine
    while _session_processes(proc.pid) and time.monotonic() < sent + 10:
        time.sleep(0.1)
    left = _session_processes(proc.pid)
    assert left == [], subprocess.run(["ps", "-o", "pid,stat,etime,args", *map(str, left)],
                                      capture_output=True, text=True).stdout
    if not group:  # the folder resumes (once is enough: the suite is slow here)
        again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert again.returncode == 0 and "leaked" not in again.stderr, again.stderr


def test_a_memory_error_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    from spart_uq.studies import run as run_module
    from spart_uq.terminal import main

    def no_memory(path):
        raise MemoryError
    monkeypatch.setattr(run_module, "load_study", no_memory)
    monkeypatch.setattr("spart_uq.studies.check_study", run_module.check_study)
    assert main(["check", str(tmp_path / "any.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("spart-uq: error: out of memory;") and err.count("\n") == 1, err


def test_check_estimates_time_memory_and_disk_from_n_and_the_chunk_size():
    # issue 20: `check` estimates a run's time as well as its memory and disk
    from spart_uq.studies.checks import estimate
    from spart_uq.studies.config import load_study
    base = load_study(Path(__file__).resolve().parent / "studies" / "ishigami_sobol.toml")
    line = estimate(base, jobs=1)
    assert line.startswith("estimate: 65,536 model runs (1 variant(s)), ")
    assert "on 1 worker(s)" in line and "of memory at the peak" in line and "of disk" in line
    doubled = dataclasses.replace(base, settings={**base.settings, "N": 16384})
    assert estimate(doubled, jobs=1).startswith("estimate: 131,072 model runs")
