"""terminal.cli, the ``spart-uq`` program: main's exit status, after gc.freeze (the
interpreter's final collections then skip what the imports made), by terminal._exit
(without the teardown of the modules' objects)."""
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
    monkeypatch.setattr(terminal, "_exit", sys.exit)   # the real one would end pytest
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


def _exit_in_a_child(body, code):
    script = ("import atexit, sys, threading, time\n"
              "from spart_uq import terminal\n" + body + f"\nterminal._exit({code!r})\n")
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=REPO)


def test_exit_waits_for_threads_runs_atexit_and_flushes_first():
    # what the interpreter would do before its teardown, in its order: the threads
    # that are not daemons, then the atexit functions, then the streams flushed
    out = _exit_in_a_child(
        "class Torn:\n"
        "    def __del__(self):\n"
        "        sys.stdout.write('teardown;')\n"
        "kept = Torn()\n"   # freed only by the modules' teardown, which is skipped
        "atexit.register(lambda: sys.stdout.write('atexit;'))\n"
        "def late():\n"
        "    time.sleep(0.3)\n"
        "    sys.stdout.write('thread;')\n"
        "threading.Thread(target=late).start()\n"
        "sys.stdout.write('buffered;')\n"
        "sys.stderr.write('err')", 3)
    assert out.returncode == 3, out.stderr
    assert out.stdout == "buffered;thread;atexit;"
    assert out.stderr == "err"


def test_exit_with_a_status_that_is_no_int_is_sys_exits():
    out = _exit_in_a_child("", "a message")
    assert out.returncode == 1 and out.stderr.strip() == "a message"


def test_exit_where_the_flush_fails_is_the_interpreter_s_own():
    # a standard output whose flush fails (a closed pipe): the interpreter reports it,
    # and sets the status, as it would have without terminal._exit
    body = ("class Closed:\n"
            "    def write(self, text):\n"
            "        return len(text)\n"
            "    def flush(self):\n"
            "        raise BrokenPipeError(32, 'Broken pipe')\n"
            "sys.stdout = Closed()")
    ours = _exit_in_a_child(body, 0)
    plain = subprocess.run([sys.executable, "-c", "import sys\n" + body + "\nsys.exit(0)"],
                           capture_output=True, text=True, cwd=REPO)
    assert ours.returncode == plain.returncode == 120
    for out in (ours, plain):   # the same report (but the object's address and the lines)
        assert out.stderr.startswith("Exception ignored") and \
            out.stderr.strip().endswith("BrokenPipeError: [Errno 32] Broken pipe"), out.stderr
