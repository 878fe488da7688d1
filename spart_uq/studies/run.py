"""run_study: a study file in, a folder of tables, figures and a report out."""
from __future__ import annotations

import contextlib
import shutil
import threading
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from ..probability import analysis
from ..probability.sampling import lhs_design, morris_design, sobol_design
from ..runner import (ExecutionError, StaleRunError, check_pool_options, chunk_paths,
                      iter_chunks, read_chunks, run_chunks)
from ..runner.store import MANIFEST_NAME, folder_lock, os_error_reason, parquet_options
from .config import Study, StudyError, load_study, parse_study
from .evaluate import Evaluator

DEFAULT_ROOT = Path("outputs")
FIGURE_ROWS = 100_000  # runs read back for scatter plots and histograms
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


def run_study(path, *, out=None, jobs=None, backend="loky", scheduler=None, fresh=False,
              chunk_rows=None, progress=True):
    """Run a study file end to end (the ``spart-uq run`` command, as one call).

    Parameters
    ----------
    path : str or Path -- the TOML study file (validated before anything runs).
    out : str or Path, optional -- output folder; default ``outputs/<study name>``.
    jobs : int, optional -- worker processes (default: all cores).
    backend : {'loky', 'dask'} -- joblib's process pool or a dask.distributed cluster.
    scheduler : str, optional -- address of a running dask scheduler.
    fresh : bool -- discard an earlier run in ``out`` (its chunks, tables, figures and
        report) and start over; without it, a folder that holds another study's
        results is refused (StaleRunError) and left as it is.
    chunk_rows : int, optional -- model runs per chunk (overrides the file's [run]).
    progress : bool -- show progress bars on stderr.

    Returns
    -------
    StudyResult with tables (DataFrames by name: indices, summary, ...) and the report.
    """
    study = load_study(path)
    probe_study(study)
    if chunk_rows is not None:
        if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 1:
            raise ValueError(f"chunk_rows: must be a positive integer; got {chunk_rows!r}")
        study = replace(study, chunk_rows=chunk_rows)
    if study.method != "table1":
        check_pool_options(jobs, backend, scheduler)   # before --fresh deletes anything
    out_dir = Path(out) if out is not None else DEFAULT_ROOT / study.name
    _prepare(out_dir)
    _claim_folder(study, out_dir, fresh)
    result = StudyResult(study, out_dir)
    t0 = time.perf_counter()
    if study.method == "table1":
        from .table1 import run_table1
        run_table1(study, result)
    else:
        opts = dict(jobs=jobs, backend=backend, scheduler=scheduler, fresh=fresh,
                    progress=progress)
        for k, (name, mdl, gain) in enumerate(study.variants):
            folder = out_dir if k == 0 else out_dir / "variants" / name
            _run_variant(study, name, mdl, gain, folder, result, opts)
    result.timings["total [s]"] = time.perf_counter() - t0
    _copy_study(path, out_dir)  # only now: a refused folder keeps its own copy
    from .report import write_report
    try:
        result.report = write_report(result)
    except OSError as e:  # tables and chunks are on disk already
        raise ExecutionError(f"cannot write the report in {out_dir}: {e.strerror or e}") from None
    return result


def probe_study(study, rows=PROBE_ROWS):
    """A trial run of ``rows`` runs per scenario and variant, before anything is written.

    The study file's own checks cannot see the errors that depend on the values
    together (e.g. R = 0 where a row enters below V_opt): the model raises them
    here, as a StudyError naming the file, the variant and the scenario, instead
    of from the first chunk of the run.  The trial points are random draws of
    the inputs' distributions, not the study's design.
    """
    if study.method == "table1":
        return
    for name, mdl, gain in study.variants:
        for j, scen in enumerate(study.scenarios):
            ev = _evaluator(study, mdl, gain, (scen,), None, rows, rows)
            try:
                ev(0)
            except (ValueError, TypeError) as e:
                where = f"Table 1 row {scen['row']}" if "row" in scen else f"scenario {j}"
                raise StudyError(f"{study.path}: a trial run of variant '{name}' ({where}) "
                                 f"fails: {e}") from None


def check_study(path):
    """The ``spart-uq check`` command: the study file validated, then a trial run
    (:func:`probe_study`).  Returns the Study; raises StudyError."""
    study = load_study(path)
    probe_study(study)
    return study


