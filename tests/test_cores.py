"""The CPUs a command may use: the default of --jobs and of every pool (spart_uq.cores)."""
from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

import joblib
import pytest

import spart_uq
from spart_uq import cores

#: the folder of the spart_uq under test, for the subprocesses' PYTHONPATH
PACKAGE_ROOT = str(Path(spart_uq.__file__).resolve().parents[1])

one_cpu = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"),
                             reason="needs an affinity mask (Linux)")

# this process bound to its first CPU, as taskset -c or a batch job's cpuset binds it
BOUND = """
import os, sys
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from spart_uq import cores
from spart_uq.runner import run_chunks
sys.path.insert(0, sys.argv[1])
import _runner_tasks as tasks
stats = run_chunks(tasks.pid_task, 3, out_dir=sys.argv[2], fingerprint={"t": 1}, progress=False)
print(os.cpu_count() >= 1, cores.usable_cores(), cores.affinity_cores(), stats.backend, stats.jobs)
"""


def test_the_usable_cores_are_joblibs_and_the_affinity_masks():
    assert cores.usable_cores() == max(1, joblib.cpu_count())
    if hasattr(os, "sched_getaffinity"):
        assert cores.affinity_cores() == len(os.sched_getaffinity(0))
    assert 1 <= cores.usable_cores() <= (os.cpu_count() or 1)


@one_cpu
def test_a_process_bound_to_one_cpu_runs_its_chunks_in_itself(tmp_path):
    """jobs=None under a one-CPU affinity mask: one process, no pool (os.cpu_count()
    still counts the machine's CPUs)."""
    env = {**os.environ, "PYTHONPATH": PACKAGE_ROOT}
    out = subprocess.run([sys.executable, "-c", BOUND, str(Path(__file__).parent),
                          str(tmp_path / "run")], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "1", "1", "sequential", "1"]


def test_one_cpu_is_one_core(monkeypatch):
    """In this process too (the bound subprocess above is not followed by mutmut):
    one CPU is one core, not the floor of 1 raised."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3}, raising=False)
    assert cores.affinity_cores() == 1
    monkeypatch.setattr(joblib, "cpu_count", lambda: 1)
    assert cores.usable_cores() == 1
    monkeypatch.setattr(joblib, "cpu_count", lambda: 0)   # never fewer than one
    assert cores.usable_cores() == 1


def test_without_an_affinity_mask_the_machines_cpus_count(monkeypatch):
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert cores.affinity_cores() == 3
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert cores.affinity_cores() == 1


def test_one_blas_thread_where_the_user_chose_none():
    env = {"MKL_NUM_THREADS": "4", "PATH": "/bin"}
    cores.one_blas_thread(env)
    assert env == {"MKL_NUM_THREADS": "4", "PATH": "/bin", "OPENBLAS_NUM_THREADS": "1",
                   "VECLIB_MAXIMUM_THREADS": "1"}
    assert set(cores.BLAS_THREADS) <= set(env)


def test_the_command_line_pins_blas_before_numpy_loads(monkeypatch):
    """cli() sets the variables in its own environment (read by the BLAS library as it
    loads, and inherited by the forkserver, its workers and the figures' children)
    before main, where the imports happen."""
    from spart_uq import terminal
    # a copy of the environment, so that what cli() sets does not outlive the test
    monkeypatch.setattr(os, "environ", {k: v for k, v in os.environ.items()
                                        if k not in cores.BLAS_THREADS})
    seen = {}

    def main():
        seen.update({name: os.environ.get(name) for name in cores.BLAS_THREADS})
        return 0
    monkeypatch.setattr(terminal, "main", main)
    monkeypatch.setattr(gc, "freeze", lambda: None)   # this long process's objects stay collectable
    monkeypatch.setattr(terminal, "_exit", sys.exit)   # the real one would end pytest
    with pytest.raises(SystemExit) as stop:
        terminal.cli()
    assert stop.value.code == 0
    assert seen == dict.fromkeys(cores.BLAS_THREADS, "1")


# band_mch.toml (Table 1 rows 1-5, 20,000 LHS rows) on rows 1 and 2 and 11,000 rows: its
# summary takes a dot product over the design rows (its clusters' residuals), which
# OpenBLAS sums on all its threads, one per core, from 10,000 values on
def small_band(shipped_studies):
    text = (shipped_studies / "band_mch.toml").read_text()
    for old, new in (("N = 20000", "N = 11000"), ("rows = [1, 2, 3, 4, 5]", "rows = [1, 2]"),
                     ('outputs = ["L_tot", "L_in", "G"]', 'outputs = ["G"]')):
        assert old in text
        text = text.replace(old, new)
    return text


@one_cpu
@pytest.mark.skipif(len(getattr(os, "sched_getaffinity", lambda _: ())(0)) < 2,
                    reason="needs two CPUs to compare with one")
def test_a_studys_numbers_do_not_depend_on_the_cores_it_runs_on(tmp_path, shipped_studies,
                                                                write_study):
    """The same study on one CPU and on all of them: the same tables, to the byte.
    Without one BLAS thread, the summary's interval of P(G<0) differed in its last
    digit (numpy's OpenBLAS splits the dot product over its threads)."""
    study = write_study(small_band(shipped_studies), "band.toml")
    env = {k: v for k, v in os.environ.items() if k not in cores.BLAS_THREADS}
    env["PYTHONPATH"] = PACKAGE_ROOT
    # the command bound to the first CPU by itself, as taskset would (no preexec_fn:
    # it is not safe in a process with threads)
    one = ("import os, runpy; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
           "runpy.run_module('spart_uq.terminal', run_name='__main__')")
    tables = {}
    for name, start in (("one", ["-c", one]), ("all", ["-m", "spart_uq.terminal"])):
        out = subprocess.run(
            [sys.executable, *start, "run", str(study), "--quiet", "--out", str(tmp_path / name)],
            capture_output=True, text=True, env=env, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        tables[name] = {p.name: p.read_bytes() for p in sorted((tmp_path / name).glob("*.csv"))}
    assert "summary.csv" in tables["one"]
    assert tables["one"] == tables["all"]
