"""What the chunked methods share: running each variant through the worker pool,
reading the runs back, and the summary, status and band tables."""
from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ...cores import usable_cores
from ...probability import analysis
from ...runner import ExecutionError, count_values, iter_chunks, read_chunks, run_chunks
from ...runner.assemble import SamplesAssembler
from ...runner.gather import ColumnGatherer
from ...runner.pools import end_workers
from ..evaluate import Evaluator, arrow_template

FIGURE_ROWS = 100_000  # runs read back for scatter plots and histograms


def evaluator(study, mdl, gain, scenarios, design, n_design, chunk_rows, source=None,
              columns=()):
    """The chunk task of one variant of ``study`` over ``scenarios`` (``columns``: the
    only columns its chunks hold, :class:`~..evaluate.Evaluator`)."""
    return Evaluator(tuple(study.names), tuple(study.inputs.values()), scenarios, mdl,
                     gain, study.needs_gain, study.seed, design, n_design, chunk_rows,
                     study.test_model, tuple(study.events.values()),
                     posterior=posterior_draws(study), columns=tuple(columns),
                     copula=getattr(study, "dependence", None), source=source,
                     arrow=arrow_template())


def posterior_draws(study):
    """(names, draws) of the study's ``[posterior]`` (montecarlo), or None."""
    post = study.settings.get("posterior")
    if not post:
        return None
    from ...probability.calibration import read_posterior
    return tuple(post["inputs"]), read_posterior(post["file"], post["inputs"])


def timed_design(result, design, study):
    """``design(study)``, its time in ``result.timings["sampling [s]"]``."""
    t = time.perf_counter()
    out = design(study)
    result.timings["sampling [s]"] = time.perf_counter() - t
    return out


def _import_report_modules():
    """Import the report's modules (matplotlib, seaborn) in a thread, while this
    process mostly waits for its workers' chunks."""
    import importlib
    import threading
    threading.Thread(target=importlib.import_module, args=("spart_uq.studies.sections",),
                     name="import-report", daemon=True).start()


def run_chunked(study, result, opts, design, analyse, source=None, columns=()):
    """Every variant of ``study`` on the unit ``design`` (None: plain Monte Carlo
    drawn on demand, or the rows of ``source``, generated on demand), each
    analysed by ``analyse(study, folder, ev)`` into tables.

    The base variant writes into the output folder, the others into
    ``variants/<name>/``.  ``result.timings`` gets each variant's model runs and
    analysis, and their totals ``model [s]`` and ``analysis [s]``.  A variant's
    analysis runs in a thread beside the next variants' model runs, while this
    process would only wait for its workers (not for the last variant, nor above
    :data:`OVERLAP_RUNS` runs, whose analysis memory should not add to the
    workers').  One thread takes the analyses in turn, so that the next model
    runs start as soon as a variant's are done, never waiting for an analysis;
    after the last model runs this thread takes the queued analyses from the
    back, so that both cores analyse.  The tables are written and recorded in
    the variants' order.
    """
    _import_report_modules()
    analyses, pending = _AnalysisThread(), []
    try:
        for k, (name, mdl, gain) in enumerate(study.variants):
            folder = result.out_dir if k == 0 else result.out_dir / "variants" / name
            last = k == len(study.variants) - 1
            # the workers are ended after the last model runs, before the analysis's
            # memory, unless analyses are still queued: ending them then waited on
            # those analyses' hold on the interpreter, while this thread could
            # analyse beside them (docs/benchmarks.md)
            ended = last and not pending
            ev, gathered, early = model_runs(study, name, mdl, gain, folder, result, opts,
                                             design, source, columns, ended)
            while pending and pending[0].finished.is_set():   # those done meanwhile
                record_variant(study, result, *pending.pop(0).result())
            job = _Analysis(study, name, mdl, gain, folder, ev, analyse, gathered, early)
            if last or ev.n_runs > OVERLAP_RUNS:
                # this thread analyses too: this variant, then the queued ones from the
                # last back, while the analysis thread takes them from the first
                for later in [job, *reversed(pending)]:
                    if later.claim():
                        later.run()
                for earlier in pending:
                    record_variant(study, result, *earlier.result())
                pending.clear()
                record_variant(study, result, *job.result())
            else:
                pending.append(analyses.submit(job))
    finally:
        analyses.close()
    if not ended and result.runs[study.variants[-1][0]].backend != "dask":
        end_workers()   # analyses were queued at the last model runs' end
    for phase, key in (("model [s]", "model runs [s]"), ("analysis [s]", "analysis [s]")):
        result.timings[phase] = sum(result.timings[f"{name}: {key}"]
                                    for name, _, _ in study.variants)


