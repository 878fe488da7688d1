"""Batch execution benchmark: runs per second on 1 and 2 workers, peak memory at 10^7 runs.

    python benchmarks/bench_batch.py            # 10^7 runs (several minutes)
    python benchmarks/bench_batch.py --n 1000000
    python benchmarks/bench_batch.py --repeat 3 # each command 3 times, alternated: medians

Each configuration runs `spart-uq run` on a plain Monte Carlo study of spin gain
(Table 1 row 2, six uncertain coefficients: studies/mc_scale.toml with N set by
--n) in its own subprocess, into its own folder, while a monitor thread samples
the resident memory of the whole process tree (the CLI and its workers) every
0.1 s.  Printed: wall time, model runs per second, the 2-worker speed-up, peak
memory, the CPU time of the process tree (its resource usage, from wait4), and
whether the two runs' summary.csv and samples.parquet are identical.  From the
CPU time follows the most that two cores could give the command: its wall time
can be no shorter than half the CPU time it spends on them.

The whole command is also run confined to one core (``taskset -c 0``, --jobs 1,
where taskset exists): the figure for what both cores buy a user.  The benchmark
also times the worker pool by itself: ``run_chunks`` on the same study's chunk task (evaluate, encode,
checksum and write each chunk; no samples.parquet, no analysis), in a fresh
subprocess per worker count.  That is the figure for "two workers against one";
the whole command is the figure for what a user waits.  The pool's time
includes its workers' start (the forkserver's preload), which one worker does
not pay, so its ratio is below that of the chunks alone.

Each run's folder (1.4 GB at 10^7 runs) is removed, and the page cache's dirty
pages flushed, before the next run starts: left in place, the later runs met
the kernel writing the earlier ones back.

With ``--repeat R`` each command runs R times, the commands alternated round by
round (the order reversed every other round), and the times printed are the
medians (each run's in brackets), the peak memory the largest: this machine's
host changes speed from one minute to the next, and one run of each command
moved the whole command's ratio by 0.1 between two calls.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd
import psutil

ROOT = Path(__file__).resolve().parents[1]


def tree_rss(proc):
    try:
        procs = [proc] + proc.children(recursive=True)
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for p in procs:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total


def run(study, out, jobs, one_core=False):
    cmd = [sys.executable, "-m", "spart_uq.terminal", "run", str(study), "--out", str(out),
           "--jobs", str(jobs), "--quiet"]
    if one_core:   # the whole command and its threads confined to core 0
        cmd = ["taskset", "-c", "0", *cmd]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=ROOT)
    ps, peak, done = psutil.Process(p.pid), [0], threading.Event()

    def watch():
        while not done.is_set():
            peak[0] = max(peak[0], tree_rss(ps))
            time.sleep(0.1)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    # wait4, not wait: the command's resource usage, which counts every process
    # of its tree that was reaped (the forkserver's workers by the forkserver, the
    # forkserver by the command), where sampling would miss each one's last 0.1 s
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = rc = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    done.set()
    th.join()
    if rc:
        raise SystemExit(f"run with --jobs {jobs} failed (exit {rc})")
    report = (out / "report.md").read_text()
    model_s = float(re.search(r"\| base: model runs \| ([0-9.e+]+) \|", report).group(1))
    return wall, model_s, peak[0], usage.ru_utime + usage.ru_stime


def results_of(out):
    """(summary.csv's bytes, SHA-256 of samples.parquet's run, L_tot and G columns) of a run."""
    digest = hashlib.sha256()
    frame = pd.read_parquet(out / "samples.parquet", columns=["run", "L_tot", "G"])
    for column in frame.columns:
        digest.update(frame[column].to_numpy().tobytes())
    return (out / "summary.csv").read_bytes(), digest.hexdigest()


def settle(out):
    """Remove a run's folder and flush the page cache's dirty pages, outside the timings.

    A 10^7-run folder is 1.4 GB; left in place, the runs after it meet the kernel
    writing it back, and took up to 2 s longer (docs/benchmarks.md, session 6). A
    user's ``--fresh`` removes the earlier run's chunks too.
    """
    shutil.rmtree(out, ignore_errors=True)
    os.sync()


POOL_ONLY = """
import sys, time
from spart_uq.runner import run_chunks
from spart_uq.studies.config import load_study
from spart_uq.studies.methods import montecarlo
from spart_uq.studies.methods._common import evaluator as _evaluator
study = load_study(sys.argv[1])
name, mdl, gain = study.variants[0]
ev = _evaluator(study, mdl, gain, study.scenarios, montecarlo.design(study), study.settings["N"],
                study.chunk_rows)
t0 = time.perf_counter()
run_chunks(ev, ev.n_chunks, out_dir=sys.argv[2], fingerprint={"bench": 1},
           jobs=int(sys.argv[3]), progress=False, rows_per_chunk=ev.chunk_rows)
