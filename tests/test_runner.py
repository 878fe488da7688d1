"""Tests of the execution layer spart_uq.runner (chunked, resumable, parallel runs).

Property tests: the same seed gives bitwise the same table for any worker count
and backend, and a run killed midway then resumed equals an uninterrupted run.
Fault tests simulate full/read-only disks by making the file writer raise (the
tests run as root, for whom chmod does not make a folder read-only).
"""

from __future__ import annotations

import errno
import functools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

import _runner_tasks as tasks
from spart_uq.runner import (
    ExecutionError,
    StaleRunError,
    chunk_paths,
    completed_chunks,
    iter_chunks,
    read_chunks,
    run_chunks,
)
from spart_uq.runner import dask_pool, store

SEED, ROWS, N = 20240611, 50, 8
FP = {"study": "toy", "seed": SEED, "rows_per_chunk": ROWS, "n_chunks": N}
TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent


@pytest.fixture(scope="module")
def expected() -> pd.DataFrame:
    return tasks.reference(SEED, ROWS, N)


def toy(**extra):
    return functools.partial(tasks.toy_task, seed=SEED, rows=ROWS, **extra)


def run(task, out_dir, **options):
    options.setdefault("jobs", 1)
    options.setdefault("progress", False)
    return run_chunks(task, N, out_dir=out_dir, fingerprint=FP, **options)


def mtimes(out_dir, chunks) -> dict:
    paths = [p for i in chunks for p in (store.chunk_path(out_dir, i),
                                         store.checksum_path(store.chunk_path(out_dir, i)))]
    return {p: p.stat().st_mtime_ns for p in paths}


# --- same seed, any worker count, same numbers --------------------------------------------


def test_sequential_run_equals_direct_computation(tmp_path, expected):
    stats = run(toy(), tmp_path)
    assert stats.computed == list(range(N))
    assert (stats.reused, stats.retried, stats.recomputed_corrupt) == (0, [], [])
    assert (stats.backend, stats.jobs) == ("sequential", 1)
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)
    manifest = json.loads((tmp_path / "chunks" / "manifest.json").read_text())
    assert manifest["fingerprint"] == FP


def test_two_loky_workers_equal_sequential_and_rerun_reuses(tmp_path, expected):
    stats = run(toy(), tmp_path, jobs=2)
    assert (stats.backend, stats.jobs, stats.computed) == ("loky", 2, list(range(N)))
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)
    before = mtimes(tmp_path, range(N))
    again = run(toy(), tmp_path, jobs=2)
    assert (again.computed, again.reused) == ([], N)
    assert mtimes(tmp_path, range(N)) == before


def test_dask_local_cluster_equals_sequential(tmp_path, expected):
    stats = run(toy(), tmp_path, jobs=2, backend="dask")
    assert (stats.backend, stats.jobs, stats.computed) == ("dask", 2, list(range(N)))
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)


# --- resuming ------------------------------------------------------------------------------


def test_killed_run_resumes_with_only_missing_chunks(tmp_path, expected):
    n_chunks = 16
    fingerprint = {"seed": SEED, "rows_per_chunk": ROWS, "n_chunks": n_chunks}
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(TESTS)]))
    cmd = [sys.executable, str(TESTS / "_runner_kill.py"), str(tmp_path),
           str(n_chunks), str(ROWS), str(SEED), "0.25", "2"]
    child = subprocess.Popen(cmd, cwd=REPO, env=env, start_new_session=True)
    try:
        _wait_for_sidecars(tmp_path, 4, child)
    finally:
        os.killpg(child.pid, signal.SIGKILL)  # the script and its loky workers
        child.wait()
    done = completed_chunks(tmp_path, n_chunks)
    assert 4 <= len(done) < n_chunks
    before = mtimes(tmp_path, done)

    stats = run_chunks(toy(), n_chunks, out_dir=tmp_path, fingerprint=fingerprint,
                       jobs=2, progress=False)
    assert stats.computed == sorted(set(range(n_chunks)) - set(done))
    assert stats.reused == len(done)
    assert mtimes(tmp_path, done) == before
    full = tasks.reference(SEED, ROWS, n_chunks)
    assert_frame_equal(read_chunks(tmp_path, n_chunks), full, check_exact=True)
    assert not list((tmp_path / "chunks").glob(".*tmp*")), "temporary files left behind"


