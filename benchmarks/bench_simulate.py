"""Time ``spart_uq.simulate`` against a per-trajectory loop over the solve_ivp reference.

Inputs: n random trajectories around the paper's nominal values (model.NOMINAL,
Table 1), drawn uniformly with one seed:

    F0       22 000 - 33 000 N        (27 514.68 +- 20 %)
    B        8.9 - 13.3 N s^2/m^2     (11.087 +- 20 %)
    V_ent    260 - 485 m/s            (Table 1 rows 1-5; all above V_opt ~ 50 m/s)
    M0       178 - 612 kg             (Table 1's range)
    M_ch     0.03 - 0.70 x M0         (Table 1: 0.034 - 0.69)
    mu0      0.15 - 0.25              (0.2 +- 25 %)
    Delta    480 - 720 m/s            (599.32 +- 20 %)
    a        0.184 - 0.276 m          (0.23 +- 20 %)
    b        0.15 - 0.25              (0.2 +- 25 %)
    omega0   250 - 450 rad/s          (350 +- 100)

every other input nominal (alpha = 0, theta = 90 deg, gravity on), engine
'matched', v_opt 'poncelet'.  Timed: spin 'constant' and spin 'dynamic' on all n
rows; the reference loop ``reference_mission(..., rtol=1e-6)`` on the first
--ref-n rows of the same sample, for each spin law, with solve_ivp's DOP853
(our reference's method) and RK45 (its default).  Both sides of each ratio
are the best of --repeat runs.
Accuracy: max relative deviation of L_tot from the rtol = 1e-11 reference on 20
rows.  Memory: tracemalloc peak of one ``simulate`` call for n and n/4 rows
(inputs allocated beforehand, so the peak is what the call itself adds).

One core: the process is pinned to one CPU and OMP/OPENBLAS/MKL threads are set
to 1 before numpy is imported; numpy's elementwise ufuncs are single-threaded
anyway, so this only removes noise from BLAS thread pools.

Where numba is installed (a dependency), the fixed-spin coasting antiderivative
and dynamic spin's spin-down run as numba kernels (spart_uq/numerics/kernels.py);
each spin law is timed again with the numpy code throughout in the same run, and
the two outputs are compared bit for bit.

Targets: >= 2e6 missions/s (constant), >= 3e5 (dynamic), >= 10 000 x the loop.

Usage: python benchmarks/bench_simulate.py [--n 1000000] [--ref-n 200] [--quick]
                                           [--engine matched|constant_thrust] [--old-n 20000]

--engine constant_thrust times the fixed-thrust mode instead (R = 50.3 kN
nominal; ignition at V_opt, speed free), spins 'constant', 'dynamic' and
'none': the burn by Radau IIA collocation (spart_uq/numerics/thrust_collocation.py),
target >= 1e6 missions/s.  In the same run the old integrator (RK4 in time with
event location, ``thrust.USE_COLLOCATION = False``) is timed on the first
--old-n rows, and the two compared row by row.
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

# Run from a checkout without installing the package.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from spart_uq import simulate  # noqa: E402
from spart_uq.numerics import kernels, thrust  # noqa: E402
from spart_uq.numerics.reference import reference_mission  # noqa: E402

SEED = 20240611
SPINS = ("constant", "dynamic")
TARGETS = {"constant": 2e6, "dynamic": 3e5}
TARGET_THRUST = 1e6   # every spin law, engine constant_thrust
SPINS_THRUST = ("constant", "dynamic", "none")
TARGET_RATIO = 1e4
#: (low, high) of each sampled input; M_ch is a fraction of M0.
RANGES = {"F0": (22000.0, 33000.0), "B": (8.9, 13.3), "V_ent": (260.0, 485.0),
          "M0": (178.0, 612.0), "M_ch": (0.03, 0.70), "mu0": (0.15, 0.25),
          "Delta": (480.0, 720.0), "a": (0.184, 0.276), "b": (0.15, 0.25),
          "omega0": (250.0, 450.0)}


def sample(n, seed=SEED):
    """Dict of (n,) float arrays drawn uniformly from RANGES (M_ch as a share of M0)."""
    rng = np.random.default_rng(seed)
    p = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in RANGES.items()}
    p["M_ch"] = p["M_ch"] * p["M0"]
    return p


def row(p, i):
    return {k: float(v[i]) for k, v in p.items()}


def pin_to_one_core():
    """Pin this process to one CPU where the OS allows; return a description."""
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError) as exc:
        return f"not pinned ({exc.__class__.__name__})"


def time_simulate(p, spin, repeat, engine="matched"):
    """Best and median wall time [s] of simulate(p) over ``repeat`` runs, and the result.

    The best CPU time of the process over the same runs is kept in CPU_BEST[0]: on a
    machine shared with other work the wall time also counts the waits for the core,
    the CPU time (one thread, pinned) only the time on it.
    """
    times, cpu, out = [], [], None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = simulate(p, spin=spin, engine=engine)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    CPU_BEST[0] = min(cpu)
    return min(times), float(np.median(times)), out


CPU_BEST = [float("nan")]


def time_reference(p, v_opt, spin, m, rtol, method="DOP853", engine="matched"):
    """Wall time [s] of a Python loop of reference_mission over the first m rows."""
    t0 = time.perf_counter()
    for i in range(m):
        reference_mission(row(p, i), V_opt=float(v_opt[i]), spin=spin, engine=engine,
                          rtol=rtol, method=method)
    return time.perf_counter() - t0


def max_rel_dev(p, out, spin, m, engine="matched"):
    """Max |L_tot - L_tot_ref| / L_tot_ref over the first m rows, reference at rtol 1e-11."""
    dev = 0.0
    for i in range(m):
        ref = reference_mission(row(p, i), V_opt=float(out.V_opt.iloc[i]), spin=spin,
                                engine=engine, rtol=1e-11)
        dev = max(dev, abs(out.L_tot.iloc[i] - ref["L_tot"]) / abs(ref["L_tot"]))
    return dev


def peak_memory(n, spin, engine="matched"):
    """tracemalloc peak [bytes] of one simulate call on n rows (inputs excluded)."""
    p = sample(n)
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    out = simulate(p, spin=spin, engine=engine)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    del out
    return peak


def old_burn(p, out, spin, rate, cpu_rate, m, repeat):
    """Print the old fixed-thrust integrator's speed (RK4 in t, thrust.USE_COLLOCATION off)
    on the first m rows, the new one's ratio to it, and the largest deviation between them."""
    head = {k: v[:m] for k, v in p.items()}
    thrust.USE_COLLOCATION = False
    try:
        best, _, old = time_simulate(head, spin, min(repeat, 2), "constant_thrust")
    finally:
        thrust.USE_COLLOCATION = True
    cols = ["L_ps", "L_v0", "L_tot", "T_ps"]
    new = out.iloc[:m][cols].to_numpy()
    dev = np.nanmax(np.abs(new / old[cols].to_numpy() - 1.0))
    print(f"  old RK4 burn: {m / best:10,.0f} missions/s  (first {m:,} rows, best of "
          f"{min(repeat, 2)}); collocation is {rate / (m / best):6.1f}x faster "
          f"({cpu_rate / (m / CPU_BEST[0]):.1f}x in CPU time); "
          f"max |new/old - 1| of L_ps, L_v0, L_tot, T_ps = {dev:.1e}")


