"""Coasting, Eq. (1) with R = 0: the phase-1, phase-3 and L_in motion of many rows at once.

With constant spin and no strength attenuation the coasting depth is a
rational integral in V, solved in closed form (:func:`closed_antiderivative`);
otherwise by fixed-step RK4 in psi = asinh(V / k), k = sqrt((F0 - M g
sin(theta)) / B): Poncelet's dx/dpsi = (M/B) tanh(psi) is bounded and analytic
in a strip of width pi/2, so only the smooth ratio of the full drag law to
Poncelet's varies.  Dynamic spin while coasting takes omega itself as the
variable (it falls monotonically, Eq. (2)-(3)), so the instant it reaches 0 is
an end point, not a kink inside a step: one Gauss collocation step over all of
[omega0, 0] where alpha = 0 and the drag is smooth (:mod:`.spin_down`), RK4
otherwise (:func:`_spin_coast`).
"""
from __future__ import annotations

import numpy as np

from .. import model
from .integrate import cubic_factor, rational_antiderivative, rk4
from .kernels import fixed_spin_antiderivative
from .rows import State, drag, inertia, rational_coefficients, step_groups, where_rows
from .spin_down import spin_down_is_smooth

# Step counts of the fixed-step integrators, chosen so that every depth and time
# is within 1e-6 (relative) of solve_ivp at rtol 1e-11 (tests/test_accuracy.py).
N_COAST = 24      # doubled where alpha times the coast's depth is large, see coast_steps
COAST_ALPHA_L = 0.3
N_SPIN_COAST = 24  # the spin falling while coasting, doubled where the drag varies fast


def _cubic_positive(c3, c2, c1, c0, v_hi):
    """True where c3 V^3 + c2 V^2 + c1 V + c0 > 0 on all of (0, v_hi] (c3 > 0, c2 >= 0).

    With c0 > 0 and c1 >= 0 every coefficient is >= 0 and the cubic is positive
    for V > 0: the usual case (drag well above the weight), decided in two
    comparisons.  Otherwise the value at v_hi and at the local minimum decide.
    c0 = 0 is a root at V = 0 shared with the depth integrand (Delta = 0): the
    drag then stays above the weight near rest iff Q/V -> c1 > 0.
    """
    ok = (c0 > 0) & (c1 >= 0)
    if ok.all():
        return ok
    hard = ~ok
    c3, c2, c1, c0, v_hi = (np.broadcast_to(v, ok.shape)[hard]
                            for v in (c3, c2, c1, c0, v_hi))
    Q = lambda v: ((c3 * v + c2) * v + c1) * v + c0  # noqa: E731
    fine = ((c0 > 0) | ((c0 == 0) & (c1 > 0))) & (Q(v_hi) > 0)
    disc = c2 * c2 - 3.0 * c3 * c1
    sq = np.sqrt(np.maximum(disc, 0.0))
    v_min = (-c2 + sq) / (3.0 * c3)            # the local minimum of the cubic
    inside = (disc > 0) & (v_min > 0) & (v_min < v_hi)
    ok[hard] = fine & ~(inside & (Q(np.clip(v_min, 0.0, None)) <= 0))
    return ok


def closed_antiderivative(law, P, M, omega, v_max):
    """Depth antiderivative G(V) of a coast at fixed mass and spin with alpha = 0.

    Spin 'none' (Poncelet): G = M/(2B) ln(F0' + B V^2), F0' = F0 - M g sin(theta).
    Otherwise dx/dV = M V (pV + c) / Q(V) with the cubic
    Q = (F0 + BV^2)(V + Delta) - M g sin(theta) (pV + c), integrated by partial
    fractions.  The depth from v_hi down to v_lo is G(v_hi) - G(v_lo), taken
    as ``G.between(v_hi, v_lo)`` (no cancellation).  M and
    v_max may carry a leading axis (several masses per row), P's arrays
    broadcast against it.

    Constant or frozen spin takes one pass of the per-row function
    :func:`.kernels.fixed_spin_row` (compiled by numba where it is, else run by
    numpy: :func:`.kernels.fixed_spin_antiderivative`), and the general numpy
    code (:func:`_rational_antiderivative`) on the rows it leaves out.

    Returns (G, ok): ok says the soil stops the penetrator, Q > 0 on [0, v_max].
    """
    gs = P.gs
    if law.spin == "none":
        F0p = P.F0 - M * gs
        ok = F0p > 0
        return PonceletAntiderivative(M, P.B, np.where(ok, F0p, P.F0)), ok
    p, c = rational_coefficients(law, P, M, omega)
    args = (M, gs, p, c, P.F0, P.B, P.Delta)
    fast = fixed_spin_antiderivative(*args) if law.spin != "routh" else None
    if fast is None:
        return _rational_antiderivative(*args, v_max)
    # the rows the per-row function leaves out, by the general numpy code
    G, ok = fast
    if not ok.all():
        bad = ~ok
        G_bad, ok[bad] = _rational_antiderivative(
            *(np.broadcast_to(v, ok.shape)[bad] for v in args + (v_max,)))
        G.put(bad, G_bad)
    return G, ok