def _wait_for_sidecars(out_dir: Path, count: int, child: subprocess.Popen) -> None:
    deadline = time.monotonic() + 30
    while len(list((out_dir / "chunks").glob("*.sha256"))) < count:
        assert child.poll() is None, "the run ended before it could be killed"
        assert time.monotonic() < deadline, "the run wrote no chunks within 30 s"
        time.sleep(0.02)


def test_corrupt_and_partial_chunks_are_recomputed(tmp_path, expected):
    run(toy(), tmp_path)
    damaged = store.chunk_path(tmp_path, 2)
    raw = bytearray(damaged.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 8] = b"\xff" * 8
    damaged.write_bytes(bytes(raw))
    store.checksum_path(store.chunk_path(tmp_path, 5)).unlink()  # killed between the files
    with pytest.raises(ExecutionError, match="chunk"):
        read_chunks(tmp_path, N)
    kept = mtimes(tmp_path, [0, 1, 3])

    stats = run(toy(), tmp_path)
    assert stats.recomputed_corrupt == [2, 5]
    assert stats.computed == [2, 5]
    assert stats.reused == N - 2
    assert mtimes(tmp_path, [0, 1, 3]) == kept
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)


def test_interrupt_mid_write_leaves_no_chunk_counted_as_done(tmp_path, monkeypatch, expected):
    real_replace = os.replace

    def interrupted_replace(src, dst):
        if Path(dst).name == "chunk-000002.parquet":
            raise KeyboardInterrupt  # Ctrl-C after the data, before the rename
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", interrupted_replace)
    with pytest.raises(KeyboardInterrupt):
        run(toy(), tmp_path)
    monkeypatch.undo()
    assert completed_chunks(tmp_path, N) == [0, 1]
    assert sorted(p.name for p in (tmp_path / "chunks").iterdir()) == [
        "chunk-000000.parquet", "chunk-000000.sha256",
        "chunk-000001.parquet", "chunk-000001.sha256", "manifest.json"]
    assert run(toy(), tmp_path).computed == list(range(2, N))
    assert_frame_equal(read_chunks(tmp_path, N), expected, check_exact=True)


def test_other_fingerprint_is_stale_until_fresh(tmp_path, expected):
    run(toy(), tmp_path)
    other = dict(FP, seed=SEED + 1)
    task = functools.partial(tasks.toy_task, seed=SEED + 1, rows=ROWS)
    with pytest.raises(StaleRunError, match="--fresh") as info:
        run_chunks(task, N, out_dir=tmp_path, fingerprint=other, jobs=1, progress=False)
    assert "seed" in str(info.value) and str(tmp_path) in str(info.value)
    stats = run_chunks(task, N, out_dir=tmp_path, fingerprint=other, jobs=1,
                       progress=False, fresh=True)
    assert stats.computed == list(range(N))
    assert_frame_equal(read_chunks(tmp_path, N), tasks.reference(SEED + 1, ROWS, N),
                       check_exact=True)


def test_chunks_without_manifest_are_stale(tmp_path):
    run(toy(), tmp_path)
    (tmp_path / "chunks" / "manifest.json").unlink()
    with pytest.raises(StaleRunError, match="no manifest"):
        run(toy(), tmp_path)


# --- faults --------------------------------------------------------------------------------


def test_stored_chunk_has_the_encoded_bytes_and_their_checksum(tmp_path):
    # store_chunk encodes straight into the file; dask's path sends encode_chunk's bytes
    table = tasks.toy_task(3, seed=SEED, rows=ROWS)
    store.chunks_dir(tmp_path).mkdir()
    store.store_chunk(tmp_path, 3, table)
    path = store.chunk_path(tmp_path, 3)
    data = path.read_bytes()
    assert data == bytes(store.encode_chunk(table, 3))
    assert store.chunk_state(tmp_path, 3) == "done"
    assert store.checksum_path(path).read_text().split()[0] == store.file_sha256(path)
    assert_frame_equal(pd.read_parquet(path), table, check_exact=True)


