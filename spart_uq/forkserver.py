"""The forkserver that the local worker processes are forked from.

:mod:`spart_uq.runner.pools` has loky start its workers from multiprocessing's
forkserver, which imports :data:`PRELOAD` once (the store's modules and the
default model's numba kernels) and forks each worker from itself.  Loading that
takes the server about a second, so the command line starts it first thing
(:func:`start`), before its own imports, and the two run side by side.  This
module imports nothing heavy for that reason.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import re
import signal
import sys
import threading

#: what the server imports before it forks the first worker
PRELOAD = ["spart_uq.runner.worker_preload"]


def available() -> bool:
    """Whether this platform has a forkserver (POSIX)."""
    return "forkserver" in multiprocessing.get_all_start_methods()


_GUARD = re.compile(r"""__name__\s*==\s*['"]__main__['"]""")


def main_is_guarded() -> bool:
    """Whether this program's main module may be imported again in a worker.

    A worker forked from the server imports the program's main module again
    before its first chunk (multiprocessing's preparation of every process it
    starts this way).  A script that runs a study at its top level, without
    ``if __name__ == "__main__":``, would then start the study again inside each
    worker, which multiprocessing refuses: each worker died before its first
    chunk, and the run ended with "the worker process died twice".  loky's own
    start method does not import the main module (it pickles what the main
    module defines by value), so such a script gets those workers instead.
    True where there is no main file (an interactive session, a notebook,
    ``python -c``) or where the file holds the guard; False for a file without
    it, or one that cannot be read (``python -`` reads standard input).
    """
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    path = getattr(spec, "origin", None) if getattr(spec, "name", None) else \
        getattr(main, "__file__", None)
    if path is None:
        return True
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return _GUARD.search(fh.read()) is not None
    except OSError:
        return False


_unused: list = []   # [True] while the server runs for an early start() no pool has used


def start(early: bool = False) -> None:
    """Start the server now, if it is not running, with :data:`PRELOAD` to load.

    Started with SIGINT ignored, which it and the workers it forks keep: a
    Ctrl-C is the command's to handle (it ends them).  In a thread other than
    the main one, signals cannot be set: the server then starts as it is.
    ``early``: started in case workers are needed (the command line), which
    :func:`stop_unused` may take back; a start by a pool marks it used.
    """
    from multiprocessing import forkserver

    if early:
        if not running():
            _unused[:] = [True]
    else:
        _unused.clear()
    forkserver.set_forkserver_preload(PRELOAD)
    if threading.current_thread() is not threading.main_thread():
        forkserver.ensure_running()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def running() -> bool:
    """Whether a server has been started and not ended by :func:`stop`."""
    from multiprocessing import forkserver
    return getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None) is not None


def stop_unused() -> None:
    """End the server if only an early :func:`start` asked for it: no worker of
    it can be running then."""
    if _unused:
        stop()


def stop() -> None:
    """End the server, if it runs; the next :func:`start` starts a new one.

    It holds the preloaded modules (about a quarter of a GiB).  Never while
    workers it forked run: loky learns of a worker's exit through the server,
    and would take them all for dead.  SIGTERM first, because forked children
    of this process (a report's figure drawers) may hold the pipe whose closing
    would otherwise tell it to go.
    """
    from multiprocessing import forkserver

    _unused.clear()
    server = getattr(forkserver, "_forkserver", None)
    pid = getattr(server, "_forkserver_pid", None)
    if pid is None:
        return
    with contextlib.suppress(Exception):
        os.kill(pid, signal.SIGTERM)
        server._stop()
