"""How wide are a Sobol' study's bootstrap intervals against the design's own spread?

Runs a sobol study file under --seeds different seeds (the [study] seed line
replaced; convergence off, and N overridden with --N) and compares, for each
first-order and total index of the base variant, the standard deviation of the
estimates over the seeds with the one the bootstrap implies, conf / z (z =
norm.ppf(0.5 + conf_level / 2)).  The seeds give independent scrambles of the
Sobol' points, so their spread is the design's real one; the bootstrap
resamples base points as if they were independent draws.

Usage: python benchmarks/sobol_seed_spread.py [STUDY] [--seeds 8] [--N 8192] [--jobs 2]
(default STUDY: studies/sobol_gain.toml; about 90 s for the default with 8 seeds)
"""
import argparse
import pathlib
import re
import sys
import tempfile
import tomllib

import pandas as pd
from scipy.stats import norm

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from spart_uq.studies.run import run_study  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def with_settings(text, seed, N):
    """The study's text with its seed (and N, if given) replaced and convergence off."""
    swaps = [(r"^seed\s*=.*$", f"seed = {seed}"), (r"^convergence\s*=.*$", "convergence = false")]
    if N is not None:
        swaps.append((r"^N\s*=.*$", f"N = {N}"))
    for pattern, line in swaps:
        text, n = re.subn(pattern, line, text, count=1, flags=re.MULTILINE)
        if not n and "convergence" not in pattern:
            sys.exit(f"the study file has no line matching {pattern!r}")
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "sobol_gain.toml"))
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--N", type=int, default=None, help="base samples (default: the file's)")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    text = pathlib.Path(args.study).read_text()
    raw = tomllib.loads(text)
    if raw.get("study", {}).get("method") != "sobol":
        sys.exit(f"{args.study}: not a sobol study")
    z = norm.ppf(0.5 + raw["sobol"].get("conf_level", 0.95) / 2)
    frames = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(1, args.seeds + 1):
            path = pathlib.Path(tmp) / f"seed{seed}.toml"
            path.write_text(with_settings(text, seed, args.N))
            out = pathlib.Path(tmp) / f"out{seed}"
            run_study(path, out=out, jobs=args.jobs, progress=False)
            frames.append(pd.read_csv(out / "indices.csv").assign(seed=seed))
            print(f"seed {seed} done", file=sys.stderr)
    d = pd.concat(frames)
    d = d[d["index"].isin(["S1", "ST"])]
    g = d.groupby(["output", "parameter", "index"])
    t = pd.DataFrame({"mean": g.value.mean(), "sd over seeds": g.value.std(ddof=1),
                      "sd of the bootstrap": g.conf.mean() / z})
    t["ratio"] = t["sd of the bootstrap"] / t["sd over seeds"]
    t = t[t["mean"].abs() > 0.01]       # indices of inputs that matter
    N = args.N or raw["sobol"]["N"]
    print(f"{args.study}: N = {N}, {args.seeds} seeds; indices above 0.01")
    print(t.to_string(float_format=lambda v: f"{v:.4g}"))
    for out, r in t.groupby(level="output")["ratio"]:
        print(f"{out}: the bootstrap's sd is {r.min():.1f}-{r.max():.1f}x the spread over seeds "
              f"(median {r.median():.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