def _rational_antiderivative(M, gs, p, c, F0, B, Delta, v_max):
    """:func:`closed_antiderivative`'s (G, ok) for the spin laws other than 'none', by numpy."""
    Mgs = M * gs
    c1, c0 = F0 - Mgs * p, F0 * Delta - Mgs * c
    ok = _cubic_positive(B, B * Delta, c1, c0, v_max)
    # Newton's first step from -Delta (the root without gravity) in closed form:
    # Q(-Delta) = M g s (p Delta - c), Q'(-Delta) = B Delta^2 + c1.
    r1 = -Delta - Mgs * (p * Delta - c) / (B * Delta * Delta + c1)
    r, s, q = cubic_factor(Delta, c1 / B, c0 / B, r1, iterations=2)
    return rational_antiderivative(M * p, M * c, 0.0, B, r, s, q), ok


class PonceletAntiderivative:
    """G(V) = M/(2B) ln(F0' + B V^2), the depth antiderivative of a Poncelet coast,
    taken only as differences (:meth:`between`)."""

    def __init__(self, M, B, F0p):
        self.M, self.B, self.F0p = M, B, F0p

    def part(self, i):
        return PonceletAntiderivative(*(np.broadcast_to(v, self.M.shape)[i]
                                        for v in (self.M, self.B, self.F0p)))

    def between(self, V_hi, V_lo):
        """G(V_hi) - G(V_lo) = M/(2B) log1p(B (V_hi^2 - V_lo^2) / (F0' + B V_lo^2)),
        which keeps its digits where B V^2 << F0' (the difference of G would not)."""
        lo = self.B * V_lo * V_lo + self.F0p
        return self.M / (2.0 * self.B) * np.log1p(self.B * (V_hi - V_lo) * (V_hi + V_lo) / lo)


def coast_closed(law, P, M, omega, v_hi, v_lo):
    """Depth [m] of a coast from v_hi down to v_lo at fixed mass and spin, alpha = 0.

    Returns (depth, ok); see :func:`closed_antiderivative`.
    """
    G, ok = closed_antiderivative(law, P, M, omega, np.maximum(v_hi, v_lo))
    return G.between(v_hi, v_lo), ok


def coast_rk(law, P, M, st, v_lo, omega_fn, n=N_COAST):
    """Coast from st.V down to v_lo by RK4 in psi = asinh(V/k); any alpha, any spin rule.

    With k^2 = (F0 - M g sin(theta))/B, Poncelet's dx/dpsi = (M/B) tanh(psi) and
    dt/dpsi = M/(B k cosh(psi)) are smooth and bounded, so only the smooth ratio
    of Poncelet's drag to the full law varies.  omega_fn(V, t) gives the spin
    [rad/s]; n is the number of steps (:func:`coast_steps` gives each row's).
    Returns (state at v_lo, ok) where ok is False if the net
    decelerating force F - M g sin(theta) was ever <= 0.
    """
    Mg = M * P.gs
    k = np.sqrt(np.maximum(np.abs(P.F0 - Mg), 1e-300) / P.B)
    worst = [np.full(M.shape, np.inf)]

    def rhs(psi, y):
        t, x = y
        V = k * np.sinh(psi)
        net = drag(law, P, V, omega_fn(V, t), x) - Mg
        worst[0] = np.minimum(worst[0], net)
        dt = -M * np.sqrt(k * k + V * V) / net  # dV < 0 while coasting
        return dt, V * dt

    t, x = rk4(rhs, np.arcsinh(st.V / k), np.arcsinh(v_lo / k), (st.t, st.x), n)
    omega = omega_fn(v_lo, t) if law.spin != "none" else np.zeros_like(t)
    return State(np.array(v_lo, dtype=float), t, x, omega * np.ones_like(t)), worst[0] > 0


