"""The whole command of two source trees, alternated run by run: the ratio of their times.

    python benchmarks/bench_interleaved.py studies/sobol_gain.toml --against /path/to/other/tree
    python benchmarks/bench_interleaved.py studies/mc_scale.toml --repeat 2 --against OLD -- --jobs 2

This machine's host changes speed by up to 2x from one minute to the next, so two
benchmarks run one after the other can differ by more than the change between
them.  Here each repeat runs ``spart-uq run STUDY --fresh`` once in this tree and
once in the other (in alternating order), after one run each that fills numba's
cache, and prints best and median wall times, the ratio of the medians (this tree
over the other) and a pure-Python probe loop timed before each repeat (lower is a
faster host).  Make the other tree with ``git worktree add --detach DIR COMMIT``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def run(tree, study, out, extra):
    cmd = [sys.executable, "-m", "spart_uq.terminal", "run", str(study), "--out", str(out),
           "--quiet", "--fresh", *extra]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, check=True, stdout=subprocess.DEVNULL,
                   env={**os.environ, "PYTHONPATH": str(tree)})
    return time.perf_counter() - t


def probe():
    t, s = time.perf_counter(), 0
    for i in range(3_000_000):
        s += i * i
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", help="study file, relative to each tree")
    ap.add_argument("--against", required=True, help="the other source tree")
    ap.add_argument("--repeat", type=int, default=4)
    argv = sys.argv[1:]
    # split at "--" by hand: argparse gives the study's positional and a trailing
    # nargs="*" one their values together, before the options, so "-- --jobs 2"
    # after the options was refused
    cut = argv.index("--") if "--" in argv else len(argv)
    args = ap.parse_args(argv[:cut])
    args.extra = argv[cut + 1:]
    trees = {"this": HERE, "other": Path(args.against).resolve()}
    times, probes = {k: [] for k in trees}, []
    with tempfile.TemporaryDirectory() as d:
        for k, tree in trees.items():
            run(tree, args.study, Path(d) / k, args.extra)
        for r in range(args.repeat):
            probes.append(probe())
            order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
            for k, tree in order:
                times[k].append(run(tree, args.study, Path(d) / k, args.extra))
    for k, v in times.items():
        print(f"{args.study} {' '.join(args.extra)} [{k}: {trees[k]}]: best {min(v):.2f} s, "
              f"median {statistics.median(v):.2f} s ({', '.join(f'{x:.2f}' for x in v)})")
    ratio = statistics.median(times["this"]) / statistics.median(times["other"])
    print(f"this tree / the other, medians: {ratio:.3f}; host probe {min(probes):.3f}-"
          f"{max(probes):.3f} s (lower is faster)")


if __name__ == "__main__":
    main()
