"""Workers started ahead of the run (runner.pools.prestart_workers, issue 18)."""
from __future__ import annotations

import functools
import os

import pandas as pd

import _runner_tasks as tasks
from spart_uq.runner import pools, read_chunks, run_chunks


def test_a_prestart_starts_the_forkserver_and_the_chunks_run_on_its_workers(tmp_path):
    """With the forkserver, a prestart only starts the server (it preloads what the
    workers need); the first chunks ask it for the workers, and warm() is not run."""
    from multiprocessing import forkserver
    warmed = tmp_path / "warmed"
    warmed.mkdir()
    pools.end_workers()
    pools.prestart_workers(2, functools.partial(tasks.record_pid, warmed))
    try:
        server = forkserver._forkserver._forkserver_pid
        assert server is not None and not pools._prestarted
        run_chunks(tasks.parent_task, 6, out_dir=tmp_path / "run", fingerprint={"t": 1},
                   jobs=2, progress=False)
        table = read_chunks(tmp_path / "run", 6)
        assert set(table.parent) == {server} and os.getpid() not in set(table.pid)
        assert len(set(table.pid)) <= 2 and not list(warmed.iterdir())
    finally:
        pools.end_workers()


LOKY_CONTEXT = """
import os, sys, functools, pathlib, tempfile
sys.path.insert(0, "tests")
from joblib.externals.loky.backend import context
context.set_start_method("loky")   # chosen before: the prestart starts warmed workers
import _runner_tasks as tasks
from spart_uq.runner import pools, read_chunks, run_chunks
tmp = pathlib.Path(tempfile.mkdtemp())
(tmp / "warmed").mkdir()
pools.prestart_workers(2, functools.partial(tasks.record_pid, tmp / "warmed"))
print(bool(pools._prestarted))
run_chunks(tasks.pid_task, 6, out_dir=tmp / "run", fingerprint={"t": 1}, jobs=2,
           progress=False)
pids = set(read_chunks(tmp / "run", 6).pid)
warmed = {int(p.name) for p in (tmp / "warmed").iterdir()}
print(bool(pids) and pids <= warmed and os.getpid() not in pids, not pools._prestarted)
pools.prestart_workers(2)
from joblib.externals.loky import reusable_executor
processes = list(reusable_executor._executor._processes.values())
pools.end_workers()
for p in processes:
    p.join(timeout=10)
print(bool(processes), not any(p.is_alive() for p in processes), not pools._prestarted)
"""


def test_without_the_forkserver_the_chunks_run_on_the_prestarted_warmed_workers():
    """loky's own start method (where a user chose it, or there is no forkserver):
    the prestart starts the workers and runs warm() in them; end_workers ends them."""
    import subprocess
    import sys
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", LOKY_CONTEXT], capture_output=True, text=True,
                         cwd=repo, timeout=300, env={**os.environ, "PYTHONPATH": repo})
    assert out.stdout.split() == ["True", "True", "True", "True", "True", "True"], (
        out.stdout + out.stderr)
    assert "Traceback" not in out.stderr, out.stderr


def test_a_failing_warm_up_is_ignored_and_the_results_are_the_same(tmp_path):
    pools.end_workers()
    pools.prestart_workers(2, tasks.raising_warm_up)
    try:
        task = functools.partial(tasks.toy_task, seed=5, rows=40)
        run_chunks(task, 4, out_dir=tmp_path / "two", fingerprint={"t": 2}, jobs=2,
                   progress=False)
    finally:
        pools.end_workers()
    run_chunks(task, 4, out_dir=tmp_path / "one", fingerprint={"t": 2}, jobs=1, progress=False)
    pd.testing.assert_frame_equal(read_chunks(tmp_path / "two", 4),
                                  read_chunks(tmp_path / "one", 4))


def test_end_workers_right_after_a_prestart_ends_the_server():
    from multiprocessing import forkserver
    pools.end_workers()
    pools.prestart_workers(2)
    server = forkserver._forkserver._forkserver_pid
    pools.end_workers()
    assert server is not None and forkserver._forkserver._forkserver_pid is None
    assert not pools._prestarted


def test_one_worker_starts_nothing():
    pools.end_workers()
    pools.prestart_workers(1)
    assert not pools._prestarted


def test_numpy_only_gives_the_kernels_numbers_and_ends_with_its_block():
    import numpy as np

    from spart_uq import simulate
    from spart_uq.numerics import kernels
    rows = {"V_ent": np.linspace(260.0, 485.0, 7), "omega0": np.linspace(0.0, 400.0, 7)}
    with_kernels = simulate(rows, spin="dynamic")
    with kernels.numpy_only():
        assert not kernels.available()
        in_numpy = simulate(rows, spin="dynamic")
    assert kernels.available() == kernels.USE_NUMBA
    pd.testing.assert_frame_equal(with_kernels, in_numpy)


