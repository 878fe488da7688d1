"""The fixed-thrust engine's numbers, pinned (docs/mutation.md, fifth session, thrust.py).

``numerics/thrust.py`` is the constant_thrust engine and the climb to V_opt of a
slow entry.  The mission tests reach it through whole missions at the 1e-6 accuracy
contract, and some of its code not at all: the kinked RK4 fallback
(``_burn_thrust_rk``) runs only where a row takes more than ``MAX_SWITCHES`` passes
through its regimes, and the falling crossing of ``_thrust_until`` is called by no
mission.  Here each function is called on small blocks of rows that go down its
paths (collocation and RK4 rows mixed, a stall in soil the thrust cannot hold, a
spin that stops or restarts, a climb that never reaches V_opt) and its results are
compared with stored numbers, ``tests/golden/thrust_pins.json``, at rtol 1e-12 (the
ulps numpy's exp and log may differ by between CPUs), integers and masks exactly.
Beside them, checks against definitions: the collocation burn against RK4 at the
accuracy contract, and the fallback's rows against ``_burn_thrust_rk`` itself.

The stored numbers are the current code's (2026-12-18): ``python
tests/test_thrust_pins.py`` records them again.  A deliberate change of the engine
that moves them records them in the same commit and says why.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate
from spart_uq.numerics import switching as sw
from spart_uq.numerics import thrust as th
from spart_uq.numerics.rows import Rows, State, rational_coefficients
from spart_uq.numerics.simulate import _broadcast, _check_options, _derive, _v_opt

GOLDEN = Path(__file__).resolve().parent / "golden" / "thrust_pins.json"
GOLD = dict(rtol=1e-12, atol=1e-300)
SPINS = ["none", "constant", "routh", "dynamic"]

#: rows of one burn from V_opt (or the speed given): nominal; soil the thrust cannot
#: hold at rest (a stall within the burn); strengthening soil (RK4); strengthening and a
#: strong spin motor; 0.5 kg of propellant; a slowing after a long burn; a slow start
#: below V_opt; a start at rest that the thrust moves; a start at rest that it cannot
#: move; a start at rest under a spin motor that beats the friction (mu0 0.02) there
#: (dynamic: the spin rises while the penetrator is held, and lowers the drag at rest
#: until the thrust moves it)
BURN = dict(alpha=[0, 0, 0.01, 0.03, 0, 0, 0, 0, 0, 0],
            F0=[27514.68, 120000, 27514.68, 27514.68, 27514.68, 55000, 27514.68, 27514.68,
                70000, 52000],
            M_ch=[18, 18, 18, 18, 0.5, 40, 18, 18, 18, 18],
            k_rot=[0.03, 0.03, 0.03, 0.2, 0.03, 0.03, 0.03, 0.03, 0.03, 0.2],
            omega0=[350, 350, 350, 350, 350, 350, 100, 0, 0, 100],
            mu0=[0.2] * 9 + [0.02])
BURN_V = [None, None, None, None, None, None, 20.0, 0.0, 0.0, 0.0]   # None: V_opt

#: rows entering below V_opt (the matched engine climbs at full thrust R, here 80 kN
#: where the nominal 50.3 kN leaves the Poncelet terminal speed below V_opt): a slow
#: entry; one from almost rest; one in strengthening soil; one whose propellant ends
#: before V_opt; one whose thrust cannot overcome the drag below V_opt; a spin of
#: little inertia's worth (a high friction, the dynamic spin stops on the way); one
#: from 0.2 m/s
CLIMB = dict(V_ent=[30.0, 2.0, 20.0, 40.0, 30.0, 25.0, 0.2],
             alpha=[0, 0, 0.02, 0, 0, 0, 0],
             M_ch=[18, 18, 18, 0.3, 18, 18, 18],
             R=[80000, 80000, 80000, 80000, 26000, 80000, 80000],
             mu0=[0.2, 0.2, 0.2, 0.2, 0.2, 0.6, 0.2],
             omega0=[350, 350, 350, 350, 350, 60, 350])

#: whole missions of the constant_thrust engine, one block per spin law: the BURN
#: soils entered fast, and slower entries (ignition at entry below V_opt)
MISSION = dict(V_ent=[280.2, 280.2, 280.2, 280.2, 280.2, 280.2, 30.0, 5.0, 60.0, 10.0],
               **{k: v for k, v in BURN.items() if k != "omega0"},
               omega0=[350, 350, 350, 350, 350, 350, 100, 0, 350, 100])


def rows(spin, **kw):
    """(law, Rows) as ``simulate`` builds them (nominal values filled in, g sin(theta),
    V_opt by the Poncelet rule)."""
    law, rule = _check_options(spin, "constant_thrust", "poncelet", True, 1000)
    cols, n, _ = _broadcast(kw)
    _derive(cols, law)
    P = Rows({k: np.broadcast_to(v, (n,)).astype(float) for k, v in cols.items()})
    P["V_opt"] = _v_opt(law, rule, P)
    return law, P


def start(P, V=None):
    """The state at ignition: depth and time 0, speed V (None: V_opt), the row's omega0."""
    n = P.F0.shape[0]
    V = P.V_opt if V is None else np.array([P.V_opt[i] if v is None else v
                                             for i, v in enumerate(V)], float)
    return State(np.array(V, float), np.zeros(n), np.zeros(n), np.array(P.omega0, float))


