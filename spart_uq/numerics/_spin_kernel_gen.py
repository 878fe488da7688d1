"""Writes ``_spin_kernels_generated.py``: the entry spin-down of :mod:`.spin_down` as
straight-line per-row code, for numba (:mod:`.kernels`).

    python -m spart_uq.numerics._spin_kernel_gen      # rewrites the file

The generated functions are :func:`.spin_down.spin_down_tier` and
:func:`.spin_down._spin_down` at the entry (t = x = 0), with every collocation
node and sweep unrolled and the tables written in as literals, so that each row
runs in registers and LLVM vectorises the loop over rows.  Every arithmetic
operation is the numpy code's, in the same order, so the numbers are the same
bit for bit (numba, like numpy, rounds each operation; no fastmath, no fused
multiply-add).  tests/test_kernels.py checks that the file is this
generator's output and that its numbers are numpy's.
"""
from __future__ import annotations

import pathlib

from .spin_down import _SPIN_TABLES, SPIN_TIERS

TARGET = pathlib.Path(__file__).with_name("_spin_kernels_generated.py")

#: Arguments of every kernel: per-row columns (float64, contiguous, one length).
COLUMNS = ("V0", "w0", "I_in", "mu", "M", "gs", "b", "a", "B", "F0", "Delta", "b1", "omega1")


def _lit(x):
    return repr(float(x))


