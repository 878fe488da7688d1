"""The matched burn: the motor throttled to hold V_opt, with the mass M as variable.

M runs over the known interval M0 -> M0 - M_ch.  With a fixed spin rule the
burn is a linear ODE in M, solved in closed form (:func:`burn_closed`);
otherwise fixed-step RK4 in M, with the spin's stop and restart as end points
(:mod:`.switching`).
"""
from __future__ import annotations

import numpy as np

from .. import model
from .integrate import log1p_ratio, rk4
from .rows import (State, drag, inertia, motor_arm, spin_of, spin_rate, step_groups,
                   where_rows)
from .switching import switching

# Step counts, chosen so that every depth and time is within 1e-6 (relative) of
# solve_ivp at rtol 1e-11 (tests/test_accuracy.py).
N_SPIN = 12        # the spin falling during a matched burn, more where alpha > 0 (see
BURN_SPIN_ALPHA_DX = 0.025  # _burn_spin_down): the drag grows with the depth x there
N_BURN = 24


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
        if law.spin == "dynamic":   # spin_rate, with the hold recorded
            acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
            hold = (w <= 0) & (acc < 0)
            np.logical_or(held, hold, out=held)
            np.logical_or(free, ~hold, out=free)
            dw = np.where(hold, 0.0, acc)
        else:
            dw = spin_rate(law, P, I, F, R, w)
        return dt, V * dt, dw * dt

    t, x, w = rk4(rhs, M_start, M_stop, (st.t, st.x, st.omega), n)
    return State(V * np.ones_like(t), t, x, np.maximum(w, 0.0)), worst[0] > 0, held & free


def _matched_rates(law, P, M, y, frozen):
    """((dt, dx, d omega)/dM, F) of a matched burn at V_opt, Eqs. (1)-(4), dynamic spin.

    y = (t, x, omega); ``frozen``: the spin held at 0, its rate too; else the
    spin rate is free (no hold at 0: the stop is an end point, :func:`~.switching.rk4_until`).
    """
    t, x, w = y
    V = P.V_opt
    F = drag(law, P, V, 0.0 * w if frozen else np.maximum(w, 0.0), x)
    R = (F - M * P.gs) / (1.0 - P.k_rot)
    dt = -P.I_sp / R
    dw = (0.0 * dt if frozen
          else model.spin_acceleration(inertia(P, M), F, R, P.mu, P.k_rot, P.D) * dt)
    return (dt, V * dt, dw), F


def _frozen_moment(law, P, M, x):
    """Net moment of (2)-(4) at omega = 0 in a matched burn [N m]:
    (kappa - mu) F - kappa M g s (:func:`~.rows.motor_arm`)."""
    kappa = motor_arm(P)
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
        falling = (st.omega > 0) & spin_cannot_rise_in_burn(P)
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
    return (st.omega <= 0) & spin_cannot_rise_in_burn(P)


def spin_cannot_rise_in_burn(P):
    """Rows where the net moment of (2)-(4) is negative throughout a matched burn.

    With R = (F - M g s)/(1 - k_rot) the moment is F (kappa - mu) - kappa M g s,
    kappa = k_rot D / (2 (1 - k_rot)): negative whenever kappa <= mu and g s >= 0.
    """
    return (motor_arm(P) <= P.mu) & (P.gs >= 0)