def _prepare(out_dir):
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ExecutionError(f"cannot create the output folder {out_dir}: "
                             f"{e.strerror or e}") from None


def _claim_folder(study, out_dir, fresh):
    """Refuse a folder that holds another study's results, or with ``fresh`` clear them.

    A run keeps a copy of its study file in the folder (``study.toml``); a
    folder whose copy differs from ``study`` in what the runs depend on
    (:meth:`~.config.Study.run_spec`: seed, method, inputs, design, scenarios,
    model) belongs to another study.  A copy that differs only in comments,
    description, outputs other than G, or analysis settings (num_resamples,
    conf_level, convergence) is this study: its runs are reused and the
    analysis, tables and report made anew.  Chunked studies are also checked chunk folder by
    chunk folder (:func:`~spart_uq.runner.run_chunks`); this check covers the
    deterministic table and the tables, figures and report around the chunks.
    """
    kept = out_dir / "study.toml"
    ours = kept.is_file() or (out_dir / "chunks" / MANIFEST_NAME).is_file()
    if fresh:
        if ours:
            with folder_lock(out_dir):
                _clear_run(out_dir)
        return
    try:
        old = kept.read_text(encoding="utf-8") if kept.is_file() else None
    except (OSError, UnicodeDecodeError) as e:
        raise StaleRunError(f"{out_dir}: cannot read its study.toml ({e}); use --fresh to "
                            "start over or another --out") from None
    if old is not None and old != study.source:
        try:
            earlier = parse_study(old)
        except (StudyError, ValueError, TypeError):
            earlier = None
        if earlier is not None and earlier.fingerprint() == study.fingerprint():
            return  # comments, description, analysis settings: the runs are reused
        was = _describe(earlier) if earlier is not None else "another study file"
        now = _describe(study)
        what = (f"{was}, not of {study.path} ({now})" if was != now else
                f"an earlier version of {study.path}, whose inputs, design, scenarios or "
                "model differ (an edit of comments, description, outputs or analysis "
                "settings alone would reuse the runs)")
        raise StaleRunError(f"{out_dir} holds the results of {what}; use --fresh to start "
                            "over or another --out")


def _describe(study):
    """A study in a few words: name, method and seed."""
    return f"study '{study.name}' ({study.method}, seed {study.seed})"


def _clear_run(out_dir):
    """Delete what an earlier run wrote in ``out_dir``: chunks, variants, samples,
    tables, figures, report and study copy (the folder itself and other files stay)."""
    paths = [out_dir / n for n in ("chunks", "variants", "samples.parquet",
                                   "samples.parquet.tmp", "report.md", "study.toml")]
    paths += sorted(out_dir.glob("*.csv")) + sorted(out_dir.glob("*.png"))
    for p in paths:
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif p.exists() or p.is_symlink():
                p.unlink()
        except OSError as e:
            raise ExecutionError(f"--fresh: cannot remove {p}: {e.strerror or e}") from None


def _copy_study(path, out_dir):
    try:
        shutil.copyfile(path, out_dir / "study.toml")
    except OSError as e:
        raise ExecutionError(f"cannot write {out_dir / 'study.toml'}: {e.strerror or e}") from None


def design_for(study):
    """The unit design of a study (None for streamed plain Monte Carlo)."""
    s, names = study.settings, study.names
    if study.method == "sobol":
        return sobol_design(names, s["N"], second_order=s["second_order"], seed=study.seed,
                            replicates=s["replicates"])
    if study.method == "morris":
        return morris_design(names, s["trajectories"], levels=s["levels"], seed=study.seed)
    if s["sampling"] == "lhs":
        return lhs_design(len(names), s["N"], seed=study.seed)
    return None


def _evaluator(study, mdl, gain, scenarios, design, n_design, chunk_rows):
    """The chunk task of one variant of ``study`` over ``scenarios``."""
    return Evaluator(tuple(study.names), tuple(study.inputs.values()), scenarios, mdl,
                     gain, study.needs_gain, study.seed, design, n_design, chunk_rows,
                     study.test_model)