def test_disk_full_in_the_middle_of_a_chunk_leaves_no_partial_file(tmp_path, monkeypatch):
    # the failure comes from inside the parquet writer, after its first write
    store.chunks_dir(tmp_path).mkdir()
    real_write, calls = store._HashingWriter.write, []

    def full_write(self, data):
        calls.append(len(data))
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(self, data)

    monkeypatch.setattr(store._HashingWriter, "write", full_write)
    with pytest.raises(ExecutionError, match="no space left") as info:
        store.store_chunk(tmp_path, 0, tasks.toy_task(0, seed=SEED, rows=ROWS))
    assert "chunk-000000.parquet" in str(info.value) and "\n" not in str(info.value)
    assert len(calls) == 2 and list(store.chunks_dir(tmp_path).iterdir()) == []


@pytest.mark.parametrize(
    ("error", "words"),
    [
        (OSError(errno.ENOSPC, "No space left on device"), "no space left"),
        (OSError(errno.EROFS, "Read-only file system"), "read-only"),
        (PermissionError(errno.EACCES, "Permission denied"), "read-only"),
    ],
)
def test_unwritable_output_gives_one_line_error(tmp_path, monkeypatch, error, words):
    real_write, calls = store._atomic_write, []

    def flaky_write(path, data):  # manifest, then 2 files per chunk: fail on chunk 3
        calls.append(path)
        if len(calls) > 1 + 2 * 3:
            raise error
        real_write(path, data)

    monkeypatch.setattr(store, "_atomic_write", flaky_write)
    with pytest.raises(ExecutionError, match=words) as info:
        run(toy(), tmp_path, jobs=1)  # in-process, where the patch applies
    message = str(info.value)
    assert "\n" not in message and str(store.chunk_path(tmp_path, 0).parent) in message
    assert len(completed_chunks(tmp_path, N)) == 3


def test_worker_side_disk_full_gives_one_line_error(tmp_path):
    # loky workers store their own chunks: a full disk there surfaces the same way.
    task = functools.partial(tasks.disk_full_task, seed=SEED, rows=ROWS, full_from=N - 2)
    with pytest.raises(ExecutionError, match="no space left") as info:
        run(task, tmp_path, jobs=2)
    assert "\n" not in str(info.value)
    done = completed_chunks(tmp_path, N)
    assert 0 < len(done) <= N - 2 and all(i < N - 2 for i in done)


def test_task_error_propagates_unchanged_after_storing_finished_chunks(tmp_path):
    task = functools.partial(tasks.failing_task, seed=SEED, rows=ROWS, fail_on=5)
    with pytest.raises(ValueError, match="toy bug in chunk 5"):
        run(task, tmp_path)
    assert completed_chunks(tmp_path, N) == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="toy bug in chunk 5"):
        run(task, tmp_path, jobs=2)
    with pytest.raises(TypeError, match=r"task\(0\) returned list"):
        run_chunks(tasks.not_a_frame, 2, out_dir=tmp_path / "b", fingerprint={}, jobs=1,
                   progress=False)


def test_a_task_error_ends_the_chunks_still_running(tmp_path):
    """The pool's other workers are stopped with the error: no chunk lands after it
    (the folder's lock is released then, and another run may take the folder)."""
    task = functools.partial(tasks.failing_or_slow_task, seed=SEED, rows=ROWS, fail_on=1,
                             delay=1.0)
    with pytest.raises(ValueError, match="toy bug in chunk 1"):
        run(task, tmp_path, jobs=2)
    at_error = completed_chunks(tmp_path, N)
    time.sleep(2.0)   # a chunk left running would be stored by now
    assert completed_chunks(tmp_path, N) == at_error
    assert 1 not in at_error and len(at_error) < N - 1


def _dying(tmp_path, always=False):
    marker_dir = tmp_path / "markers"
    marker_dir.mkdir()
    return functools.partial(tasks.dying_task, seed=SEED, rows=ROWS, die_on=3,
                             marker_dir=str(marker_dir), always=always)


@pytest.mark.parametrize("backend", ["loky", "dask"])
def test_worker_that_dies_once_is_retried(tmp_path, expected, backend):
    stats = run(_dying(tmp_path), tmp_path / "out", jobs=2, backend=backend)
    assert 3 in stats.retried
    assert stats.computed == list(range(N))
    assert len(list((tmp_path / "markers").iterdir())) == 1
    assert_frame_equal(read_chunks(tmp_path / "out", N), expected, check_exact=True)


