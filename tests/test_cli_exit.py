"""terminal.cli, the ``spart-uq`` program: main's exit status, after gc.freeze (the
interpreter's final collections then skip what the imports made)."""
from __future__ import annotations

import gc
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from spart_uq import terminal

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("code", [0, 2, 130])
def test_cli_exits_with_mains_status_after_freezing(monkeypatch, code):
    monkeypatch.setattr(terminal, "main", lambda: code)
    gc.unfreeze()
    try:
        with pytest.raises(SystemExit) as e:
            terminal.cli()
        assert e.value.code == code
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()   # this test process goes on: let the collector see them again


def test_main_itself_does_not_freeze():
    gc.unfreeze()
    assert terminal.main(["check", str(REPO / "studies" / "sobol_gain.toml")]) == 0
    assert gc.get_freeze_count() == 0


def test_the_console_script_is_cli():
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["project"]["scripts"]["spart-uq"] == "spart_uq.terminal:cli"


def test_python_dash_m_runs_cli():
    # the module's own entry: a bad option exits 2 with one line, as the program does
    out = subprocess.run([sys.executable, "-m", "spart_uq.terminal", "run",
                          str(REPO / "studies" / "sobol_gain.toml"), "--jobs", "0"],
                         capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
