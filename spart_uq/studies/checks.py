"""What ``spart-uq check`` decides before a run: the trial run's outcome and the
memory and disk a run needs (GH issue 20).

Both raise a :class:`~.config.StudyError` of one line naming the file and the
key to change; nothing is allocated or written before.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from ..cores import usable_cores
from .config import StudyError

#: bytes a model run costs while its chunk is computed (the solver's ~60 float64
#: temporaries per row, measured peak of a 65536-row chunk: about 0.3 GB)
CHUNK_BYTES_PER_RUN = 480
#: share of this machine's available memory and free disk a run may take
SHARE = 0.9


def trial_outcome(study, frame, variant, where):
    """Raise when no trial run of a scenario gives a finite value of an output.

    Such a study would run every chunk and then fail in its analysis (e.g.
    Delta = 0 or omega0 = 1e12: every run ends "no stop").  The message names
    the status of the trial runs and the inputs they were given.
    """
    for o in study.outputs:
        if o not in frame or np.isfinite(frame[o].to_numpy(float)).any():
            continue
        col = frame["status"].astype(str)
        if (col == "ok").all() and "twin_status" in frame:
            col = frame["twin_status"].astype(str)
        counts = col.value_counts()
        status, n = counts.index[0], int(counts.iloc[0])
        raise StudyError(f"{study.path}: every trial run of variant '{variant}' ({where}) "
                         f"gives no finite {o}: {n} of {len(frame)} end with status "
                         f"'{status}'; inputs: {_inputs(study)}")


def _inputs(study):
    """The fixed values and uncertain inputs of a study, in a few words."""
    parts = [f"{k} = {v:g} (fixed)" for k, v in study.fixed.items()]
    parts += [f"{k} ~ {d.describe()}" for k, d in study.inputs.items()]
    return ", ".join(parts) or "the nominal values"


def n_runs(study):
    """Model runs of one variant of ``study``, from its settings alone (None if the
    method's count is not known here, as for 'reliability', whose max_runs is a cap
    it usually stops far below)."""
    s, d, scen = study.settings, len(study.inputs), len(study.scenarios)
    counts = {
        "sobol": lambda: s["N"] * ((2 * d + 2) if s["second_order"] else (d + 2))
        * s.get("replicates", 1),
        "morris": lambda: s["trajectories"] * (d + 1),
        "montecarlo": lambda: s["N"] * scen,
        "design": lambda: s["N"] * max(len(s.get("values") or ()), 1),
    }
    try:
        return int(counts[study.method]())
    except (KeyError, TypeError):
        return None


def needs(study, bytes_per_run, jobs=None):
    """Estimated memory and disk in bytes of a run of ``study``, with the key that
    drives each: ``([(memory, key), ...], (disk, key))``, the size of the design first.

    Disk: every run's row once (its chunk; samples.parquet hard-links the
    chunk files), per variant.
    Memory: the larger of the analysis (the outputs of every run read back, the
    unit design, a Sobol' bootstrap's 4 N num_resamples index bytes, a Morris
    bootstrap's) and the chunks computing at once (``jobs`` of them).
    """
    runs = n_runs(study)
    if runs is None:
        return None
    s, d = study.settings, len(study.inputs)
    size_key = {"sobol": "sobol.N", "morris": "morris.trajectories"}.get(
        study.method, f"{study.method}.N")
    disk = runs * bytes_per_run * len(study.variants)
    analysis = runs * 8 * (len(study.outputs) + 4) + (runs * d * 8 if study.method in
                                                       ("sobol", "morris") else 0)
    memory = [(analysis, size_key)]
    if "num_resamples" in s:
        units = s["N"] * s.get("replicates", 1) if study.method == "sobol" else runs
        memory.append((units * s["num_resamples"] * 8, f"{study.method}.num_resamples"))
    workers = jobs or usable_cores()
    memory.append((min(study.chunk_rows, runs) * CHUNK_BYTES_PER_RUN * workers,
                   "run.chunk_rows"))
    return memory, (disk, size_key)


def check_fits(study, bytes_per_run, out_dir=None, jobs=None):
    """Raise StudyError if a run cannot fit this machine's available memory or the
    free disk where its folder is (``out_dir``, default ``outputs/<name>``)."""
    found = needs(study, bytes_per_run, jobs)
    if found is None:
        return
    memory, (disk, disk_key) = found
    free_mem = available_memory()
    for mem, mem_key in memory:   # the first that does not fit names its key
        if free_mem is not None and mem > SHARE * free_mem:
            raise StudyError(f"{study.path}: {mem_key}: a run needs about {_size(mem)} of "
                             f"memory, more than this machine's {_size(free_mem)} available; "
                             "lower it")
    free_disk = free_space(out_dir if out_dir is not None else Path("outputs") / study.name)
    if free_disk is not None and disk > SHARE * free_disk:
        raise StudyError(f"{study.path}: {disk_key}: {n_runs(study):,} runs need about "
                         f"{_size(disk)} of disk (its chunks), more than the "
                         f"{_size(free_disk)} free there; lower it or use another --out")


def available_memory():
    """Bytes of memory available to a new process (Linux MemAvailable), or None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def free_space(folder):
    """Free bytes on the disk of ``folder`` (or of its nearest existing parent)."""
    p = Path(folder).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def _size(n):
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000


#: rows of the timed trial behind :func:`estimate`: enough that the solver's
#: per-call overhead does not dominate the time per run
TIMING_ROWS = 2048


def estimate(study, jobs=None):
    """What a run of ``study`` will take, for ``spart-uq check``: one line, or None
    where the method's number of runs is not known before it runs.

    The time is the model's alone (no start-up, analysis or figures): a timed
    trial of :data:`TIMING_ROWS` runs of the base variant's first scenario,
    scaled to every run and variant and divided among the workers.  The
    machine's load moves it, so it is an order of magnitude, not a promise.
    """
    import time

    from .methods import REGISTRY, _common
    runs = n_runs(study)
    if runs is None or not REGISTRY[study.method].chunked:
        return None
    name, mdl, gain = study.variants[0]
    rows = min(TIMING_ROWS, runs)
    ev = _common.evaluator(study, mdl, gain, study.scenarios[:1], None, rows, rows)
    ev(0)                                   # kernels loaded, caches warm
    t = time.perf_counter()
    frame = ev(0)
    per_run = (time.perf_counter() - t) / rows
    row_bytes = frame.memory_usage(index=False).sum() / max(len(frame), 1)
    memory, (disk, _) = needs(study, row_bytes, jobs)
    workers = jobs or usable_cores()
    total = runs * len(study.variants)
    seconds = total * per_run / min(workers, max(1, -(-runs // study.chunk_rows)))
    return (f"estimate: {total:,} model runs ({len(study.variants)} variant(s)), "
            f"{_duration(seconds)} of model time on {workers} worker(s), "
            f"{_size(max(m for m, _ in memory))} of memory at the peak, {_size(disk)} of disk")


def _duration(seconds):
    if seconds < 1:
        return "under 1 s"
    if seconds < 120:
        return f"about {seconds:.0f} s"
    if seconds < 7200:
        return f"about {seconds / 60:.0f} min"
    return f"about {seconds / 3600:.1f} h"
