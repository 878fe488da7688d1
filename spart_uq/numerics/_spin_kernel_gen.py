"""The one definition of the dynamic spin-down: writes ``_spin_kernels_generated.py``.

    python -m spart_uq.numerics._spin_kernel_gen      # rewrites the file

The spin-down's tier test (:func:`.spin_down.spin_down_tier`) and its Gauss
collocation (:func:`.spin_down.spin_down`) exist only here, as per-row
straight-line code: every collocation node and sweep unrolled, the tables
written in as literals.  Each generated function is arithmetic on its
arguments, with every branch written as ``where(c, x, y)`` or
``minimum(x, y)``, so the same function runs two ways (:mod:`.kernels`):

- compiled by numba over a loop of rows (``where``, ``minimum`` bound to
  scalar functions), so each row stays in registers and LLVM vectorises the
  loop over rows;
- run by numpy on whole columns at once (``where``, ``minimum`` bound to
  ``np.where``, ``np.minimum``), where numba is missing or turned off.

Both round each operation the same way in the same order (no fastmath, no fused
multiply-add), so the two give the same numbers bit for bit
(tests/test_kernels.py, which also checks that the file is this generator's
output).  To change the spin-down, change this file and run it.
"""
from __future__ import annotations

import pathlib

from .spin_down import _SPIN_TABLES, SPIN_TIERS

TARGET = pathlib.Path(__file__).with_name("_spin_kernels_generated.py")

#: Per-row parameters of every function (float64 columns of one length in the
#: loops): the row's coefficients and its mass M.
PARAMS = ("I_in", "mu", "M", "gs", "b", "a", "B", "F0", "Delta", "b1", "omega1")


def _lit(x):
    return repr(float(x))


def collocation_name(nodes, sweeps):
    """The name of the per-row collocation of ``nodes`` nodes and ``sweeps`` sweeps."""
    return f"collocation_{nodes}_{sweeps}"


def _inertia():
    # rows.inertia: np.where(np.isnan(I), a mu M, I)
    return ["I = where(I_in != I_in, (a * mu) * M, I_in)", "kappa = I / (mu * M)"]


def _tier_body():
    """spin_down_tier(P, M, V_stop, V0, omega0) for one row (or all, by numpy)."""
    out = _inertia() + [
        "Ve = V0 - kappa * w0",
        "half = 0.5 * (V0 - Ve)",
        "k2 = F0 / B",
        "s_im = (np.sqrt(V0 * V0 + k2) + np.sqrt(Ve * Ve + k2)) / (2.0 * half)",
        "s_re = (V0 + Ve + 2.0 * Delta) / (2.0 * half)",
        "s_min = minimum(s_im, s_re)",
        # model.spin_drag(Ve, 0, 0, ...): F_V * attenuation (1.0 exactly) * spin_factor
        "F_e = (F0 + (B * Ve) * Ve) * ((Ve + Delta) / "
        "(((Ve + b1 * omega1) + b * (Ve + a * 0.0)) + Delta))",
        "theta = (((V0 - Ve) * ((M * gs) / F_e)) * 2.0) / Ve",
        "usable = (Ve >= V_stop) & (gs >= 0)",
        "tier = -1",
    ]
    for t in range(len(SPIN_TIERS) - 1, -1, -1):   # the first tier met wins
        _, _, rho, theta_max = SPIN_TIERS[t]
        out.append(f"tier = where(usable & (s_min >= {_lit(0.5 * (rho + 1.0 / rho))}) "
                   f"& (theta <= {_lit(theta_max)}), {t}, tier)")
    return out