print(time.perf_counter() - t0)
"""


def pool_only(study, out, jobs):
    """Seconds of run_chunks alone (the worker pool: chunks computed and stored)."""
    res = subprocess.run([sys.executable, "-c", POOL_ONLY, str(study), str(out), str(jobs)],
                         cwd=ROOT, capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"run_chunks with jobs={jobs} failed:\n{res.stderr}")
    return float(res.stdout.split()[-1])


def rounds(configs, repeat, measure):
    """``measure(config)`` for each config, ``repeat`` times alternated (reversed every
    other round); returns config -> list of results."""
    out = {c: [] for c in configs}
    for r in range(repeat):
        for c in (configs if r % 2 == 0 else configs[::-1]):
            out[c].append(measure(c))
    return out


def times(values):
    """'median s' (with each value in brackets when there are several)."""
    text = f"{statistics.median(values):7.1f} s"
    return text + (f" ({', '.join(f'{v:.1f}' for v in values)})" if len(values) > 1 else "")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000_000, help="Monte Carlo runs")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each command, alternated; medians printed (default 1)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat: must be >= 1; got {args.repeat}")
    text = (ROOT / "studies" / "mc_scale.toml").read_text()
    text = re.sub(r"N = \d+", f"N = {args.n}", text)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = tmp / "mc_bench.toml"
        study.write_text(text)
        one = shutil.which("taskset") is not None
        configs = (("core0",) if one else ()) + (1, 2)
        kept = {}

        def command(key):
            out = tmp / f"jobs{key}"
            result = run(study, out, 1 if key == "core0" else key, one_core=key == "core0")
            kept.setdefault(key, []).append(results_of(out))
            settle(out)
            return result

        res = rounds(configs, args.repeat, command)
        med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v),
                   max(r[2] for r in v), statistics.median(r[3] for r in v))
               for k, v in res.items()}
        for key in configs:
            label = "taskset -c 0 --jobs 1" if key == "core0" else f"--jobs {key}"
            wall, model_s, peak, _ = med[key]
            print(f"{label:22s}: wall {times([r[0] for r in res[key]])}, model runs "
                  f"{times([r[1] for r in res[key]])} = {args.n / model_s:,.0f} runs/s, "
                  f"peak memory {peak / 2**30:.2f} GiB, CPU time of its process tree "
                  f"{times([r[3] for r in res[key]])}")
        if one:
            print(f"speed-up, whole command, 2 workers on 2 cores against taskset -c 0 --jobs 1: "
                  f"{med['core0'][0] / med[2][0]:.2f}x (target >= 1.8)")
            # two cores cannot finish in less wall time than half the CPU time that
            # the two-core command spends: its own bound, whatever the scheduling
            print(f"  the most that both cores could give this command: its CPU time "
                  f"{med[2][3]:.1f} s over 2 cores = {med[2][3] / 2:.1f} s, "
                  f"{med['core0'][0] / (med[2][3] / 2):.2f}x; the cores were busy "
                  f"{med[2][3] / (2 * med[2][0]):.0%} of its wall time")
            # the whole command's ratio is held below its model runs' by what runs
            # before and after them (start-up; analysis, figures, report), about as
            # long on two cores as on one
            rest1, rest2 = (med[k][0] - med[k][1] for k in ("core0", 2))
            print(f"  the model runs: {med['core0'][1] / med[2][1]:.2f}x; the rest of the command "
                  f"(start-up, analysis, figures, report): {rest1:.1f} s on one core, {rest2:.1f} s "
                  f"on two. 1.8x needs the command in {med['core0'][0] / 1.8:.1f} s: with its model "
                  f"runs as they are, the rest in {med['core0'][0] / 1.8 - med[2][1]:.1f} s")
        print(f"speed-up of 2 workers over 1 in the command's model-run phase: "
              f"{med[1][1] / med[2][1]:.2f}x")
        print(f"speed-up, whole command, --jobs 2 against --jobs 1 (both on every core): "
              f"{med[1][0] / med[2][0]:.2f}x")

        def pool_run(jobs):
            seconds = pool_only(study, tmp / f"pool{jobs}", jobs)
            settle(tmp / f"pool{jobs}")
            return seconds

        pool = rounds((1, 2), args.repeat, pool_run)
        for jobs in (1, 2):
            print(f"worker pool alone, {jobs} worker{'s' if jobs > 1 else ''}: "
                  f"{times(pool[jobs])} = {args.n / statistics.median(pool[jobs]):,.0f} runs/s "
                  "(run_chunks: chunks computed, encoded, checksummed, written)")
        print(f"speed-up of 2 workers over 1 (worker pool alone): "
              f"{statistics.median(pool[1]) / statistics.median(pool[2]):.2f}x (target >= 1.7)")
        print(f"peak memory of the process tree with 2 workers: {med[2][2] / 2**30:.2f} GiB "
              "(target < 1.0 GiB)")
        (summary1, samples1), (summary2, samples2) = kept[1][0], kept[2][0]
        steady = all(r == v[0] for v in kept.values() for r in v)
        print(f"identical results: summary.csv {summary1 == summary2}, samples (run, L_tot, G) "
              f"{samples1 == samples2}"
              + (f"; each command the same in every round: {steady}" if args.repeat > 1 else ""))


if __name__ == "__main__":
    main()