def burn_time(P):
    return P.M_ch * P.I_sp / P.R


def state_dict(st):
    return {"V": st.V, "t": st.t, "x": st.x, "omega": st.omega}


# --------------------------------------------------------------------------
# The computations pinned: name -> function of the spin law giving {key: array}
# --------------------------------------------------------------------------

def burn_collocation_or_rk4(spin):
    law, P = rows(spin, **BURN)
    return state_dict(th.burn_thrust(law, P, start(P, BURN_V), P.M0, burn_time(P)))


def burn_rk4(spin):
    law, P = rows(spin, **BURN)
    return state_dict(th._burn_thrust_rk4(law, P, start(P, BURN_V), P.M0, burn_time(P)))


def creeping(spin):
    """The BURN rows and one more, at rest where the thrust beats the drag by 0.5 M0
    (a net acceleration of 0.5 m/s^2 at ignition: it moves, slowly); for Routh's law,
    every other row with a given I (where the spin, mu M V / I, depends on the mass)."""
    kw = {k: v + v[-3:-2] for k, v in BURN.items()}
    if spin == "routh":
        kw["I"] = [np.nan, 3.0] * 5 + [np.nan]
    law, P = rows(spin, **kw)
    st = start(P, BURN_V + [0.0])
    push = (1.0 - P.k_rot[-1]) * P.R[-1] + P.M0[-1] * P.gs[-1]
    drag0 = push - th._rest_force(law, P, P.M0, st.omega, st.x)[-1]   # linear in F0
    F0 = np.array(P.F0)
    F0[-1] *= (push - 0.5 * P.M0[-1]) / drag0
    P["F0"] = F0
    return law, P, st


def burn_kinked(spin):
    """The kinked RK4 fallback at two step counts, and the switching RK4 burn, on the
    creeping rows (Routh's with a given I among them: its spin reads the mass)."""
    law, P, st = creeping(spin)
    out = {}
    for n in (16, 128):
        s1 = th._burn_thrust_rk(law, P, st, P.M0, burn_time(P), n)
        out.update({f"{k}{n}": v for k, v in state_dict(s1).items()})
    s1 = th._burn_thrust_rk4(law, P, st, P.M0, burn_time(P))
    out.update({f"{k}_switching": v for k, v in state_dict(s1).items()})
    return out


def counts(spin):
    law, P = rows(spin, **BURN)
    st, T = start(P, BURN_V), burn_time(P)
    out = {"steps": th._thrust_steps(law, P, st, P.M0, T),
           "stall_time": th._stall_time(law, P, st, P.M0),
           "rest_force": th._rest_force(law, P, P.M0, st.omega, st.x + 3.0),
           "collocation_rows": th.collocation_rows(law, P, P.M0, T, st.V, st.omega),
           "brakes": th._spin_brakes_under_thrust(law, P, P.M0, st.omega)}
    if spin == "dynamic":
        out["spin_steps"] = th._thrust_spin_steps(law, P, st, P.M0, T)
    acc, dw = th._thrust_rates(law, P, P.M0, st.t, st.t + 0.25, st.V, st.x + 1.0,
                               st.omega - 120.0)
    acc0, dw0 = th._thrust_rates(law, P, P.M0, st.t, st.t + 0.25, st.V, st.x + 1.0,
                                 st.omega - 120.0, hold=False)
    out.update(acc=acc, dw=dw, acc_free=acc0, dw_free=dw0)
    return out


