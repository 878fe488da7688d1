"""How wide are a Sobol' study's intervals against the design's own spread?

Runs the base variant of a sobol study file under --seeds different seeds
(seed replaced, replicates = 1, convergence off, [[variants]] dropped, N
overridden with --N) and compares, for each first-order and total index above
0.01, the standard deviation of the estimates over the seeds with the one the
interval implies, conf / z (z = norm.ppf(0.5 + conf_level / 2)).  The seeds
give independent scrambles of the Sobol' points, so their spread is the
design's real one; the bootstrap resamples base points as if they were
independent draws, and the asymptotic interval is its normal limit.  The
study's conf_method is used, or --conf-method's.

With --replicates R, the study is also run once with ``replicates = R`` (its
own seed) and its Student-t half-widths are compared with t(R - 1) sd / sqrt(R),
sd the spread over the seeds: what they estimate (1 where they are calibrated).

Usage: python benchmarks/sobol_seed_spread.py [STUDY] [--seeds 24] [--N N] [--replicates R]
       [--conf-method bootstrap|asymptotic]
(default STUDY: studies/sobol_gain.toml; about 75 s for it with 24 seeds, 15 s more
for --replicates 4, 50 s more for --replicates 16)
"""
import argparse
import pathlib
import re
import sys
import tempfile
import tomllib

import pandas as pd
from scipy.stats import norm, t as student_t

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from spart_uq.studies.config import METHOD_DEFAULTS  # noqa: E402
from spart_uq.studies.run import run_study  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def set_key(text, section, key, value):
    """``text`` with ``key = value`` in ``[section]``: the line replaced, or added under
    the header."""
    lines = text.splitlines()
    head = next((i for i, ln in enumerate(lines) if ln.strip() == f"[{section}]"), None)
    if head is None:
        return text + f"\n[{section}]\n{key} = {value}\n"
    end = next((i for i in range(head + 1, len(lines)) if lines[i].lstrip().startswith("[")),
               len(lines))
    for i in range(head + 1, end):
        if re.match(rf"\s*{re.escape(key)}\s*=", lines[i]):
            lines[i] = f"{key} = {value}"
            break
    else:
        lines.insert(head + 1, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def without_variants(text):
    """``text`` without its [[variants]] tables (only the base variant is compared)."""
    out, skipping = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("["):
            skipping = line.strip() == "[[variants]]"
        if not skipping:
            out.append(line)
    return "\n".join(out) + "\n"


def study_text(text, seed, N, replicates, conf_method=None):
    text = without_variants(text)
    if conf_method is not None:
        text = set_key(text, "sobol", "conf_method", f'"{conf_method}"')
    text = set_key(text, "study", "seed", seed)
    text = set_key(text, "sobol", "convergence", "false")
    text = set_key(text, "sobol", "replicates", replicates)
    return text if N is None else set_key(text, "sobol", "N", N)


def run_indices(text, tmp, label):
    path = pathlib.Path(tmp) / f"{label}.toml"
    path.write_text(text)
    res = run_study(path, out=pathlib.Path(tmp) / label, jobs=None, progress=False)
    ind = res.tables["indices"]
    print(f"{label} done", file=sys.stderr)
    return ind[ind["index"].isin(["S1", "ST"])].set_index(["output", "parameter", "index"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "sobol_gain.toml"))
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--N", type=int, default=None, help="base samples (default: the file's)")
    ap.add_argument("--replicates", type=int, default=None,
                    help="also run the study once with this many replicates")
    ap.add_argument("--conf-method", choices=("bootstrap", "asymptotic"), default=None,
                    help="the intervals to compare (default: the study file's)")
    args = ap.parse_args(argv)
    text = pathlib.Path(args.study).read_text()
    raw = tomllib.loads(text)
    if raw.get("study", {}).get("method") != "sobol":
        sys.exit(f"{args.study}: not a sobol study")
    settings = {**METHOD_DEFAULTS["sobol"], **raw.get("sobol", {})}
    conf_level, N = settings["conf_level"], args.N or settings["N"]
    method = args.conf_method or settings["conf_method"]
    z = norm.ppf(0.5 + conf_level / 2)
    with tempfile.TemporaryDirectory() as tmp:
        runs = [run_indices(study_text(text, seed, args.N, 1, args.conf_method), tmp,
                            f"seed{seed}")
                for seed in range(1, args.seeds + 1)]
        rep = (run_indices(study_text(text, 1000 + args.seeds, args.N, args.replicates), tmp,
                           f"replicates{args.replicates}") if args.replicates else None)
    values = pd.concat([r["value"] for r in runs], axis=1)
    confs = pd.concat([r["conf"] for r in runs], axis=1)
    tab = pd.DataFrame({"mean": values.mean(axis=1), "sd over seeds": values.std(axis=1, ddof=1),
                        f"sd of the {method}": confs.mean(axis=1) / z})
    tab["ratio"] = tab[f"sd of the {method}"] / tab["sd over seeds"]
    if rep is not None:
        R = args.replicates
        tab[f"conf, R = {R}"] = rep["conf"]
        # what the half-width estimates: t(R - 1) sd / sqrt(R), sd that of one design
        expected = student_t.ppf(0.5 + conf_level / 2, R - 1) * tab["sd over seeds"] / R ** 0.5
        tab["/ expected"] = rep["conf"] / expected
    tab = tab[tab["mean"].abs() > 0.01]       # indices of inputs that matter
    print(f"{args.study}: N = {N}, {args.seeds} seeds, {method} intervals; indices above 0.01")
    print(tab.to_string(float_format=lambda v: f"{v:.4g}"))
    for out, sub in tab.groupby(level="output"):
        r = sub["ratio"]
        line = (f"{out}: the {method} sd is {r.min():.1f}-{r.max():.1f}x the spread over "
                f"seeds (median {r.median():.1f})")
        if rep is not None:
            e = sub["/ expected"]
            line += (f"; replicates = {args.replicates}: half-widths {e.min():.2f}-"
                     f"{e.max():.2f}x t(R - 1) sd / sqrt(R), sd the spread over seeds")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
