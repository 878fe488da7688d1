"""A scalar reference solver: one trajectory at a time, in time, with scipy's solve_ivp.

It integrates Eqs. (1)-(5) of MODEL.md directly, state (V, x, omega, M) against
time, with event location for every phase end.  It shares no numerics with
the vectorised solver and is used to check it (tests) and as the baseline of
the speed benchmark -- it is far too slow for studies.
"""
from __future__ import annotations

import math

from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .. import model


class _Traj:
    """Scalar parameters and the drag/spin laws of one trajectory."""

    def __init__(self, p, spin, gravity):
        self.p, self.spin = p, spin
        self.mu = model.friction_arm(p["mu0"], p["D"], math.radians(p["beta_deg"]))
        self.gs = model.G_EARTH * math.sin(math.radians(p["theta_deg"])) if gravity else 0.0
        self.I_given = p.get("I", float("nan"))

    def inertia(self, M):
        I = self.I_given
        return I if I == I else self.p["a"] * self.mu * M

    def omega(self, V, M, w):
        if self.spin == "constant":
            return self.p["omega0"]
        if self.spin == "routh":
            return self.mu * M * V / self.inertia(M)
        return max(w, 0.0)

    def drag(self, V, M, w, x):
        p = self.p
        FV = (p["F0"] + p["B"] * V * V) * (2.0 - math.exp(-p["alpha"] * x))
        if self.spin == "none":
            return FV
        om = self.omega(V, M, w)
        return FV * (V + p["Delta"]) / (V + p["b1"] * p["omega1"] + p["b"] * (V + p["a"] * om)
                                        + p["Delta"])

    def domega(self, V, M, w, x, R, frozen):
        if self.spin != "dynamic" or frozen:
            return 0.0
        F = self.drag(V, M, w, x)
        return (self.p["k_rot"] * R * self.p["D"] / 2.0 - self.mu * F) / self.inertia(M)


def _run(fun, y0, t_span, events, rtol, method, dense=False):
    sol = solve_ivp(fun, t_span, y0, method=method, rtol=rtol, atol=1e-12 * rtol / 1e-11,
                    events=events, dense_output=dense)
    return sol


def _segment(tr, y0, t0, thrust, M_stop, V_stop, t_max, rtol, method="DOP853"):
    """Integrate y = (V, x, omega, M, t) until V = V_stop, M = M_stop or t = t_max.

    thrust: None (coast), 'matched' (dV = 0, R from (1)) or a fixed R [N].
    Two switches, each with an event for both ways (MODEL.md: omega never
    goes below 0; a fixed thrust that cannot move the penetrator from rest
    leaves it there):

    - dynamic spin reaching 0 restarts with the spin frozen at 0 while the net
      moment of (2)-(4) at omega = 0 brakes it, and is released the instant
      that moment turns positive (a matched burn whose mass falls, k_rot large);
    - under a fixed thrust, a speed falling to 0 restarts with the penetrator
      held at rest while the net force of (1) at V = 0 holds it, and is
      released the instant that force turns positive (spin-up lowering the
      drag at rest, or the weight growing relative to it).

    Under a fixed thrust the speed's extrema are events too (a peak while it
    rises, a trough while it falls): solve_ivp sees an event only as a sign
    change between step ends, and a step over a peak just above V_stop (or a
    trough just below 0) would miss the crossing; stopped at the extremum, the
    crossing is found inside the last step (:func:`_missed_crossing`).
    """
    y, t = list(y0), t0
    fixed = thrust is not None and thrust != "matched"
    dynamic = tr.spin == "dynamic"
    release_spin = release_motion = False
    rising = None   # the speed's trend while it moves under a fixed thrust
    for _ in range(200):
        frozen = (dynamic and not release_spin and y[2] <= 0.0
                  and _net_moment(tr, y, thrust) <= 0)
        resting = (fixed and not release_motion and y[0] <= 0.0
                   and _net_force_at_rest(tr, y, thrust) <= 0)
        if frozen:
            y[2] = 0.0
        if resting:
            y[0] = 0.0
        fun = _rhs(tr, thrust, frozen, resting)
        if rising is None:
            rising = fun(t, y)[0] >= 0
        events, tags = _events(tr, thrust, V_stop, M_stop, dynamic, frozen, fixed, resting)
        if fixed and not resting:   # the next extremum of the speed
            if rising:
                # a rising speed falls through 0 only after its peak, whose event ends
                # the stretch first; armed from rest, the stall event would find its
                # root at the stretch's own start whenever the first step passes both
                keep = [k for k, tag in enumerate(tags) if tag != "stall"]
                events, tags = [events[k] for k in keep], [tags[k] for k in keep]
            events, tags = _extremum_event(fun, rising, events, tags)
        sol = _run(fun, y, (t, t_max), events, rtol, method, dense=fixed and not resting)
        y, t = list(sol.y[:, -1]), sol.t[-1]
        hit = {tag for tag, te in zip(tags, sol.t_events) if len(te)}
        release_spin, release_motion = "spin_restart" in hit, "motion_restart" in hit
        if "peak" in hit or "trough" in hit:
            rising = "trough" in hit
            missed = _missed_crossing(sol, V_stop)
            if missed is not None:
                t, tag = missed
                y, hit = list(sol.sol(t)), {tag}
        if "motion_restart" in hit:
            rising = True
        if not hit or "V" in hit or "M" in hit or t >= t_max:
            if "V" in hit:
                y[0] = V_stop
            if dynamic:
                y[2] = max(y[2], 0.0)
            return y, t
        if "stall" in hit:
            y[0] = 0.0   # at rest: held there if the thrust cannot move it
        if "spin_stop" in hit:
            y[2] = 0.0   # spin stopped: frozen if the net moment brakes it
    raise RuntimeError("reference solver: too many spin or stall restarts")