def _collocation_body(nodes, sweeps):
    """spin_down's collocation from the state (V0, t0, x0, w0) to omega = 0, one row."""
    c, A, b = _SPIN_TABLES[nodes]
    out = _inertia() + ["h = -w0", "p = 1.0 + b", "c_rest = Delta + b1 * omega1",
                        "c_top = (b * a) * w0", "c_all = c_rest + c_top"]
    out += [f"c{j} = c_all - {_lit(c[j])} * c_top" for j in range(nodes)]
    out.append("kMg = (kappa * M) * gs")

    def inv_drag(V, cc):   # 1/F at alpha = 0, in spin_down's order
        return f"(p * {V} + {cc}) / ((((B * {V}) * {V}) + F0) * ({V} + Delta))"

    # the start: the coasting invariant with 1/F linear in omega (spin_down.py)
    out += [f"q0 = {inv_drag('V0', 'c_all')}", "Vl = V0 - kappa * w0",
            f"qe = {inv_drag('Vl', 'c_rest')}", "scale = ((I / mu) * w0) * gs",
            "g1 = q0 * scale - kappa * w0", "g2 = (0.5 * scale) * (qe - q0)"]
    out += [f"Y{j} = (({_lit(c[j])} * g2) + g1) * {_lit(c[j])} + V0" for j in range(nodes)]

    def rhs():
        for j in range(nodes):
            out.extend([f"Q{j} = {inv_drag(f'Y{j}', f'c{j}')}", f"G{j} = kappa - kMg * Q{j}"])

    rhs()
    for _ in range(sweeps):        # Y = y0 + h A F, summed over k in order
        for j in range(nodes):
            s = f"{_lit(A[j, 0])} * G0"
            for k in range(1, nodes):
                s = f"({s}) + {_lit(A[j, k])} * G{k}"
            out.append(f"Z{j} = (({s}) * h) + V0")
        out += [f"Y{j} = Z{j}" for j in range(nodes)]
        rhs()
    tt, xx = f"{_lit(b[0])} * Q0", f"{_lit(b[0])} * (Y0 * Q0)"
    for k in range(1, nodes):
        tt = f"({tt}) + Q{k} * {_lit(b[k])}"
        xx = f"({xx}) + (Y{k} * Q{k}) * {_lit(b[k])}"
    # the invariant I omega - mu M V + mu M g s t = const gives V at omega = 0
    return out + [f"tt = {tt}", f"xx = {xx}", "dt = -(I / mu) * h", "t_end = t0 + dt * tt",
                  "x_end = x0 + dt * xx", "V_end = (V0 - kappa * w0) + gs * (t_end - t0)"]


def _function(name, args, doc, body, result):
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    return "\n".join(lines + [f"    {s}" for s in body] + [f"    return {result}"])


def _loop(name, row_fn, args, row_args, outs, doc, extra=()):
    """A numba loop over rows: column ``k_`` holds argument ``k`` of row i."""
    cols = [f"{a}_" for a in args]
    lines = [f"def {name}({', '.join(cols + list(outs))}):", f'    """{doc}"""',
             f"    for i in range({cols[0]}.shape[0]):"]
    call = ", ".join(f"{a}_[i]" if a in args else a for a in row_args)
    targets = ", ".join(f"{o}[i]" for o in outs[-3:])
    lines += [f"        {s}" for s in extra]
    lines.append(f"        {targets} = {row_fn}({call})")
    return "\n".join(lines)


def source():
    """The text of ``_spin_kernels_generated.py``."""
    head = ['"""Generated by ``python -m spart_uq.numerics._spin_kernel_gen``: do not edit.',
            "",
            "The dynamic spin-down per row (the generator's docstring says how): ``tier`` and",
            "``collocation_<nodes>_<sweeps>``, run by numpy on columns or compiled by numba;",
            "``*_rows`` are numba's loops over rows.  ``where`` and ``minimum`` are bound by",
            "kernels.py (numpy's functions, or numba's scalar ones).",
            '"""', "import numpy as np", "", "#: SPIN_TIERS the functions were generated from",
            f"SPIN_TIERS = {SPIN_TIERS!r}",
            "#: the collocation function of each tier",
            "COLLOCATIONS = " + repr(tuple(collocation_name(n, s) for n, s, *_ in SPIN_TIERS)),
            ""]
    state = ("V0", "t0", "x0", "w0")
    body = [_function("tier", ("V0", "w0", *PARAMS, "V_stop"),
                      "spin_down_tier: the SPIN_TIERS index of the row's collocation, -1 for "
                      "none.", _tier_body(), "tier")]
    names = []
    for nodes, sweeps, *_ in SPIN_TIERS:
        name = collocation_name(nodes, sweeps)
        names.append(name)
        body.append(_function(name, (*state, *PARAMS),
                              f"Spin-down to omega = 0, {nodes}-node collocation, {sweeps} "
                              "sweeps: (V, t, x).", _collocation_body(nodes, sweeps),
                              "V_end, t_end, x_end"))
    outs = ("V_out", "t_out", "x_out")
    for name in names:
        body.append(_loop(f"{name}_rows", name, (*state, *PARAMS), (*state, *PARAMS), outs,
                          f"{name} on every row."))
    tier_args = ("V0", "w0", *PARAMS, "V_stop")
    body.append(_loop("tier_rows", "tier", tier_args, tier_args, ("tier_out",),
                      "tier on every row."))
    # from entry (t = x = 0), the tier and the first tier's collocation in one pass
    body.append(_loop("entry_rows", names[0], tier_args, ("V0", "0.0", "0.0", "w0", *PARAMS),
                      ("tier_out", *outs), f"tier and {names[0]} from entry on every row.",
                      extra=(f"tier_out[i] = tier({', '.join(f'{a}_[i]' for a in tier_args)})",)))
    return "\n".join(head) + "\n\n" + "\n\n\n".join(body) + "\n"


if __name__ == "__main__":
    TARGET.write_text(source())
    print(f"wrote {TARGET}")
