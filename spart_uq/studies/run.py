"""run_study: a study file in, a folder of tables, figures and a report out."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd

from ..cores import usable_cores
from ..numerics.kernels import numpy_only
from ..runner import ExecutionError, check_pool_options
from ..runner.assemble import SamplesAssembler  # noqa: F401  (its old home)
from . import checks, folders
from .config import Study, StudyError, load_study
from .methods import REGISTRY, _common

DEFAULT_ROOT = Path("outputs")
_ROW_BYTES = 200       # bytes of a model run's row where no trial run measured it
PROBE_ROWS = 16        # runs per scenario and variant of the trial run (probe_study)


@dataclass
class StudyResult:
    """What a run produced: the output folder, its tables and the report path."""

    study: Study
    out_dir: Path
    tables: dict = field(default_factory=dict)
    report: Path | None = None
    timings: dict = field(default_factory=dict)
    runs: dict = field(default_factory=dict)
    variants: list = field(default_factory=list)   # (name, model, gain, summary table)
    sample: pd.DataFrame | None = None             # up to FIGURE_ROWS runs, for figures
    warnings: list = field(default_factory=list)   # lines the command line prints (exit 0)
    jobs: int | None = None                        # processes it may use (None: the usable cores)


def run_study(path, *, out=None, jobs=None, backend="loky", scheduler=None, fresh=False,
              chunk_rows=None, progress=True, check=False, started=None):
    """Run a study file end to end (the ``spart-uq run`` command, as one call).

    Parameters
    ----------
    path : str or os.PathLike
        The TOML study file (validated, and a trial run made, before anything
        is written).
    out : str or os.PathLike, optional, keyword-only
        Output folder; default ``outputs/<study name>``.
    jobs : int, optional, keyword-only
        Worker processes (default: the cores this process may use,
        :func:`~spart_uq.cores.usable_cores`).
    backend : {'loky', 'dask'}, keyword-only
        joblib's process pool or a dask.distributed cluster.
    scheduler : str, optional, keyword-only
        Address of a running dask scheduler (``tcp://host:8786``).
    fresh : bool, keyword-only
        Discard an earlier run in ``out`` (its chunks, tables, figures and
        report) and start over; without it, a folder that holds another study's
        results is refused (StaleRunError) and left as it is, and one of this
        study reuses its finished chunks.
    chunk_rows : int, optional, keyword-only
        Model runs per chunk (overrides the file's ``[run]``); the numbers do
        not depend on it, the folder's chunks do.
    progress : bool, keyword-only
        Show progress bars on stderr.
    check : bool, keyword-only
        A calibration's importance-sampling check (``--check``), as
        ``[calibration] check = true``; other methods refuse it.
    started : float, optional, keyword-only
        ``time.perf_counter()`` when the command started (the command line's),
        for the ``start-up [s]`` timing; default: this call.

    Returns
    -------
    StudyResult
        ``out_dir``, ``tables`` (DataFrames by name: summary, indices, ...;
        depths in m, times in s, G a ratio), ``report`` (the path of report.md,
        report.html beside it), ``runs`` (what each variant computed or reused)
        and ``timings`` [s].

    Raises
    ------
    StudyError
        The study file is invalid, or its trial run fails (one line naming
        the file, the variant and the scenario).
    StaleRunError
        ``out`` holds the results of another study (without ``fresh``).
    ExecutionError
        The folder cannot be written, a worker died twice on the same chunk,
        or the dask scheduler cannot be reached.
    ValueError
        A bad ``jobs``, ``backend``, ``scheduler`` or ``chunk_rows``.
    """
    started = time.perf_counter() if started is None else started
    study = load_study(path)
    _prestart(study, out, jobs, backend, scheduler, fresh)
    row_bytes = probe_study(study) or _ROW_BYTES
    if chunk_rows is not None:
        if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 1:
            raise ValueError(f"chunk_rows: must be a positive integer; got {chunk_rows!r}")
        study = replace(study, chunk_rows=chunk_rows)
    method = REGISTRY[study.method]
    if check and "check" not in method.defaults:
        raise ValueError(f"--check: the importance-sampling check is for calibration studies; "
                         f"{study.path} is a {study.method!r} study")
    if method.chunked:
        check_pool_options(jobs, backend, scheduler)   # before --fresh deletes anything
    out_dir = folders.out_folder(out, study)
    checks.check_fits(study, row_bytes, out_dir, jobs)   # before anything is allocated
    with folders.claim(study, out_dir, fresh, path):
        result = StudyResult(study, out_dir, jobs=jobs)
        t0 = time.perf_counter()
        # imports, the study file's checks, the trial run and the folder's claim
        result.timings["start-up [s]"] = t0 - started
        # fresh=False: claim() has removed the earlier run's files already, and only
        # those (the runner's fresh would remove the whole chunks folder)
        opts = dict(jobs=jobs, backend=backend, scheduler=scheduler, fresh=False,
                    progress=progress)
        if "check" in method.defaults:  # a calibration's --check
            opts["check"] = check
        method.run(study, result, opts)
        result.timings["total [s]"] = time.perf_counter() - t0
        folders.copy_study(path, out_dir)  # only now: a refused folder keeps its own copy
        from .report import write_report
        try:
            result.report = write_report(result)
        except OSError as e:  # tables and chunks are on disk already
            raise ExecutionError(f"cannot write the report in {out_dir}: "
                                 f"{e.strerror or e}") from None
    return result


def _prestart(study, out, jobs, backend, scheduler, fresh):
    """Start the worker processes of a chunked study now, so that their start-up
    overlaps the trial run and the design (:func:`~spart_uq.runner.pools.prestart_workers`).

    Not where the options are wrong (the checks below refuse them), nor where the
    folder holds an earlier run that may need no model run at all (a rerun)."""
    if not _needs_workers(study, out, jobs, backend, scheduler, fresh):
        from .. import forkserver
        forkserver.stop_unused()   # started by the command line in case: not needed
        return
    from functools import partial

    from ..runner.pools import prestart_workers
    from .evaluate import warm_up
    variants = [(mdl, gain) for _, mdl, gain in study.variants]
    prestart_workers(jobs if jobs is not None else usable_cores(),
                     partial(warm_up, variants, study.needs_gain))


def _needs_workers(study, out, jobs, backend, scheduler, fresh):
    """Whether :func:`_prestart` starts workers for this run (see there)."""
    method = REGISTRY[study.method]
    if not method.chunked or backend != "loky" or scheduler is not None:
        return False
    try:
        check_pool_options(jobs, backend, scheduler)
        out_dir = folders.out_folder(out, study)
    except (TypeError, ValueError, ExecutionError):
        return False
    return fresh or not (out_dir / "study.toml").exists()


def probe_study(study, rows=PROBE_ROWS):
    """A trial run of ``rows`` runs per scenario and variant, before anything is written.

    The study file's own checks cannot see the errors that depend on the values
    together (e.g. R = 0 where a row enters below V_opt): the model raises them
    here, as a StudyError naming the file, the variant and the scenario, instead
    of from the first chunk of the run.  The trial points are random draws of
    the inputs' distributions, not the study's design.  A scenario whose trial
    runs give no finite value of an output is refused too
    (:func:`~.checks.trial_outcome`).

    Returns the bytes of a model run's row in memory (None where not measured).
    """
    method = REGISTRY[study.method]
    if method.probe is not None:
        method.probe(study)
        return None
    if not method.chunked:
        return None
    sizes = []
    for name, mdl, gain in study.variants:
        for j, scen in enumerate(study.scenarios):
            ev = _common.evaluator(study, mdl, gain, (scen,), None, rows, rows)
            where = f"Table 1 row {scen['row']}" if "row" in scen else f"scenario {j}"
            try:
                with numpy_only():   # the workers load the kernels; this process needn't
                    frame = ev(0)
            except (ValueError, TypeError) as e:
                raise StudyError(f"{study.path}: a trial run of variant '{name}' ({where}) "
                                 f"fails: {e}") from None
            checks.trial_outcome(study, frame, name, where)
            sizes.append(frame.memory_usage(index=False).sum() / max(len(frame), 1))
    return max(sizes, default=None)


def check_study(path):
    """The ``spart-uq check`` command: the study file validated, then a trial run.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML study file.

    Returns
    -------
    Study
        As :func:`~.config.load_study`; nothing is written.

    Raises
    ------
    StudyError
        The file is invalid, a trial run of a few rows of each scenario and
        variant (:func:`probe_study`) fails in the model or gives no finite
        output, or a run would not fit this machine's memory or free disk
        (:func:`~.checks.check_fits`).
    """
    study = load_study(path)
    checks.check_fits(study, probe_study(study) or _ROW_BYTES)
    return study