def _events(tr, thrust, V_stop, M_stop, dynamic, frozen, fixed, resting):
    """Terminal events of one stretch of :func:`_segment` and their tags."""
    def event(fun, tag, direction=0):
        fun.terminal, fun.direction = True, direction
        return fun, tag

    pairs = [event(lambda t_, z: z[0] - V_stop, "V"), event(lambda t_, z: z[3] - M_stop, "M")]
    if dynamic and not frozen:   # the spin falling through 0
        pairs.append(event(lambda t_, z: z[2], "spin_stop", -1))
    if dynamic and frozen and thrust is not None:  # the net moment at omega = 0
        # turning positive (never while coasting: it is -mu F there)
        pairs.append(event(lambda t_, z: _net_moment(tr, z, thrust), "spin_restart", 1))
    if fixed and not resting:    # the speed falling to 0 under thrust
        pairs.append(event(lambda t_, z: z[0], "stall", -1))
    if fixed and resting:        # the net force at rest turning positive
        pairs.append(event(lambda t_, z: _net_force_at_rest(tr, z, thrust), "motion_restart", 1))
    return [e for e, _ in pairs], [tag for _, tag in pairs]


def _missed_crossing(sol, V_stop):
    """(t, tag) of a crossing of V = V_stop ("V") or of V = 0 downwards ("stall")
    inside the last step of ``sol``, which ended at an extremum of the speed on
    the far side of it; None where there is none (the earliest where both)."""
    t_a, t_e = sol.t[-2], sol.t[-1]
    found = []
    for level, tag in ((V_stop, "V"), (0.0, "stall")):
        def gap(s, level=level):
            return sol.sol(s)[0] - level

        g_a, g_e = gap(t_a), gap(t_e)
        if g_a * g_e < 0 and (tag == "V" or g_a > 0):
            found.append((brentq(gap, t_a, t_e, xtol=1e-14 * max(1.0, abs(t_e)), rtol=1e-15),
                          tag))
    return min(found) if found else None


def _extremum_event(fun, rising, events, tags):
    """Add the terminal event of the speed's next peak (rising) or trough (falling)."""
    def accel(t_, z):
        return fun(t_, z)[0]

    accel.terminal, accel.direction = True, (-1 if rising else 1)
    return events + [accel], tags + ["peak" if rising else "trough"]