OVERLAP_RUNS = 2_000_000   # runs of a variant whose analysis may overlap the next model runs


def model_runs(study, name, mdl, gain, folder, result, opts, design, source=None, columns=(),
               last=False):
    """One variant's chunks computed (or reused) in ``folder``; returns its Evaluator,
    the :class:`~spart_uq.runner.gather.ColumnGatherer` of its analysis's columns
    and, for the base variant, the :class:`EarlySample` of its figures (else None).
    ``last``: the worker processes are ended after these model runs."""
    n_design = (design.shape[0] if design is not None else
                source.n_rows if source is not None else study.settings["N"])
    ev = evaluator(study, mdl, gain, study.scenarios, design, n_design, study.chunk_rows,
                   source, columns)
    fingerprint = {"study_sha256": study.fingerprint(), "variant": name, "model": mdl,
                   "gain": gain, "seed": study.seed, "n_runs": ev.n_runs,
                   "chunk_rows": ev.chunk_rows}
    t = time.perf_counter()
    # samples.parquet, a folder of the chunk files hard-linked, is built as each
    # chunk is on disk (runner/assemble.py), and the analysis's columns gathered
    gatherer = ColumnGatherer(folder, ev.n_chunks, ev.chunk_rows, ev.n_runs,
                              analysis_columns(study), count="status")
    early = (EarlySample(folder, ev.n_chunks, ev.chunk_rows, ranked_columns(study))
             if name == "base" else None)
    with SamplesAssembler(folder, ev.n_chunks) as assembler:
        def ready(i):
            assembler.ready(i)
            gatherer.ready(i)
            if early is not None:
                early.ready(i)
        stats = run_chunks(ev, ev.n_chunks, out_dir=folder, fingerprint=fingerprint,
                           rows_per_chunk=ev.chunk_rows, desc=f"{study.name}:{name}",
                           on_chunk=ready, **opts)
        result.timings[f"{name}: model runs [s]"] = time.perf_counter() - t
        result.runs[name] = stats
    if last and stats.backend != "dask":
        # the analysis's peak memory without the idle workers' and the forkserver's
        # (started for a run that turned out to fit in one chunk, or to be complete)
        end_workers()
    return ev, gatherer, early


class _Analysis:
    """``analyse(study, folder, ev)`` of one variant, here or in :class:`_AnalysisThread`:
    by the first to :meth:`claim` it."""

    _claims = threading.Lock()

    def __init__(self, study, name, mdl, gain, folder, ev, analyse, gathered=None, early=None):
        self.args = (study, folder, ev)
        self.variant = (name, mdl, gain, folder, ev)
        self.analyse, self.out, self.error = analyse, None, None
        self.gathered, self.early = gathered, early
        self.finished = threading.Event()
        self.claimed = False

    def claim(self):
        """True for the first caller only: the one that runs it."""
        with self._claims:
            first, self.claimed = not self.claimed, True
        return first

    def run(self):
        t = time.perf_counter()
        try:
            with _gathered_for(self.args[1], self.gathered):
                tables = self.analyse(*self.args)
            self.gathered = None   # its columns' memory, before the figures
            seconds = time.perf_counter() - t
            # the base variant's runs for the figures: read while its model runs went on
            # (EarlySample), else here, not between model runs
            _, folder, ev = self.args
            sample = None
            if self.variant[0] == "base":
                sample = self.early.result() if self.early is not None else None
                if sample is None:
                    sample = figure_sample(folder, ev.n_chunks)
            self.out = (tables, seconds, sample)
        except BaseException as e:   # raised in the caller's thread, by result()
            self.error = e
        finally:
            self.finished.set()

    def result(self):
        """(name, mdl, gain, folder, ev, tables, seconds, figure sample), or the
        analysis's error."""
        self.finished.wait()
        if self.error is not None:
            raise self.error
        return (*self.variant, *self.out)


