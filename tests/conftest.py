"""Shared fixtures and markers of the test suite (docs/testing.md).

The ``slow`` marker: a test that runs a study, a subprocess or a long
computation (over about a second alone on the project's 2-core machine).
The files and tests listed in :data:`SLOW` are marked here, at collection,
so their own files need no decorator; a test may also mark itself with
``@pytest.mark.slow``.  ``pytest -m "not slow"`` is then the edit-test loop
(under a minute); the full suite, ``pytest -n auto --cov``, stays the
README's and CI's command.

Every test writes only below its own ``tmp_path`` (or ``tmp_path_factory``),
which pytest-xdist gives each worker apart, so the tests run in any order
and on any number of workers.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
#: How long one command-line run in a subprocess may take before the test fails.
#: Generous: on a shared 2-core machine running two test workers, a small study
#: that takes 5 s alone has taken over 120 s.
CLI_TIMEOUT_S = 600

#: file -> test function names marked slow ("*": the whole file).  Measured with
#: ``pytest -n 2 --durations=0`` (docs/testing.md): each over about 1 s.
SLOW = {
    "test_accuracy.py": "*",
    "test_batch.py": "*",
    "test_golden.py": (),   # its slow tests mark themselves
    "test_figures.py": "*",
    "test_studies.py": "*",
    "test_runner.py": "*",
    "test_cli.py": {"test_run_prints_the_report_path", "test_console_script_check_ok",
                    "test_check_ok", "test_check_error", "test_command_line_starts_light"},
    "test_validation_rules.py": {"test_rule_CLI_EXIT_2", "test_rule_TRIAL_RUN"},
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = SLOW.get(item.path.name, ())
        if names == "*" or getattr(item, "originalname", item.name) in names:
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
