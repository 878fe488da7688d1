"""Tests of the command line ``spart-uq`` (spart_uq.terminal), run as a subprocess.

Bad input of any kind -- study file, option, output folder -- is one line on
stderr, exit status 2, no traceback and no output folder.
"""
from __future__ import annotations

import shutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

from spart_uq.terminal import main

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
STUDIES = TESTS / "studies"
CLI = [sys.executable, "-m", "spart_uq.terminal"]


def run_cli(*args, cwd=None):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


def assert_one_line_error(proc):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("spart-uq: error: "), proc.stderr
    assert proc.stdout == ""
    return lines[0]


def test_command_line_starts_light():
    """Parsing (and --help) imports neither numpy nor the study layers: a Ctrl-C while
    they load is caught by main(), and the backend choices are the runner's."""
    code = ("import sys, spart_uq.terminal as t; "
            "print(sorted(m for m in ('numpy', 'pandas', 'spart_uq.studies') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    from spart_uq import runner, terminal
    assert terminal.BACKENDS == runner.BACKENDS


def test_check_ok():
    proc = run_cli("check", STUDIES / "ishigami_sobol.toml")
    assert proc.returncode == 0, proc.stderr
    first, second = proc.stdout.strip().splitlines()
    assert first == (f"{STUDIES / 'ishigami_sobol.toml'}: ok (sobol, "
                     "3 uncertain inputs, 1 variant(s))")
    # issue 20: check estimates the run's time, memory and disk (N = 8192, d = 3, second order: 8192 x 8 runs)
    assert re.fullmatch(r"estimate: 65,536 model runs \(1 variant\(s\)\), (under 1 s|about \d+ s) "
                        r"of model time on \d+ worker\(s\), [\d.]+ [kMGT]?B of memory at the "
                        r"peak, [\d.]+ [kMGT]?B of disk", second), second
    assert proc.stderr == ""


@pytest.mark.skipif(shutil.which("spart-uq") is None, reason="console script not on PATH")
def test_console_script_check_ok():
    proc = subprocess.run(["spart-uq", "check", str(REPO / "studies" / "sobol_gain.toml")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "ok (sobol, 7 uncertain inputs, 5 variant(s))" in proc.stdout


def test_check_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nmethod = "sobol"\n[sobol]\nN = 100\n[inputs.F0]\n'
                   'dist = "uniform"\nlow = 1.0\nhigh = 2.0\n', encoding="utf-8")
    line = assert_one_line_error(run_cli("check", bad))
    assert str(bad) in line and "sobol.N" in line


@pytest.mark.parametrize("command", ["check", "run"])
def test_missing_study_file(tmp_path, capsys, command):
    """In-process (cheap): the same main() the console script calls."""
    missing = tmp_path / "missing.toml"
    extra = ["--out", str(tmp_path / "out")] if command == "run" else []
    assert main([command, str(missing), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(missing) in err and "cannot read" in err
    assert not (tmp_path / "out").exists()


R0_STUDY = """
[study]
name = "r0"
method = "montecarlo"
seed = 1
outputs = ["L_tot"]
[scenario]
row = 6
[fixed]
R = 0.0
[montecarlo]
N = 1000
[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
"""


@pytest.mark.parametrize("command", ["check", "run"])
def test_values_that_fail_together_are_found_by_a_trial_run(tmp_path, capsys, command):
    # Each value is in range, but R = 0 cannot lift row 6 (V_ent = 0) to V_opt:
    # check and run both say so, in one line naming the file and R, and run writes nothing.
    study = tmp_path / "r0.toml"
    study.write_text(R0_STUDY, encoding="utf-8")
    out = tmp_path / "out"
    extra = ["--out", str(out), "--quiet"] if command == "run" else []
    assert main([command, str(study), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spart-uq: error: ")
    assert str(study) in err and "'R' must be > 0" in err and "Table 1 row 6" in err
    assert not out.exists()


def test_run_prints_the_report_path(tmp_path):
    out = tmp_path / "out"
    proc = run_cli("run", STUDIES / "ishigami_morris.toml", "--out", out, "--jobs", "1",
                   "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == [f"report: {out / 'report.md'}"]
    assert (out / "report.md").is_file() and (out / "indices.csv").is_file()
    assert proc.stderr == ""  # --quiet: no progress bars
    assert (out / "study.toml").read_bytes() == (STUDIES / "ishigami_morris.toml").read_bytes()


@pytest.mark.parametrize("options, words", [
    (["--jobs", "0"], ["--jobs", ">= 1"]),
    (["--jobs", "-3"], ["--jobs", ">= 1"]),
    (["--scheduler", "tcp://127.0.0.1:8786"], ["--scheduler", "--backend dask"]),
    (["--backend", "loky", "--scheduler", "tcp://127.0.0.1:8786"], ["--scheduler"]),
    (["--chunk-rows", "0"], ["chunk_rows", "positive"]),
])
def test_bad_options_one_line_exit_2_no_folder(tmp_path, capsys, options, words):
    """In-process through main(): exit status 2, one line, no output folder."""
    out = tmp_path / "out"
    assert main(["run", str(STUDIES / "ishigami_morris.toml"), "--out", str(out), "--quiet",
                 *options]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith("spart-uq: error: ")
    assert all(w in captured.err for w in words), captured.err
    assert not out.exists()


@pytest.mark.parametrize("option, named", [(("--jobs", "0"), "--jobs"),
                                           (("--scheduler", "tcp://127.0.0.1:8786"),
                                            "--backend dask")])
def test_bad_run_option_subprocess_one_line(tmp_path, option, named):
    out = tmp_path / "out"
    line = assert_one_line_error(run_cli("run", STUDIES / "ishigami_morris.toml", "--out", out,
                                         *option))
    assert named in line
    assert not out.exists()


def test_out_is_a_file(tmp_path, capsys):
    out = tmp_path / "a_file"
    out.write_text("keep me", encoding="utf-8")
    assert main(["run", str(STUDIES / "ishigami_morris.toml"), "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(out) in err
    assert out.read_text(encoding="utf-8") == "keep me"


def test_damaged_chunk_is_reported_on_rerun(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", str(STUDIES / "ishigami_morris.toml"), "--out", str(out), "--quiet",
            "--jobs", "1", "--chunk-rows", "200"]
    assert main(args) == 0
    chunk = out / "chunks" / "chunk-000001.parquet"
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0xFF
    chunk.write_bytes(bytes(data))
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "damaged chunk files [1]" in err and "recomputed" in err
    assert "1 damaged and recomputed" in (out / "report.md").read_text()
