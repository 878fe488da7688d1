"""Saltelli's design: ``sampling.sobol_design`` against SALib's own sampler, same points.

    python benchmarks/bench_design.py                  # the flagship's N = 8192, d = 7
    python benchmarks/bench_design.py --N 65536 --repeat 3

Both draw the same scrambled Sobol' base sequence; SALib then fills the design
row by row in Python, sobol_design by whole-array selections.  The parent makes
the design before any worker can start, so its time is on the command's
critical path.  Prints the best of ``--repeat`` for each, their ratio, and
whether the two designs are equal bit for bit.

Then the design as the parent meets it, in a fresh process that has numpy and
pandas loaded (as the command has by then): sobol_design with its own Sobol'
points (``sobol_sequence``, numpy alone) against the same with scipy's engine,
whose import of ``scipy.stats`` comes with it; alternated, ``--repeat`` of each.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from spart_uq.probability import sampling  # noqa: E402


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=8192, help="base points (default 8192)")
    ap.add_argument("--d", type=int, default=7, help="inputs (default 7)")
    ap.add_argument("--first-order", action="store_true", help="no second-order rows")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    from SALib.sample import sobol as salib_sobol
    names = [f"x{k}" for k in range(a.d)]
    second = not a.first_order
    seed = sampling._int_seed(1, sampling._SOBOL)
    theirs_t, theirs = best(lambda: salib_sobol.sample(
        sampling.unit_problem(names), a.N, calc_second_order=second, scramble=True,
        seed=seed), a.repeat)
    ours_t, ours = best(lambda: sampling.sobol_design(
        names, a.N, second_order=second, seed=1), a.repeat)
    print(f"Saltelli design, N = {a.N}, d = {a.d}, {'second' if second else 'first'} order: "
          f"{ours.shape[0]:,} rows")
    print(f"  SALib.sample.sobol.sample  {1e3 * theirs_t:8.1f} ms (the baseline)")
    print(f"  sampling.sobol_design      {1e3 * ours_t:8.1f} ms: {theirs_t / ours_t:.0f}x faster")
    print(f"  the same points bit for bit: {np.array_equal(ours, theirs)}")
    fresh(a, names, second)


FRESH = """
import time, numpy, pandas
t = time.perf_counter()
import spart_uq.probability.sobol_sequence as seq
if {scipy}:
    seq._joe_kuo = lambda: None       # scipy's engine, and its import
from spart_uq.probability.sampling import sobol_design
u = sobol_design({names!r}, {N}, second_order={second}, seed=1)
print(time.perf_counter() - t, u[-1, -1])
"""


def fresh(a, names, second):
    """sobol_design in fresh processes, own points against scipy's engine, alternated."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    times = {False: [], True: []}
    last = {}
    for _ in range(a.repeat):
        for scipy in (False, True):
            code = FRESH.format(scipy=scipy, names=names, N=a.N, second=second)
            out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()
            times[scipy].append(float(out[0]))
            last[scipy] = out[1]
    own, theirs = min(times[False]), min(times[True])
    print("In a fresh process with numpy and pandas loaded (best of "
          f"{a.repeat}, alternated):")
    print(f"  with scipy's engine (imports scipy.stats) {1e3 * theirs:8.1f} ms (the baseline)")
    print(f"  with sobol_sequence (numpy alone)         {1e3 * own:8.1f} ms: "
          f"{theirs - own:.2f} s less, {theirs / own:.0f}x faster")
    print(f"  the same last point: {last[False] == last[True]}")


if __name__ == "__main__":
    main()
