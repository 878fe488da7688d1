"""The three mission phases of MODEL.md, each advancing many trajectories at once.

A phase takes a :class:`Rows` of parameters (one entry per trajectory) and a
:class:`State`, and returns the state at its end.  Where the integrand allows,
a phase is solved in closed form (constant spin and no strength attenuation:
the coasting depth is a rational integral in V, the matched burn a linear ODE
in M); otherwise by fixed-step RK4 in a variable chosen to keep the integrand
smooth (see :mod:`spart_uq.numerics.integrate`).

Independent variables
---------------------
coast : psi = asinh(V / k), k = sqrt((F0 - M g sin(theta)) / B).  Poncelet's
    dx/dpsi = (M/B) tanh(psi) is bounded and analytic in a strip of width pi/2,
    so only the smooth ratio of the full drag law to Poncelet's varies.
dynamic spin while coasting : omega itself (it falls monotonically, Eq. (2)-(3)),
    so the instant it reaches 0 is an end point, not a kink inside a step.
    With alpha = 0 and a smooth drag over the interval, one Gauss collocation
    step over all of [omega0, 0] (spin_down); otherwise RK4 (_spin_coast).
matched burn : the mass M, from M0 to M0 - M_ch (a known interval).
constant thrust : time t over the known burn time M_ch I_sp / R.

Step counts are functions of each row alone (never of the other rows of a
block), chosen from a cheap measure of how fast the integrand varies.  Where
the motion switches regime inside an interval -- the spin stopping or
restarting, the penetrator coming to rest or moving again -- the switch is
made an end point (:func:`rk4_until`, :func:`switching`) rather than a kink
inside a step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import model
from .integrate import (collocate, cubic_factor, gauss_collocation, log1p_ratio,
                        rational_antiderivative, rk4)

# Step counts of the fixed-step integrators, chosen so that every depth and time
# is within 1e-6 (relative) of solve_ivp at rtol 1e-11 (tests/test_accuracy.py).
N_COAST = 24      # doubled where alpha times the coast's depth is large, see coast_steps
COAST_ALPHA_L = 0.3
N_SPIN = 12        # the spin falling during a matched burn, more where alpha > 0 (see
BURN_SPIN_ALPHA_DX = 0.025  # _burn_spin_down): the drag grows with the depth x there
N_SPIN_COAST = 24  # the spin falling while coasting, doubled where the drag varies fast
N_BURN = 24
N_THRUST = 32  # steps per 4 relaxation times of the speed, see burn_thrust
MAX_THRUST_STEPS = 4096
THRUST_ALPHA_DX = 0.04  # the most alpha x may grow in a step of a fixed-thrust burn
N_STALL = 64            # steps per the time a fixed thrust takes to stall, see _thrust_steps
N_SPIN_THRUST = 16     # steps per the spin-down's length under a fixed thrust, see
MAX_SPIN_THRUST_STEPS = 2 ** 15  # _thrust_spin_steps (the pass ends where the spin stops)
# Gauss collocation of the dynamic spin-down (spin_down), in tiers of
# (nodes, fixed-point sweeps, least Bernstein-ellipse parameter rho of the
# drag's poles, largest contraction factor theta of a sweep): a row takes the
# first tier whose rho and theta it meets (spin_down_tier).  Within them, time
# and depth of the phase are within 3e-8 of a 1000-step RK4 (tests/test_fast_paths.py).
SPIN_TIERS = ((5, 2, 8.0, 0.02), (6, 3, 5.0, 0.06))
_SPIN_TABLES = {n: gauss_collocation(n) for n, *_ in SPIN_TIERS}

NO_STOP = "no stop: the soil drag at low speed does not exceed the weight M g sin(theta)"
NEG_THRUST = "negative thrust: holding V_opt would need R < 0 (drag below the weight)"


def where_rows(mask):
    """Index of the True rows: a slice (views, no copies) when all are True."""
    return slice(None) if mask.all() else np.flatnonzero(mask)


def step_groups(steps):
    """(rows, n) for each distinct per-row step count n, rows as :func:`where_rows`.

    Step counts are functions of a row alone, so grouping rows by them keeps
    every result independent of the other rows of the block.
    """
    for n in np.unique(steps):
        yield where_rows(steps == n), int(n)


class Rows(dict):
    """Per-trajectory parameters: name -> (m,) float array, with attribute access.

    ``mu``, the friction arm of Eq. (3), is derived from mu0, D and beta_deg on
    first use (the fixed-spin closed forms never need it).
    """

    __getattr__ = dict.__getitem__

    def __missing__(self, key):
        if key != "mu":
            raise KeyError(key)
        mu = self["mu"] = model.friction_arm(self["mu0"], self["D"], np.deg2rad(self["beta_deg"]))
        return mu

    def take(self, idx):
        return Rows({k: v[idx] for k, v in self.items()})


@dataclass
class State:
    """Kinematic state of m trajectories: speed [m/s], time [s], depth [m], spin [rad/s]."""

    V: np.ndarray
    t: np.ndarray
    x: np.ndarray
    omega: np.ndarray

    def take(self, idx):
        return State(self.V[idx], self.t[idx], self.x[idx], self.omega[idx])

    def copy(self):
        return State(self.V.copy(), self.t.copy(), self.x.copy(), self.omega.copy())

    def put(self, idx, other):
        for f in ("V", "t", "x", "omega"):
            getattr(self, f)[idx] = getattr(other, f)


@dataclass(frozen=True)
class Law:
    """The model options of one call: the spin law and whether gravity acts."""

    spin: str       # none | constant | routh | dynamic
    gravity: bool


# --------------------------------------------------------------------------
# Drag and spin in the solver's terms
# --------------------------------------------------------------------------

def inertia(P, M):
    """I [kg m^2]: the given one, else a mu M with the current mass (MODEL.md)."""
    return np.where(np.isnan(P.I), model.default_inertia(P.a, P.mu, M), P.I)


def spin_of(law, P, V, M, omega_state):
    """Spin rate seen by the drag law [rad/s] for the law's rule (MODEL.md)."""
    if law.spin == "constant":
        return P.omega0
    if law.spin == "routh":
        return model.routh_omega(V, M, inertia(P, M), P.mu)   # Eq. (5)
    return omega_state  # dynamic (or unused for none)


