"""Experiment: would a numba kernel of the dynamic spin-down reach 10,000x the solve_ivp loop?

Not part of spart_uq (numba is not a dependency): this script measures one way
of closing the gap that bench_simulate.py reports for dynamic spin, so that the
figure in the README can be checked.  It needs ``pip install numba``.

The kernel is ``_spin_down`` of spart_uq/numerics/spin_down.py written
as loops over the rows of each collocation node, in the same operation order,
so LLVM vectorises it and the numbers are bitwise the same (checked below on
every row of the run).  Timed on the benchmark's inputs (bench_simulate.sample),
one pinned core, the variants alternating in one process, best of --repeat:

  constant spin, dynamic spin as shipped, dynamic spin with the kernel, and the
  per-trajectory solve_ivp loop (DOP853 and RK45, rtol 1e-6) on --ref-n rows.

Usage: python benchmarks/try_numba_spin_down.py [--n 1000000] [--ref-n 100] [--repeat 5]
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_simulate import pin_to_one_core, sample, time_reference  # noqa: E402

from spart_uq import simulate  # noqa: E402
from spart_uq.numerics import spin_down as sd  # noqa: E402
from spart_uq.numerics.rows import inertia  # noqa: E402

try:
    import numba
except ImportError:
    sys.exit("this experiment needs numba: pip install numba")


@numba.njit(fastmath=False, boundscheck=False, cache=False, error_model="numpy")
def _kernel(V0, w0, t0, x0, I, mu, M, gs, b, a, B, F0, Delta, b1, omega1,
            cn, A, bw, sweeps, V_out, t_out, x_out):  # pragma: no cover - compiled
    s, m = cn.shape[0], V0.shape[0]
    kappa, p, cr, ct, kMg = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    g1, g2 = np.empty(m), np.empty(m)
    for i in range(m):
        kappa[i] = I[i] / (mu[i] * M[i])
        p[i] = 1.0 + b[i]
        cr[i] = Delta[i] + b1[i] * omega1[i]
        ct[i] = b[i] * a[i] * w0[i]
        kMg[i] = kappa[i] * M[i] * gs[i]
        v = V0[i]
        q0 = (p[i] * v + (cr[i] + ct[i])) / (((B[i] * v) * v + F0[i]) * (v + Delta[i]))
        ve = v - kappa[i] * w0[i]
        qe = (p[i] * ve + cr[i]) / (((B[i] * ve) * ve + F0[i]) * (ve + Delta[i]))
        scale = (I[i] / mu[i]) * w0[i] * gs[i]
        g1[i] = q0 * scale - kappa[i] * w0[i]
        g2[i] = (0.5 * scale) * (qe - q0)
    Y, Q, Fv = np.empty((s, m)), np.empty((s, m)), np.empty((s, m))
    for sweep in range(sweeps + 1):
        for j in range(s):
            c = cn[j]
            if sweep == 0:          # the start: the line plus g s t(omega)
                for i in range(m):
                    Y[j, i] = ((c * g2[i] + g1[i]) * c) + V0[i]
            else:                   # a fixed-point sweep of the collocation
                for i in range(m):
                    Y[j, i] = A[j, 0] * Fv[0, i]
                for k in range(1, s):
                    ajk = A[j, k]
                    for i in range(m):
                        Y[j, i] += ajk * Fv[k, i]
                for i in range(m):
                    Y[j, i] = Y[j, i] * (-w0[i]) + V0[i]
        for j in range(s):          # every node's stage from the same sweep
            c = cn[j]
            for i in range(m):
                v = Y[j, i]
                cc = (cr[i] + ct[i]) - c * ct[i]
                q = (p[i] * v + cc) / (((B[i] * v) * v + F0[i]) * (v + Delta[i]))
                Q[j, i] = q
                Fv[j, i] = kappa[i] - kMg[i] * q
    for i in range(m):
        tt, xx = bw[0] * Q[0, i], bw[0] * (Y[0, i] * Q[0, i])
        for k in range(1, s):
            tt += Q[k, i] * bw[k]
            xx += (Y[k, i] * Q[k, i]) * bw[k]
        dt = -(I[i] / mu[i]) * (-w0[i])
        t_out[i] = t0[i] + dt * tt
        x_out[i] = x0[i] + dt * xx
        V_out[i] = V0[i] - kappa[i] * w0[i] + gs[i] * (t_out[i] - t0[i])


def numba_spin_down(P, M, st, nodes, sweeps):
    """Drop-in for spin_down._spin_down, through the kernel."""
    cn, A, bw = sd._SPIN_TABLES[nodes]
    cols = (st.V, st.omega, st.t, st.x, inertia(P, M), P.mu, M, P.gs, P.b, P.a, P.B, P.F0,
            P.Delta, P.b1, P.omega1)
    args = [np.ascontiguousarray(np.broadcast_to(v, M.shape), dtype=float) for v in cols]
    out = [np.empty(M.shape) for _ in range(3)]
    _kernel(*args, cn, A, bw, sweeps, *out)
    return tuple(out)


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--ref-n", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"numba {numba.__version__}, numpy {np.__version__}; {pin_to_one_core()}")
    p = sample(args.n)
    shipped = sd._spin_down
    ref = simulate(p, spin="dynamic")
    sd._spin_down = numba_spin_down
    try:
        simulate(sample(64), spin="dynamic")        # compile
        fast = simulate(p, spin="dynamic")
    finally:
        sd._spin_down = shipped
    same = ref.equals(fast)
    print(f"kernel's simulate output bitwise equal to the shipped one on {args.n:,} rows: {same}")

    def dynamic_numba():
        sd._spin_down = numba_spin_down
        try:
            simulate(p, spin="dynamic")
        finally:
            sd._spin_down = shipped

    t = {"constant": [], "dynamic": [], "dynamic + numba spin-down": []}
    for _ in range(args.repeat):    # alternating, so drift in the machine hits all three
        t["constant"].append(best_of(lambda: simulate(p, spin="constant"), 1))
        t["dynamic"].append(best_of(lambda: simulate(p, spin="dynamic"), 1))
        t["dynamic + numba spin-down"].append(best_of(dynamic_numba, 1))
    loops = {}
    for spin in ("constant", "dynamic"):
        out = ref if spin == "dynamic" else simulate(p, spin="constant")
        v_opt = out.V_opt.to_numpy()
        for method in ("DOP853", "RK45"):
            loops[spin, method] = args.ref_n / min(
                time_reference(p, v_opt, spin, args.ref_n, 1e-6, method) for _ in range(3))
    for name, ts in t.items():
        rate = args.n / min(ts)
        spin = "constant" if name == "constant" else "dynamic"
        ratios = ", ".join(f"{rate / loops[spin, m]:,.0f}x {m}" for m in ("DOP853", "RK45"))
        print(f"{name:26s}: {rate / 1e6:5.2f} M missions/s (best of {args.repeat}); "
              f"against the solve_ivp loop {ratios}")
    c, d, k = (min(v) for v in t.values())
    print(f"kernel against shipped, dynamic: {d / k:.2f}x; dynamic time / constant time: "
          f"{d / c:.2f} shipped, {k / c:.2f} with the kernel")
    print(f"solve_ivp loop, dynamic time / constant time: "
          f"{loops['constant', 'DOP853'] / loops['dynamic', 'DOP853']:.2f} (DOP853), "
          f"{loops['constant', 'RK45'] / loops['dynamic', 'RK45']:.2f} (RK45)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
