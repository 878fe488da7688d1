"""Shared fixtures and markers of the test suite (docs/testing.md).

The ``slow`` marker: a test that runs a study, a subprocess or a long
computation.  Every test is marked here, at collection, except those of the
quick files of :data:`QUICK`; a test of a quick file may also mark itself
with ``@pytest.mark.slow``.  ``pytest -m "not slow"`` is then the edit-test loop
(under a minute); the full suite, ``pytest -n auto --cov``, stays the
README's and CI's command.

Every test writes only below its own ``tmp_path`` (or ``tmp_path_factory``),
which pytest-xdist gives each worker apart, so the tests run in any order
and on any number of workers.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# pytest-xdist runs one test worker per core, and a test's command-line runs start
# worker processes of their own: OpenBLAS's threads (one per core in each process)
# would then only contend for the cores, and each small LAPACK call (a 2x2 triangular
# solve of scipy's gaussian_kde, a FORM step) waits for them to wake (docs/testing.md).
# Set before the workers start, so they and their subprocesses load OpenBLAS with it;
# a value the user set is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
#: How long one command-line run in a subprocess may take before the test fails.
#: Generous: on a shared 2-core machine running two test workers, a small study
#: that takes 5 s alone has taken over 120 s.
CLI_TIMEOUT_S = 600

#: The quick files: file -> names of its tests that are slow all the same.  Every
#: test of a file not listed here is slow: a new test file joins the quick loop
#: by its entry here.  Chosen from mutmut's per-test timings (docs/testing.md).
QUICK = {
    "test_chunk_table.py": (),
    "test_chunk_schema.py": (),
    "test_count_values.py": (),
    "test_gather.py": {"test_the_analysis_reads_no_chunk_back_and_its_tables_are_the_read_ones",
                       "test_a_rerun_over_finished_chunks_gathers_them_too"},
    "test_heap.py": ("test_the_workers_keep_the_heap",),
    "test_fork_memory.py": (),
    "test_required_columns.py": (),
    "test_store_pins2.py": (),
    "test_sobol_design.py": (),
    "test_sobol_sequence.py": (),
    "test_cubic_polish.py": (),
    "test_cli_exit.py": (),
    "test_model.py": (),
    "test_model_pins.py": (),
    "test_store_pins.py": (),
    "test_config_pins.py": (),
    "test_analysis_pins.py": (),
    "test_gain_pins.py": (),
    "test_gain_pins2.py": (),
    "test_spin_down_pins.py": (),
    "test_rows_pins.py": (),
    "test_sobol_analysis_pins.py": (),
    "test_reliability_pins.py": (),
    "test_calibration_pins.py": (),   # its sampler runs and SALib defaults mark themselves slow
    "test_calibration_pins2.py": (),
    "test_numerics_pins.py": (),
    "test_numerics_pins2.py": (),
    "test_numerics_pins3.py": (),
    "test_thrust_pins.py": (),
    "test_numerics_pins4.py": (),
    "test_numerics_pins5.py": (),
    "test_numerics_pins6.py": (),
    "test_closed_form.py": (),
    "test_probability_pins.py": (),
    "test_gauss_tables.py": (),
    "test_reference_pins.py": (),
    "test_chunk_task.py": (),
    "test_summary_select.py": (),
    "test_golden.py": (),   # its slow tests (they run studies) mark themselves
    "test_validation_rules.py": {"test_rule_CLI_EXIT_2", "test_rule_TRIAL_RUN"},
    "test_summary.py": {"test_grouped_intervals_cover_where_the_runs_of_a_group_are_alike"},
    "test_gain.py": {"test_gain_is_pairwise_ratio_against_the_twin",
                     "test_gas_inputs_alone_give_one_row_each"},
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        slow_here = QUICK.get(item.path.name)
        if slow_here is None or getattr(item, "originalname", item.name) in slow_here:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def repo():
    """The repository's root folder."""
    return REPO


@pytest.fixture(scope="session")
def test_studies():
    """tests/studies/, the small study files of the tests."""
    return TESTS / "studies"


@pytest.fixture(scope="session")
def shipped_studies():
    """studies/, the study files shipped with the package."""
    return REPO / "studies"


@pytest.fixture
def run_cli():
    """``run_cli(*args, cwd=None)``: ``spart-uq ARGS`` in a subprocess, its output captured."""
    def run(*args, cwd=None):
        return subprocess.run([sys.executable, "-m", "spart_uq.terminal", *map(str, args)],
                              capture_output=True, text=True, cwd=cwd, timeout=CLI_TIMEOUT_S)
    return run


@pytest.fixture
def write_study(tmp_path):
    """``write_study(text, name="study.toml")``: a study file in this test's folder."""
    def write(text, name="study.toml"):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path
    return write
