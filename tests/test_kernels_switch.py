"""The numba kernels' switch and first use: SPART_UQ_NO_NUMBA reaches worker
processes; the first use from many threads at once builds one set of kernels."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

#: each test starts an interpreter that imports numba and compiles the kernels
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]


def python(code, **env):
    """Run ``code`` in a fresh interpreter (first use of the kernels is its own)."""
    full = {**os.environ, "PYTHONPATH": str(REPO), **env}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=full,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_first_use_from_eight_threads_builds_one_set_of_kernels():
    # before the lock, each of the 8 threads found no kernels and built (and
    # compiled) its own: 8 distinct dispatchers
    out = python("""
        import threading
        from spart_uq.numerics import kernels
        seen, barrier = [], threading.Barrier(8)
        def first_use():
            barrier.wait()
            k = kernels._kernels()
            seen.append((len(k), id(k["fixed_spin_coast"]), id(k["entry_rows"])))
        threads = [threading.Thread(target=first_use) for _ in range(8)]
        for t in threads: t.start()
        for t in threads: t.join()
        print(len(seen), len({s[0] for s in seen}), len(set(seen)))
    """)
    assert out == "8 1 1"


WORKERS = """
    import joblib
    from spart_uq.numerics import kernels
    def state():
        from spart_uq.numerics import kernels
        return kernels.USE_NUMBA, kernels.available()
    here = state()
    there = set(joblib.Parallel(n_jobs=2, backend="loky")(
        joblib.delayed(state)() for _ in range(4)))
    print(here, sorted(there))
"""


def test_no_numba_environment_variable_reaches_the_workers():
    assert python(WORKERS, SPART_UQ_NO_NUMBA="1") == "(False, False) [(False, False)]"


def test_numba_is_on_without_the_variable_and_with_0():
    assert python(WORKERS, SPART_UQ_NO_NUMBA="0") == "(True, True) [(True, True)]"


def test_disable_reaches_workers_started_after_it():
    out = python("""
        import joblib
        from spart_uq.numerics import kernels
        kernels.disable()
        def state():
            from spart_uq.numerics import kernels
            return kernels.available()
        print(kernels.available(), set(joblib.Parallel(n_jobs=2, backend="loky")(
            joblib.delayed(state)() for _ in range(4))))
    """, SPART_UQ_NO_NUMBA="")
    assert out == "False {False}"
