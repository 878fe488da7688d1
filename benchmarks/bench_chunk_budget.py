"""Where one chunk's time goes, and what that bounds for the whole command.

    python benchmarks/bench_chunk_budget.py                       # studies/mc_scale.toml
    python benchmarks/bench_chunk_budget.py studies/sobol_gain.toml --chunks 6

A worker's chunk is: draw the rows and compute the missions (the model's two
solves, spinning SPART and twin, timed inside ``simulate``), build the table
(Arrow), mark its columns required (``store.required_columns``), encode it as
parquet, hash it (SHA-256, the sidecar's checksum) and write it to a file in
the output's file system.  Each
step is timed on the same chunks, one process, after a first chunk that warms
the kernels; the median over ``--chunks`` chunks is printed with its share.
The baselines measured beside it: the same chunk as a DataFrame converted with
``pa.Table.from_pandas`` (the path before ``Evaluator.table``), and the chunk's
parquet encoded and read back with its columns left optional (before
``store.required_columns``).

The whole command's bound then follows (Amdahl): with ``c`` seconds of a
chunk, ``n`` chunks and ``j`` workers, the model phase takes at least
``n * c / j``.  Given the parent's serial phases (start-up, analysis, figures)
from the report of a run of the same study (``--report``), it prints the
least wall time on ``j`` cores and the most speed-up over one core.
"""
from __future__ import annotations

import argparse
import hashlib
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from spart_uq.runner import store  # noqa: E402
from spart_uq.studies import config  # noqa: E402
from spart_uq.studies.methods import _common  # noqa: E402
import spart_uq.studies.methods  # noqa: E402,F401  (each method's module, for its design)

STEPS = ("model solves", "rest of the task", "parquet encode", "sha256", "file write")


def _timed(timings, key, fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    timings.setdefault(key, []).append(time.perf_counter() - t)
    return out


def chunk_budget(study_path, n_chunks):
    """({step: median seconds per chunk} over up to ``n_chunks`` chunks after the
    first, the study's number of chunks, the number timed, bytes of the last, and
    (the baseline's task besides the solves, the same of Evaluator.table)).
    A study of several variants: its base variant's chunks."""
    study = config.load_study(study_path)
    design = sys.modules[f"spart_uq.studies.methods.{study.method}"].design(study)
    n_design = design.shape[0] if design is not None else study.settings["N"]
    ev = _common.evaluator(study, study.model, study.gain, study.scenarios, design,
                           n_design, study.chunk_rows)
    sim = sys.modules["spart_uq.numerics.simulate"]
    solve, timings = sim._solve_checked, {}
    ev(0)   # kernels compiled or loaded, caches warm
    sim._solve_checked = lambda *a, **k: _timed(timings, "solve", solve, *a, **k)
    try:
        with tempfile.TemporaryDirectory(dir=tempfile.gettempdir()) as tmp:
            chunks = list(range(1, ev.n_chunks))[:n_chunks] or [0]
            for i in chunks:
                before = len(timings.get("solve", ()))
                arrow = _timed(timings, "task", ev.table, i)
                timings.setdefault("model solves", []).append(
                    sum(timings["solve"][before:]))
                # the baseline: the chunk as a DataFrame, then converted (what the
                # pools did before Evaluator.table)
                _timed(timings, "frame path", lambda: pa.Table.from_pandas(
                    ev(i), preserve_index=False))
                # the baseline: the table's columns left optional, as before
                # store.required_columns; the two alternated, as the reads below
                sink, optional = pa.BufferOutputStream(), pa.BufferOutputStream()
                encodes = [("parquet encode", sink, store.required_columns),
                           ("optional encode", optional, lambda t: t)]
                for key, out, prepare in encodes[::1 if i % 2 else -1]:
                    _timed(timings, key, lambda: pq.write_table(
                        prepare(arrow), out, **store.parquet_options(arrow.schema)))
                data, optional = sink.getvalue(), optional.getvalue()
                # alternated, so that neither read always comes first to fresh memory
                reads = [("read back", data), ("optional read", optional)]
                for key, buf in reads[::1 if i % 2 else -1]:
                    _timed(timings, key, pq.read_table, pa.BufferReader(buf))
                _timed(timings, "sha256", lambda: hashlib.sha256(data).hexdigest())
                path = Path(tmp) / f"chunk_{i}.parquet"
                _timed(timings, "file write", path.write_bytes, data)
    finally:
        sim._solve_checked = solve
    med = {k: statistics.median(v) for k, v in timings.items()}
    frame_path = statistics.median(
        [f - s for f, s in zip(timings["frame path"], timings["model solves"])])
    med["rest of the task"] = med.pop("task") - med["model solves"]
    med.pop("solve")
    return ({k: med[k] for k in STEPS}, ev.n_chunks, len(chunks), len(data),
            (frame_path, med["rest of the task"]),
            {k: med[k] for k in ("optional encode", "parquet encode", "optional read",
                                 "read back")})


def serial_phases(report):
    """(start-up, analysis, figures) seconds from the Timings table of a report.md."""
    text = Path(report).read_text(encoding="utf-8").split("Timings.", 1)[1]
    rows = dict(re.findall(r"^\| ([^|]+?) \| ([0-9.e+-]+) \|", text, re.MULTILINE))
    return tuple(float(rows.get(k, 0.0)) for k in ("start-up", "analysis", "figures"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "mc_scale.toml"))
    ap.add_argument("--chunks", type=int, default=8, help="chunks timed (default 8)")
    ap.add_argument("--jobs", type=int, default=2, help="workers of the bound (default 2)")
    ap.add_argument("--report", help="report.md of a run of the study, for the serial phases")
    a = ap.parse_args(argv)
    budget, n, timed, size, (frame_rest, arrow_rest), req = chunk_budget(a.study, a.chunks)
    per_chunk = sum(budget.values())
    print(f"{Path(a.study).name}: {n} chunks, {size / 1e6:.1f} MB each as parquet; "
          f"median of {timed} chunk(s), one process")
    for k, v in budget.items():
        print(f"  {k:18s} {1e3 * v:7.1f} ms  {100 * v / per_chunk:5.1f} %")
    print(f"  {'one chunk':18s} {1e3 * per_chunk:7.1f} ms; the model's solves are "
          f"{100 * budget['model solves'] / per_chunk:.0f} % of it")
    print(f"the task besides the solves: {1e3 * arrow_rest:.1f} ms to an Arrow table "
          f"(Evaluator.table) against {1e3 * frame_rest:.1f} ms by a DataFrame and "
          f"from_pandas, the baseline: {arrow_rest / frame_rest:.2f}x")
    print(f"parquet encoding with required columns (store.required_columns): "
          f"{1e3 * req['parquet encode']:.1f} ms against {1e3 * req['optional encode']:.1f} ms "
          f"with optional ones, the baseline: {req['parquet encode'] / req['optional encode']:.2f}x; "
          f"reading the chunk back (the analysis's reads): {1e3 * req['read back']:.1f} ms against "
          f"{1e3 * req['optional read']:.1f} ms, {req['read back'] / req['optional read']:.2f}x")
    print(f"the base variant's model phase at least {n * per_chunk / a.jobs:.2f} s on {a.jobs} workers "
          f"({n * per_chunk:.2f} s of worker time)")
    if a.report:
        serial = sum(serial_phases(a.report))
        one, many = serial + n * per_chunk, serial + n * per_chunk / a.jobs
        print(f"with the report's start-up + analysis + figures ({serial:.2f} s, serial): "
              f"at least {many:.2f} s on {a.jobs} cores, at most {one / many:.2f}x over one")


if __name__ == "__main__":
    main()
