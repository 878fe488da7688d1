"""Time ``spart_uq.probability.sobol_analysis.analyze`` against SALib's and OpenTURNS's.

Part 1, against SALib: Sobol' G function with D = 10
(SALib.test_functions.Sobol_G), Saltelli sample of N = 2**14 base points
with second order (N * 22 model runs), 1000 bootstrap resamples. Both
analysers get the same integer seed, and draw the resampling rows the same
way, so the intervals should agree to rounding; the printed relative
difference checks that. Point estimates must agree to 1e-10.

Part 2, asymptotic intervals against OpenTURNS (skipped where openturns is
not installed; it is no dependency): the flagship's size, D = 7 and
N = 2**17, first and total order (N * 9 runs of the G function's first seven
inputs). ``conf_method="asymptotic"`` against OpenTURNS's Martinez and
Saltelli algorithms with ``setUseAsymptoticDistribution(True)`` on the same
runs, put in OpenTURNS's order (A, B, then the D matrices E_i, which are
SALib's AB_i) beforehand; each timing is its analysis from the sample in the
library's own container to the indices and intervals, best of 3, alternated.
Also printed: our 1000-resample bootstrap, and how its half-widths and
OpenTURNS's compare with ours (other estimators than ours, so only close).

``--quick`` uses N = 2**11 and 2**14 for a smoke run.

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


def best_of(runs, *calls):
    """Best wall time [s] of each zero-argument call over ``runs`` alternated rounds,
    and each call's last result."""
    best, out = [float("inf")] * len(calls), [None] * len(calls)
    for _ in range(runs):
        for k, call in enumerate(calls):
            out[k], t = timed(call)
            best[k] = min(best[k], t)
    return best, out


def against_openturns(N, D=7):
    """Part 2: asymptotic intervals at N, D, first and total order, against OpenTURNS."""
    try:
        import openturns as ot
    except ImportError:
        print("openturns is not installed: the comparison with OpenTURNS is skipped")
        return
    problem = {"num_vars": D, "names": [f"x{i + 1}" for i in range(D)],
               "bounds": [[0.0, 1.0]] * D}
    X = salib_sample.sample(problem, N, calc_second_order=False, scramble=True, seed=SEED)
    Y = Sobol_G.evaluate(X, a=A_COEFF[:D])
    # SALib's rows per base point: A, AB_1..AB_D, B; OpenTURNS's blocks: A, B, E_1..E_D
    order = np.r_[0, D + 1, 1:D + 1]
    blocks = lambda Z: np.concatenate([Z.reshape(N, D + 2, -1)[:, c] for c in order])
    X_ot, Y_ot = ot.Sample(blocks(X)), ot.Sample(blocks(Y[:, None]))

    def openturns(algorithm):
        def run():
            alg = algorithm(X_ot, Y_ot, N)
            alg.setUseAsymptoticDistribution(True)
            return (np.array(alg.getFirstOrderIndices()), np.array(alg.getTotalOrderIndices()),
                    alg.getFirstOrderIndicesInterval(), alg.getTotalOrderIndicesInterval())
        return run
    ours = lambda method: lambda: analyze(problem, Y, calc_second_order=False,
                                          conf_method=method, seed=SEED)
    (t_asy, t_mar, t_sal), (res, mar, sal) = best_of(
        3, ours("asymptotic"), openturns(ot.MartinezSensitivityAlgorithm),
        openturns(ot.SaltelliSensitivityAlgorithm))
    boot, t_boot = timed(ours("bootstrap"))
    print(f"\nD={D}, N={N} (Y has {Y.size} values), first and total order, asymptotic "
          f"intervals, openturns {ot.__version__}")
    print(f"spart_uq analyze, asymptotic       : {t_asy:9.3f} s")
    print(f"OpenTURNS Martinez, asymptotic     : {t_mar:9.3f} s   ours {t_mar / t_asy:6.1f}x faster")
    print(f"OpenTURNS Saltelli, asymptotic     : {t_sal:9.3f} s   ours {t_sal / t_asy:6.1f}x faster")
    print(f"spart_uq analyze, 1000 bootstraps  : {t_boot:9.3f} s   ({t_boot / t_asy:.0f}x the "
          "asymptotic)")
    for key, k in (("S1", 2), ("ST", 3)):
        ci = np.array(mar[k].getUpperBound()) - np.array(mar[k].getLowerBound())
        ours_hw = getattr(res, key + "_conf")
        print(f"{key} half-widths, ours / our bootstrap's: "
              f"{_span(ours_hw / getattr(boot, key + '_conf'))}; "
              f"ours / Martinez's: {_span(ours_hw / (ci / 2))}")
    print(f"max |S1 - Martinez's S1| {np.max(np.abs(res.S1 - mar[0])):.1e}, "
          f"max |ST - Martinez's ST| {np.max(np.abs(res.ST - mar[1])):.1e}")
    return t_asy <= t_mar


def _span(ratios):
    return f"{np.min(ratios):.2f}-{np.max(ratios):.2f}"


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
    fast = against_openturns(2**14 if args.quick else 2**17)
    return 0 if point <= 1e-10 and fast is not False else 1


if __name__ == "__main__":
    sys.exit(main())
