"""Layer 6 -- the ``spart-uq`` command line.

    spart-uq run STUDY.toml [--out DIR] [--jobs N] [--backend loky|dask]
                            [--scheduler ADDRESS] [--chunk-rows N] [--fresh] [--quiet]
                            [--check]
    spart-uq check STUDY.toml

Bad input (a study file, an option, an output folder) prints one line and
exits with status 2; nothing already computed is removed.
"""
from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time

from .cores import affinity_cores, one_blas_thread

#: When the command started (before its heavy imports), for the report's start-up time.
_STARTED = time.perf_counter()

#: runner.BACKENDS, written out so that parsing the command line imports nothing heavy
BACKENDS = ("loky", "dask")


def _parser():
    p = argparse.ArgumentParser(prog="spart-uq", description="Uncertainty studies of SPART "
                                "penetration depth and spin gain.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a study file")
    r.add_argument("study", help="TOML study file (see studies/)")
    r.add_argument("--out", help="output folder (default outputs/<study name>)")
    r.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: the cores this process may use)")
    r.add_argument("--backend", choices=BACKENDS, default="loky",
                   help="loky: processes on this machine; dask: a dask.distributed cluster")
    r.add_argument("--scheduler", help="address of a running dask scheduler, e.g. "
                   "tcp://10.0.0.5:8786 (default: start a LocalCluster)")
    r.add_argument("--chunk-rows", type=int, default=None, help="model runs per chunk")
    r.add_argument("--fresh", action="store_true",
                   help="discard the earlier run in the folder (chunks, tables, figures, report)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    r.add_argument("--check", action="store_true", help="calibration: check the posterior "
                   "by importance sampling (10^6 prior draws)")
    c = sub.add_parser("check", help="validate a study file without running it")
    c.add_argument("study")
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C is: the same clean stop (the
    worker pool closed and its processes ended, finished chunks kept)."""


def _on_sigterm(signum, frame):
    raise Terminated


@contextlib.contextmanager
def _sigterm_stops():
    """SIGTERM raises :class:`Terminated` while the command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv=None):
    args = _parser().parse_args(argv)
    _start_forkserver(args)
    with _sigterm_stops():
        try:
            return _main(args)
        finally:
            _end_workers()


def _start_forkserver(args):
    """Start the worker processes' forkserver now, before the heavy imports, where
    the command may need local workers: loading its preload (about a second)
    then runs beside them (:mod:`spart_uq.forkserver`).  A study that turns out
    to need no workers (a rerun over its chunks, a method without chunks) ends
    it again (:func:`spart_uq.studies.run.run_study`)."""
    if args.command != "run" or args.backend != "loky" or args.scheduler is not None:
        return
    if (args.jobs is not None and args.jobs < 2) or affinity_cores() < 2:
        return
    if _study_method(args.study) in UNCHUNKED:
        return
    from . import forkserver
    if forkserver.available():
        forkserver.start(early=True)


#: the methods that run no chunks (the registry's ``chunked=False``; a test keeps them equal)
UNCHUNKED = ("calibration", "table1")


def _study_method(path):
    """``[study] method`` of a study file, read with tomllib alone; None where it
    cannot be read (the study's own checks will say why)."""
    import tomllib
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh).get("study", {}).get("method")
    except (OSError, ValueError, AttributeError):
        return None


def _end_workers():
    """The worker pool's processes ended before exit (see runner.pools.end_workers)."""
    pools = sys.modules.get("spart_uq.runner.pools")
    if pools is not None:  # nothing to end where no pool was ever imported
        with contextlib.suppress(KeyboardInterrupt):
            pools.end_workers()