def climb(spin):
    law, P = rows(spin, **CLIMB)
    n = P.F0.shape[0]
    st = State(P.V_ent.copy(), np.zeros(n), np.zeros(n), np.array(P.omega0, float))
    out, M, ok = th.climb(law, P, st, P.M0.copy())
    return dict(state_dict(out), M=M, ok=ok)


def until_falling(spin):
    """The speed's fall to a target below it (no mission calls it so): from 70 m/s down
    to 55, to 50 (reached later), and to 20 (below the terminal speed: not reached);
    and a slow rise."""
    law, P = rows(spin, F0=[27514.68] * 3, omega0=[350.0] * 3)
    st = State(np.full(3, 70.0), np.zeros(3), np.zeros(3), np.array(P.omega0, float))
    s1, M, ok = th._thrust_until(law, P, st, P.M0.copy(), burn_time(P), 64,
                                 np.array([55.0, 50.0, 20.0]), rising=False)
    # and a rise under 80 kN from 0.2 m/s, below 1 m/s at the end of the first of 256
    # steps, to 20, 30 and 45 m/s: each is reached (a slow speed is no stall)
    law, P = rows(spin, R=[80000.0] * 3, omega0=[350.0] * 3)
    st = State(np.full(3, 0.2), np.zeros(3), np.zeros(3), np.array(P.omega0, float))
    s2, M2, ok2 = th._thrust_until(law, P, st, P.M0.copy(), burn_time(P), 256,
                                   np.array([20.0, 30.0, 45.0]), rising=True)
    return dict(state_dict(s1), M=M, ok=ok, **{f"{k}_rising": v for k, v in
                                                dict(state_dict(s2), M=M2, ok=ok2).items()})


def until_after_stall(spin):
    """A rise to 2, 5 and 10 m/s from 1 m/s at 10 m deep, where the thrust cannot hold
    the penetrator but its spin motor beats the friction: the free speed falls through 0
    (a stall), then rises past each target as the spin lowers the drag.  No crossing
    counts after a stall: ok is False for all three.  And the fall through 0.5, 0 and
    -1 m/s of the same rows."""
    law, P = rows(spin, F0=[52000.0] * 3, mu0=[0.02] * 3, k_rot=[0.2] * 3,
                  omega0=[100.0] * 3, M_ch=[40.0] * 3)
    st = State(np.ones(3), np.zeros(3), np.full(3, 10.0), np.full(3, 100.0))
    s1, M, ok = th._thrust_until(law, P, st, P.M0.copy(), burn_time(P), 64,
                                 np.array([2.0, 5.0, 10.0]), rising=True)
    # falling: to 0.5 m/s (crossed, then the speed returns above it: still the first
    # crossing), 0 and -1 m/s
    s2, M2, ok2 = th._thrust_until(law, P, st, P.M0.copy(), burn_time(P), 64,
                                   np.array([0.5, 0.0, -1.0]), rising=False)
    return dict(state_dict(s1), M=M, ok=ok, **{f"{k}_falling": v for k, v in
                                                dict(state_dict(s2), M=M2, ok=ok2).items()})


def spin_release(spin):
    """A spin that friction stops at 100 m/s and releases once the speed, and the drag
    with it, has fallen (F0 2 kN, R 3 kN, k_rot 0.5: the motor's moment beats mu F
    below about 23 m/s): the RK4 burn with the spin's stop and restart as end points."""
    law, P = rows(spin, F0=[2000.0] * 2, R=[3000.0] * 2, k_rot=[0.5] * 2, omega0=[50.0, 5.0],
                  M_ch=[5.0] * 2)
    out = th._burn_thrust_rk4(law, P, start(P, [100.0, 100.0]), P.M0, burn_time(P))
    assert (out.omega > 0).all()   # released
    return state_dict(out)


