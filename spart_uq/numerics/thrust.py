"""Fixed thrust R: the constant_thrust engine, and the climb to V_opt after a slow entry.

Time t is the variable, over the known burn time M_ch I_sp / R.  Where the
drag law is fixed for the whole burn and the penetrator cannot stall
(:func:`collocation_rows`), Radau IIA collocation (:mod:`.thrust_collocation`);
elsewhere fixed-step RK4, with stalls, restarts and the spin's stops and
restarts as end points (:mod:`.switching`), and a crossing of a target speed
as an end point too (:func:`_thrust_until`).
"""
from __future__ import annotations

import numpy as np

from .. import model
from .integrate import rk4
from .rows import (Rows, State, drag, inertia, rational_coefficients, spin_after, spin_of,
                   spin_rate, step_groups, where_rows)
from .switching import rk4_until, switching
from .thrust_collocation import fixed_thrust_burn

#: Burns that suit it by Radau IIA collocation (:func:`collocation_rows`); False
#: takes RK4 in time on every row, as before (benchmarks/bench_simulate.py times both).
USE_COLLOCATION = True

# Step counts, chosen so that every depth and time is within 1e-6 (relative) of
# solve_ivp at rtol 1e-11 (tests/test_accuracy.py).
N_THRUST = 32  # steps per 4 relaxation times of the speed, see burn_thrust
MAX_THRUST_STEPS = 4096
THRUST_ALPHA_DX = 0.04  # the most alpha x may grow in a step of a fixed-thrust burn
N_STALL = 64            # steps per the time a fixed thrust takes to stall, see _thrust_steps
N_SPIN_THRUST = 16     # steps per the spin-down's length under a fixed thrust, see
MAX_SPIN_THRUST_STEPS = 2 ** 15  # _thrust_spin_steps (the pass ends where the spin stops)


def burn_thrust(law, P, st, M_start, T_burn, *, smooth=None):
    """Constant-thrust engine: R fixed, speed free, for T_burn = M_ch I_sp/R.

    M(t) = M_start - R t/I_sp; dV/dt from (1); d omega/dt from (2)-(4).  Rows
    of :func:`collocation_rows` (fixed drag law, no stall) by Radau IIA
    collocation (:func:`_burn_collocation`), the others, and any row whose
    Newton iteration did not converge, by RK4 in t (:func:`_burn_thrust_rk4`).
    Each row's result depends on that row alone.  ``smooth``: the rows'
    :func:`collocation_rows` where the caller has it.  Returns the state at burn-out.
    """
    if smooth is None:
        smooth = collocation_rows(law, P, M_start, T_burn, st.V, st.omega)
    if not smooth.any():
        return _burn_thrust_rk4(law, P, st, M_start, T_burn)
    idx = where_rows(smooth)
    out, fine = _burn_collocation(law, P.take(idx), st.take(idx), M_start[idx], T_burn[idx])
    if isinstance(idx, slice) and fine.all():
        return out
    full = st.copy()
    full.put(idx, out)
    rest = ~smooth
    rest[idx] |= ~fine
    if rest.any():
        full.put(rest, _burn_thrust_rk4(law, P.take(rest), st.take(rest), M_start[rest],
                                        T_burn[rest]))
    return full


def collocation_rows(law, P, M_start, T_burn, V, omega):
    """Rows whose fixed-thrust burn :func:`_burn_collocation` solves (a function of each row).

    The drag law must be fixed for the whole burn: alpha = 0; spin 'none',
    'constant', Routh's with the default I (omega = V/a), or dynamic spin at 0
    that friction holds there at every speed (:func:`_spin_brakes_under_thrust`);
    the thrust must move the penetrator from rest at both ends of the burn (the
    net force at V = 0 is linear in the mass), so that it never stalls; V >= 0
    and T_burn > 0.  All False where USE_COLLOCATION is off.
    """
    if not USE_COLLOCATION:
        return np.zeros(np.shape(M_start), bool)
    ok = (P.alpha == 0) & (T_burn > 0) & (V >= 0) & np.isfinite(V)
    if law.spin == "routh":
        ok &= np.isnan(P.I)
    w = np.zeros_like(M_start) if law.spin != "constant" else P.omega0 * np.ones_like(M_start)
    if law.spin == "dynamic":
        ok &= (omega <= 0) & _spin_brakes_under_thrust(law, P, M_start, w)
    if law.spin == "none":
        F_rest = P.F0
    else:   # F_V (V + Delta)/(p V + c) at V = 0; its limit F0/p where c = Delta = 0
        p, c = rational_coefficients(law, P, M_start, w)
        F_rest = np.where(c > 0, P.F0 * P.Delta / np.where(c > 0, c, 1.0), P.F0 / p)
    push = (1.0 - P.k_rot) * P.R - F_rest   # the net force at rest less M g s
    M_end = M_start - P.R * T_burn / P.I_sp
    return ok & (push + M_start * P.gs > 0) & (push + M_end * P.gs > 0)


def _burn_collocation(law, P, st, M_start, T_burn):
    """The burn of :func:`burn_thrust` by :func:`~.thrust_collocation.fixed_thrust_burn`, on
    rows of :func:`collocation_rows`: (state at burn-out, fine); rows not fine (Newton
    not converged) need the RK4 burn."""
    w = P.omega0 if law.spin == "constant" else np.zeros_like(M_start)
    p, c = rational_coefficients(law, P, M_start, w)
    V, L, fine = fixed_thrust_burn(st.V, M_start, T_burn, P.R / P.I_sp, (1.0 - P.k_rot) * P.R,
                                   P.gs, P.F0, P.B, p, c, P.Delta, law.spin != "none")
    M_end = M_start - P.R * T_burn / P.I_sp
    omega = spin_after(law, P, V, M_end, np.zeros_like(V) if law.spin == "dynamic" else w)
    return State(V, st.t + T_burn, st.x + L, omega), fine


def _burn_thrust_rk4(law, P, st, M_start, T_burn):
    """:func:`burn_thrust` by RK4 in t, any row.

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
    return State(V, t_end, x, spin_after(law, P, V, M_end, w)), done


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
    nothing, :func:`~.switching._still_pass`).  Rounded up to a power of two, at most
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
    # NaN where the coast before the burn already failed (a row the soil cannot stop
    # reaches ignition at x = -inf): one step, the row is flagged anyway
    want = np.nan_to_num(want, nan=1.0)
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
    step in which omega reaches 0, that step cut where it does (:func:`~.switching.rk4_until`),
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
    (without, the spin's stop must be an end point: :func:`~.switching.rk4_until`).
    """
    M = M_start - P.R * (t - t0) / P.I_sp
    F = drag(law, P, V, spin_of(law, P, V, M, np.maximum(w, 0.0)), x)
    acc = model.translational_acceleration(M, P.R, F, P.k_rot, P.gs)
    if hold:
        return acc, spin_rate(law, P, inertia(P, M), F, P.R, w)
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
                 spin_after(law, P, np.maximum(V, 0.0), M_end, w))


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
    out.omega = spin_after(law, P, out.V, M, out.omega)
    return out, M, ok
