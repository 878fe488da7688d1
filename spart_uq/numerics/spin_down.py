"""Dynamic spin while coasting at alpha = 0: the spin-down to omega = 0 by Gauss collocation.

In omega as variable, Eqs. (1)-(3) make V nearly linear in omega (exactly
without gravity), so one collocation step over all of [omega0, 0], iterated to
its fixed point, resolves the whole phase (:func:`spin_down`); the tier of
nodes and sweeps a row takes is :func:`spin_down_tier`'s.  Both are defined
once, per row, in :mod:`._spin_kernel_gen` (which writes
``_spin_kernels_generated.py``), and run as numba kernels or by numpy on
whole columns (:mod:`.kernels`), with the same numbers either way: to change
the spin-down, edit the generator and run ``python -m
spart_uq.numerics._spin_kernel_gen`` (tests/test_kernels.py fails until the
file is its output).
"""
from __future__ import annotations

import numpy as np

from .integrate import gauss_collocation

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
    tier's parameter rho (so the collocation polynomial converges fast): the
    focal-distance sums over 2 half = V0 - V_e, rho + 1/rho = (|z - V0| + |z - Ve|)
    / half, are at least the tier's; and the fixed-point contraction theta =
    (V0 - V_e) (M g s / F(V_e)) (2 / V_e) is at most the tier's.  The thresholds
    were set on log-uniform and uniform sweeps of F0, B, M0, Delta, a, b, omega0
    and V_ent against a converged RK4.

    Parameters
    ----------
    P : Rows (n,) -- the rows' coefficients.
    M : (n,) or float -- mass [kg].
    V_stop : (n,) or float -- least speed where the spin may stop [m/s].
    V0, omega0 : (n,), optional -- speed [m/s] and spin [rad/s] where the coast
        starts (default: entry, V_ent and omega0).

    Returns
    -------
    (n,) int8 -- the tier, or -1.
    """
    from . import kernels
    return kernels.spin_tier(P, M, V_stop, P.V_ent if V0 is None else V0,
                             P.omega0 if omega0 is None else omega0)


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
    The sweeps start from the gravity-free line plus g s t(omega), with t from
    1/F interpolated linearly in omega between the start and the gravity-free
    stop: at the nodes that start is typically 1/30 as far from the fixed point
    as the line (at worst 1/3, over the sweeps of tests/test_fast_paths.py),
    which saves a sweep.

    Parameters
    ----------
    P : Rows (n,) -- the rows' coefficients.
    M : (n,) -- mass [kg].
    st : State (n,) -- V [m/s], t [s], x [m], omega [rad/s] where the coast starts.
    tier : (n,) int, optional -- from :func:`spin_down_tier` (computed here if
        not given); rows of tier -1 take the last tier.

    Returns
    -------
    (V, t, x) : (n,) arrays -- speed [m/s], time [s] and depth [m] when the spin stops.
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
    V, t, x = (np.array(v) for v in _by_tier(main, P, M, st))
    for i, count in enumerate(counts):
        if count and i != main:
            idx = np.flatnonzero(tier == i)
            V[idx], t[idx], x[idx] = _by_tier(i, P.take(idx), M[idx], st.take(idx))
    return V, t, x


def _by_tier(k, P, M, st):
    from . import kernels
    return kernels.spin_collocation(k, P, M, st)


def _spin_down(P, M, st, nodes, sweeps):
    """:func:`spin_down` by ``nodes``-point collocation and ``sweeps`` sweeps (a tier's)."""
    k = [n_s[:2] for n_s in SPIN_TIERS].index((nodes, sweeps))
    return _by_tier(k, P, M, st)