def spin_down(spin):
    """Dynamic spin that friction brakes under the thrust: taken to its stop (rows 0-2),
    one whose spin outlasts the burn (3), one at rest (4: unchanged), one at 0.8 m/s
    whose spin (0.5 rad/s) stops before the speed reaches 1 m/s (5: taken to the stop)."""
    law, P = rows(spin, mu0=[0.6, 0.4, 0.9, 0.2, 0.6, 0.9],
                  omega0=[60.0, 30.0, 200.0, 350.0, 60.0, 0.5],
                  alpha=[0.0, 0.01, 0.0, 0.0, 0.0, 0.0])
    st = start(P, [None, None, None, None, 0.0, 0.8])
    s1, M, T, peak = th._thrust_spin_down(law, P, st, P.M0.copy(), burn_time(P))
    return dict(state_dict(s1), M=M, T=T, peak=peak)


def missions(spin):
    out = simulate(pd.DataFrame(MISSION), spin=spin, engine="constant_thrust")
    res = {k: out[k].to_numpy() for k in out.columns if k != "status"}
    res["status"] = np.array([str(s) for s in out["status"]])
    return res


def climbs(spin):
    out = simulate(pd.DataFrame(CLIMB), spin=spin, engine="matched")
    res = {k: out[k].to_numpy() for k in out.columns if k != "status"}
    res["status"] = np.array([str(s) for s in out["status"]])
    return res


CASES = {f.__name__: f for f in (burn_collocation_or_rk4, burn_rk4, burn_kinked, counts,
                                 climb, until_falling, missions, climbs)}
DYNAMIC_ONLY = {"spin_down": spin_down, "until_after_stall": until_after_stall,
                "spin_release": spin_release}


def _ids():
    return [(name, spin) for name in CASES for spin in SPINS] + [
        (name, "dynamic") for name in DYNAMIC_ONLY]


def _compute(name, spin):
    return {**CASES, **DYNAMIC_ONLY}[name](spin)


def _stored():
    return json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}


def _compare(got, want):
    assert sorted(got) == sorted(want)
    for k, w in want.items():
        g = np.asarray(got[k])
        kind = np.asarray(w).dtype.kind   # masks stay bool, counts integers
        if kind in "biU":
            assert g.dtype.kind == kind, (k, g.dtype)
            assert g.tolist() == w, k
        else:
            np.testing.assert_allclose(g, np.array(w, dtype=float), err_msg=k, **GOLD)


@pytest.mark.parametrize("name,spin", _ids(), ids=lambda x: x)
def test_the_stored_numbers(name, spin):
    want = _stored().get(f"{name}-{spin}")
    assert want is not None, f"{GOLDEN} lacks {name}-{spin}: python tests/test_thrust_pins.py"
    _compare(_compute(name, spin), want)


# --------------------------------------------------------------------------
# Checks against definitions
# --------------------------------------------------------------------------

@pytest.mark.parametrize("spin", ["none", "constant", "routh"])
def test_the_collocation_rows_are_the_rk4_burn_within_the_contract(spin):
    law, P = rows(spin, **BURN)
    st, T = start(P, BURN_V), burn_time(P)
    smooth = th.collocation_rows(law, P, P.M0, T, st.V, st.omega)
    assert smooth.sum() >= 3 and not smooth.all()
    a = th.burn_thrust(law, P, st, P.M0, T)
    b = th._burn_thrust_rk4(law, P, st, P.M0, T)
    for f in ("V", "x"):
        np.testing.assert_allclose(getattr(a, f)[smooth], getattr(b, f)[smooth], rtol=1e-6)
        # the other rows are RK4's, bit for bit
        np.testing.assert_array_equal(getattr(a, f)[~smooth], getattr(b, f)[~smooth])
    np.testing.assert_array_equal(a.t, T)


#: collocation_rows' conditions, one row failing each (the others as the base row):
#: base; alpha > 0; no propellant (T_burn = 0); V < 0; V NaN; V inf; V = 0; the net
#: force at rest 0.5 N above 0 at burn-out; 1 N below 0 at burn-out only (the mass
#: falls); 1 N below 0 at ignition; 0.5 N above 0 throughout (theta = 0: no weight);
#: Delta = b1 = 0 (c = 0 at omega = 0: F0/p at rest); the same 1 N below 0 and 0.5 N
#: above 0 at burn-out (F0 at rest for spin 'none', whose drag has no p; 0 for the
#: constant law's c > 0); Delta = 0.5 (c = 0.5 at omega = 0) 1 N below 0 at burn-out;
#: I given; a spin (dynamic: not held at 0); a spin of 0.5 rad/s; friction that cannot
#: hold a spin at 0 (mu0 0.02)
COLLOCATION = ["base", "alpha", "T_burn", "V<0", "V nan", "V inf", "V=0", "end+0.5",
               "end-1", "start-1", "level+0.5", "c=0", "c=0 end-1", "c=0 end+0.5",
               "c=0.5 end-1", "I", "omega", "omega 0.5", "mu0"]