def coast_steps(P, M, V_hi, v_lo):
    """RK4 steps of a coast in psi (:func:`coast_rk`): a function of the row alone.

    N_COAST, doubled (up to 16x) as alpha L exceeds 0.3, 0.9, 2.7, 8.1, where
    L = M/(2B) ln((F0' + B V_hi^2)/(F0' + B v_lo^2)), F0' = |F0 - M g sin(theta)|,
    is Poncelet's depth of the coast (:meth:`PonceletAntiderivative.between`,
    which keeps it where B V^2 << F0'; the plain ratio's log gave 0 m at B =
    1e-22 and so too few steps, 3e-4 off at alpha = 0.01 /m): the attenuation factor (2 - exp(-alpha x)) then changes much within
    it (24 steps left 2e-6 at alpha L = 2, alpha = 0.02-0.03 /m from 440-500 m/s).
    """
    F0p = np.maximum(np.abs(P.F0 - M * P.gs), 1e-300)
    L = PonceletAntiderivative(M, P.B, F0p).between(V_hi, v_lo)   # no cancellation
    ratio = np.nan_to_num(P.alpha * L / COAST_ALPHA_L)
    doublings = np.ceil(np.log(np.maximum(ratio, 1.0)) / np.log(3.0))
    return N_COAST * 2 ** np.clip(doublings, 0, 4).astype(int)


def _coast_rk_rows(law, P, M, st, v_lo, omega_rule):
    """:func:`coast_rk` with each row's :func:`coast_steps`; omega_rule(P, M, st)
    builds omega_fn for a block of rows."""
    out, ok = st.copy(), np.ones(M.shape, bool)
    for idx, n in step_groups(coast_steps(P, M, st.V, v_lo)):
        Pn, Mn, sn = P.take(idx), M[idx], st.take(idx)
        s1, ok[idx] = coast_rk(law, Pn, Mn, sn, v_lo[idx], omega_rule(Pn, Mn, sn), n)
        out.put(idx, s1)
    return out, ok


def _spin_coast(law, P, M, st, v_lo):
    """Dynamic spin: coast while omega > 0, ending at omega = 0 or at v_lo, first reached.

    While coasting, (1)-(3) give I omega - mu M V + mu M g sin(theta) t = const
    (MODEL.md): in omega as variable, dV/domega = I/(mu M) (1 - M g s/F) and
    dt/domega = -I/(mu F).  Rows whose speed would fall below v_lo before the
    spin stops are redone in psi (:func:`coast_rk`) with omega from that invariant.
    """
    I = inertia(P, M)
    # N_SPIN_COAST steps where the drag is smooth over the spin-down (the
    # collocation's test), twice that elsewhere: 12 steps left errors up to
    # 4e-6 there.  The count is a function of the row, as burn_thrust's.
    smooth = spin_down_is_smooth(P, M, -np.inf, st.V, st.omega)
    steps = np.where(smooth, N_SPIN_COAST, 2 * N_SPIN_COAST)
    V, t, x = np.empty_like(st.V), np.empty_like(st.V), np.empty_like(st.V)
    lowest = np.empty_like(st.V)   # the least speed at any RK4 stage
    for idx, n in step_groups(steps):
        Pn, In, Mn = P.take(idx), I[idx], M[idx]
        low = [st.V[idx]]

        def rhs(w, y, Pn=Pn, In=In, Mn=Mn, low=low):
            Vq, tq, xq = y
            low[0] = np.minimum(low[0], Vq)
            F = drag(law, Pn, Vq, w, xq)
            dt = -In / (Pn.mu * F)
            return In / (Pn.mu * Mn) * (1.0 - Mn * Pn.gs / F), dt, Vq * dt

        V[idx], t[idx], x[idx] = rk4(rhs, st.omega[idx], np.zeros_like(st.omega[idx]),
                                     (st.V[idx], st.t[idx], st.x[idx]), n)
        lowest[idx] = low[0]
    out, ok = State(V, t, x, np.zeros_like(V)), np.ones(V.shape, bool)
    # Rows that reach v_lo before the spin stops -- at the end or at any stage
    # (past rest the drag law is meaningless and RK4 can return a plausible
    # speed from a diverged path) -- are redone in psi.
    short = ~(V >= v_lo) | ~(lowest >= v_lo)
    if np.any(short):
        s1, ok1 = _coast_rk_rows(law, P.take(short), M[short], st.take(short), v_lo[short],
                                 _coast_invariant)
        out.put(short, s1)
        ok[short] = ok1
    return out, ok