def drag(law, P, V, omega, x):
    """Soil drag [N]: F_V (2 - e^(-alpha x)) for spin 'none', else Eq. (8)/(9)."""
    if law.spin == "none":
        return model.poncelet_drag(V, P.F0, P.B) * model.attenuation(x, P.alpha)
    return model.spin_drag(V, omega, x, P.F0, P.B, P.a, P.b, P.Delta,
                           P.alpha, P.b1, P.omega1)


def rational_coefficients(law, P, M, omega):
    """(p, c) with F = F_V (V + Delta)/(p V + c) when alpha = 0 and omega is fixed.

    constant spin or dynamic spin frozen at ``omega``: p = 1 + b,
    c = Delta + b a omega + b1 omega1; Routh (5): omega = mu M V / I, so
    p = 1 + b + b a mu M / I and c = Delta + b1 omega1.
    """
    if law.spin == "routh":
        p = 1.0 + P.b + P.b * P.a * P.mu * M / inertia(P, M)
        return p, P.Delta + P.b1 * P.omega1
    return 1.0 + P.b, P.Delta + P.b * P.a * omega + P.b1 * P.omega1  # constant, dynamic


# --------------------------------------------------------------------------
# Coasting, Eq. (1) with R = 0
# --------------------------------------------------------------------------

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
    fractions.  The depth from v_hi down to v_lo is G(v_hi) - G(v_lo).  M and
    v_max may carry a leading axis (several masses per row), P's arrays
    broadcast against it.

    Returns (G, ok): ok says the soil stops the penetrator, Q > 0 on [0, v_max].
    """
    gs = P.gs
    if law.spin == "none":
        F0p = P.F0 - M * gs
        ok = F0p > 0
        return PonceletAntiderivative(M, P.B, np.where(ok, F0p, P.F0)), ok
    p, c = rational_coefficients(law, P, M, omega)
    Mgs = M * gs
    c1, c0 = P.F0 - Mgs * p, P.F0 * P.Delta - Mgs * c
    ok = _cubic_positive(P.B, P.B * P.Delta, c1, c0, v_max)
    # Newton's first step from -Delta (the root without gravity) in closed form:
    # Q(-Delta) = M g s (p Delta - c), Q'(-Delta) = B Delta^2 + c1.
    r1 = -P.Delta - Mgs * (p * P.Delta - c) / (P.B * P.Delta * P.Delta + c1)
    r, s, q = cubic_factor(P.Delta, c1 / P.B, c0 / P.B, r1, iterations=2)
    return rational_antiderivative(M * p, M * c, 0.0, P.B, r, s, q), ok


class PonceletAntiderivative:
    """G(V) = M/(2B) ln(F0' + B V^2), the depth antiderivative of a Poncelet coast."""

    def __init__(self, M, B, F0p):
        self.M, self.B, self.F0p = M, B, F0p

    def part(self, i):
        return PonceletAntiderivative(*(np.broadcast_to(v, self.M.shape)[i]
                                        for v in (self.M, self.B, self.F0p)))

    def __call__(self, V):
        return self.M / (2.0 * self.B) * np.log(self.F0p + self.B * V * V)

    def at_zero(self):
        return self.M / (2.0 * self.B) * np.log(self.F0p)


def coast_closed(law, P, M, omega, v_hi, v_lo):
    """Depth [m] of a coast from v_hi down to v_lo at fixed mass and spin, alpha = 0.

    Returns (depth, ok); see :func:`closed_antiderivative`.
    """
    G, ok = closed_antiderivative(law, P, M, omega, np.maximum(v_hi, v_lo))
    return G(v_hi) - G(v_lo), ok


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
    L = M/(2B) ln((k^2 + V_hi^2)/(k^2 + v_lo^2)) is Poncelet's depth of the
    coast: the attenuation factor (2 - exp(-alpha x)) then changes much within
    it (24 steps left 2e-6 at alpha L = 2, alpha = 0.02-0.03 /m from 440-500 m/s).
    """
    k2 = np.maximum(np.abs(P.F0 - M * P.gs), 1e-300) / P.B
    L = M / (2.0 * P.B) * np.log((k2 + V_hi * V_hi) / (k2 + v_lo * v_lo))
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


# --------------------------------------------------------------------------
# Switches (spin stop and restart, stall and restart) located as end points
# --------------------------------------------------------------------------

ROOT_ITERATIONS = 12  # Illinois steps placing a switch inside its RK4 step
MAX_SWITCHES = 8      # passes a row may take through the regimes of a phase


def rk4_until(rhs, s0, s1, y0, n, switches, observe=None):
    """RK4 in s from s0 to s1 (n equal steps), ended where a switch g(s, y) turns positive.

    The step in which some g of ``switches`` turns positive is redone as one
    RK4 step over the fraction of it where that g reaches 0 (found by the
    Illinois variant of regula falsi, ROOT_ITERATIONS steps; the earliest
    where several do), so the switch is an end point, not a kink inside a
    step.  Every g must be <= 0 at s0.  ``observe(y, fired)``, if given, sees
    the state at every step end.  Returns (s, y, which): which is -1 where no
    switch fired (s = s1, y there), else the index of the one that did (s and
    y at the switch).
    """
    h = (s1 - s0) / n
    y, last, s_last = tuple(y0), [np.array(v, dtype=float) for v in y0], np.array(s0, dtype=float)
    fired = np.zeros(np.shape(s0), bool)
    for i in range(n):
        s = s0 + i * h
        y_new = rk4(rhs, s, s + h, y, 1)
        now = np.zeros(fired.shape, bool)
        for g in switches:
            now |= g(s + h, y_new) > 0
        now &= ~fired
        if now.any():   # keep the state at the start of the step that fired
            idx = np.flatnonzero(now)
            for a, b in zip(last, y):
                a[idx] = b[idx]
            s_last[idx] = s[idx]
            fired |= now
        if observe is not None:
            observe(y_new, fired)
        y = y_new
        if fired.all():
            break
    last = tuple(last)
    which = np.full(fired.shape, -1)
    if not fired.any():
        return s1, y, which
    # every row takes the root search (rhs and switches are the block's), the
    # rows that fired keep its result
    theta = np.full(fired.shape, np.inf)
    for j, g in enumerate(switches):
        th = _switch_fraction(rhs, g, s_last, last, h)
        which[fired & (th < theta)] = j
        theta = np.minimum(theta, th)
    theta = np.where(fired, theta, 1.0)
    y_s = rk4(rhs, s_last, s_last + theta * h, last, 1)
    return (np.where(fired, s_last + theta * h, s1),
            tuple(np.where(fired, a, b) for a, b in zip(y_s, y)), which)


def _switch_fraction(rhs, g, s, y, h):
    """Fraction theta in [0, 1] of an RK4 step of length h from (s, y) where g = 0.

    inf where g stays <= 0 over the step.  The Illinois variant of regula falsi
    on g(theta) = g after one RK4 step of length theta h: bracketed, and
    superlinear where g is smooth.
    """
    def value(th):
        return g(s + th * h, rk4(rhs, s, s + th * h, y, 1))

    lo, hi = np.zeros_like(s), np.ones_like(s)
    g_lo, g_hi = np.minimum(g(s, y), 0.0), value(hi)
    crosses = g_hi > 0
    side = np.zeros(s.shape, np.int8)
    th = hi.copy()
    for _ in range(ROOT_ITERATIONS):
        span = g_hi - g_lo
        th = np.where(span > 0, (lo * g_hi - hi * g_lo) / np.where(span > 0, span, 1.0), hi)
        g_th = value(th)
        left = g_th <= 0
        g_hi = np.where(left & (side < 0), 0.5 * g_hi, g_hi)   # Illinois: the kept end halved
        g_lo = np.where(~left & (side > 0), 0.5 * g_lo, g_lo)
        lo, g_lo = np.where(left, th, lo), np.where(left, g_th, g_lo)
        hi, g_hi = np.where(left, hi, th), np.where(left, g_hi, g_th)
        side = np.where(left, -1, 1).astype(np.int8)
    return np.where(crosses, th, np.inf)


def switching(P, s, y, s_end, n, spec):
    """Rows through the regimes of ``spec`` up to s_end, each switch an end point.

    ``spec.vars``: indices into y of the switch variables (the spin, the
    speed), each free or held at 0; ``spec.rates(P, s, y, held)``: dy/ds in
    the regime ``held`` (a bool per variable); ``spec.release(P, s, y, j)``:
    what releases variable j held at 0 once positive (the net moment at
    omega = 0, the net force at V = 0); ``spec.still(held)``: True where y
    does not change in that regime and every switch test is linear in s
    (then located exactly, without steps).  As the reference's events: a free
    variable that reaches 0 is held there where release <= 0; a held one is
    released the instant release turns positive (:func:`rk4_until`; a pass
    takes n steps (a power of 2, per row) over the whole of [s, s_end], fewer,
    by powers of 2, over what is left of it after a switch).  Returns (s, y,
    done); done is False where a row took more than MAX_SWITCHES passes (the
    caller's fallback).  Each row's path depends on that row alone.
    """
    s, y = np.array(s, dtype=float), [np.array(v, dtype=float) for v in y]
    held = np.array([(y[v] <= 0) & (spec.release(P, s, tuple(y), j) <= 0)
                     for j, v in enumerate(spec.vars)])
    active, done = np.ones(s.shape, bool), np.zeros(s.shape, bool)
    weights = (1 << np.arange(len(spec.vars)))[:, None]
    span = s_end - s
    for _ in range(MAX_SWITCHES):
        if not active.any():
            break
        left = np.where(span != 0, (s_end - s) / np.where(span != 0, span, 1.0), 1.0)
        steps = np.minimum(2 ** np.ceil(np.log2(np.clip(n * left, 1.0, None))), n).astype(int)
        code = (held * weights).sum(axis=0) + (1 << len(spec.vars)) * steps
        for c in np.unique(code[active]):
            sub = np.flatnonzero(active & (code == c))
            regime = tuple(bool(c >> j & 1) for j in range(len(spec.vars)))
            which = _switching_pass(P.take(sub), s, y, sub, s_end[sub],
                                    int(c >> len(spec.vars)), spec, regime)
            done[sub[which < 0]] = True
            active[sub[which < 0]] = False
            for j, v in enumerate(spec.vars):
                rows = sub[which == j]
                if regime[j]:
                    held[j, rows] = False          # released
                elif rows.size:                    # reached 0: held if nothing releases it
                    y[v][rows] = 0.0
                    held[j, rows] = spec.release(P.take(rows), s[rows],
                                                 tuple(u[rows] for u in y), j) <= 0
    return s, tuple(y), done


def _switching_pass(Ps, s, y, sub, s_end, n, spec, regime):
    """One pass of :func:`switching` on rows ``sub`` in ``regime``: s, y updated in place."""
    def rhs(s_, y_):
        return spec.rates(Ps, s_, y_, regime)

    def stop(v):        # a free variable reaching 0
        return lambda s_, y_: -y_[v]

    def release(j):     # a held variable released
        return lambda s_, y_: spec.release(Ps, s_, y_, j)

    switches = [release(j) if regime[j] else stop(v) for j, v in enumerate(spec.vars)]
    y0 = tuple(v[sub] for v in y)
    if spec.still(regime):
        s[sub], which = _still_pass(switches, s[sub], s_end, y0)
        return which
    s1, y1, which = rk4_until(rhs, s[sub], s_end, y0, n, switches)
    s[sub] = s1
    for v, v1 in zip(y, y1):
        v[sub] = v1
    return which


def _still_pass(switches, s0, s1, y):
    """A regime in which nothing moves (y constant) and every switch is linear in s.

    Returns (s at the first switch or s1, which), see :func:`rk4_until`.
    """
    which, frac = np.full(s0.shape, -1), np.full(s0.shape, np.inf)
    for j, g in enumerate(switches):
        g0, g1 = np.minimum(g(s0, y), 0.0), g(s1, y)
        th = np.where(g1 > 0, g0 / np.where(g1 > 0, g0 - g1, 1.0), np.inf)
        which[th < frac] = j
        frac = np.minimum(frac, th)
    return np.where(which >= 0, s0 + np.where(which >= 0, frac, 0.0) * (s1 - s0), s1), which


# --------------------------------------------------------------------------
# Engine phases
# --------------------------------------------------------------------------

def _spin_rate_rhs(law, P, I, F, R, omega):
    """d omega/dt of Eq. (2)-(4) for dynamic spin, held at 0 once the spin has stopped."""
    if law.spin != "dynamic":
        return np.zeros_like(F)
    acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
    return np.where((omega <= 0) & (acc < 0), 0.0, acc)


def burn_closed(law, P, omega, M_start, M_stop):
    """Matched burn at V_opt with fixed spin and alpha = 0, in closed form.

    (1) with dV = 0: (1 - k_rot) R = F* - M g s, and dM/dt = -R/I_sp, so
    dM/dx = -(F* - M g s)/C with C = (1 - k_rot) I_sp V_opt, whence
    L_ps = C M_ch/(F* - M_start g s) * ln(1 + z)/z, z = M_ch g s/(F* - M_start g s).

    Returns (L_ps [m], T_ps [s], ok); ok is False where R would be negative.
    """
    V = P.V_opt
    if law.spin == "none":
        F = model.poncelet_drag(V, P.F0, P.B)
    else:  # alpha = 0: the attenuation factor is exactly 1
        F = model.spin_drag(V, spin_of(law, P, V, M_start, omega), 0.0, P.F0, P.B, P.a,
                            P.b, P.Delta, 0.0, P.b1, P.omega1)
    net0 = F - M_start * P.gs
    ok = net0 > 0
    net0 = np.where(ok, net0, 1.0)
    M_ch = M_start - M_stop
    C = (1.0 - P.k_rot) * P.I_sp * V
    L = C * M_ch / net0 * log1p_ratio(M_ch * P.gs / net0)
    return L, L / V, ok


def burn_rk(law, P, st, M_start, M_stop):
    """Matched burn at V_opt by RK4 in the mass M (any spin rule, any alpha).

    dt/dM = -I_sp/R with R = (F - M g s)/(1 - k_rot) from (1); dx/dM = V dt/dM;
    d omega/dM from (2)-(4).  A row takes N_BURN steps, doubled (up to 32x)
    while alpha times the burn's length at the starting drag exceeds 1, 2, 4, ...:
    the attenuation factor (2 - exp(-alpha x)) then changes much within the
    burn (24 steps left 1.3e-6 on a 500 m burn at alpha = 0.007 /m).  The count
    is a function of the row.  Returns (state, ok).
    """
    V = P.V_opt
    F = drag(law, P, V, spin_of(law, P, V, M_start, np.maximum(st.omega, 0.0)), st.x)
    length = ((1.0 - P.k_rot) * P.I_sp * V * (M_start - M_stop)
              / np.maximum(F - M_start * P.gs, 1e-300))
    doublings = np.clip(np.ceil(np.log2(np.maximum(P.alpha * length, 1.0))), 0, 5)
    steps = N_BURN * 2 ** np.nan_to_num(doublings).astype(int)
    out, ok = st.copy(), np.ones(M_start.shape, bool)
    redo = np.zeros(M_start.shape, bool)
    for idx, n in step_groups(steps):
        s1, ok1, redo[idx] = _burn_rk(law, P.take(idx), st.take(idx), M_start[idx],
                                      M_stop[idx], n)
        out.put(idx, s1)
        ok[idx] = ok1
    # Dynamic spin that stops, or restarts (the motor's moment may come to
    # beat friction), inside the burn: a kink inside a step; those rows are
    # redone with both as end points (ok, the sign of the thrust, stays the
    # first pass's).
    if np.any(redo):
        idx = np.flatnonzero(redo)
        s1, done = _burn_switching(law, P.take(idx), st.take(idx), M_start[idx], M_stop[idx],
                                   steps[idx])
        out.put(idx[done], s1.take(done))
    return out, ok


def _burn_rk(law, P, st, M_start, M_stop, n):
    """RK4 in M over a matched burn: (state, ok, kinked), kinked where dynamic
    spin was held at 0 at some stage and not at another (a kink inside a step)."""
    V = P.V_opt
    worst = [np.full(M_start.shape, np.inf)]
    held, free = np.zeros(M_start.shape, bool), np.zeros(M_start.shape, bool)

    def rhs(M, y):
        t, x, w = y
        I = inertia(P, M)
        F = drag(law, P, V, spin_of(law, P, V, M, np.maximum(w, 0.0)), x)
        net = F - M * P.gs
        worst[0] = np.minimum(worst[0], net)
        R = net / (1.0 - P.k_rot)
        dt = -P.I_sp / R
        if law.spin == "dynamic":   # _spin_rate_rhs, with the hold recorded
            acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
            hold = (w <= 0) & (acc < 0)
            np.logical_or(held, hold, out=held)
            np.logical_or(free, ~hold, out=free)
            dw = np.where(hold, 0.0, acc)
        else:
            dw = _spin_rate_rhs(law, P, I, F, R, w)
        return dt, V * dt, dw * dt

    t, x, w = rk4(rhs, M_start, M_stop, (st.t, st.x, st.omega), n)
    return State(V * np.ones_like(t), t, x, np.maximum(w, 0.0)), worst[0] > 0, held & free


def _matched_rates(law, P, M, y, frozen):
    """((dt, dx, d omega)/dM, F) of a matched burn at V_opt, Eqs. (1)-(4), dynamic spin.

    y = (t, x, omega); ``frozen``: the spin held at 0, its rate too; else the
    spin rate is free (no hold at 0: the stop is an end point, :func:`rk4_until`).
    """
    t, x, w = y
    V = P.V_opt
    F = drag(law, P, V, 0.0 * w if frozen else np.maximum(w, 0.0), x)
    R = (F - M * P.gs) / (1.0 - P.k_rot)
    dt = -P.I_sp / R
    dw = (0.0 * dt if frozen
          else model.spin_acceleration(inertia(P, M), F, R, P.mu, P.k_rot, P.D) * dt)
    return (dt, V * dt, dw), F


def _motor_arm(P):
    """kappa = k_rot D / (2 (1 - k_rot)) [m]: the motor's moment is kappa (F - M g s) in a
    matched burn, Eqs. (1), (4)."""
    return P.k_rot * P.D / (2.0 * (1.0 - P.k_rot))


def _frozen_moment(law, P, M, x):
    """Net moment of (2)-(4) at omega = 0 in a matched burn [N m]:
    (kappa - mu) F - kappa M g s (:func:`_motor_arm`)."""
    kappa = _motor_arm(P)
    F = drag(law, P, P.V_opt, 0.0 * M, x)
    return (kappa - P.mu) * F - kappa * M * P.gs


class _MatchedSwitches:
    """Spec for :func:`switching` of a matched burn with dynamic spin: s = M, y = (t, x, omega).

    The spin stops (reaches 0) and is frozen while the net moment at omega = 0
    brakes it; it restarts the instant that moment turns positive (the mass
    falls, or the soil strengthens, with kappa > mu: :func:`_frozen_moment`).
    """

    vars = (2,)

    def __init__(self, law):
        self.law = law

    def still(self, held):   # the state moves with M in every regime
        return False

    def rates(self, P, M, y, held):
        return _matched_rates(self.law, P, M, y, held[0])[0]

    def release(self, P, M, y, j):
        return _frozen_moment(self.law, P, M, y[1])


def _burn_switching(law, P, st, M_start, M_stop, n):
    """Matched burn whose dynamic spin may stop and restart, each an end point: (state, done)."""
    _, (t, x, w), done = switching(P, M_start, (st.t, st.x, st.omega), M_stop, n,
                                   _MatchedSwitches(law))
    return State(P.V_opt * np.ones_like(t), t, x, np.maximum(w, 0.0)), done


def _burn_spin_down(law, P, st, M_start, M_stop):
    """Dynamic spin that falls monotonically during the burn: RK4 in omega to omega = 0.

    A row takes N_SPIN steps, doubled (up to 64x) while alpha times the depth
    covered per step exceeds BURN_SPIN_ALPHA_DX (:func:`_burn_spin_steps`):
    the attenuation factor then changes much within a step (12 steps left
    7e-6 where alpha x grew by 4.5 over the spin-down).  Returns (state, M)
    at the instant the spin stops (M may be past burn-out).
    """
    steps = _burn_spin_steps(law, P, st, M_start, M_stop)
    M, out = np.empty_like(M_start), st.copy()
    for idx, n in step_groups(steps):
        s1, M[idx] = _burn_spin_down_rk(law, P.take(idx), st.take(idx), M_start[idx], n)
        out.put(idx, s1)
    return out, M


def _burn_spin_steps(law, P, st, M_start, M_stop):
    """Steps of :func:`_burn_spin_down`, a function of the row alone.

    The depth of the spin-down is at most V_opt I omega / |moment| at the start
    (the braking moment only grows as the soil strengthens), and at most the
    burn's length at the starting drag (a spin outlasting the burn is not used).
    """
    V = P.V_opt
    F = drag(law, P, V, st.omega, st.x)
    net = F - M_start * P.gs
    moment = -model.spin_acceleration(1.0, F, net / (1.0 - P.k_rot), P.mu, P.k_rot, P.D)
    span = V * inertia(P, M_start) * st.omega / np.maximum(moment, 1e-300)
    length = (1.0 - P.k_rot) * P.I_sp * V * (M_start - M_stop) / np.maximum(net, 1e-300)
    per_step = P.alpha * np.minimum(span, length) / (N_SPIN * BURN_SPIN_ALPHA_DX)
    doublings = np.clip(np.ceil(np.log2(np.maximum(np.nan_to_num(per_step), 1.0))), 0, 6)
    return N_SPIN * 2 ** doublings.astype(int)


def _burn_spin_down_rk(law, P, st, M_start, n):
    V = P.V_opt

    def rhs(w, y):
        M, t, x = y
        I = inertia(P, M)
        F = drag(law, P, V, w, x)
        R = (F - M * P.gs) / (1.0 - P.k_rot)
        dt = 1.0 / model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
        return -R / P.I_sp * dt, dt, V * dt

    M, t, x = rk4(rhs, st.omega, np.zeros_like(st.omega), (M_start, st.t, st.x), n)
    return State(V * np.ones_like(t), t, x, np.zeros_like(t)), M


def burn_matched(law, P, st, M_start, M_stop):
    """The engine phase in optimal mode: speed held at V_opt until M reaches M_stop.

    Closed form where spin and drag are constant (alpha = 0 and the spin rule
    gives a fixed omega); for dynamic spin that stops during the burn, RK4 in
    omega up to the stop, then the rest; RK4 in M otherwise.  Returns (state, ok).
    """
    out = State(P.V_opt.copy(), st.t.copy(), st.x.copy(), st.omega.copy())
    ok = np.ones(M_start.shape, bool)
    fixed = _fixed_spin_in_burn(law, P, st)
    if law.spin == "dynamic":
        falling = (st.omega > 0) & _spin_cannot_rise_in_burn(P)
        if np.any(falling):
            idx = np.flatnonzero(falling)
            s1, M1 = _burn_spin_down(law, P.take(idx), st.take(idx), M_start[idx],
                                     M_stop[idx])
            stops = M1 > M_stop[idx]       # the spin stops before burn-out
            idx, s1, M1 = idx[stops], s1.take(stops), M1[stops]
            st, M_start = st.copy(), M_start.copy()
            st.put(idx, s1)
            M_start[idx] = M1
            fixed[idx] = True
    closed = fixed & (P.alpha == 0)
    if np.any(closed):
        idx = where_rows(closed)
        Pc = P.take(idx)
        L, T, ok1 = burn_closed(law, Pc, np.zeros_like(Pc.F0), M_start[idx], M_stop[idx])
        out.x[idx], out.t[idx], out.omega[idx] = st.x[idx] + L, st.t[idx] + T, st.omega[idx]
        ok[idx] = ok1
    if np.any(~closed):
        idx = where_rows(~closed)
        s1, ok1 = burn_rk(law, P.take(idx), st.take(idx), M_start[idx], M_stop[idx])
        out.put(idx, s1)
        ok[idx] = ok1
    return out, ok


def _fixed_spin_in_burn(law, P, st):
    """Rows whose drag is constant during a matched burn (if alpha = 0)."""
    if law.spin in ("none", "constant"):
        return np.ones(st.V.shape, bool)
    if law.spin == "routh":
        return np.isnan(P.I)  # default I = a mu M gives omega = V/a
    return (st.omega <= 0) & _spin_cannot_rise_in_burn(P)


def _spin_cannot_rise_in_burn(P):
    """Rows where the net moment of (2)-(4) is negative throughout a matched burn.

    With R = (F - M g s)/(1 - k_rot) the moment is F (kappa - mu) - kappa M g s,
    kappa = k_rot D / (2 (1 - k_rot)): negative whenever kappa <= mu and g s >= 0.
    """
    return (_motor_arm(P) <= P.mu) & (P.gs >= 0)


def burn_thrust(law, P, st, M_start, T_burn):
    """Constant-thrust engine: R fixed, speed free, for T_burn = M_ch I_sp/R, RK4 in t.

    M(t) = M_start - R t/I_sp; dV/dt from (1), held at 0 while the penetrator is
    at rest and the thrust cannot move it; d omega/dt from (2)-(4), held at 0
    while the spin has stopped and the net moment brakes it.  The speed
    relaxes towards its terminal value on the time scale tau = M/(2 B V), so a
    row takes N_THRUST steps per 4 tau of burn, more in strengthening soil and
    where it stalls (:func:`_thrust_steps`, a function of the row alone, so
    results do not depend on the chunking).  Dynamic spin that the motor cannot
    hold is first taken to its stop (:func:`_thrust_spin_down`); the stalls,
    restarts and spin stops and restarts are end points, not kinks inside a
    time step (:func:`_thrust_switching`).  Returns the state at burn-out.
    """
    if law.spin == "dynamic":
        st, M_start, T_burn, _ = _thrust_spin_down(law, P, st, M_start, T_burn)
    steps = _thrust_steps(law, P, st, M_start, T_burn)
    out, done = _thrust_switching(law, P, st, M_start, T_burn, steps)
    if not done.all():  # more switches than MAX_SWITCHES: the holds inside steps
        for idx, n in step_groups(np.where(done, 0, steps)):
            if n:
                out.put(idx, _burn_thrust_rk(law, P.take(idx), st.take(idx), M_start[idx],
                                             T_burn[idx], n))
    return out


class _ThrustSwitches:
    """Spec for :func:`switching` of a fixed-thrust burn: s = t, y = (V, x, omega).

    The speed reaching 0 is held there while the net force of (1) at V = 0,
    (1 - k_rot) R + M g s - F(0, omega, x), is <= 0, and released the instant
    it turns positive (spin-up lowering the drag at rest); dynamic spin
    likewise with the net moment of (2)-(4) at omega = 0.  P carries M_ref,
    the mass at time t_ref.
    """

    def __init__(self, law):
        self.law = law
        self.vars = (0, 2) if law.spin == "dynamic" else (0,)

    def _mass(self, P, t):
        return P.M_ref - P.R * (t - P.t_ref) / P.I_sp

    def still(self, held):
        """At rest with the spin held (or not dynamic): y is constant, and the
        release tests are linear in t (through M) or constant."""
        return held[0] and (len(held) == 1 or held[1])

    def rates(self, P, t, y, held):
        at_rest, spin_held = held[0], len(held) > 1 and held[1]
        V = 0.0 * y[0] if at_rest else y[0]
        w = 0.0 * y[2] if spin_held else y[2]
        acc, dw = _thrust_rates(self.law, P, P.M_ref, P.t_ref, t, V, y[1], w, hold=False)
        if at_rest:
            acc = 0.0 * acc
        if spin_held or self.law.spin != "dynamic":
            dw = 0.0 * dw
        return acc, V, dw

    def release(self, P, t, y, j):
        law, M = self.law, self._mass(P, t)
        if j == 0:   # the net force at rest
            return _rest_force(law, P, M, y[2], y[1])
        F = drag(law, P, np.maximum(y[0], 0.0), 0.0 * y[2], y[1])
        return model.spin_moment(P.R, P.k_rot, P.D) - P.mu * F


def _thrust_switching(law, P, st, M_start, T_burn, n):
    """Fixed-thrust burn with its stalls, restarts and spin stops and restarts as end
    points (:class:`_ThrustSwitches`): (state at burn-out, done)."""
    Pt = Rows(P, M_ref=M_start, t_ref=st.t)
    t_end = st.t + T_burn
    _, (V, x, w), done = switching(Pt, st.t, (st.V, st.x, st.omega), t_end, n,
                                   _ThrustSwitches(law))
    M_end = M_start - P.R * T_burn / P.I_sp
    return State(V, t_end, x, _spin_after(law, P, V, M_end, w)), done


def _thrust_until(law, P, st, M_start, T_burn, n, V_target, rising):
    """A fixed-thrust burn up to the instant the speed reaches V_target.

    RK4 in t (n steps over T_burn, the speed free of the hold at rest) up to
    the last step before the speed crosses V_target (upwards if ``rising``,
    else downwards), then RK4 in V
    from there to V_target (dt/dV = 1/V', dx/dV = V/V', d omega/dV =
    omega'/V'), where V' keeps its sign: the crossing is an end point, not a
    point inside a step.  Returns (state at V_target, mass there, ok); ok is
    False where the speed does not reach V_target before burn-out, or V'
    changed sign on the last stretch.
    """
    t0 = st.t
    h = T_burn / n

    def rhs_t(t, y):  # no hold at rest: a fall through 0 must show as a crossing
        V, x, w = y
        acc, dw = _thrust_rates(law, P, M_start, t0, t, V, x, w)
        return acc, V, dw

    y, t = (st.V, st.x, st.omega), t0
    last, t_last = y, t0
    crossed, stalled = np.zeros(t0.shape, bool), np.zeros(t0.shape, bool)
    for _ in range(n):
        y_new = rk4(rhs_t, t, t + h, y, 1)
        if rising:  # past a stall the free speed is meaningless: no crossing after one
            stalled |= ~crossed & (y_new[0] < 0)
            crossed |= ~stalled & (y_new[0] >= V_target)
        else:
            crossed |= y_new[0] <= V_target
        last = tuple(np.where(crossed, a, b) for a, b in zip(last, y_new))
        t_last = np.where(crossed, t_last, t + h)
        y, t = y_new, t + h
    sign = 1.0 if rising else -1.0
    worst = [np.full(t0.shape, np.inf)]

    def rhs_V(V, z):
        tq, xq, wq = z
        acc, dw = _thrust_rates(law, P, M_start, t0, tq, V, xq, wq)
        worst[0] = np.minimum(worst[0], sign * acc)
        dt = 1.0 / acc
        return dt, V * dt, dw * dt

    V_end = np.broadcast_to(np.asarray(V_target, dtype=float), t0.shape)
    t, x, w = rk4(rhs_V, last[0], V_end, (t_last, last[1], last[2]), 16)
    M = M_start - P.R * (t - t0) / P.I_sp
    ok = crossed & (worst[0] > 0) & ((last[0] < V_end) if rising else (last[0] > V_end))
    return State(V_end.copy(), t, x, w), M, ok


def _thrust_steps(law, P, st, M_start, T_burn):
    """RK4 steps of a fixed-thrust burn: N_THRUST per 4 relaxation times.

    tau = M/(2 B A V) at the faster of the start speed and V_opt, or at the
    Poncelet terminal speed under the thrust, sqrt(((1 - k_rot) R + M g s - F0)/B),
    where that is faster (up to twice); A = 2 - exp(-alpha x) is the attenuation
    factor at the deepest the burn can reach, x + V T_burn (a stall in
    strengthening soil is that much faster: 256 steps left 1e-6 on one at
    A = 1.5).  In strengthening soil also at least alpha V T_burn /
    THRUST_ALPHA_DX, so that alpha x grows by at most THRUST_ALPHA_DX a step
    (32 steps left 1.5e-6 on a burn that stalls at alpha = 0.028 /m).  Where
    the thrust cannot hold the penetrator at rest from the start (net force (1)
    at V = 0 negative) it stalls within about T_stop = M V / (F - (1 - k_rot) R
    - M g s): at least N_STALL steps per T_stop (the steps after the stall cost
    nothing, :func:`_still_pass`).  Rounded up to a power of two, at most
    MAX_THRUST_STEPS (a function of the row alone).
    """
    push = (1.0 - P.k_rot) * P.R + M_start * P.gs - P.F0
    V_term = np.sqrt(np.maximum(push, 0.0) / P.B)
    V = np.maximum(np.maximum(st.V, P.V_opt), 1.0)
    V = np.maximum(V, np.minimum(V_term, 2.0 * V))  # at most doubled (bounds the cost)
    A = model.attenuation(st.x + V * T_burn, P.alpha)
    tau = M_start / (2.0 * P.B * A * V)
    want = N_THRUST * np.maximum(T_burn / (4.0 * tau), 1.0)
    want = np.maximum(want, P.alpha * V * T_burn / THRUST_ALPHA_DX)
    want = np.maximum(want, N_STALL * T_burn / _stall_time(law, P, st, M_start))
    return np.minimum(2 ** np.clip(np.ceil(np.log2(want)), 0, 12).astype(int), MAX_THRUST_STEPS)


def _rest_force(law, P, M, omega, x):
    """Net force of (1) at V = 0 under the fixed thrust R [N]:
    (1 - k_rot) R + M g s - F(0, omega, x); the penetrator at rest moves where > 0."""
    zero = 0.0 * x
    F = drag(law, P, zero, spin_of(law, P, zero, M, np.maximum(omega, 0.0)), x)
    return (1.0 - P.k_rot) * P.R + M * P.gs - F


def _stall_time(law, P, st, M_start):
    """T_stop [s] of :func:`_thrust_steps`: M V / (F - push) where the net force at
    rest (:func:`_rest_force`) is negative (push = (1 - k_rot) R + M g s), else inf."""
    push = (1.0 - P.k_rot) * P.R + M_start * P.gs
    V = np.maximum(st.V, 0.0)
    w = np.maximum(st.omega, 0.0)
    brake = drag(law, P, V, spin_of(law, P, V, M_start, w), st.x) - push
    T = M_start * V / np.maximum(brake, 1e-300)
    return np.where((_rest_force(law, P, M_start, st.omega, st.x) < 0) & (brake > 0) & (V > 0),
                    T, np.inf)


def _thrust_spin_down(law, P, st, M_start, T_burn):
    """Dynamic spin under a fixed thrust R, taken to its stop where that comes first.

    Used for rows whose braking moment beats the motor's for any speed (mu F_min >
    k_rot R D/2 with F_min = F0 min(Delta/c, 1/p) <= F), omega' = (k_rot R D/2 -
    mu F)/I < 0 from (2)-(4): RK4 in t (:func:`_thrust_spin_steps`) up to the
    step in which omega reaches 0, that step cut where it does (:func:`rk4_until`),
    so the stop is an end point.  (RK4 in omega all the way took its longest
    steps in time where the speed changes fastest, at the start: 48 steps left
    2e-5 after a slow entry.)  For
    rows whose spin stops before burn-out with the speed positive, the returned
    state is the one where the spin stops (omega = 0), with the mass there and the
    burn time left; other rows are returned unchanged.  Also returned: the highest
    speed at a step end on the way (the start speed for unchanged rows).
    """
    brakes = _spin_brakes_under_thrust(law, P, M_start, st.omega) & (st.omega > 0) & (st.V > 0)
    peak = np.array(st.V, dtype=float)
    if not np.any(brakes):
        return st, M_start, T_burn, peak
    st, M_start, T_burn = st.copy(), M_start.copy(), T_burn.copy()
    idx = np.flatnonzero(brakes)
    steps = _thrust_spin_steps(law, P.take(idx), st.take(idx), M_start[idx], T_burn[idx])
    for k, n in step_groups(steps):
        sub = idx[k]
        s1, high, used = _thrust_spin_down_rk(law, P.take(sub), st.take(sub), M_start[sub],
                                              T_burn[sub], n)
        sub, s1 = sub[used], s1.take(used)
        peak[sub] = high[used]
        M_start[sub] = M_start[sub] - P.R[sub] * (s1.t - st.t[sub]) / P.I_sp[sub]
        T_burn[sub] = T_burn[sub] - (s1.t - st.t[sub])
        st.put(sub, s1)
    return st, M_start, T_burn, peak


def _spin_brakes_under_thrust(law, P, M, omega):
    """Rows where friction beats the motor's moment at every speed and depth, spin <= omega.

    mu F_min > k_rot R D/2 with F_min = F0 min(Delta/c, 1/p) <= F (Eq. (8)-(9),
    c at the spin omega): the spin can only fall under a fixed thrust R.
    """
    p, c = rational_coefficients(law, P, M, omega)
    F_min = P.F0 * np.minimum(P.Delta / c, 1.0 / p)
    return P.mu * F_min > model.spin_moment(P.R, P.k_rot, P.D)


def _thrust_spin_steps(law, P, st, M_start, T_burn):
    """Steps of :func:`_thrust_spin_down` over the whole burn (it ends at the stop).

    Those of the burn (:func:`_thrust_steps`), or N_SPIN_THRUST per the spin-down's
    length at the starting rate, T_s = I omega / (mu F - k_rot R D/2), if more:
    a short spin-down changes the drag much within a step of the burn (up to
    ~20 % through b a omega in Eq. (8)).  A power of two, at most MAX_SPIN_THRUST_STEPS.
    """
    F = drag(law, P, st.V, st.omega, st.x)
    brake = P.mu * F - model.spin_moment(P.R, P.k_rot, P.D)
    T_s = inertia(P, M_start) * st.omega / np.maximum(brake, 1e-300)
    want = np.maximum(N_SPIN_THRUST * T_burn / np.maximum(T_s, 1e-300), 1.0)
    n = 2 ** np.clip(np.ceil(np.log2(np.nan_to_num(want))), 0, 30).astype(np.int64)
    n = np.maximum(n, _thrust_steps(law, P, st, M_start, T_burn))
    return np.minimum(n, MAX_SPIN_THRUST_STEPS)


def _thrust_spin_down_rk(law, P, st, M_start, T_burn, n):
    """:func:`_thrust_spin_down` on rows of one step count n: (state, peak, used)."""
    t0 = st.t

    def rhs(t, y):
        acc, dw = _thrust_rates(law, P, M_start, t0, t, y[0], y[1], y[2], hold=False)
        return acc, y[0], dw

    high, low = [st.V.copy()], [st.V.copy()]

    def observe(y, fired):  # the speeds on the way, up to the stop
        V = np.where(fired, st.V, y[0])
        high[0], low[0] = np.maximum(high[0], V), np.minimum(low[0], V)

    t, (V, x, w), which = rk4_until(rhs, t0, t0 + T_burn, (st.V, st.x, st.omega), n,
                                    [lambda t, y: -y[2]], observe)
    used = (which == 0) & (low[0] > 0) & (V > 0)
    return State(V, t, x, np.zeros_like(V)), np.maximum(high[0], V), used


def _thrust_rates(law, P, M_start, t0, t, V, x, w, hold=True):
    """(dV/dt, d omega/dt) under the fixed thrust R at time t, Eqs. (1)-(4).

    M = M_start - R (t - t0)/I_sp; with ``hold`` the spin rate is held at 0
    once the spin has stopped and the net moment would brake it further
    (without, the spin's stop must be an end point: :func:`rk4_until`).
    """
    M = M_start - P.R * (t - t0) / P.I_sp
    F = drag(law, P, V, spin_of(law, P, V, M, np.maximum(w, 0.0)), x)
    acc = model.translational_acceleration(M, P.R, F, P.k_rot, P.gs)
    if hold:
        return acc, _spin_rate_rhs(law, P, inertia(P, M), F, P.R, w)
    return acc, model.spin_acceleration(inertia(P, M), F, P.R, P.mu, P.k_rot, P.D)


def _burn_thrust_rk(law, P, st, M_start, T_burn, n):
    """RK4 in t over a fixed-thrust burn, held at rest where the thrust cannot move
    it and the spin at 0 where it brakes (the holds as kinks inside steps: the
    fallback of :func:`burn_thrust`).  Returns the state at burn-out."""
    R = P.R
    t0 = st.t

    def rhs(t, y):
        V, x, w = y
        Vp = np.maximum(V, 0.0)
        acc, dw = _thrust_rates(law, P, M_start, t0, t, Vp, x, w)
        acc = np.where((V <= 0) & (acc < 0), 0.0, acc)  # at rest: held there
        return acc, Vp, dw

    V, x, w = rk4(rhs, t0, t0 + T_burn, (st.V, st.x, st.omega), n)
    M_end = M_start - R * T_burn / P.I_sp
    return State(np.maximum(V, 0.0), t0 + T_burn, x,
                 _spin_after(law, P, np.maximum(V, 0.0), M_end, w))


def _spin_after(law, P, V, M, w):
    """Spin at the end of a segment for the law's rule [rad/s]."""
    if law.spin == "dynamic":
        return np.maximum(w, 0.0)
    if law.spin == "none":
        return np.zeros_like(V)
    return spin_of(law, P, V, M, w) * np.ones_like(V)


def climb(law, P, st, M_start):
    """Entry below V_opt: fixed thrust R raises the speed to V_opt.

    In t over the whole burn M_ch I_sp / R, with the last stretch to V_opt in
    V (:func:`_thrust_until`; RK4 in V all the way is singular where the net
    force nearly vanishes on the way, and once saw V_opt reached when it is
    not).  Returns (state at V_opt, mass there, ok); ok is False where the
    speed does not reach V_opt before burn-out.
    """
    T_burn = P.M_ch * P.I_sp / P.R
    if law.spin == "dynamic":  # the spin's stop as an end point too, where it comes first
        s1, M1, T1, peak = _thrust_spin_down(law, P, st, M_start, T_burn)
        first = peak < P.V_opt   # V_opt not reached while the spin falls
        st, M_start, T_burn = st.copy(), M_start.copy(), T_burn.copy()
        st.put(first, s1.take(first))
        M_start[first], T_burn[first] = M1[first], T1[first]
    steps = np.minimum(2 * _thrust_steps(law, P, st, M_start, T_burn), MAX_THRUST_STEPS)
    out, M, ok = st.copy(), M_start.copy(), np.zeros(M_start.shape, bool)
    for idx, n in step_groups(steps):
        s1, M1, ok1 = _thrust_until(law, P.take(idx), st.take(idx), M_start[idx],
                                    T_burn[idx], n, P.V_opt[idx], rising=True)
        out.put(idx, s1)
        M[idx], ok[idx] = M1, ok1
    out.omega = _spin_after(law, P, out.V, M, out.omega)
    return out, M, ok