def _kernel(name, nodes, sweeps, with_tier):
    """Source of one kernel: ``nodes``-point collocation, ``sweeps`` sweeps; with the
    tier of :func:`.spin_down.spin_down_tier` (argument V_stop, output tier) if asked."""
    c, A, b = _SPIN_TABLES[nodes]
    ins = [f"{k}_" for k in COLUMNS] + (["V_stop_", "tier_"] if with_tier else [])
    lines = [f"def {name}({', '.join(ins)}, V_out, t_out, x_out):",
             f'    """Spin-down from entry, {nodes}-node collocation, {sweeps} sweeps'
             + (", with the tier." if with_tier else ".") + '"""',
             "    for i in range(V0_.shape[0]):"]

    def emit(s):
        lines.append("        " + s)

    for k in COLUMNS:
        emit(f"{k} = {k}_[i]")
    # inertia(): np.where(np.isnan(I), a mu M, I)
    emit("I = (a * mu) * M if I_in != I_in else I_in")
    emit("kappa = I / (mu * M)")
    if with_tier:
        # spin_down_tier(P, M, V_stop) at V0 = V_ent, omega0 = P.omega0
        emit("Ve = V0 - kappa * w0")
        emit("half = 0.5 * (V0 - Ve)")
        emit("k2 = F0 / B")
        emit("s_im = (np.sqrt(V0 * V0 + k2) + np.sqrt(Ve * Ve + k2)) / (2.0 * half)")
        emit("s_re = (V0 + Ve + 2.0 * Delta) / (2.0 * half)")
        # np.minimum: NaN if either is NaN
        emit("s_min = s_im if (s_im != s_im or s_im <= s_re) else s_re")
        emit("if s_re != s_re:")
        emit("    s_min = s_re")
        # model.spin_drag(Ve, 0, 0, ...): F_V * attenuation (1.0 exactly) * spin_factor
        emit("F_e = (F0 + (B * Ve) * Ve) * ((Ve + Delta) / "
             "(((Ve + b1 * omega1) + b * (Ve + a * 0.0)) + Delta))")
        emit("theta = (((V0 - Ve) * ((M * gs) / F_e)) * 2.0) / Ve")
        emit("usable = (Ve >= V_stop_[i]) and (gs >= 0)")
        emit("tier = -1")
        for t in range(len(SPIN_TIERS) - 1, -1, -1):   # the first tier met wins
            _, _, rho, theta_max = SPIN_TIERS[t]
            emit(f"if usable and s_min >= {_lit(0.5 * (rho + 1.0 / rho))} "
                 f"and theta <= {_lit(theta_max)}:")
            emit(f"    tier = {t}")
        emit("tier_[i] = tier")
    # _spin_down(P, M, st, nodes, sweeps) with st = (V0, t = 0, x = 0, w0)
    emit("h = -w0")
    emit("p = 1.0 + b")
    emit("c_rest = Delta + b1 * omega1")
    emit("c_top = (b * a) * w0")
    emit("c_all = c_rest + c_top")
    for j in range(nodes):
        emit(f"c{j} = c_all - {_lit(c[j])} * c_top")
    emit("kMg = (kappa * M) * gs")

    def inv_drag(V, cc):
        return f"(p * {V} + {cc}) / ((((B * {V}) * {V}) + F0) * ({V} + Delta))"

    emit(f"q0 = {inv_drag('V0', 'c_all')}")
    emit("Vl = V0 - kappa * w0")
    emit(f"qe = {inv_drag('Vl', 'c_rest')}")
    emit("scale = ((I / mu) * w0) * gs")
    emit("g1 = q0 * scale - kappa * w0")
    emit("g2 = (0.5 * scale) * (qe - q0)")
    for j in range(nodes):
        emit(f"Y{j} = (({_lit(c[j])} * g2) + g1) * {_lit(c[j])} + V0")

    def rhs():
        for j in range(nodes):
            emit(f"Q{j} = {inv_drag(f'Y{j}', f'c{j}')}")
            emit(f"G{j} = kappa - kMg * Q{j}")

    rhs()
    for _ in range(sweeps):        # collocate(): Y = y0 + h A F, in collocate's order
        for j in range(nodes):
            s = f"{_lit(A[j, 0])} * G0"
            for k in range(1, nodes):
                s = f"({s}) + {_lit(A[j, k])} * G{k}"
            emit(f"Z{j} = (({s}) * h) + V0")
        for j in range(nodes):
            emit(f"Y{j} = Z{j}")
        rhs()
    tt, xx = f"{_lit(b[0])} * Q0", f"{_lit(b[0])} * (Y0 * Q0)"
    for k in range(1, nodes):
        tt = f"({tt}) + Q{k} * {_lit(b[k])}"
        xx = f"({xx}) + (Y{k} * Q{k}) * {_lit(b[k])}"
    emit(f"tt = {tt}")
    emit(f"xx = {xx}")
    emit("dt = -(I / mu) * h")
    emit("t_end = 0.0 + dt * tt")
    emit("t_out[i] = t_end")
    emit("x_out[i] = 0.0 + dt * xx")
    emit("V_out[i] = (V0 - kappa * w0) + gs * (t_end - 0.0)")
    return "\n".join(lines)


def source():
    """The text of ``_spin_kernels_generated.py``."""
    head = [
        '"""Generated by ``python -m spart_uq.numerics._spin_kernel_gen``: do not edit.',
        "",
        "The entry spin-down of spin_down.py as per-row code for numba (kernels.py):",
        "``entry_with_tier`` is tier 0's collocation with every row's tier; ``entry_tier<k>``",
        "the collocation of tier k >= 1.  Plain Python functions; kernels.py compiles them.",
        '"""',
        "import numpy as np",
        "",
        "#: SPIN_TIERS the kernels were generated from",
        f"SPIN_TIERS = {SPIN_TIERS!r}",
        "",
    ]
    n0, s0, *_ = SPIN_TIERS[0]
    body = [_kernel("entry_with_tier", n0, s0, True)]
    for t, (n, s, *_) in enumerate(SPIN_TIERS[1:], start=1):
        body.append(_kernel(f"entry_tier{t}", n, s, False))
    return "\n".join(head) + "\n\n" + "\n\n\n".join(body) + "\n"


if __name__ == "__main__":
    TARGET.write_text(source())
    print(f"wrote {TARGET}")