def verdict(value, target):
    return "meets" if value >= target else "MISSES"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="trajectories per timed call")
    ap.add_argument("--ref-n", type=int, default=200, help="rows of the solve_ivp loop")
    ap.add_argument("--repeat", type=int, default=5,
                    help="timed runs of simulate and of each loop (best kept)")
    ap.add_argument("--quick", action="store_true", help="smoke run: n = 20000, ref-n = 20")
    ap.add_argument("--engine", choices=("matched", "constant_thrust"), default="matched",
                    help="engine mode of every timed call (default matched)")
    ap.add_argument("--old-n", type=int, default=20_000,
                    help="rows timed with the old RK4 fixed-thrust burn (constant_thrust)")
    args = ap.parse_args(argv)
    n, ref_n, n_acc, engine = args.n, args.ref_n, 20, args.engine
    if args.quick:
        n, ref_n, n_acc, args.repeat, args.old_n = 20_000, 20, 5, 1, 2000
    ref_n = min(ref_n, n)

    pinned = pin_to_one_core()
    print(f"spart_uq.simulate benchmark: n = {n:,}, ref-n = {ref_n}, seed {SEED}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.processor() or platform.machine()}; {pinned}; "
          "OMP/OPENBLAS/MKL threads = 1")
    print("note: numpy's elementwise ufuncs are single-threaded, so this is one core's speed")
    if kernels.available():
        import numba
        print(f"kernels: numba {numba.__version__} (spart_uq/numerics/kernels.py); each spin law "
              "timed again with the numpy code throughout, in the same run")
    else:
        print("kernels: none (numba is not installed); the numpy code throughout")
    print("inputs: " + ", ".join(f"{k} {lo:g}-{hi:g}" for k, (lo, hi) in RANGES.items())
          + f" (M_ch as a share of M0); engine {engine}, v_opt poncelet, gravity on")
    print()

    p = sample(n)
    spins = SPINS if engine == "matched" else SPINS_THRUST
    for spin in spins:   # warm-up: imports, first-call costs (numba's compilation)
        simulate(sample(64), spin=spin, engine=engine)
    for spin in spins:
        best, med, out = time_simulate(p, spin, args.repeat, engine)
        rate = n / best
        n_ok = int((out.status == "ok").sum())
        dev = max_rel_dev(p, out, spin, min(n_acc, n), engine)
        target = TARGETS[spin] if engine == "matched" else TARGET_THRUST
        print(f"spin={spin!r}, engine={engine!r}")
        cpu_rate = n / CPU_BEST[0]
        print(f"  vectorised : {rate:12,.0f} missions/s  (best {best:.3f} s, median {med:.3f} s "
              f"of {args.repeat}; {n_ok:,}/{n:,} ok)   target {target:.0e}: "
              f"{verdict(rate, target)}")
        print(f"    in CPU time: {cpu_rate:12,.0f} missions/s (the process's time on its core, "
              f"best of {args.repeat}): {verdict(cpu_rate, target)}")
        if engine == "constant_thrust":
            old_burn(p, out, spin, rate, cpu_rate, min(args.old_n, n), args.repeat)
            best_m, _, _ = time_simulate(p, spin, args.repeat, "matched")
            print(f"  matched engine, same rows and run: {n / best_m:12,.0f} missions/s "
                  f"({n / CPU_BEST[0]:,.0f} in CPU time); constant_thrust runs at "
                  f"{best_m / best:.2f} of its speed ({CPU_BEST[0] * cpu_rate / n:.2f} in CPU time)")
        numpy_rate = None
        if kernels.available():
            kernels.USE_NUMBA = False    # the same call by the numpy code throughout
            try:
                best_np, med_np, out_np = time_simulate(p, spin, args.repeat, engine)
            finally:
                kernels.USE_NUMBA = True
            numpy_rate = n / best_np
            print(f"  without the numba kernels: {numpy_rate:12,.0f} missions/s  (best {best_np:.3f} s, "
                  f"median {med_np:.3f} s); the kernels make it {best_np / best:.2f}x faster; "
                  f"outputs bitwise equal: {out.equals(out_np)}")
        # Two baselines: DOP853 (what our tight reference uses) and RK45, solve_ivp's
        # default method, both at rtol 1e-6 with event location.
        # Each loop is timed as often as simulate and its best run kept: the same
        # statistic on both sides of the ratio.
        for method in ("DOP853", "RK45"):
            t_ref = min(time_reference(p, out.V_opt.to_numpy(), spin, ref_n, 1e-6, method,
                                       engine)
                        for _ in range(args.repeat))
            ref_rate = ref_n / t_ref
            ratio = rate / ref_rate
            print(f"  solve_ivp {method:6s}: {ref_rate:9,.1f} missions/s  (loop of {ref_n} rows, "
                  f"rtol 1e-6, best {t_ref:.2f} s of {args.repeat}); ratio {ratio:8,.0f} x   "
                  f"target {TARGET_RATIO:,.0f} x: {verdict(ratio, TARGET_RATIO)}")
            if numpy_rate is not None:
                print(f"    (without the kernels: {numpy_rate / ref_rate:8,.0f} x)")
        print(f"  accuracy   : max |L_tot - ref| / ref = {dev:.2e} over {min(n_acc, n)} rows "
              "(reference rtol 1e-11; contract 1e-6)")
    del p, out
    print()
    print("peak memory of one simulate call (tracemalloc; inputs excluded; the work arrays "
          "of one chunk are a fixed cost on top of the output):")
    for spin in spins:
        sizes = (n // 4, n)
        peaks = [peak_memory(m, spin, engine) for m in sizes]
        line = ", ".join(f"n = {m:,}: {pk / 2**20:8.1f} MiB ({pk / m:5.1f} B/row)"
                         for m, pk in zip(sizes, peaks))
        marginal = (peaks[1] - peaks[0]) / (sizes[1] - sizes[0])
        print(f"  {spin:8s}: {line}; ratio {peaks[1] / peaks[0]:.2f} for 4x rows, "
              f"{marginal:.1f} B per added row")
    return 0


if __name__ == "__main__":
    sys.exit(main())