COLLOCATION_MASKS = {
    "none": [1, 0, 0, 0, 0, 0, 1, 1, 0, 0, 1, 1, 0, 1, 0, 1, 1, 1, 1],
    "constant": [1, 0, 0, 0, 0, 0, 1, 1, 0, 0, 1, 1, 1, 1, 0, 1, 1, 1, 1],
    "routh": [1, 0, 0, 0, 0, 0, 1, 1, 0, 0, 1, 1, 0, 1, 0, 0, 1, 1, 1],
    # c = 0: _spin_brakes_under_thrust's Delta / c is 0/0, NaN, so the row is not
    # taken as held at 0 (RK4 with the spin's switches solves it)
    "dynamic": [1, 0, 0, 0, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0]}


@pytest.mark.parametrize("spin", SPINS)
def test_collocation_rows_takes_exactly_the_rows_of_its_definition(spin):
    n = len(COLLOCATION)
    kw = {k: np.full(n, v) for k, v in dict(F0=27514.68, alpha=0.0, M_ch=18.0, Delta=599.32,
                                            b1=0.0, I=np.nan, mu0=0.2, omega0=350.0,
                                            theta_deg=90.0).items()}
    col = COLLOCATION.index
    kw["alpha"][col("alpha")] = 0.01
    kw["M_ch"][col("T_burn")] = 0.0
    kw["Delta"][[col("c=0"), col("c=0 end-1"), col("c=0 end+0.5")]] = 0.0
    kw["Delta"][col("c=0.5 end-1")] = 0.5
    kw["theta_deg"][col("level+0.5")] = 0.0
    kw["I"][col("I")] = 3.0
    kw["mu0"][col("mu0")] = 0.02
    law, P = rows(spin, **kw)
    V = np.array(P.V_opt)
    V[[col("V<0"), col("V nan"), col("V inf"), col("V=0")]] = [-1.0, np.nan, np.inf, 0.0]
    omega = np.zeros(n) if spin == "dynamic" else np.array(P.omega0)
    omega[col("omega")] = 350.0
    omega[col("omega 0.5")] = 0.5
    T = burn_time(P)
    M_end = P.M0 - P.R * T / P.I_sp
    # F0 where the net force at rest, (1 - k_rot) R + M g s - F0 f, is +-1 N (0.5 N) at
    # the mass given; f, the drag at rest per newton of F0, is 1 for spin 'none', else
    # Eq. (8)'s (V + Delta)/(p V + c) at V = 0 (its limit 1/p where c = Delta = 0), at
    # the spin the collocation assumes (omega0 for the constant law, else 0)
    w = P.omega0 if spin == "constant" else np.zeros(n)
    p, c = rational_coefficients(law, P, P.M0, w)
    f = (np.ones(n) if spin == "none"
         else np.where(c > 0, P.Delta / np.where(c > 0, c, 1.0), 1.0 / p))
    F0 = np.array(P.F0)
    for name, M, dF in (("end+0.5", M_end, -0.5), ("end-1", M_end, 1.0),
                        ("start-1", P.M0, 1.0), ("level+0.5", P.M0, -0.5),
                        ("c=0 end-1", M_end, 1.0), ("c=0 end+0.5", M_end, -0.5),
                        ("c=0.5 end-1", M_end, 1.0)):
        i = col(name)
        if f[i] == 0:   # no drag at rest: F0 stays
            continue
        F0[i] = ((1.0 - P.k_rot[i]) * P.R[i] + M[i] * P.gs[i] + dF) / f[i]
    P["F0"] = F0
    with np.errstate(all="ignore"):   # as simulate calls it (the row c = 0 divides 0/0)
        got = th.collocation_rows(law, P, P.M0, T, V, omega)
    assert got.dtype == bool
    assert dict(zip(COLLOCATION, got.astype(int).tolist())) == dict(
        zip(COLLOCATION, COLLOCATION_MASKS[spin]))


