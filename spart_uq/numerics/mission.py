"""The mission of MODEL.md: coast to V_opt, burn, coast to rest -- for many rows at once."""
from __future__ import annotations

import numpy as np

from .. import model
from .burn import burn_closed, burn_matched, spin_cannot_rise_in_burn
from .coast import closed_antiderivative, coast
from .rows import NEG_THRUST, NO_STOP, NON_FINITE, Law, Rows, State, rational_coefficients, where_rows
from .kernels import spin_down_at_entry
from .thrust import burn_thrust, climb, collocation_rows

#: Codes of the ``status`` column.
STATUS = ("ok", NO_STOP, NEG_THRUST, NON_FINITE)

#: Output columns of :func:`spart_uq.simulate`, with units.
OUTPUTS = {
    "L_in": "depth with the engine never fired [m]",
    "L_vopt": "depth of the inertia phase down to V_opt [m]",
    "L_ps": "depth while the engine burns [m]",
    "L_v0": "depth of the inertia phase after burn-out [m]",
    "L_tot": "total depth L_vopt + L_ps + L_v0 [m]",
    "T_ps": "engine burn time [s]",
    "V_opt": "optimal (engine) speed [m/s]",
    "omega_end": "spin rate when the penetrator comes to rest [rad/s]",
}


def v_opt_numeric(law, P):
    """argmax over V of V / F(V) with the full drag law (8)-(9) [m/s].

    The spin used: omega0 for 'constant'; Routh's law (5) at the entry mass for
    'routh'; 0 for 'dynamic' (its spin stops long before the burn, MODEL.md);
    'none' gives sqrt(F0/B).  With F = F_V (V + Delta)/(pV + c), d(V/F)/dV = 0
    is the quartic -pB V^4 - 2cB V^3 + (p F0 - c B Delta) V^2 + 2p F0 Delta V
    + c F0 Delta = 0, solved by Newton's method from sqrt(F0/B).
    """
    if law.spin == "none":
        return model.v_opt_poncelet(P.F0, P.B)
    omega = P.omega0 if law.spin == "constant" else np.zeros_like(P.F0)
    p, c = rational_coefficients(law, P, P.M0, omega)
    B, F0, D = P.B, P.F0, P.Delta
    co = (-p * B, -2 * c * B, p * F0 - c * B * D, 2 * p * F0 * D, c * F0 * D)
    V = model.v_opt_poncelet(F0, B)
    for _ in range(12):  # a fixed count: each row's result must not depend on the others
        h = (((co[0] * V + co[1]) * V + co[2]) * V + co[3]) * V + co[4]
        dh = ((4 * co[0] * V + 3 * co[1]) * V + 2 * co[2]) * V + co[3]
        V = V - h / dh
    return V


def solve(law, engine, P):
    """Advance every row of ``P`` (a :class:`~.rows.Rows`) through its mission.

    Returns a dict of the :data:`OUTPUTS` arrays and ``status``, an int8 code
    into :data:`STATUS`.  Rows whose whole mission has closed forms take
    :func:`_solve_closed`; the others :func:`_solve_general`.
    """
    fast = (P.alpha == 0) & (P.V_ent >= P.V_opt)
    closed = _solve_closed
    if engine != "matched":  # the burn by collocation, from V_opt with the spin stopped
        fast &= (P.M_ch == 0) | _thrust_burn_smooth(law, P)
    if law.spin == "routh":
        fast &= np.isnan(P.I)
    elif law.spin == "dynamic":
        if engine == "matched":
            fast &= spin_cannot_rise_in_burn(P)
        closed = _solve_spin_down_closed
    out = (closed(law, engine, P) if fast.all()
           else _split(law, engine, P, fast, closed, _solve_general))
    _flag_non_finite(out)
    bad = out["status"] != 0
    if bad.any():
        for k in OUTPUTS:
            if k != "V_opt":
                out[k][bad] = np.nan
    return out


def _flag_non_finite(out):
    """Status NON_FINITE for 'ok' rows with an output that is not finite (an
    overflow, e.g. B = 1e304 or V_ent = 1e155 gave L_tot = inf as 'ok'; GH issue 20)."""
    ok = out["status"] == 0
    finite = np.logical_and.reduce([np.isfinite(out[k]) for k in OUTPUTS])
    out["status"][ok & ~finite] = STATUS.index(NON_FINITE)