def test_the_trial_run_of_a_study_does_not_load_the_kernels(tmp_path):
    import subprocess
    import sys
    code = ("from spart_uq.studies.run import load_study, probe_study\n"
            "from spart_uq.numerics import kernels\n"
            "probe_study(load_study('studies/sobol_gain.toml'))\n"
            "print(bool(kernels._compiled))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         check=True)
    assert out.stdout.strip() == "False"


def test_importing_the_package_and_its_studies_does_not_import_numba():
    import subprocess
    import sys
    code = ("import sys, spart_uq, spart_uq.studies.run, spart_uq.studies.sections\n"
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_workers_end_when_their_parent_is_killed(tmp_path):
    """SIGKILL leaves the parent no chance to end its workers: they watch it."""
    import signal
    import subprocess
    import sys
    import time
    psutil = __import__("pytest").importorskip("psutil")
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    errors = open(tmp_path / "stderr", "w+")   # why a command that ended early ended
    proc = subprocess.Popen([sys.executable, "-m", "spart_uq.terminal", "run",
                             "studies/mc_scale.toml", "--out", str(tmp_path / "o"), "--jobs",
                             "2", "--quiet"], cwd=repo, stdout=subprocess.DEVNULL,
                            stderr=errors, start_new_session=True)
    try:
        deadline, workers = time.monotonic() + 120, []
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            workers = loky_workers(psutil.Process(proc.pid))
            time.sleep(0.1)
        errors.seek(0)
        assert len(workers) == 2, f"no workers started; the command said: {errors.read()}"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        gone, alive = psutil.wait_procs(workers, timeout=10)
        assert not alive, f"workers left running: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
        errors.close()


def loky_workers(command):
    """The worker processes under ``command``: forked by its forkserver (their
    command line is the server's), or loky's own processes."""
    found = []
    for p in command.children(recursive=True):
        try:
            line, parent = " ".join(p.cmdline()), " ".join(p.parent().cmdline())
        except Exception:   # gone meanwhile
            continue
        if "LokyProcess" in line or ("forkserver" in line and "forkserver" in parent):
            found.append(p)
    return found


def test_ending_workers_right_after_a_prestart_prints_nothing():
    """Closing the warm-up before the executor raced loky's manager thread: a KeyError
    traceback on stderr, e.g. after a trial run that failed (one in three runs here)."""
    import subprocess
    import sys
    code = ("from spart_uq.runner import pools\n"
            "for _ in range(4):\n"
            "    pools.prestart_workers(2)\n"
            "    pools.end_workers()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    assert "Traceback" not in out.stderr and "KeyError" not in out.stderr, out.stderr


def test_workers_are_forked_from_a_server_that_loaded_the_kernels():
    """The forkserver imports runner.worker_preload once, which loads the default
    model's kernels: each worker's first task finds them loaded, and the worker is
    the server's child, not the command's."""
    import subprocess
    import sys
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = ("import os, sys, joblib\n"
            "sys.path.insert(0, 'tests')\n"
            "import _runner_tasks as t\n"
            "from spart_uq.runner import pools\n"
            "pools._fork_from_server()\n"
            "states = joblib.Parallel(n_jobs=2, backend='loky', max_nbytes=None)(\n"
            "    joblib.delayed(t.worker_state)() for _ in range(4))\n"
            "parents = {s[0] for s in states}\n"
            "print(sorted({s[1:] for s in states}), len(parents), os.getpid() in parents)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=repo, check=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": repo})
    assert out.stdout.strip() == "[(True, True)] 1 False", out.stdout
    assert "Traceback" not in out.stderr, out.stderr


def test_a_start_method_chosen_before_is_kept():
    import subprocess
    import sys
    code = ("from joblib.externals.loky.backend import context\n"
            "context.set_start_method('loky')\n"
            "from spart_uq.runner import pools\n"
            "pools._fork_from_server()\n"
            "print(context.get_start_method())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "loky"


def test_end_workers_ends_the_forkserver_and_the_next_pool_starts_another(tmp_path):
    """The server holds the preloaded modules: it is ended with its workers (the
    analysis and the figures do without it), and the next run starts a new one."""
    from multiprocessing import forkserver
    psutil = __import__("pytest").importorskip("psutil")
    pools.end_workers()
    pids = []
    for k in range(2):
        run_chunks(tasks.pid_task, 4, out_dir=tmp_path / f"run{k}", fingerprint={"t": k},
                   jobs=2, progress=False)
        server = forkserver._forkserver._forkserver_pid
        assert server is not None and set(read_chunks(tmp_path / f"run{k}", 4).pid)
        pools.end_workers()
        assert forkserver._forkserver._forkserver_pid is None
        assert not psutil.pid_exists(server) or psutil.Process(server).status() == "zombie"
        pids.append(server)
    assert pids[0] != pids[1]


def test_an_early_server_is_ended_where_no_pool_used_it():
    """The command line starts the server before it knows the study; a run that
    needs no workers ends it, one that used it keeps it until end_workers."""
    from spart_uq import forkserver
    pools.end_workers()
    forkserver.start(early=True)
    assert forkserver.running()
    forkserver.stop_unused()
    assert not forkserver.running()
    forkserver.start(early=True)
    forkserver.start()                  # a pool's start: now in use
    forkserver.stop_unused()
    assert forkserver.running()
    pools.end_workers()
    assert not forkserver.running()


def test_the_command_line_starts_the_server_only_where_local_workers_may_run():
    from spart_uq import forkserver, terminal
    pools.end_workers()
    for argv, expected in ((["run", "s.toml", "--jobs", "1"], False),
                           (["run", "s.toml", "--backend", "dask"], False),
                           (["check", "s.toml"], False),
                           (["run", "s.toml", "--jobs", "2"], True)):
        terminal._start_forkserver(terminal._parser().parse_args(argv))
        assert forkserver.running() == expected, argv
        forkserver.stop()


def test_a_rerun_over_its_chunks_ends_the_early_server(tmp_path):
    from spart_uq import forkserver
    from spart_uq.studies import run_study
    study = os.path.join(os.path.dirname(os.path.abspath(__file__)), "studies",
                         "ishigami_sobol.toml")
    pools.end_workers()
    run_study(study, out=tmp_path / "o", jobs=2, progress=False)
    forkserver.start(early=True)        # as `spart-uq run` does before the study is read
    run_study(study, out=tmp_path / "o", jobs=2, progress=False)
    assert not forkserver.running()


def test_the_command_line_knows_which_methods_run_no_chunks(tmp_path):
    from spart_uq import forkserver, terminal
    from spart_uq.studies.methods import REGISTRY
    assert set(terminal.UNCHUNKED) == {m for m, meth in REGISTRY.items() if not meth.chunked}
    pools.end_workers()
    table1 = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          "studies", "table1.toml")
    terminal._start_forkserver(terminal._parser().parse_args(["run", table1]))
    assert not forkserver.running()
    assert terminal._study_method(tmp_path / "missing.toml") is None
    (tmp_path / "bad.toml").write_text("[study\n")
    assert terminal._study_method(tmp_path / "bad.toml") is None


def test_the_workers_preload_leaves_out_what_only_the_parent_uses():
    # every worker is forked from a server that imports worker_preload first; the
    # progress bars, the figures, dask and pandas (the analysis's) are the parent's alone
    import subprocess
    import sys
    code = ("import sys, spart_uq.runner.worker_preload; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'tqdm', 'matplotlib', 'seaborn', 'dask', 'distributed', 'jinja2', 'pandas'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


SCRIPT = """
import sys
sys.path.insert(0, "tests")
import _runner_tasks as tasks
from joblib.externals.loky.backend import context
from spart_uq.runner import read_chunks, run_chunks
{guard}
run_chunks(tasks.parent_task, 4, out_dir={out!r}, fingerprint={{"t": 1}}, jobs=2,
           progress=False)
print(len(read_chunks({out!r}, 4)), context.get_start_method())
"""


def _script(tmp_path, guard):
    """A script file that runs chunks on two workers, with or without the guard
    (its run indented under it), run as ``python FILE`` from the repository."""
    import subprocess
    import sys
    import textwrap
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    text = SCRIPT.format(guard='if __name__ == "__main__":' if guard else "",
                         out=str(tmp_path / "run"))
    if guard:
        head, body = text.split('if __name__ == "__main__":\n')
        text = head + 'if __name__ == "__main__":\n' + textwrap.indent(body, "    ")
    path = tmp_path / "script.py"
    path.write_text(text)
    return subprocess.run([sys.executable, str(path)], capture_output=True, text=True,
                          cwd=repo, timeout=300, env={**os.environ, "PYTHONPATH": repo})


def test_a_script_without_the_main_guard_runs_on_loky_s_own_workers(tmp_path):
    """A worker forked from the server imports the main module again: a script that
    runs at its top level would run again in each worker, which died before its
    first chunk ("died twice").  Such a script gets loky's own workers instead."""
    out = _script(tmp_path, guard=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["4", "None"]   # every chunk; no forkserver chosen
    assert "Traceback" not in out.stderr, out.stderr


def test_a_script_with_the_main_guard_gets_the_forkserver(tmp_path):
    out = _script(tmp_path, guard=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["4", "forkserver"]


def test_main_is_guarded_reads_the_main_module_s_file(tmp_path, monkeypatch):
    import sys
    import types
    from spart_uq import forkserver

    def main(path=None, spec_name=None, origin=None):
        module = types.ModuleType("__main__")
        if path is not None:
            module.__file__ = str(path)
        module.__spec__ = (types.SimpleNamespace(name=spec_name, origin=str(origin))
                           if spec_name else None)
        monkeypatch.setitem(sys.modules, "__main__", module)
        return forkserver.main_is_guarded()
    guarded, bare = tmp_path / "guarded.py", tmp_path / "bare.py"
    guarded.write_text("import x\nif __name__ == '__main__':\n    x.run()\n")
    bare.write_text("import x\nx.run()  # __main__ named only in a comment\n")
    assert main() is True                              # interactive, a notebook, python -c
    assert main(guarded) is True
    assert main(bare) is False
    assert main(tmp_path / "missing.py") is False       # python - (standard input)
    assert main(bare, spec_name="pkg.tool", origin=guarded) is True   # python -m: the module
    assert main(guarded, spec_name="pkg.tool", origin=bare) is False