def test_a_spin_brakes_where_friction_beats_the_motor_at_the_lowest_drag():
    """``_spin_brakes_under_thrust``: mu F_min > k_rot R D/2, F_min = F0 min(Delta/c, 1/p),
    on rows whose mu puts mu F_min a relative 1e-6 either side of the motor's moment;
    at 350 rad/s 1/p (1/1.2) is the smaller factor, at 5000 rad/s Delta/c (0.72)."""
    omega = np.array([350.0, 350.0, 5000.0, 5000.0])
    law, P = rows("dynamic", omega0=omega)
    p, c = 1.0 + P.b, P.Delta + P.b * P.a * omega + P.b1 * P.omega1
    factor = np.minimum(P.Delta / c, 1.0 / p)
    assert factor[0] == 1.0 / p[0] and factor[2] == P.Delta[2] / c[2]
    moment = P.k_rot * P.R * P.D / 2.0
    P["mu"] = moment / (P.F0 * factor) * np.array([1 + 1e-6, 1 - 1e-6, 1 + 1e-6, 1 - 1e-6])
    got = th._spin_brakes_under_thrust(law, P, P.M0, omega)
    assert got.tolist() == [True, False, True, False]


def test_collocation_off_sends_every_row_to_rk4(monkeypatch):
    law, P = rows("constant", **BURN)
    st, T = start(P, BURN_V), burn_time(P)
    monkeypatch.setattr(th, "USE_COLLOCATION", False)
    mask = th.collocation_rows(law, P, P.M0, T, st.V, st.omega)
    assert mask.dtype == bool and mask.shape == (10,) and not mask.any()
    a = th.burn_thrust(law, P, st, P.M0, T)
    b = th._burn_thrust_rk4(law, P, st, P.M0, T)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("spin", ["none", "dynamic"])
def test_rows_past_max_switches_take_the_kinked_rk4(monkeypatch, spin):
    """With one pass allowed, the rows that stall (or whose spin stops) are not done by
    the switching burn: each is ``_burn_thrust_rk`` at its own step count, alone."""
    law, P = rows(spin, **BURN)
    st, T = start(P, BURN_V), burn_time(P)
    if spin == "dynamic":
        st, M0, T, _ = th._thrust_spin_down(law, P, st, P.M0, T)
    else:
        M0 = P.M0
    steps = th._thrust_steps(law, P, st, M0, T)
    full, done_full = th._thrust_switching(law, P, st, M0, T, steps)
    monkeypatch.setattr(sw, "MAX_SWITCHES", 1)
    _, done = th._thrust_switching(law, P, st, M0, T, steps)
    assert done_full.all() and not done.all() and done.any()
    got = th._burn_thrust_rk4(law, *((P, st, M0, T) if spin != "dynamic" else
                                    (P, start(P, BURN_V), P.M0, burn_time(P))))
    for i in range(10):
        if done[i]:
            want = full.take([i])
        else:
            want = th._burn_thrust_rk(law, P.take([i]), st.take([i]), M0[[i]], T[[i]],
                                      int(steps[i]))
        for f in ("V", "t", "x", "omega"):
            assert getattr(got, f)[i] == getattr(want, f)[0], (i, f)


def test_a_spin_that_friction_cannot_brake_is_returned_unchanged():
    law, P = rows("dynamic", k_rot=[0.2, 0.2], omega0=[350.0, 0.0])
    st = start(P)
    s1, M, T, peak = th._thrust_spin_down(law, P, st, P.M0, burn_time(P))
    assert s1 is st and M is P.M0
    np.testing.assert_array_equal(T, burn_time(P))
    np.testing.assert_array_equal(peak, P.V_opt)
    assert peak is not st.V