def _main(args):
    try:
        # imported here, inside the handlers: a Ctrl-C while they load (about a
        # second) is reported like any other
        from .runner import ExecutionError
        from .studies import StudyError, check_study, run_study
    except KeyboardInterrupt as e:
        return _interrupted(e, "")
    try:
        if args.command == "check":
            s = check_study(args.study)
            print(f"{args.study}: ok ({s.method}, {len(s.inputs)} uncertain inputs, "
                  f"{len(s.variants)} variant(s))")
            from .studies.checks import estimate
            line = estimate(s)
            if line:
                print(line)
            return 0
        if args.jobs is not None and args.jobs < 1:
            raise ValueError(f"--jobs: must be >= 1; got {args.jobs}")
        if args.scheduler and args.backend != "dask":
            raise ValueError("--scheduler: needs --backend dask")
        res = run_study(args.study, out=args.out, jobs=args.jobs, backend=args.backend,
                        scheduler=args.scheduler, fresh=args.fresh, chunk_rows=args.chunk_rows,
                        progress=not args.quiet, check=args.check, started=_STARTED)
    except (StudyError, ExecutionError, ValueError, TypeError) as e:
        print(f"spart-uq: error: {e}", file=sys.stderr)
        return 2
    except MemoryError:  # what check's estimate did not foresee: one line, not a traceback
        print("spart-uq: error: out of memory; lower N, num_resamples or [run] chunk_rows, "
              "or use --jobs 1 (finished chunks are kept)", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        return _interrupted(e, "; finished chunks are kept, run again to resume")
    for name, st in res.runs.items():
        if st.retried:
            print(f"spart-uq: warning: a worker process died; chunks {st.retried} of "
                  f"'{name}' were computed again", file=sys.stderr)
        if st.recomputed_corrupt:
            print(f"spart-uq: warning: damaged chunk files {st.recomputed_corrupt} of "
                  f"'{name}' were recomputed", file=sys.stderr)
        if getattr(st, "recomputed_foreign", None):
            print(f"spart-uq: warning: chunk files {st.recomputed_foreign} of '{name}' "
                  "belonged to another chunk or run (copied or swapped) and were recomputed",
                  file=sys.stderr)
    for line in res.warnings:
        print(f"spart-uq: warning: {line}", file=sys.stderr)
    print(f"report: {res.report}")
    return 0


def _interrupted(e, what):
    """One line for Ctrl-C (exit 130) or SIGTERM (exit 143)."""
    if isinstance(e, Terminated):
        print(f"spart-uq: terminated (SIGTERM){what}", file=sys.stderr)
        return 143
    print(f"spart-uq: interrupted{what}", file=sys.stderr)
    return 130


def cli():
    """The ``spart-uq`` program: :func:`main`, then the exit with its status.

    Everything the command writes is written and closed, and its workers ended,
    when main returns.  What is left is the interpreter's own shutdown: its
    garbage collections, which traverse every object the imports made
    (matplotlib, pandas, scipy) several times over, and then the teardown of
    every module, object by object (docs/benchmarks.md).  ``gc.freeze`` moves
    the objects out of the collector's sight, and :func:`_exit` leaves without
    the teardown.  Not in main itself, which tests call in one long process;
    nor the one BLAS thread (:func:`~spart_uq.cores.one_blas_thread`), which
    must be set before numpy loads.
    """
    import gc
    one_blas_thread()   # before numpy loads, here or in the processes it starts
    code = main()
    gc.freeze()
    _exit(code)


def _exit(code):
    """End the process with status ``code`` as the interpreter would, less the
    teardown of its modules' objects, which the operating system frees at once.

    What the interpreter does first is done here too, in its order: wait for
    the threads that are not daemons, run the ``atexit`` functions (those of
    multiprocessing, concurrent.futures, logging and weakref finalizers, and a
    coverage measurement's), and flush the standard streams.  Where the flush
    fails (a closed pipe), the interpreter's own exit reports it as before.
    """
    import atexit
    import os
    if not isinstance(code, int) or isinstance(code, bool):
        sys.exit(code)
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        sys.exit(code)
    os._exit(code)


if __name__ == "__main__":
    cli()