@pytest.mark.parametrize("backend", ["loky", "dask"])
def test_chunk_that_always_kills_its_worker_gives_execution_error(tmp_path, backend):
    with pytest.raises(ExecutionError, match="died twice while computing chunk 3"):
        run(_dying(tmp_path, always=True), tmp_path / "out", jobs=2, backend=backend)
    assert len(list((tmp_path / "markers").iterdir())) == 2
    assert 3 not in completed_chunks(tmp_path / "out", N)


def test_unreachable_scheduler_fails_quickly(tmp_path, monkeypatch):
    monkeypatch.setattr(dask_pool, "CONNECT_TIMEOUT_S", 1.0)
    start = time.perf_counter()
    with pytest.raises(ExecutionError, match="cannot reach the dask scheduler at tcp://127.0.0.1:1"):
        run(toy(), tmp_path, backend="dask", scheduler="tcp://127.0.0.1:1")
    assert time.perf_counter() - start < 10


def test_lost_scheduler_gives_execution_error(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(TESTS)]))
    cli = [sys.executable, "-m"]
    scheduler = subprocess.Popen(
        [*cli, "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--no-dashboard"], env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen(
        [*cli, "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-dashboard"],
        env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    killer = threading.Thread(target=_kill_after_chunks, args=(tmp_path, 2, scheduler))
    killer.start()
    try:
        with pytest.raises(ExecutionError, match=f"lost the dask scheduler at {address}"):
            run(toy_slow(0.3), tmp_path, backend="dask", scheduler=address)
    finally:
        killer.join()
        for child in (scheduler, worker):
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
    assert 2 <= len(completed_chunks(tmp_path, N)) < N


def toy_slow(delay):
    return functools.partial(tasks.slow_task, seed=SEED, rows=ROWS, delay=delay)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _kill_after_chunks(out_dir: Path, count: int, child: subprocess.Popen) -> None:
    deadline = time.monotonic() + 30
    while len(list(out_dir.glob("chunks/*.sha256"))) < count and time.monotonic() < deadline:
        time.sleep(0.02)
    child.kill()


def test_missing_dask_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutionError, match=r"pip install 'spart_uq\[dask\]'"):
        run(toy(), tmp_path, backend="dask")


def test_missing_dask_with_fresh_deletes_nothing(tmp_path, monkeypatch):
    run(toy(), tmp_path)
    before = sorted(p.name for p in (tmp_path / "chunks").iterdir())
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutionError, match="optional extra"):
        run(toy(), tmp_path, backend="dask", fresh=True)
    assert sorted(p.name for p in (tmp_path / "chunks").iterdir()) == before
    assert run(toy(), tmp_path).reused == N


def test_pool_workers_start_with_ctrl_c_ignored():
    """Ctrl-C reaches the whole process group: workers must not print tracebacks of their
    own, the parent reports it.  A process started in the block inherits SIG_IGN."""
    from spart_uq.runner.pools import _children_ignore_sigint
    probe = [sys.executable, "-c",
             "import signal; print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)"]
    # from a known state: pytest started in the background of a non-interactive shell
    # ('pytest &') inherits SIGINT ignored, and the check of 'outside' could not tell
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with _children_ignore_sigint():
            inside = subprocess.run(probe, capture_output=True, text=True, check=True).stdout
        outside = subprocess.run(probe, capture_output=True, text=True, check=True).stdout
        assert (inside.strip(), outside.strip()) == ("True", "False")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)


