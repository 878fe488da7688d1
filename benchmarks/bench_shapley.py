"""Shapley effects of the flagship's 7 inputs for L_tot and G: time and precision.

Runs ``studies/shapley_soil.toml`` (F0 and B rank-correlated 0.7) end to end with
``--jobs`` workers, and prints its wall time, its number of runs and the widest
95 % interval half-width of any effect, against the targets (under 60 s on 2
cores, every effect to +-0.01).  The baseline, measured in the same run, is the
model alone: the same number of spin-gain runs in one process, one call per
65,536 rows; the ratio says what the design, the worker pool, the chunk files and
the analysis cost on top of the runs.  Then the same study with independent
inputs (``[dependence]`` removed), and both sets of effects side by side.

    python benchmarks/bench_shapley.py [--jobs 2] [--N 12288] [--no-independent]
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from spart_uq.probability.gain import spin_gain  # noqa: E402
from spart_uq.studies import run_study  # noqa: E402
from spart_uq.studies.config import load_study  # noqa: E402
from spart_uq.studies.methods.shapley import design  # noqa: E402

STUDY = ROOT / "studies" / "shapley_soil.toml"
TARGET_S, TARGET_CONF = 60.0, 0.01


def model_alone(study, n_rows, block=65536):
    """Seconds for n_rows spin-gain runs of the study's inputs in one process."""
    rng = np.random.default_rng(0)
    scen = {k: v for k, v in study.scenarios[0].items() if k != "row"}
    t = time.perf_counter()
    for start in range(0, n_rows, block):
        n = min(block, n_rows - start)
        values = {k: d.ppf(rng.random(n)) for k, d in study.inputs.items()}
        spin_gain({**scen, **values}, **study.gain, **study.model)
    return time.perf_counter() - t


def run(text, out, jobs):
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
    t = time.perf_counter()
    res = run_study(f.name, out=out, jobs=jobs, fresh=True, progress=False)
    wall = time.perf_counter() - t
    print("  phases: " + ", ".join(f"{k} {v:.1f}" for k, v in res.timings.items()))
    return wall, res.tables["indices"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--N", type=int, default=None, help="outer draws (default: the study's)")
    ap.add_argument("--no-independent", action="store_true")
    args = ap.parse_args()
    text = STUDY.read_text()
    if args.N is not None:
        text = re.sub(r"(?m)^N = \d+", f"N = {args.N}", text)
    tmp = Path(tempfile.mkdtemp(prefix="bench_shapley_"))
    (tmp / "s.toml").write_text(text)
    study = load_study(tmp / "s.toml")
    n_rows = design(study).n_rows
    print(f"shapley_soil: {len(study.names)} inputs, N = {study.settings['N']}, "
          f"{n_rows:,} runs, jobs = {args.jobs}")
    base = model_alone(study, n_rows)
    print(f"baseline, the model alone (one process): {base:.1f} s "
          f"({n_rows / base / 1e6:.2f} M runs/s)")
    wall, dep = run(text, tmp / "dependent", args.jobs)
    worst = dep.groupby("output")["conf"].max()
    print(f"study, F0-B rank-correlated 0.7: {wall:.1f} s ({wall / base:.2f} x the model alone)"
          f"; target < {TARGET_S:.0f} s: {'met' if wall < TARGET_S else 'NOT met'}")
    for o, c in worst.items():
        print(f"  widest 95 % half-width of {o}: {c:.4f}; target <= {TARGET_CONF}: "
              f"{'met' if c <= TARGET_CONF else 'NOT met'}")
    table = dep.pivot(index="parameter", columns="output", values="value")
    if not args.no_independent:
        indep_text = text[:text.index("[dependence]")]
        wall_i, ind = run(indep_text, tmp / "independent", args.jobs)
        print(f"study, independent inputs: {wall_i:.1f} s")
        indep = ind.pivot(index="parameter", columns="output", values="value")
        table = table.join(indep.rename(columns=lambda c: f"{c} (indep.)"))
    order = list(study.names)
    print("\nShapley effects (value +- half-width printed above):")
    print(table.loc[order].round(4).to_string())
    print(f"\n(outputs in {tmp})")


if __name__ == "__main__":
    main()