def _solve_closed(law, engine, P):
    """Closed-form missions: fixed spin rule, alpha = 0, entry >= V_opt.

    The two coasting masses (entry M0 and burnt-out M0 - M_ch) share one
    antiderivative over a stacked (2, m) axis.  The matched burn is closed
    too; the fixed-thrust burn is collocation (:func:`~.thrust.burn_thrust`).
    """
    engine_on = P.M_ch > 0
    every = bool(engine_on.all())           # the usual case: skip the selections
    on = (lambda a, b: a) if every else (lambda a, b: np.where(engine_on, a, b))  # noqa: E731
    omega = P.omega0 if law.spin == "constant" else np.zeros_like(P.F0)
    M = np.stack((P.M0, P.M0 - P.M_ch))
    if engine == "matched":
        L_ps, T_ps, ok_b = burn_closed(law, P, omega, M[0], M[1])
        V_burnt = P.V_opt
    else:
        V_burnt, L_ps, T_ps = _thrust_burn(law, P, omega, engine_on)
        ok_b = np.ones(P.F0.shape, bool)
    top = np.stack((P.V_ent, V_burnt))      # where the coast at each mass starts
    G, ok = closed_antiderivative(law, P, M, omega, top)
    to_rest = G.between(top, 0.0)           # L_in at M0; L_v0 at M0 - M_ch
    L_in = to_rest[0]
    L_vopt = on(G.part(0).between(P.V_ent, P.V_opt), L_in)
    L_ps, T_ps = on(L_ps, 0.0), on(T_ps, 0.0)
    L_v0 = on(to_rest[1], 0.0)
    status = np.zeros(P.F0.shape, np.int8)
    if not (ok.all() and ok_b.all()):
        status[engine_on & ~ok_b] = STATUS.index(NEG_THRUST)
        status[~ok[0] | (engine_on & ~ok[1])] = STATUS.index(NO_STOP)
    omega_end = omega if law.spin == "constant" else np.zeros_like(P.F0)
    return {"L_in": L_in, "L_vopt": L_vopt, "L_ps": L_ps, "L_v0": L_v0,
            "L_tot": L_vopt + L_ps + L_v0, "T_ps": T_ps, "V_opt": P.V_opt,
            "omega_end": omega_end.copy(), "status": status}


def _thrust_burn_smooth(law, P):
    """Rows whose fixed-thrust burn from V_opt, the spin stopped if dynamic, is
    collocation's (:func:`~.thrust.collocation_rows`)."""
    w = P.omega0 if law.spin == "constant" else np.zeros_like(P.F0)
    return collocation_rows(law, P, P.M0, P.M_ch * P.I_sp / np.where(P.R > 0, P.R, 1.0),
                            P.V_opt, w)


def _thrust_burn(law, P, omega, engine_on):
    """(burn-out speed, L_ps, T_ps) of the fixed-thrust burn from V_opt at spin omega;
    V_opt, 0 and 0 on rows without propellant.  Every row with propellant is
    collocation's (:func:`_thrust_burn_smooth`, tested by :func:`solve`)."""
    V, L, T = P.V_opt.copy(), np.zeros_like(P.F0), np.zeros_like(P.F0)
    idx = where_rows(engine_on)
    Pe = P.take(idx)
    T_b = Pe.M_ch * Pe.I_sp / Pe.R
    zero = np.zeros_like(T_b)
    start = State(Pe.V_opt.copy(), zero, zero.copy(), omega[idx] * np.ones_like(T_b))
    sb = burn_thrust(law, Pe, start, Pe.M0, T_b, smooth=np.ones(T_b.shape, bool))
    V[idx], L[idx], T[idx] = sb.V, sb.x, sb.t
    return V, L, T


def _split(law, engine, P, mask, fn_true, fn_false):
    """The outputs of fn_true on the rows of ``mask`` and of fn_false on the others."""
    out = {k: np.empty(P.F0.shape) for k in OUTPUTS}
    out["status"] = np.empty(P.F0.shape, np.int8)
    for rows, fn in ((mask, fn_true), (~mask, fn_false)):
        if rows.any():
            idx = np.flatnonzero(rows)
            for k, v in fn(law, engine, P.take(idx)).items():
                out[k][idx] = v
    return out


def _solve_spin_down_closed(law, engine, P):
    """Dynamic spin whose spin stops before V_opt and cannot restart in the burn, alpha = 0.

    The spin-down at M0 by collocation (:func:`~.kernels.spin_down_at_entry`:
    :func:`~.spin_down.spin_down`, compiled where numba is installed); from there
    on omega = 0, and the rest of the mission is :func:`_solve_closed` with a
    fixed spin of 0 from the speed where the spin stopped.  Rows whose
    spin-down does not suit the collocation (:func:`~.spin_down.spin_down_tier`:
    it may outlast the coast to V_opt, or its drag varies too fast) go to
    :func:`_solve_general`.
    """
    tier, V_s, x_s = spin_down_at_entry(P)
    smooth = (P.omega0 <= 0) | (tier >= 0)
    if not smooth.all():
        keep = np.flatnonzero(smooth)
        return _split(law, engine, P, smooth,
                      lambda law, engine, Q: _closed_from_rest_of_spin(
                          law, engine, Q, V_s[keep], x_s[keep]),
                      _solve_general)
    return _closed_from_rest_of_spin(law, engine, P, V_s, x_s)


