"""Dynamic spin while coasting at alpha = 0: the spin-down to omega = 0 by Gauss collocation.

In omega as variable, Eqs. (1)-(3) make V nearly linear in omega (exactly
without gravity), so one collocation step over all of [omega0, 0], iterated to
its fixed point, resolves the whole phase (:func:`spin_down`); the tier of
nodes and sweeps a row takes is :func:`spin_down_tier`'s.  From entry, the
mission runs both as numba kernels written from this code (:mod:`.kernels`,
the same numbers bit for bit): an edit here goes also into
:mod:`._spin_kernel_gen`'s template, then ``python -m
spart_uq.numerics._spin_kernel_gen`` rewrites them (tests/test_kernels.py
fails until the three agree).
"""
from __future__ import annotations

import numpy as np

from .. import model
from .integrate import collocate, gauss_collocation
from .rows import inertia

# Gauss collocation of the dynamic spin-down (spin_down), in tiers of
# (nodes, fixed-point sweeps, least Bernstein-ellipse parameter rho of the
# drag's poles, largest contraction factor theta of a sweep): a row takes the
# first tier whose rho and theta it meets (spin_down_tier).  Within them, time
# and depth of the phase are within 3e-8 of a 1000-step RK4 (tests/test_fast_paths.py).
SPIN_TIERS = ((5, 2, 8.0, 0.02), (6, 3, 5.0, 0.06))
_SPIN_TABLES = {n: gauss_collocation(n) for n, *_ in SPIN_TIERS}


def spin_down_tier(P, M, V_stop, V0=None, omega0=None):
    """Index into :data:`SPIN_TIERS` of the collocation a row's spin-down takes; -1 for none.

    Without gravity the speed where the spin stops is V_e = V0 - kappa omega0
    (kappa = I/(mu M)); gravity (g sin(theta) >= 0) only raises it.  A row
    qualifies for a tier where V_e >= V_stop, the poles of 1/F (V = +-i sqrt(F0/B)
    and V = -Delta) lie outside the Bernstein ellipse of [V_e, V0] with the
    tier's parameter rho (so the collocation polynomial converges fast), and the
    fixed-point contraction theta = (V0 - V_e) (M g s / F(V_e)) (2 / V_e) is at
    most the tier's.  The thresholds were set on log-uniform and uniform sweeps
    of F0, B, M0, Delta, a, b, omega0 and V_ent against a converged RK4.
    V0 and omega0 (default: entry) are the speed and spin where the coast starts.
    """
    kappa = inertia(P, M) / (P.mu * M)
    V0 = P.V_ent if V0 is None else V0
    Ve = V0 - kappa * (P.omega0 if omega0 is None else omega0)
    half = 0.5 * (V0 - Ve)
    k2 = P.F0 / P.B
    # focal-distance sums over 2 * half: the ellipse through a pole z has
    # rho + 1/rho = (|z - V0| + |z - Ve|) / half
    s_im = (np.sqrt(V0 * V0 + k2) + np.sqrt(Ve * Ve + k2)) / (2.0 * half)
    s_re = (V0 + Ve + 2.0 * P.Delta) / (2.0 * half)
    s_min = np.minimum(s_im, s_re)
    F_e = model.spin_drag(Ve, 0.0, 0.0, P.F0, P.B, P.a, P.b, P.Delta, 0.0, P.b1, P.omega1)
    theta = (V0 - Ve) * (M * P.gs / F_e) * 2.0 / Ve
    usable = (Ve >= V_stop) & (P.gs >= 0)
    tier = np.full(np.shape(usable), -1, np.int8)
    for i in range(len(SPIN_TIERS) - 1, -1, -1):   # the first tier met wins
        _, _, rho, theta_max = SPIN_TIERS[i]
        tier[usable & (s_min >= 0.5 * (rho + 1.0 / rho)) & (theta <= theta_max)] = i
    return tier


def spin_down_is_smooth(P, M, V_stop, V0=None, omega0=None):
    """Rows whose spin-down at mass M suits :func:`spin_down` (any tier of
    :func:`spin_down_tier`, same arguments)."""
    return spin_down_tier(P, M, V_stop, V0, omega0) >= 0