def test_the_step_counts_follow_their_rule():
    """``_thrust_steps`` against its docstring's rule written out, on the BURN rows, a
    row of 1e9 s of burn (the cap), and one of F0 5 N and R 157.2 N (V_opt under 1 m/s,
    a terminal speed of 22 m/s, past twice the speed: the doubling's bound; 300 s of
    burn, more than 4 relaxation times)."""
    kw = {k: v + v[:1] for k, v in dict(BURN, M_ch=BURN["M_ch"][:9] + [1e6]).items()}
    kw.update(R=[50300.0] * 10 + [157.2], F0=kw["F0"][:10] + [5.0])
    law, P = rows("none", **kw)
    st, T = start(P, BURN_V + [None]), burn_time(P)
    push = (1.0 - P.k_rot) * P.R + P.M0 * P.gs - P.F0
    V = np.maximum(np.maximum(st.V, P.V_opt), 1.0)
    V = np.maximum(V, np.minimum(np.sqrt(np.maximum(push, 0) / P.B), 2 * V))
    A = 2.0 - np.exp(-P.alpha * (st.x + V * T))
    want = np.maximum(th.N_THRUST * T / (4 * P.M0 / (2 * P.B * A * V)), th.N_THRUST)
    want = np.maximum(want, P.alpha * V * T / th.THRUST_ALPHA_DX)
    want = np.maximum(want, th.N_STALL * T / th._stall_time(law, P, st, P.M0))
    rule = np.minimum(2 ** np.ceil(np.log2(want)), th.MAX_THRUST_STEPS)
    got = th._thrust_steps(law, P, st, P.M0, T)
    assert got.dtype.kind == "i"
    np.testing.assert_array_equal(got, rule)
    assert got[-2] == th.MAX_THRUST_STEPS and len(set(got.tolist())) >= 4


def test_the_spin_down_steps_at_a_braking_moment_of_half_a_newton_metre():
    """``_thrust_spin_steps``: N_SPIN_THRUST per T_s = I omega / (mu F - k_rot R D/2),
    here with the net braking moment set to 0.5 N m (its guard, max(., 1e-300), must
    not act) and a spin of 0.1 rad/s (a short spin-down: more steps than the burn's)."""
    law, P = rows("dynamic", omega0=[0.1, 0.1, 350.0])
    st = start(P)
    F = th.drag(law, P, st.V, st.omega, st.x)
    moment = th.model.spin_moment(P.R, P.k_rot, P.D)
    P["mu"] = (moment + np.array([0.5, 2.0, 2.0])) / F
    T = burn_time(P)
    T_s = th.inertia(P, P.M0) * st.omega / (P.mu * F - moment)
    rule = np.minimum(np.maximum(2 ** np.ceil(np.log2(np.maximum(th.N_SPIN_THRUST * T / T_s, 1))),
                                 th._thrust_steps(law, P, st, P.M0, T)), th.MAX_SPIN_THRUST_STEPS)
    got = th._thrust_spin_steps(law, P, st, P.M0, T)
    assert got.dtype.kind == "i"
    np.testing.assert_array_equal(got, rule)
    assert got.tolist() == [512, 2048, 32]


def test_a_stall_within_a_millimetre_a_second_sets_the_count():
    """``_stall_time`` is M V / (F - push) where the thrust cannot hold the penetrator at
    rest: here at 1 mm/s with the drag 0.5 N above the push (T_stop 1.07 s), which sets
    the count, 64 (N_STALL per T_stop) against N_THRUST's 32."""
    law, P = rows("none", F0=[27514.68, 27514.68])
    push = (1.0 - P.k_rot) * P.R + P.M0 * P.gs
    V = np.array([1e-3, 1e-3])
    P["F0"] = push + 0.5 - P.B * V ** 2 + np.array([0.0, -1.0])   # row 1: the thrust moves it
    st = start(P, list(V))
    T_stop = th._stall_time(law, P, st, P.M0)
    np.testing.assert_allclose(T_stop[0], P.M0[0] * V[0] / 0.5, rtol=1e-9)
    assert T_stop[1] == np.inf
    assert th._thrust_steps(law, P, st, P.M0, burn_time(P)).tolist() == [64, 32]


def test_a_row_after_a_failed_coast_takes_one_step():
    law, P = rows("none", F0=[27514.68, 27514.68])
    st = start(P)
    st.x[1] = -np.inf     # a row the soil could not stop before ignition
    with np.errstate(invalid="ignore"):   # as simulate calls it
        steps = th._thrust_steps(law, P, st, P.M0, burn_time(P))
    assert steps.tolist() == [32, 1]


def record():
    """Rewrite tests/golden/thrust_pins.json from the current code."""
    out = {}
    for name, spin in _ids():
        res = _compute(name, spin)
        out[f"{name}-{spin}"] = {k: np.asarray(v).tolist() for k, v in res.items()}
    GOLDEN.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {GOLDEN}: {len(out)} cases")


if __name__ == "__main__":
    sys.exit(record())
