"""coast()'s and solve()'s own rules at their edges (docs/mutation.md, sixth session).

Written from mutation testing of ``coast.py`` and ``mission.py`` against the numerics
target's whole selection: the missions reach coast() only from a speed above the
coast's end and solve()'s routing only on rows far from its boundaries, so these
rules were unseen there.  Each case takes the functions alone on rows placed on an
edge: a state already at the coast's end (at rest, or above rest on a soil too weak to
hold the penetrator), a spin below 1 rad/s, a net force of 0.5 N or exactly 0, and the
rows solve() sends to the closed forms (an entry exactly at V_opt, no propellant, a
matched burn whose thrust could not move the penetrator from rest).

The golden numbers were computed once with the code of main on 2026-12-18 (numpy
path, ``SPART_UQ_NO_NUMBA=1`` and numba alike: coast() has no kernel of its own) and are
checked at rtol 1e-12 (the ulps that numpy's vectorised exp and log may differ by
between CPUs); each is also checked against its closed form at the accuracy that the
method promises, where there is one.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from spart_uq import model
from spart_uq.numerics import coast, mission
from spart_uq.numerics.rows import Law, State, drag

from test_numerics_pins3 import nominal_rows   # the nominal SPART's rows, as simulate builds them

GOLD = dict(rtol=1e-12, atol=0.0)


# --------------------------------------------------------------------------
# coast(): states already at the coast's end
# --------------------------------------------------------------------------

def test_a_coast_from_its_end_is_nothing_and_at_rest_checks_the_soil_holds():
    # Poncelet, alpha = 0: (0) at rest on a soil that holds it (F0 = 2 M g s); (1) at rest
    # where F0 = M g s / 2; (2) at 5 m/s = v_lo on that weak soil: nothing to coast, so ok
    # (the soil is judged where the penetrator comes to rest, not here); (3) a coast to
    # rest; (4), (5) at rest, M = 4096 kg, F0 - M g s exactly 0 (not held) and 0.5 N
    # (held).  v_lo as an integer array: the state's speed is float all the same.
    P = nominal_rows(6)
    M = np.array([533.0, 533.0, 533.0, 533.0, 4096.0, 4096.0])
    P["gs"] = np.array([0.5, 2.0, 2.0, 0.5, 1.0, 1.0]) * P.F0 / M
    P["gs"][5] = (P.F0[5] - 0.5) / M[5]
    assert P.F0[4] - M[4] * P.gs[4] == 0.0 and 0.0 < P.F0[5] - M[5] * P.gs[5] < 1.0
    st = State(np.array([0.0, 0.0, 5.0, 100.0, 0.0, 0.0]), np.arange(1, 7) / 10.0,
               np.arange(1.0, 7.0), np.zeros(6))
    out, ok = coast.coast(Law("none", True), P, M, st, np.array([0, 0, 5, 0, 0, 0]))
    np.testing.assert_array_equal(ok, [True, False, True, True, False, True])
    assert out.V.dtype == np.float64
    np.testing.assert_array_equal(out.V, [0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(out.t, st.t)       # closed-form rows keep their time
    np.testing.assert_array_equal(out.omega, np.zeros(6))
    np.testing.assert_array_equal(out.x[[0, 1, 2, 4, 5]], st.x[[0, 1, 2, 4, 5]])
    # row 3: 4 m + M/(2B) log1p(B V^2 / F0'), F0' = F0 - M g s = F0 / 2
    F0p = P.F0[3] / 2
    np.testing.assert_allclose(out.x[3], 4.0 + M[3] / (2 * P.B[3]) * np.log1p(
        P.B[3] * 1e4 / F0p), rtol=1e-13)
    np.testing.assert_allclose(out.x[3], 56.972025071530055, **GOLD)


def test_a_dynamic_spin_at_rest_or_at_the_coasts_end_keeps_spinning():
    # dynamic spin, alpha = 0; M g s between the drag at rest at two spins:
    # (0) at rest at 0.5 rad/s, M g s between F(0, 0.5) and F(0, 1): held (0.53 N to spare);
    # (1) at rest at 50 rad/s, M g s between F(0, 50) and F(0, 0): not held (spin lowers
    #     the drag at rest, F0 Delta / (Delta + b a omega)); the spin is kept;
    # (2) a coast from 100 m/s at 0.5 rad/s (a spin below 1 rad/s still spins down first);
    # (3) at v_lo = 5 m/s spinning at 50 rad/s, on a soil too weak to hold it: nothing to do
    law = Law("dynamic", True)
    P = nominal_rows(4)
    M = P.M0.copy()
    x0 = np.array([1.0, 2.0, 3.0, 4.0])
    z = np.zeros(4)
    F = lambda w: drag(law, P, z, np.full(4, w), x0)  # noqa: E731
    gs = np.full(4, model.G_EARTH)
    gs[0] = 0.5 * (F(0.5) + F(1.0))[0] / M[0]
    gs[1] = 0.5 * (F(0.0) + F(50.0))[1] / M[1]
    gs[3] = 2 * P.F0[3] / M[3]
    P["gs"] = gs
    assert F(0.5)[0] - M[0] * gs[0] > 0.5 and F(1.0)[0] - M[0] * gs[0] < -0.5
    assert F(50.0)[1] - M[1] * gs[1] < -50 and F(0.0)[1] - M[1] * gs[1] > 50
    st = State(np.array([0.0, 0.0, 100.0, 5.0]), np.array([0.1, 0.2, 0.3, 0.4]), x0.copy(),
               np.array([0.5, 50.0, 0.5, 50.0]))
    out, ok = coast.coast(law, P, M, st, np.array([0.0, 0.0, 0.0, 5.0]))
    np.testing.assert_array_equal(ok, [True, False, True, True])
    np.testing.assert_array_equal(out.V, [0.0, 0.0, 0.0, 5.0])
    np.testing.assert_array_equal(out.omega, [0.5, 50.0, 0.0, 50.0])
    np.testing.assert_array_equal(out.t[[0, 1, 3]], st.t[[0, 1, 3]])
    np.testing.assert_array_equal(out.x[[0, 1, 3]], st.x[[0, 1, 3]])
    np.testing.assert_allclose(out.t[2], 0.3004560045338413, **GOLD)
    np.testing.assert_allclose(out.x[2], 46.730274078201674, **GOLD)


def test_a_spin_that_outlasts_the_coast_to_rest_keeps_the_coasts_verdict():
    # dynamic spin with a given I of 1e6 kg m^2, so the spin barely falls (350 rad/s to
    # rest) and the coast is redone in psi with the coasting invariant's spin; B = 0.5
    # N s^2/m^2, so the drag dips 28 N below its value at rest around 7.5 m/s.  M g s is
    # 10 N (0) and 40 N (1) under the drag at rest: both are held at rest, spinning, but
    # the first crosses the dip, where the weight wins: not ok, whatever the rest says.
    law = Law("dynamic", True)
    P = nominal_rows(2, B=0.5)
    P["I"] = np.full(2, 1e6)
    M = P.M0.copy()
    at_rest = drag(law, P, np.zeros(2), np.full(2, 350.0), np.zeros(2))
    P["gs"] = (at_rest - np.array([10.0, 40.0])) / M
    st = State(np.full(2, 280.0), np.zeros(2), np.zeros(2), np.full(2, 350.0))
    out, ok = coast.coast(law, P, M, st, np.zeros(2))
    np.testing.assert_array_equal(ok, [False, True])
    np.testing.assert_array_equal(out.V, [0.0, 0.0])
    assert out.omega[0] > 349.0                          # at rest, still spinning
    np.testing.assert_allclose([out.t[1], out.x[1], out.omega[1]],
                               [559.7227152081157, 7953.198164125014, 349.7762311658225],
                               **GOLD)


def test_a_spin_down_whose_stages_pass_rest_is_redone_in_psi():
    # dynamic spin, I = 2064 kg m^2, B = 0.214 N s^2/m^2, from 133 m/s at 20.7 rad/s: the
    # penetrator stops before its spin does, and the spin-down in omega passes rest
    # inside a step (a stage below 0 m/s) yet ends at a speed >= 0 from the diverged
    # path; the row is redone in psi all the same (202 m, still spinning at 20.05 rad/s,
    # by the coasting invariant), not left at the diverged path's -3.4e5 m.  The inputs
    # are one row of a scan of 4,000 random rows, kept to the bit: the stage's sign is a
    # knife edge.
    law = Law("dynamic", True)
    P = nominal_rows(1, B=0.21376235474624272)
    P["I"] = np.array([2064.127297431165])
    M = P.M0.copy()
    st = State(np.array([133.23447454357398]), np.zeros(1), np.zeros(1),
               np.array([20.679219279733427]))
    out, ok = coast.coast(law, P, M, st, np.zeros(1))
    assert ok.all()
    np.testing.assert_allclose([out.x[0], out.t[0], out.omega[0]],
                               [202.35801562073638, 3.097431238537401, 20.054125677803203],
                               **GOLD)
    invariant = st.omega + P.mu * M * ((0.0 - st.V) - P.gs * out.t) / P.I
    np.testing.assert_allclose(out.omega, invariant, rtol=1e-12)


def test_a_fixed_spin_law_takes_its_spin_from_the_law_not_the_state():
    # The state's spin is the dynamic law's variable; 'constant' spins at omega0 and
    # 'none' not at all, whatever the state carries (here 0 and 7 rad/s).  At rest under
    # constant spin, M g s between the drag at rest at omega0 = 350 rad/s and at 0: not
    # held (the drag at omega0 decides); a coast from 100 m/s ends at omega0.
    P = nominal_rows(2)
    M = P.M0.copy()
    law = Law("constant", True)
    spun = drag(law, P, np.zeros(2), P.omega0, np.zeros(2))
    still = drag(law, P, np.zeros(2), np.zeros(2), np.zeros(2))
    P["gs"] = 0.5 * (spun + still) / M
    st = State(np.array([0.0, 100.0]), np.zeros(2), np.zeros(2), np.zeros(2))
    out, ok = coast.coast(law, P, M, st, np.zeros(2))
    np.testing.assert_array_equal(ok, [False, False])
    np.testing.assert_array_equal(out.omega, [350.0, 350.0])
    out, ok = coast.coast(Law("none", True), nominal_rows(1), M[:1],
                          State(np.array([100.0]), np.zeros(1), np.zeros(1), np.array([7.0])),
                          np.zeros(1))
    np.testing.assert_array_equal(out.omega, [0.0])
    assert ok.all()


# --------------------------------------------------------------------------
# coast_rk: a net force of 0.5 N and of exactly 0
# --------------------------------------------------------------------------

def test_coast_rk_with_a_net_force_of_half_a_newton_and_of_zero():
    # Poncelet from 50 m/s to rest, M = 4096 kg, F0 - M g s = 0.5 N and exactly 0: the
    # first stops (its psi scale k = sqrt(0.5 N / B), not a floor of 1 N), after
    # M/(2B) ln(1 + B V^2 / 0.5 N) = 2,017.7 m; the second never does (the net force
    # reaches 0 at rest: not ok, and the steps' time and depth are not finite).
    P = nominal_rows(2)
    M = np.full(2, 4096.0)
    P["gs"] = (P.F0 - np.array([0.5, 0.0])) / M
    assert P.F0[1] - M[1] * P.gs[1] == 0.0
    st = State(np.full(2, 50.0), np.zeros(2), np.zeros(2), np.zeros(2))
    with np.errstate(divide="ignore", invalid="ignore"):
        s1, ok = coast.coast_rk(Law("none", True), P, M, st, np.zeros(2), lambda V, t: None)
    np.testing.assert_array_equal(ok, [True, False])
    np.testing.assert_allclose(s1.x[0], M[0] / (2 * P.B[0]) * np.log1p(P.B[0] * 2500.0 / 0.5),
                               rtol=1e-6)
    np.testing.assert_allclose(s1.x[0], 2017.70404239998, **GOLD)
    np.testing.assert_allclose(s1.t[0], 2725.2850381406633, **GOLD)
    assert not np.isfinite(s1.x[1])


# --------------------------------------------------------------------------
# solve(): which rows take the closed forms
# --------------------------------------------------------------------------

def spy_paths(monkeypatch):
    """{'closed': [V_ent of each row handed to _solve_closed], 'general': [...]}."""
    seen = {"closed": [], "general": []}
    for key, name in (("closed", "_solve_closed"), ("general", "_solve_general")):
        real = getattr(mission, name)

        def spy(law, engine, P, real=real, key=key):
            seen[key].extend(P.V_ent.tolist())
            return real(law, engine, P)
        monkeypatch.setattr(mission, name, spy)
    return seen


@pytest.mark.parametrize("engine", ["matched", "constant_thrust"])
def test_solve_sends_the_rows_with_closed_forms_to_them(monkeypatch, engine):
    # constant spin, alpha = 0: (0) entry exactly at V_opt (no coast to V_opt: closed);
    # (1) no propellant (closed: nothing burns); (2) a matched burn whose thrust R could
    # not move the penetrator from rest (closed all the same: R is read only in a climb;
    # for the fixed-thrust engine, not collocation's: general); (3) entry above V_opt;
    # (4) entry below V_opt (general: the climb); (5) a thrust that moves the burnt-out
    # penetrator from rest only because the spin omega0 lowers the drag at rest (the
    # collocation's test takes the law's spin: closed); (6) no propellant and R = 0
    # (closed, without a numpy warning); (7) a thrust that moves the penetrator from rest
    # at entry but not once burnt out, 100 kg lighter (the fixed-thrust burn: general);
    # (8) R = 0.5 N and 10 g of propellant, M g s 0.1 N under the drag at rest at M0 and
    # the net push at rest 0 at M0 - 7.5 g: the burnt-out M0 - 10 g does not move from
    # rest (general; a burn of M_ch I_sp / R, not M_ch I_sp / 1 N, ends at that mass);
    # NO_STOP: the drag at omega0 dips more than 0.1 N below its value at rest.
    # A block of both kinds is split, and its status is int8 as a closed block's.
    n = 9
    P = nominal_rows(n, omega0=300.0)
    law = Law("constant", True)
    P["V_opt"] = mission.v_opt_numeric(law, P)
    P["V_ent"] = P.V_opt * np.array([1.0, 1.2, 1.3, 1.4, 0.8, 1.6, 1.5, 1.7, 1.8])
    P["M_ch"] = np.array([18.0, 0.0, 18.0, 18.0, 18.0, 18.0, 0.0, 100.0, 0.01])
    spun = drag(law, P, np.zeros(n), P.omega0, np.zeros(n))   # F0 Delta / c at rest
    still = drag(law, P, np.zeros(n), np.zeros(n), np.zeros(n))
    thrust = 1.0 - P.k_rot          # the net share of R along the path
    weight_end = (P.M0 - P.M_ch) * P.gs
    R = np.array([50300.0, 50300.0, 1000.0, 50300.0, 50300.0, 0.0, 0.0, 0.0, 0.5])
    R[5] = (spun[5] - weight_end[5] + 300.0) / thrust[5]      # 300 N to spare
    assert thrust[5] * R[5] - still[5] + weight_end[5] < 0.0  # not without spin
    R[7] = (spun[7] - weight_end[7] - 300.0) / thrust[7]      # 300 N short, once burnt out
    assert thrust[7] * R[7] - spun[7] + P.M0[7] * P.gs[7] > 0.0
    P["R"] = R
    P["gs"][8] = (spun[8] - thrust[8] * 0.5) / (P.M0[8] - 0.0075)
    V = np.linspace(0.0, 5.0, 501)
    low = drag(law, P.take(np.full(V.size, 8)), V, np.full(V.size, 300.0), np.zeros(V.size))
    assert low.min() < P.M0[8] * P.gs[8] < spun[8]          # held at rest, not in the dip
    seen = spy_paths(monkeypatch)
    # row 8 alone: in one block with row 2, its fixed-thrust burn (not ok) overflows
    # on the way (numpy warnings, not numbers: each row's numbers are its own)
    outs = []
    for rows in (np.arange(8), [8]):
        with warnings.catch_warnings():   # e.g. row 6's burn time is 0 / 1 N, not 0 / 0
            warnings.simplefilter("error")
            outs.append(mission.solve(law, engine, P.take(rows)))
    out = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    closed = [0, 1, 2, 3, 5, 6, 7, 8] if engine == "matched" else [0, 1, 3, 5, 6]
    general = [4] if engine == "matched" else [2, 4, 7, 8]
    assert seen["closed"] == P.V_ent[closed].tolist()
    assert seen["general"] == P.V_ent[general].tolist()
    assert all(o["status"].dtype == np.int8 for o in outs)
    np.testing.assert_array_equal(out["status"], [0, 0, 0, 0, 0, 0, 0, 0, 1])  # (8): the dip
    np.testing.assert_array_equal(out["L_vopt"][0], 0.0)   # entry at V_opt: no coast to it
    np.testing.assert_array_equal(out["L_ps"][[1, 6]], 0.0)  # no propellant: no burn


def test_a_dynamic_spin_stopping_before_v_opt_takes_the_closed_forms(monkeypatch):
    # dynamic spin, the fixed-thrust engine: the nominal spin (350 rad/s) stops at 200,
    # 320 and 520 m/s from entries at 280, 400 and 600 m/s, long before V_opt (51 m/s), so
    # the burn is collocation's at spin 0 and every row is closed-form (the spin-down,
    # then _solve_closed from where the spin stopped): none is general
    law = Law("dynamic", True)
    P = nominal_rows(3)
    P["V_opt"] = mission.v_opt_numeric(law, P)
    P["V_ent"] = np.array([280.0, 400.0, 600.0])
    seen = spy_paths(monkeypatch)
    out = mission.solve(law, "constant_thrust", P)
    assert seen["general"] == []
    np.testing.assert_allclose(seen["closed"], [200.18976595, 319.81499438, 519.63323393],
                               rtol=1e-8)
    np.testing.assert_array_equal(out["status"], np.zeros(3))


# --------------------------------------------------------------------------
# _solve_general: both coasts at the entry mass must stop
# --------------------------------------------------------------------------

def test_the_general_solver_needs_both_coasts_at_the_entry_mass_to_stop():
    # constant spin, B = 0.5 N s^2/m^2, alpha = 1e-9 /m (so every phase is RK4; the
    # attenuation adds under 1e-6 N): the drag at 350 rad/s dips 28 N below its value at
    # rest around 7.5 m/s (F0 Delta / c at rest, falling first where b (a omega - Delta)
    # < 0).  (0) no propellant, M g s 10 N under the drag at rest: held at rest, but the
    # coast to rest crosses the dip, where the weight wins (NO_STOP); (1) 150 kg of
    # propellant, M0 g s 1.2 times the drag at rest and the burnt-out mass held: the
    # burn's mission would stop, the coast with the engine never fired (L_in) does not
    # (NO_STOP); (2) the same soil under Earth's gravity: ok, its numbers stored.
    law = Law("constant", True)
    P = nominal_rows(3, B=0.5, alpha=1e-9, M_ch=[0.0, 150.0, 18.0])
    P["V_opt"] = mission.v_opt_numeric(law, P)
    P["V_ent"] = 1.2 * P.V_opt
    at_rest = drag(law, P, np.zeros(3), P.omega0, np.zeros(3))
    P["gs"] = np.array([(at_rest[0] - 10.0) / P.M0[0], 1.2 * at_rest[1] / P.M0[1],
                        model.G_EARTH])
    V = np.linspace(0.0, 20.0, 2001)
    dip = drag(law, P.take(np.zeros(V.size, int)), V, np.full(V.size, 350.0), np.zeros(V.size))
    assert dip.min() < at_rest[0] - 25.0                          # the weight wins there
    assert (P.M0[1] - P.M_ch[1]) * P.gs[1] < 0.9 * at_rest[1]     # the burnt-out mass held
    out = mission.solve(law, "matched", P)
    np.testing.assert_array_equal(out["status"], [1, 1, 0])       # NO_STOP, NO_STOP, ok
    for k, want in dict(L_in=609.1427657207471, L_vopt=129.51937126241785,
                        L_ps=232.46570564741864, L_v0=460.79807926684225,
                        L_tot=822.7831561766787, T_ps=0.9588174522053716).items():
        np.testing.assert_allclose(out[k][2], want, err_msg=k, **GOLD)
        assert np.isnan(out[k][:2]).all(), k