def test_cli_interrupted_prints_one_line(tmp_path):
    """SIGINT to the process group of a 2-worker run: one line, exit 130, no traceback;
    the run then resumes to the same chunks as an uninterrupted one."""
    study = tmp_path / "mc.toml"
    text = (Path(__file__).parent / "studies" / "spart_mc_resume.toml").read_text()
    study.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "spart_uq.terminal", "run", str(study), "--out", str(out),
           "--jobs", "2", "--quiet"]
    # SIGINT at its default in the command, as a terminal gives it: a test run started
    # in the background of a non-interactive shell ('pytest &') ignores SIGINT, and the
    # command would inherit that and run to the end (seen as this test's skip)
    child = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while len(list(out.glob("chunks/*.sha256"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(child.pid, signal.SIGINT)   # as Ctrl-C: the parent and its workers
    _, err = child.communicate(timeout=60)
    if child.returncode == 0:
        pytest.skip("the run finished before the interrupt")
    assert child.returncode == 130, err
    assert err.strip() == ("spart-uq: interrupted; finished chunks are kept, "
                           "run again to resume"), err
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr


def test_second_writer_is_refused(tmp_path):
    with store.folder_lock(tmp_path):
        with pytest.raises(ExecutionError, match="another run"):
            run(toy(), tmp_path)


# --- reading, progress, validation ---------------------------------------------------------


def test_reading_columns_and_streaming(tmp_path, expected):
    run(toy(), tmp_path)
    assert chunk_paths(tmp_path, 2) == [tmp_path / "chunks" / "chunk-000000.parquet",
                                        tmp_path / "chunks" / "chunk-000001.parquet"]
    assert_frame_equal(read_chunks(tmp_path, N, ["u", "run"]), expected[["u", "run"]],
                       check_exact=True)
    parts = list(iter_chunks(tmp_path, N, columns=["depth"], verify=False))
    assert len(parts) == N and all(len(p) == ROWS for p in parts)
    assert_frame_equal(pd.concat(parts, ignore_index=True), expected[["depth"]],
                       check_exact=True)
    with pytest.raises(ValueError, match="nope"):
        read_chunks(tmp_path, N, ["nope"])
    with pytest.raises(ExecutionError, match=r"1 of 9 chunks missing .*chunk 8"):
        read_chunks(tmp_path, N + 1)
    with pytest.raises(ExecutionError, match="missing"):
        iter_chunks(tmp_path, N + 1)  # checked before the first chunk is asked for


def test_progress_bar_counts_chunks_and_runs(tmp_path, capsys):
    run(toy(), tmp_path, progress=True, rows_per_chunk=ROWS, desc="toy study")
    err = capsys.readouterr().err
    assert "toy study" in err and f"{N}/{N}" in err and "runs/s" in err
    run(toy(), tmp_path, progress=False)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("options", "error", "field"),
    [
        ({"jobs": 0}, ValueError, "jobs"),
        ({"jobs": 1.5}, TypeError, "jobs"),
        ({"backend": "mpi"}, ValueError, "backend"),
        ({"scheduler": "tcp://x:1"}, ValueError, "scheduler"),
        ({"rows_per_chunk": -1}, ValueError, "rows_per_chunk"),
        ({"fingerprint": {"f": object()}}, TypeError, "fingerprint"),
        ({"fingerprint": ["seed"]}, TypeError, "fingerprint"),
    ],
)
def test_bad_options_name_the_field(tmp_path, options, error, field):
    options = {"out_dir": tmp_path, "fingerprint": FP, "progress": False, **options}
    with pytest.raises(error, match=field):
        run_chunks(toy(), N, **options)
    with pytest.raises(ValueError, match="n_chunks"):
        run_chunks(toy(), 0, out_dir=tmp_path, fingerprint=FP)
    with pytest.raises(TypeError, match="task"):
        run_chunks("toy", N, out_dir=tmp_path, fingerprint=FP)


@pytest.mark.parametrize("jobs", [1, 2])
def test_on_chunk_hears_of_every_chunk_once_it_is_on_disk(tmp_path, jobs):
    # first run: chunks 0-2 only (the others damaged afterwards); second run reuses 0-2
    heard = []

    def on_chunk(i):
        # the chunk is complete on disk when we hear of it
        assert store.chunk_state(tmp_path, i) == "done"
        heard.append(i)

    run(toy(), tmp_path, jobs=jobs, on_chunk=on_chunk)
    assert sorted(heard) == list(range(N)) and len(heard) == N
    for i in range(3, N):
        store.chunk_path(tmp_path, i).write_bytes(b"damaged")
    heard.clear()
    stats = run(toy(), tmp_path, jobs=jobs, on_chunk=on_chunk)
    assert stats.computed == list(range(3, N))
    assert heard[:3] == [0, 1, 2]                 # the reused ones first, in order
    assert sorted(heard[3:]) == list(range(3, N))