def _run_variant(study, name, mdl, gain, folder, result, opts):
    design = design_for(study)
    n_design = design.shape[0] if design is not None else study.settings["N"]
    ev = _evaluator(study, mdl, gain, study.scenarios, design, n_design, study.chunk_rows)
    fingerprint = {"study_sha256": study.fingerprint(), "variant": name, "model": mdl,
                   "gain": gain, "seed": study.seed, "n_runs": ev.n_runs,
                   "chunk_rows": ev.chunk_rows}
    t = time.perf_counter()
    # samples.parquet is assembled in a thread while the chunks run (the chunks
    # in index order, each once it is on disk); pyarrow releases the GIL
    with SamplesAssembler(folder, ev.n_chunks) as assembler:
        stats = run_chunks(ev, ev.n_chunks, out_dir=folder, fingerprint=fingerprint,
                           rows_per_chunk=ev.chunk_rows, desc=f"{study.name}:{name}",
                           on_chunk=assembler.ready, **opts)
        result.timings[f"{name}: model runs [s]"] = time.perf_counter() - t
        result.runs[name] = stats
        t = time.perf_counter()
    tables = analyse(study, folder, ev)
    result.timings[f"{name}: analysis [s]"] = time.perf_counter() - t
    for key, df in tables.items():
        _write_csv(df, folder / f"{key}.csv")
        result.tables[key if name == "base" else f"{name}/{key}"] = df
    result.variants.append((name, mdl, gain, tables["summary"]))
    if name == "base":
        result.sample = figure_sample(folder, ev.n_chunks)


def _write_csv(df, path):
    try:
        df.to_csv(path, index=False)
    except OSError as e:
        raise ExecutionError(f"cannot write {path}: {e.strerror or e}") from None


class SamplesAssembler:
    """Writes samples.parquet from the chunk files, in index order, in a thread.

    ``ready(i)`` says chunk i is complete on disk; the thread appends chunk
    after chunk as each becomes ready, holding one chunk at a time.  On a clean
    exit of the ``with`` block the thread finishes the file and it is renamed
    into place; on an exception it is stopped and its temporary file removed.
    The file's bytes do not depend on the order in which chunks became ready.
    """

    def __init__(self, folder, n_chunks):
        self.folder, self.n_chunks = Path(folder), n_chunks
        self.path = self.folder / "samples.parquet"
        self.tmp = self.folder / "samples.parquet.tmp"
        self._ready, self._stop, self._error = set(), False, None
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="samples.parquet", daemon=True)

    def ready(self, i):
        with self._cond:
            self._ready.add(i)
            self._cond.notify()

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            with self._cond:
                self._stop = True
                self._cond.notify()
        self._thread.join()
        error = self._error
        if exc_type is None and error is None:
            try:
                self.tmp.replace(self.path)
                return False
            except OSError as e:
                error = e
        with contextlib.suppress(OSError):
            self.tmp.unlink()
        if exc_type is not None:
            return False                          # the caller's own error goes on
        # a failed write, or a chunk file that pyarrow cannot read back
        why = os_error_reason(error) if isinstance(error, OSError) else error
        raise ExecutionError(f"cannot write {self.path}: {why}") from error

    def _run(self):
        writer = None
        try:
            for i, chunk in enumerate(chunk_paths(self.folder, self.n_chunks)):
                with self._cond:
                    self._cond.wait_for(lambda: i in self._ready or self._stop)
                    if self._stop:
                        return
                table = pq.read_table(chunk)
                if writer is None:
                    writer = pq.ParquetWriter(self.tmp, table.schema,
                                              **parquet_options(table.schema))
                writer.write_table(table)
        except BaseException as e:  # reported by __exit__, in the caller's thread
            self._error = e
        finally:
            if writer is not None:
                try:
                    writer.close()
                except OSError as e:
                    self._error = self._error or e


def _sobol_tables(study, data):
    """The indices (and convergence) tables of a Sobol' study's outputs.

    A constant output gets indices 0 (SALib's rule) and the report says so
    once; its RuntimeWarning, raised for every convergence step, is not shown.
    """
    s, idx, conv = study.settings, [], []
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Y is constant", category=RuntimeWarning)
        for o in study.outputs:
            Y = data[o].to_numpy()
            kw = dict(output=o, second_order=s["second_order"], conf_level=s["conf_level"],
                      seed=study.seed, replicates=s["replicates"])
            idx.append(analysis.sobol_indices(study.names, Y, num_resamples=s["num_resamples"],
                                              **kw))
            if s["convergence"]:
                conv.append(analysis.sobol_convergence(study.names, Y, n_base=s["N"], **kw))
    out = {"indices": pd.concat(idx, ignore_index=True)}
    if conv:
        out["convergence"] = pd.concat(conv, ignore_index=True)
    return out