def spin_down(P, M, st, tier=None):
    """Dynamic spin, alpha = 0: coast at mass M from st until the spin stops (omega = 0).

    In omega as variable (it falls monotonically), Eqs. (1)-(3) give
    dV/domega = kappa (1 - M g s / F), dt/domega = -I/(mu F), dx/domega = V dt/domega,
    kappa = I/(mu M).  Without gravity V is linear in omega; with it, the
    correction is small (M g s << F at these speeds), so Gauss collocation
    over the whole interval [st.omega, 0], iterated to its fixed point, is
    exact to ~1e-8 in a few sweeps of a few drag evaluations (the tier's,
    :data:`SPIN_TIERS`).  1/F = (p V + c(omega)) / ((F0 + B V^2)(V + Delta))
    with p = 1 + b, c = Delta + b1 omega1 + b a omega (Eq. (8)-(9) at alpha = 0).

    ``tier``: per row, from :func:`spin_down_tier` (computed here if not
    given); rows of tier -1 take the last tier.  Returns (V, t, x) when the
    spin stops.
    """
    if tier is None:
        tier = spin_down_tier(P, M, -np.inf, st.V, st.omega)
    tier = np.where(tier < 0, len(SPIN_TIERS) - 1, tier)
    if not tier.size:
        return st.V.copy(), st.t.copy(), st.x.copy()
    # the most common tier on every row (no selection to copy), then the
    # others on their rows; each row's result is that of its own tier
    counts = [np.count_nonzero(tier == i) for i in range(len(SPIN_TIERS))]
    main = int(np.argmax(counts))
    V, t, x = _spin_down(P, M, st, *SPIN_TIERS[main][:2])
    for i, count in enumerate(counts):
        if count and i != main:
            idx = np.flatnonzero(tier == i)
            V[idx], t[idx], x[idx] = _spin_down(P.take(idx), M[idx], st.take(idx),
                                                *SPIN_TIERS[i][:2])
    return V, t, x


def _spin_down(P, M, st, nodes, sweeps):
    """:func:`spin_down` by ``nodes``-point collocation and ``sweeps`` fixed-point sweeps.

    The sweeps start from the gravity-free line plus g s t(omega), with t from
    1/F interpolated linearly in omega between the start and the gravity-free
    stop: at the nodes that start is typically 1/30 as far from the fixed point
    as the line (at worst 1/3, over the sweeps of tests/test_fast_paths.py),
    which saves a sweep.
    """
    table = _SPIN_TABLES[nodes]
    c_nodes, _, b = table
    frac = c_nodes[:, None]                       # omega = omega0 (1 - frac) at the nodes
    I = inertia(P, M)
    kappa = I / (P.mu * M)
    h = -st.omega                                 # omega runs from st.omega to 0
    p = 1.0 + P.b
    c_rest = P.Delta + P.b1 * P.omega1            # c at omega = 0
    c_top = P.b * P.a * st.omega
    c = frac * c_top                              # c at the nodes, c_rest + b a omega
    np.subtract(c_rest + c_top, c, out=c)
    kMg = kappa * M * P.gs
    last = {}

    def inv_drag(V, c):  # 1/F, in place
        q = p * V
        q += c
        den = P.B * V
        den *= V
        den += P.F0
        den *= np.add(V, P.Delta)
        q /= den
        return q

    def rhs(V):  # kappa - kMg / F
        q = last["q"] = inv_drag(V, c)
        g = np.multiply(kMg, q)
        return np.subtract(kappa, g, out=g)

    # the start: V = V0 + kappa (omega - omega0) + g s (t - t0) (the coasting
    # invariant), t - t0 = (I/mu) int 1/F domega with 1/F linear in omega
    # between the start and the gravity-free stop: V0 + frac g1 + frac^2 g2
    q0 = inv_drag(st.V, c_rest + c_top)
    q_e = inv_drag(st.V - kappa * st.omega, c_rest)
    scale = (I / P.mu) * st.omega * P.gs
    g1 = q0 * scale - kappa * st.omega
    g2 = (0.5 * scale) * (q_e - q0)
    guess = frac * g2
    guess += g1
    guess *= frac
    guess += st.V
    V, _ = collocate(rhs, st.V, h, table, sweeps, guess=guess)
    q = last["q"]                                  # 1/F at the final stage values
    t, x, term = b[0] * q[0], b[0] * (V[0] * q[0]), np.empty_like(q[0])
    for k in range(1, nodes):                      # the quadratures, in place
        np.multiply(q[k], b[k], out=term)
        t += term
        np.multiply(V[k], q[k], out=term)
        term *= b[k]
        x += term
    dt = -(I / P.mu) * h
    t_end, x_end = st.t + dt * t, st.x + dt * x
    # the coasting invariant I omega - mu M V + mu M g s t = const gives V at omega = 0
    V_end = st.V - kappa * st.omega + P.gs * (t_end - st.t)
    return V_end, t_end, x_end
