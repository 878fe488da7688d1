"""Time ``spart_uq.probability.sobol_analysis.analyze`` against SALib's.

Sobol' G function with D = 10 (SALib.test_functions.Sobol_G), Saltelli
sample of N = 2**14 base points with second order (N * 22 model runs),
1000 bootstrap resamples. ``--quick`` uses N = 2**11 for a smoke run.

Both analysers get the same integer seed, and draw the resampling rows the
same way, so the intervals should agree to rounding; the printed relative
difference checks that. Point estimates must agree to 1e-10.

Usage: python benchmarks/bench_sobol_analysis.py [--quick]
"""

import argparse
import pathlib
import sys
import time

import numpy as np
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sample
from SALib.test_functions import Sobol_G

# Run from a checkout without installing the package.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from spart_uq.probability.sobol_analysis import analyze, to_salib_dict  # noqa: E402

D = 10
NUM_RESAMPLES = 1000
SEED = 20240601  # sample and bootstrap seed (non-zero: SALib ignores seed=0)
# G-function coefficients: a few influential inputs, the rest nearly inert.
A_COEFF = np.array([0, 0.5, 1, 2, 4.5, 9, 19, 49, 99, 99], dtype=float)


def make_output(N):
    """Problem dict and model output Y (N * (2D + 2),) of the G function."""
    problem = {"num_vars": D, "names": [f"x{i + 1}" for i in range(D)],
               "bounds": [[0.0, 1.0]] * D}
    X = salib_sample.sample(problem, N, calc_second_order=True,
                            scramble=True, seed=SEED)
    return problem, Sobol_G.evaluate(X, a=A_COEFF)


def timed(func, *args, **kwargs):
    """Return ``(func(*args, **kwargs), elapsed wall time [s])``."""
    start = time.perf_counter()
    out = func(*args, **kwargs)
    return out, time.perf_counter() - start


def max_differences(ref, ours):
    """Max abs difference of point estimates, max relative one of intervals."""
    point, conf = 0.0, 0.0
    for key in ("S1", "ST", "S2"):
        a, b = np.asarray(ref[key]), ours[key]
        defined = np.isfinite(a)
        if not np.array_equal(defined, np.isfinite(b)):
            raise RuntimeError(f"{key}: NaN pattern differs from SALib's")
        point = max(point, float(np.max(np.abs(a[defined] - b[defined]))))
        ca, cb = np.asarray(ref[key + "_conf"])[defined], ours[key + "_conf"][defined]
        conf = max(conf, float(np.max(np.abs(ca - cb) / np.abs(ca))))
    return point, conf


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 2**11 smoke run")
    args = parser.parse_args(argv)
    N = 2**11 if args.quick else 2**14

    problem, Y = make_output(N)
    print(f"D={D}, N={N} (Y has {Y.size} values), second order, "
          f"{NUM_RESAMPLES} resamples")
    ref, t_salib = timed(salib_sobol.analyze, problem, Y, calc_second_order=True,
                         num_resamples=NUM_RESAMPLES, seed=SEED)
    ours, t_ours = timed(analyze, problem, Y, calc_second_order=True,
                         num_resamples=NUM_RESAMPLES, seed=SEED)
    point, conf = max_differences(ref, to_salib_dict(ours))
    print(f"SALib sobol.analyze : {t_salib:9.3f} s")
    print(f"spart_uq analyze    : {t_ours:9.3f} s")
    print(f"speed ratio         : {t_salib / t_ours:9.1f} x")
    print(f"max |point estimate difference| : {point:.3e}  (must be <= 1e-10)")
    print(f"max relative CI difference      : {conf:.3e}")
    return 0 if point <= 1e-10 else 1


if __name__ == "__main__":
    sys.exit(main())