class _AnalysisThread:
    """One daemon thread that runs the analyses submitted to it, in turn.

    Daemon: a Ctrl-C in the main thread ends the command without waiting for an
    analysis whose tables would not be written anyway.
    """

    def __init__(self):
        self.jobs, self.thread = None, None

    def submit(self, job):
        if self.thread is None:
            import queue
            self.jobs = queue.SimpleQueue()
            self.thread = threading.Thread(target=self._work, name="analysis", daemon=True)
            self.thread.start()
        self.jobs.put(job)
        return job

    def _work(self):
        while (job := self.jobs.get()) is not None:
            if job.claim():   # else the caller's thread took it
                job.run()

    def close(self):
        """No more jobs: the thread ends after those it has."""
        if self.thread is not None:
            self.jobs.put(None)


def record_variant(study, result, name, mdl, gain, folder, ev, tables, seconds, sample=None):
    """A variant's tables written to ``folder`` and recorded in ``result`` (the base
    variant's ``sample`` of runs too, for the figures)."""
    result.timings[f"{name}: analysis [s]"] = seconds
    t = time.perf_counter()
    for key, df in tables.items():
        write_csv(df, folder / f"{key}.csv")
        result.tables[key if name == "base" else f"{name}/{key}"] = df
    result.timings["writing [s]"] = (result.timings.get("writing [s]", 0.0)
                                     + time.perf_counter() - t)
    result.variants.append((name, mdl, gain, tables["summary"]))
    if name == "base":
        result.sample = sample


_gathered: dict = {}   # output folder -> the ColumnGatherer of the analysis running on it


@contextlib.contextmanager
def _gathered_for(folder, gatherer):
    """While a variant's analysis runs: the columns gathered from its chunks as they
    were stored (:func:`read_runs`, :func:`status_counts` take them from there)."""
    if gatherer is None:
        yield
        return
    key = Path(folder)
    _gathered[key] = gatherer
    try:
        yield
    finally:
        _gathered.pop(key, None)


#: the outputs whose bands over M_ch a study of several scenarios tabulates (the last
#: two only where it runs the spin-gain twin)
BAND_OUTPUTS = ("V_ent", "L_in", "L_tot", "G", "L_twin")


def analysis_columns(study):
    """The columns of each run that :func:`analyse_variant` reads, besides any its
    caller names: the outputs, and with several scenarios the bands' columns."""
    cols = set(study.outputs)
    if len(study.scenarios) > 1:
        cols |= {"scenario", "M_ch", *(BAND_OUTPUTS if study.needs_gain else BAND_OUTPUTS[:3])}
    return sorted(cols)


def _gatherer(folder):
    """The ColumnGatherer of the analysis running on ``folder``, or None."""
    return _gathered.get(Path(folder))


def read_runs(folder, n_chunks, columns):
    """``columns`` of every run in run order: those gathered as the chunks were
    stored, where the analysis running on ``folder`` has them, else read back."""
    gatherer = _gatherer(folder)
    data = gatherer.frame(columns) if gatherer is not None else None
    if data is None:
        data = read_chunks(folder, n_chunks, columns=columns, verify=False)
    return data


def _map_outputs(fn, outputs, n_rows, threads_from=1_000_000):
    """``[fn(o) for o in outputs]``, in threads from ``threads_from`` rows on.

    A large summary's time is nearly all numpy's partition (its quantiles and
    order-statistic intervals), which releases the GIL; the workers are gone by
    then, so the outputs share the cores.  Each
    summary depends on its output alone, so the tables are the same either way.
    """
    workers = min(len(outputs), usable_cores())
    if n_rows < threads_from or workers < 2:
        return [fn(o) for o in outputs]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(workers, thread_name_prefix="summary") as pool:
        return list(pool.map(fn, outputs))