def _closed_from_rest_of_spin(law, engine, P, V_s, x_s):
    """:func:`_solve_closed` with spin 0 from speed V_s at depth x_s (the spin has stopped)."""
    Pc = Rows(P, V_ent=V_s, omega0=np.zeros_like(P.F0))
    out = _solve_closed(Law("constant", law.gravity), engine, Pc)
    out["L_in"] = out["L_in"] + x_s
    out["L_vopt"] = out["L_vopt"] + x_s
    out["L_tot"] = out["L_vopt"] + out["L_ps"] + out["L_v0"]
    return out


def _solve_general(law, engine, P):
    """Missions that need the general phase integrators (any option, any row)."""
    m = P.F0.shape[0]
    M0, M_end = P.M0, P.M0 - P.M_ch
    engine_on = P.M_ch > 0
    st0 = State(P.V_ent.copy(), np.zeros(m), np.zeros(m),
                P.omega0.copy() if law.spin in ("constant", "dynamic") else np.zeros(m))
    v1 = np.where(engine_on, np.minimum(P.V_opt, P.V_ent), 0.0)
    st1, ok_stop = coast(law, P, M0, st0, v1)
    s_in, ok_in = coast(law, P, M0, st1, 0.0)
    out = {k: np.zeros(m) for k in OUTPUTS}
    out["L_in"] = s_in.x
    out["V_opt"] = P.V_opt.copy()
    out["L_vopt"] = np.where(engine_on, st1.x, s_in.x)
    out["L_tot"] = out["L_vopt"].copy()
    out["omega_end"] = s_in.omega.copy()
    ok_stop &= ok_in
    ok_burn = np.ones(m, bool)
    if np.any(engine_on):
        idx = where_rows(engine_on)
        r = _engine(law, engine, P.take(idx), st1.take(idx), M0[idx], M_end[idx])
        for k in ("L_ps", "L_v0", "T_ps", "omega_end"):
            out[k][idx] = r[k]
        out["L_tot"][idx] = out["L_vopt"][idx] + r["L_ps"] + r["L_v0"]
        ok_stop[idx] &= r["ok_stop"]
        ok_burn[idx] = r["ok_burn"]
    status = np.zeros(m, np.int8)
    status[~ok_burn] = STATUS.index(NEG_THRUST)
    status[~ok_stop] = STATUS.index(NO_STOP)
    out["status"] = status
    return out


def _engine(law, engine, P, st, M0, M_end):
    """Engine and post-burn coast for rows that carry propellant."""
    if engine == "constant_thrust":
        T_b = P.M_ch * P.I_sp / P.R
        sb = burn_thrust(law, P, st, M0, T_b)  # ignition at V_opt, or at entry if slower
        ok_burn = np.ones(M0.shape, bool)
    else:
        slow = st.V < P.V_opt
        sb, ok_burn = _matched_with_climb(law, P, st, M0, M_end, slow)
    s3, ok_stop = coast(law, P, M_end, sb, 0.0)
    return {"L_ps": sb.x - st.x, "L_v0": s3.x - sb.x, "T_ps": sb.t - st.t,
            "omega_end": s3.omega, "ok_stop": ok_stop, "ok_burn": ok_burn}


def _matched_with_climb(law, P, st, M0, M_end, slow):
    """Matched burn; rows entering below V_opt first climb to it at full thrust R.

    The rule for an entry below V_opt (MODEL.md, row 6): the motor fires at
    entry at its full thrust R until the speed reaches V_opt, then throttles
    to hold it.  Where V_opt is never reached -- R cannot overcome the drag
    below V_opt, or the propellant is spent first -- the whole burn is at
    full thrust R (M_ch I_sp / R seconds) with the speed free.  ok is False
    where holding V_opt would need negative thrust.
    """
    M_start, st = M0.copy(), st.copy()
    ok, ok_climb = np.ones(M0.shape, bool), np.ones(M0.shape, bool)
    if np.any(slow):
        idx = where_rows(slow)
        sc, Mc, okc = climb(law, P.take(idx), st.take(idx), M0[idx])
        st.put(idx, sc)
        M_start[idx] = Mc
        ok_climb[idx] = okc
    short = slow & ~(ok_climb & (M_start > M_end))  # V_opt never reached
    run = ~short
    out = st.copy()
    if np.any(run):
        idx = where_rows(run)
        sb, okb = burn_matched(law, P.take(idx), st.take(idx), M_start[idx], M_end[idx])
        out.put(idx, sb)
        ok[idx] &= okb
    if np.any(short):
        idx = where_rows(short)
        Ps = P.take(idx)
        zero = np.zeros_like(Ps.F0)
        s0 = State(Ps.V_ent.copy(), zero, zero.copy(),
                   Ps.omega0.copy() if law.spin in ("constant", "dynamic") else zero.copy())
        out.put(idx, burn_thrust(law, Ps, s0, M0[idx], Ps.M_ch * Ps.I_sp / Ps.R))
    return out, ok