def _coast_invariant(P, M, s0):
    """omega_fn(V, t) of a coast from s0 by the coasting invariant of (1)-(3) (MODEL.md)."""
    I = inertia(P, M)

    def omega_fn(Vq, tq):
        w = s0.omega + P.mu * M * ((Vq - s0.V) - P.gs * (tq - s0.t)) / I
        return np.maximum(w, 0.0)
    return omega_fn


def coast(law, P, M, st, v_lo):
    """Coast (R = 0) from st.V down to v_lo at mass M: the phase-1, phase-3 and L_in motion.

    Returns (state, ok).  Time is tracked only where it matters (dynamic spin
    or alpha > 0); closed-form rows keep st.t.
    """
    v_lo = np.broadcast_to(np.asarray(v_lo, dtype=float), M.shape).copy()
    ok = np.ones(M.shape, bool)
    st = st.copy()
    if law.spin == "dynamic":
        spinning = (st.omega > 0) & (st.V > v_lo)
        if np.any(spinning):
            s1, ok1 = _spin_coast(law, P.take(spinning), M[spinning], st.take(spinning),
                                  v_lo[spinning])
            st.put(spinning, s1)
            ok[spinning] = ok1
    out = State(v_lo.copy(), st.t.copy(), st.x.copy(), st.omega.copy())
    frozen = st.omega <= 0 if law.spin == "dynamic" else np.ones(M.shape, bool)
    todo = frozen & (st.V > v_lo)
    closed = todo & (P.alpha == 0)
    if np.any(closed):
        idx = where_rows(closed)
        Pc = P.take(idx)
        w = Pc.omega0 if law.spin == "constant" else np.zeros_like(Pc.F0)
        dx, ok1 = coast_closed(law, Pc, M[idx], w, st.V[idx], v_lo[idx])
        out.x[idx] = st.x[idx] + dx
        ok[idx] &= ok1
    rest = ~todo & (v_lo == 0)  # already at rest: the soil must hold it there
    if np.any(rest):
        idx = where_rows(rest)
        Ps = P.take(idx)
        w = (np.maximum(st.omega[idx], 0.0) if law.spin == "dynamic"  # may rest spinning
             else _frozen_omega(law, Ps, M[idx])(np.zeros_like(Ps.F0), st.t[idx]))
        ok[idx] &= drag(law, Ps, np.zeros_like(Ps.F0), w, st.x[idx]) - M[idx] * Ps.gs > 0
    rk = todo & ~closed
    if np.any(rk):
        idx = where_rows(rk)
        s1, ok1 = _coast_rk_rows(law, P.take(idx), M[idx], st.take(idx), v_lo[idx],
                                 lambda P, M, st: _frozen_omega(law, P, M))
        out.x[idx], out.t[idx] = s1.x, s1.t
        ok[idx] &= ok1
    if law.spin == "constant":
        out.omega[:] = P.omega0
    elif law.spin == "routh":
        out.omega[:] = model.routh_omega(v_lo, M, inertia(P, M), P.mu)
    elif law.spin == "none":
        out.omega[:] = 0.0
    return out, ok


def _frozen_omega(law, P, M):
    """omega_fn(V, t) for coast_rk where the spin follows its law without a kink
    (dynamic rows reach here only once their spin has stopped)."""
    if law.spin == "routh":
        I = inertia(P, M)
        return lambda V, t: model.routh_omega(V, M, I, P.mu)
    if law.spin == "constant":
        return lambda V, t: P.omega0
    if law.spin == "dynamic":
        return lambda V, t: np.zeros_like(V)
    return lambda V, t: None
