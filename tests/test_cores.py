"""The CPUs a command may use: the default of --jobs and of every pool (spart_uq.cores)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import joblib
import pytest

import spart_uq
from spart_uq import cores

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
    env = {**os.environ, "PYTHONPATH": str(Path(spart_uq.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", BOUND, str(Path(__file__).parent),
                          str(tmp_path / "run")], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "1", "1", "sequential", "1"]


def test_without_an_affinity_mask_the_machines_cpus_count(monkeypatch):
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert cores.affinity_cores() == 3
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert cores.affinity_cores() == 1
