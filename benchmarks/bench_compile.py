"""numba's cold start: the first ``simulate`` of each engine and spin law, with an empty cache.

    python benchmarks/bench_compile.py
    python benchmarks/bench_compile.py --against /path/to/other/tree

A user's first study of an engine and spin law compiles its kernels (numba caches
them on disk for every later run).  Each case runs in a fresh process with a new,
empty ``NUMBA_CACHE_DIR``: ``simulate`` of 8 rows once (the compile, or the
load, and the run), then again in a second fresh process over the filled cache
(the load alone).  Printed: both times per case and, with ``--against``, the
other tree's, measured alternately case by case, with the ratio of the cold
starts (this tree over the other).  Make the other tree with
``git worktree add --detach DIR COMMIT``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
CASES = [("matched", "dynamic"), ("constant_thrust", "none"), ("constant_thrust", "constant"),
         ("constant_thrust", "dynamic")]
CHILD = """
import time
import numpy as np, pandas as pd
from spart_uq import simulate
rng = np.random.default_rng(0)
rows = pd.DataFrame(dict(V_ent=rng.uniform(260, 485, 8), omega0=rng.uniform(200, 500, 8),
                         M0=533.0, M_ch=18.0))
t = time.perf_counter()
simulate(rows, spin={spin!r}, engine={engine!r})
print(time.perf_counter() - t)
"""


def first_call(tree, engine, spin, cache):
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache)}
    # run in the tree: ``python -c`` puts the working directory first on sys.path
    out = subprocess.run([sys.executable, "-c", CHILD.format(engine=engine, spin=spin)],
                         cwd=tree, env=env, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"simulate(engine={engine!r}, spin={spin!r}) in {tree} failed:\n"
                         f"{out.stderr}")
    return float(out.stdout.split()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", help="another source tree, measured alternately")
    args = ap.parse_args()
    trees = {"this": HERE} | ({"other": Path(args.against).resolve()} if args.against else {})
    print(f"{'engine':16} {'spin':9} " + "  ".join(f"{k + ' cold':>11} {k + ' cached':>12}"
                                                    for k in trees)
          + ("   cold ratio" if args.against else ""))
    totals = dict.fromkeys(trees, 0.0)
    for engine, spin in CASES:
        row = {}
        for k, tree in trees.items():
            with tempfile.TemporaryDirectory() as cache:
                row[k] = (first_call(tree, engine, spin, cache),
                          first_call(tree, engine, spin, cache))
            totals[k] += row[k][0]
        line = f"{engine:16} {spin:9} " + "  ".join(f"{c:9.2f} s {w:10.2f} s"
                                                    for c, w in row.values())
        if args.against:
            line += f"   {row['this'][0] / row['other'][0]:9.3f}x"
        print(line, flush=True)
    print("cold starts in all: " + ", ".join(f"{k} {v:.1f} s" for k, v in totals.items())
          + (f" ({totals['this'] / totals['other']:.3f}x)" if args.against else ""))


if __name__ == "__main__":
    main()