def write_csv(df, path):
    try:
        df.to_csv(path, index=False)
    except OSError as e:
        raise ExecutionError(f"cannot write {path}: {e.strerror or e}") from None


def analyse_variant(study, folder, ev, *, indices=None, columns=(), group=1, clusters=None,
                    intervals=True):
    """The tables of one variant: ``indices(study, data)`` (a dict of tables, if
    given), then summary, band (several scenarios) and status_counts.

    ``columns`` are read beside the outputs; ``group`` and ``clusters`` say which
    runs are one independent unit for the summary's intervals
    (:func:`~spart_uq.probability.analysis.summarize`).
    """
    s, out = study.settings, {}
    several = len(study.scenarios) > 1
    data = read_runs(folder, ev.n_chunks, sorted(set(analysis_columns(study)) | set(columns)))
    if indices is not None:
        out.update(indices(study, data))
    def summary(o):
        return analysis.summarize(data[o].to_numpy(), output=o,
                                  conf_level=s.get("conf_level", 0.95), seed=study.seed,
                                  group=group, clusters=clusters, intervals=intervals,
                                  indicator=o in study.events)
    out["summary"] = pd.concat(_map_outputs(summary, study.outputs, len(data)),
                               ignore_index=True)
    if several:
        band = band_table(data, [o for o in BAND_OUTPUTS if o in data])
        rows = [sc.get("row") for sc in study.scenarios]
        if all(r is not None for r in rows):   # scenario j is Table 1 row rows[j]
            band.insert(1, "row", [rows[j] for j in band["scenario"]])
        out["band"] = band
    out["status_counts"] = status_counts(folder, ev.n_chunks)
    return out


def status_counts(folder, n_chunks):
    """Runs per status, most frequent first (ties in the categories' order)."""
    gatherer = _gatherer(folder)
    counts = gatherer.counts() if gatherer is not None else None
    if counts is None:
        counts = count_values(folder, n_chunks, "status", verify=False)
    return pd.DataFrame(sorted(((str(k), v) for k, v in counts.items()), key=lambda kv: -kv[1]),
                        columns=["status", "count"])


def ranked_columns(study):
    """The columns of the figure sample that the report ranks (a plain Monte Carlo
    study's rank correlations of its inputs with each output); none for the other
    methods, whose drivers come from their indices."""
    return [*study.names, *study.outputs] if study.method == "montecarlo" else []


class EarlySample:
    """The base variant's figure sample (:func:`figure_sample`), read as soon as the
    chunks that hold it are stored, and the ranks its report will ask for
    (:func:`~..findings.ranks_of`), in a thread while the other chunks are computed:
    after the last chunk both cores would otherwise wait on them.

    ``ready(i)`` takes each stored chunk (an ``on_chunk``).  :meth:`result` gives
    the sample, or None where its chunks were not all met (a resumed run reuses
    them) or the read failed: the caller then reads it after the run, meeting any
    error there with its message.
    """

    def __init__(self, folder, n_chunks, rows_per_chunk, columns=(), max_rows=None):
        max_rows = FIGURE_ROWS if max_rows is None else max_rows
        # the first chunks, as many as hold max_rows runs: read as a run of that
        # many chunks, they are the runs figure_sample() reads from the whole run
        first = min(n_chunks, -(-max_rows // rows_per_chunk))
        self.args = (folder, first, max_rows)
        self.columns = list(columns)
        self.missing = set(range(first))
        self.thread, self.sample = None, None

    def ready(self, i):
        self.missing.discard(i)
        if not self.missing and self.thread is None:
            self.thread = threading.Thread(target=self._read, name="figure-sample",
                                           daemon=True)
            self.thread.start()

    def _read(self):
        try:
            sample = figure_sample(*self.args)
            columns = [c for c in self.columns if c in sample]
            if columns:
                from ..findings import ranks_of
                ranks_of(sample, columns)
            self.sample = sample
        except Exception:   # any: read again after the run, where it is reported
            self.sample = None

    def result(self):
        if self.thread is None:
            return None
        self.thread.join()
        return self.sample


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
