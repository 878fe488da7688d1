"""What two processes get out of this machine's two cores, with no spart_uq in between.

    python benchmarks/bench_cores.py              # 3 rounds
    python benchmarks/bench_cores.py --rounds 5

Two fixed loads, each timed in one process alone and in two processes at once
(the same work in each, started together), alternated round by round:

- ``python``: a pure-Python loop (the interpreter, the caches of one core);
- ``solver``: ``spin_gain_arrays`` on 100,000 rows of the flagship's inputs, 8
  times: the model work of a chunk (numba's kernels, numpy's arrays, memory traffic).

Printed per load: the best time alone and two at once, and the throughput of
two processes over one (2.0 where the cores do not share anything).  That ratio
is the ceiling of any two-worker speed-up here: the batch benchmark's "pool"
and "whole command" figures are read against it (docs/benchmarks.md).  The
machine is shared: compare the ratios of one run, not times across runs.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LOADS = {
    "python": """
import time
t = time.perf_counter()
s = 0
for i in range(6_000_000):
    s += i * i
print(time.perf_counter() - t)
""",
    "solver": """
import time
import numpy as np
from spart_uq.probability.gain import spin_gain_arrays as spin_gain
rng = np.random.default_rng(1)
n = 100_000
rows = {"V_ent": np.full(n, 280.2), "M0": np.full(n, 533.0), "M_ch": np.full(n, 18.0),
        "F0": rng.uniform(22000, 33000, n), "B": rng.uniform(8.87, 13.3, n),
        "Delta": rng.uniform(420, 780, n), "a": rng.uniform(0.16, 0.3, n),
        "b": rng.uniform(0.1, 0.3, n)}
spin_gain({k: v[:100] for k, v in rows.items()})    # numba's cache loaded first
t = time.perf_counter()
for _ in range(8):
    spin_gain(rows)
print(time.perf_counter() - t)
""",
}


def timed(code, copies):
    """Seconds of ``code``'s timed part in each of ``copies`` processes started at once."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(copies)]
    outs = [p.communicate() for p in procs]
    for p, (_, err) in zip(procs, outs):
        if p.returncode:   # e.g. a Python without numpy: say so, not an IndexError
            raise SystemExit(f"the timed process failed (exit {p.returncode}; run this "
                             f"benchmark with the project's Python):\n{err}")
    return [float(out.split()[-1]) for out, _ in outs]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    print(f"{os.cpu_count()} cores; best of {a.rounds} rounds, alone and two at once "
          "alternated")
    for name, code in LOADS.items():
        alone, pair = [], []
        for _ in range(a.rounds):
            alone.append(timed(code, 1)[0])
            pair.append(max(timed(code, 2)))
        one, two = min(alone), min(pair)
        print(f"  {name:7s} alone {one:6.3f} s, two at once {two:6.3f} s: "
              f"two processes do {2 * one / two:.2f}x the work of one")


if __name__ == "__main__":
    main()
