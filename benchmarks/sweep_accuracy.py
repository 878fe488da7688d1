"""Accuracy sweep: simulate against the solve_ivp reference on many random points.

The accuracy tests draw a handful of points per spin law and engine; this
script draws --n points per seed from the same generator
(tests/test_accuracy.random_points: entries above and below V_opt, no
propellant, alpha > 0, inclined paths, k_rot up to 0.05) and prints, for every
spin law and engine, the worst relative deviation of any depth or burn time
from ``reference_mission`` at rtol 1e-11, and the row where it occurs.

    python benchmarks/sweep_accuracy.py                  # 150 points, seeds 7 21 33 99
    python benchmarks/sweep_accuracy.py --n 40 --seeds 1
    python benchmarks/sweep_accuracy.py --engine constant_thrust

Exit status 1 if any deviation exceeds the contract (1e-6).
"""
import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from _reference_check import DEPTHS  # noqa: E402
from test_accuracy import random_points  # noqa: E402

from spart_uq import simulate  # noqa: E402
from spart_uq.numerics.reference import reference_mission  # noqa: E402

CONTRACT = 1e-6


def worst_deviation(points, spin, engine):
    """(worst relative deviation, row, column, rows compared, reference failures)."""
    out = simulate(points, spin=spin, engine=engine)
    worst, where, compared, failed = 0.0, None, 0, 0
    for i in range(len(points)):
        if out.status.iloc[i] != "ok":
            continue
        try:
            ref = reference_mission(points.iloc[i].to_dict(), V_opt=out.V_opt.iloc[i],
                                    spin=spin, engine=engine)
        except RuntimeError:
            failed += 1
            continue
        compared += 1
        for k in DEPTHS:
            err = abs(out[k].iloc[i] - ref[k])
            dev = 0.0 if err <= 1e-9 else err / abs(ref[k])
            if dev > worst:
                worst, where = dev, (i, k)
    return worst, where, compared, failed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150, help="points per seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 21, 33, 99])
    ap.add_argument("--engine", choices=("matched", "constant_thrust"), nargs="+",
                    default=["matched", "constant_thrust"], help="engines swept (default both)")
    args = ap.parse_args(argv)
    t0, bad = time.perf_counter(), False
    print(f"{args.n} points per seed, seeds {args.seeds}; contract {CONTRACT:g}")
    for spin in ("none", "constant", "routh", "dynamic"):
        for engine in args.engine:
            for seed in args.seeds:
                worst, where, compared, failed = worst_deviation(random_points(seed, args.n),
                                                                 spin, engine)
                bad |= worst > CONTRACT
                print(f"  {spin:8s} {engine:15s} seed {seed:3d}: worst {worst:.1e} at "
                      f"{where}  ({compared} rows compared, {failed} reference failures)")
    print(f"{time.perf_counter() - t0:.0f} s; " + ("CONTRACT BROKEN" if bad else "all within 1e-6"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