def _net_force_at_rest(tr, y, thrust):
    x, w, M = y[1], max(y[2], 0.0), y[3]
    return (1 - tr.p["k_rot"]) * thrust + M * tr.gs - tr.drag(0.0, M, w, x)


def _net_moment(tr, y, thrust):
    V, x, w, M = y[:4]
    F = tr.drag(V, M, 0.0, x)
    R = _thrust(tr, thrust, V, M, 0.0, x)
    return tr.p["k_rot"] * R * tr.p["D"] / 2.0 - tr.mu * F


def _thrust(tr, thrust, V, M, w, x):
    if thrust is None:
        return 0.0
    if thrust == "matched":
        return (tr.drag(V, M, w, x) - M * tr.gs) / (1.0 - tr.p["k_rot"])
    return thrust


def _rhs(tr, thrust, frozen, resting=False):
    p = tr.p

    def f(t, z):
        V, x, w, M = (0.0 if resting else z[0]), z[1], (0.0 if frozen else z[2]), z[3]
        R = _thrust(tr, thrust, V, M, w, x)
        F = tr.drag(V, M, w, x)
        dV = (0.0 if thrust == "matched" or resting
              else ((1 - p["k_rot"]) * R + M * tr.gs - F) / M)
        dw = tr.domega(V, M, w, x, R, frozen)
        return [dV, V, dw, -R / p["I_sp"]]

    return f


def reference_mission(params, *, V_opt, spin="constant", engine="matched", gravity=True,
                      rtol=1e-11, method="DOP853"):
    """One trajectory through MODEL.md's mission, integrated in time with solve_ivp.

    Parameters
    ----------
    params : dict -- every input of :func:`spart_uq.simulate` as a float (I optional).
    V_opt : float -- the optimal speed [m/s] (from the vectorised solver's rule).
    spin, engine, gravity : as :func:`spart_uq.simulate`.
    rtol : float -- relative tolerance.
    method : str -- solve_ivp's method; DOP853 (default) suits tight tolerances,
        'RK45' is solve_ivp's own default.

    Returns
    -------
    dict with L_in, L_vopt, L_ps, L_v0, L_tot [m], T_ps [s], omega_end [rad/s].
    """
    p = {**model.NOMINAL, **params}
    tr = _Traj(p, spin, gravity)
    w0 = p["omega0"] if spin in ("constant", "dynamic") else 0.0
    big, M0, M1 = 1e6, p["M0"], p["M0"] - p["M_ch"]
    y0 = [p["V_ent"], 0.0, w0, M0]
    if p["M_ch"] <= 0:
        y, _ = _segment(tr, y0, 0.0, None, -1.0, 0.0, big, rtol, method)
        return dict(L_in=y[1], L_vopt=y[1], L_ps=0.0, L_v0=0.0, L_tot=y[1], T_ps=0.0,
                    omega_end=tr.omega(0.0, M0, y[2]) if spin != "none" else 0.0)
    y1, t1 = (_segment(tr, y0, 0.0, None, -1.0, V_opt, big, rtol, method)
              if p["V_ent"] > V_opt else (y0, 0.0))
    y_in, _ = _segment(tr, y1, t1, None, -1.0, 0.0, big, rtol, method)
    if engine == "constant_thrust":
        yb, tb = _segment(tr, y1, t1, p["R"], -1.0, -1.0, t1 + p["M_ch"] * p["I_sp"] / p["R"],
                          rtol, method)
    else:
        yb, tb = y1, t1
        if y1[0] < V_opt:  # climb at full thrust R
            yb, tb = _segment(tr, y1, t1, p["R"], M1, V_opt, big, rtol, method)
        if yb[3] > M1 + 1e-9 * M0:
            yb, tb = _segment(tr, yb, tb, "matched", M1, -1.0, big, rtol, method)
    y3, _ = _segment(tr, yb, tb, None, -1.0, 0.0, big, rtol, method)
    L_vopt = y1[1]
    return dict(L_in=y_in[1], L_vopt=L_vopt, L_ps=yb[1] - y1[1], L_v0=y3[1] - yb[1],
                L_tot=y3[1], T_ps=tb - t1,
                omega_end=tr.omega(0.0, M1, y3[2]) if spin != "none" else 0.0)