def analyse(study, folder, ev):
    """Indices (sobol, morris), convergence, summary and band tables of one variant."""
    s, names, out = study.settings, study.names, {}
    band_cols = {"V_ent", "L_in", "L_tot"} | ({"G", "L_twin"} if study.needs_gain else set())
    several = len(study.scenarios) > 1
    cols = (set(study.outputs) | ({"scenario", "M_ch"} | band_cols if several else set())
            | ({f"u_{n}" for n in names} if study.method == "morris" else set()))
    data = read_chunks(folder, ev.n_chunks, columns=sorted(cols), verify=False)
    seed = study.seed
    if study.method == "sobol":
        out.update(_sobol_tables(study, data))
    elif study.method == "morris":
        X = data[[f"u_{n}" for n in names]].to_numpy()
        out["indices"] = pd.concat(
            [analysis.morris_indices(names, X, data[o].to_numpy(), output=o, levels=s["levels"],
                                     num_resamples=s["num_resamples"],
                                     conf_level=s["conf_level"], seed=seed)
             for o in study.outputs], ignore_index=True)
    # the independent units: a Saltelli design's base points, each with its
    # 2d + 2 runs that share coordinates; a Morris design's points are a grid
    # that shares coordinates along each trajectory, and get no intervals
    group = (analysis.sobol_rows_per_base(len(names), s["second_order"])
             if study.method == "sobol" else 1)
    # several Monte Carlo scenarios reuse one design (run j takes row j % n_design):
    # a row's runs across the scenarios are one independent unit
    clusters = (np.arange(ev.n_runs) % ev.n_design
                if study.method == "montecarlo" and several else None)
    out["summary"] = pd.concat([analysis.summarize(data[o].to_numpy(), output=o,
                                                   conf_level=s.get("conf_level", 0.95),
                                                   seed=seed, group=group, clusters=clusters,
                                                   intervals=study.method != "morris")
                                for o in study.outputs], ignore_index=True)
    if len(study.scenarios) > 1:
        band = band_table(data, [o for o in ("V_ent", "L_in", "L_tot", "G", "L_twin")
                                 if o in data])
        rows = [sc.get("row") for sc in study.scenarios]
        if all(r is not None for r in rows):   # scenario j is Table 1 row rows[j]
            band.insert(1, "row", [rows[j] for j in band["scenario"]])
        out["band"] = band
    out["status_counts"] = status_counts(folder, ev.n_chunks)
    return out


def status_counts(folder, n_chunks):
    """Runs per status, read chunk by chunk."""
    counts = {}
    for df in iter_chunks(folder, n_chunks, columns=["status"], verify=False):
        for k, v in df["status"].value_counts(sort=False).items():  # on the categories
            if v:
                counts[str(k)] = counts.get(str(k), 0) + int(v)
    return pd.DataFrame(sorted(counts.items(), key=lambda kv: -kv[1]),
                        columns=["status", "count"])


def figure_sample(folder, n_chunks, max_rows=FIGURE_ROWS):
    """The first ``max_rows`` runs (all columns), for the figures."""
    parts, n = [], 0
    for df in iter_chunks(folder, n_chunks, verify=False):
        parts.append(df)
        n += len(df)
        if n >= max_rows:
            break
    return pd.concat(parts, ignore_index=True).iloc[:max_rows]


def band_table(data, outputs):
    """5/50/95 % quantiles of each output per M_ch (one scenario per Table 1 row)."""
    rows = []
    for (scen, m_ch), g in data.groupby(["scenario", "M_ch"], sort=True):
        for o in outputs:
            v = g[o].to_numpy(float)
            v = v[np.isfinite(v)]
            if v.size:
                q = np.quantile(v, [0.05, 0.5, 0.95])
                rows.append((int(scen), float(m_ch), o, *q))
    return pd.DataFrame(rows, columns=["scenario", "M_ch", "output", "q05", "q50", "q95"])
