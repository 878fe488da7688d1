"""The burn's, coast's and mission's own choices against their definitions (docs/mutation.md,
target ``numerics``, the fourth session).

The stored missions of test_numerics_pins.py pin the numbers at rtol 1e-12, but a rule
that picks a step count only shows where a row sits at its boundary, and none of the
stored rows does.  Here the step-count rules of the matched burn are checked on rows
placed just either side of each power of 2 (so a change of the quantity whose log2
sets the count, by a relative 1e-7 or more either way, moves a count), and at the caps.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from spart_uq import model, simulate
from spart_uq.numerics import burn, mission
from spart_uq.numerics.rows import Law, Rows, State

#: how far either side of a boundary the rows sit (relative); far above rounding
EPS = 1e-7


def nominal_rows(n, **cols):
    """n rows of the nominal SPART (gravity straight down, I the default a mu M), with
    ``cols`` replaced, as simulate builds them (mu, gs and V_opt derived)."""
    P = Rows({k: np.full(n, float(v)) for k, v in model.NOMINAL.items()})
    P.update({k: np.broadcast_to(np.asarray(v, float), (n,)).copy() for k, v in cols.items()})
    P["I"] = np.full(n, np.nan)
    P["mu"] = model.friction_arm(P.mu0, P.D, np.deg2rad(P.beta_deg))
    P["gs"] = np.full(n, model.G_EARTH)
    P["V_opt"] = model.v_opt_poncelet(P.F0, P.B)
    return P


def rest(n, omega=0.0):
    """The state at the start of a burn at depth 0."""
    return State(np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, float(omega)))


def targets(top):
    """Values just either side of 1, 2, 4, ..., 2^top, and 0.5 (no doubling)."""
    powers = 2.0 ** np.arange(top + 1)
    return np.concatenate([[0.5], powers * (1 - EPS), powers * (1 + EPS)])


def counts(base, cap, values):
    """The documented rule: base steps, doubled once for each power of 2 that ``values``
    exceeds, at most ``cap`` times."""
    return base * 2 ** np.clip(np.ceil(np.log2(np.maximum(values, 1.0))), 0, cap).astype(int)


def record_step_groups(monkeypatch):
    """The per-row step counts the burn hands to step_groups, call by call."""
    seen, real = [], burn.step_groups

    def spy(steps):
        seen.append(np.array(steps))
        return real(steps)

    monkeypatch.setattr(burn, "step_groups", spy)
    return seen


def start_drag(law, P, omega):
    """The drag at the burn's start (depth 0, so alpha does not enter) [N]."""
    if law.spin == "none":
        return P.F0 + P.B * P.V_opt ** 2
    return model.spin_drag(P.V_opt, omega, 0.0, P.F0, P.B, P.a, P.b, P.Delta, 0.0,
                           P.b1, P.omega1)


# --------------------------------------------------------------------------
# burn_rk: N_BURN steps, doubled for each power of 2 of alpha times the burn's length
# --------------------------------------------------------------------------

def burn_rows(spin):
    """Rows at each boundary of burn_rk's count (alpha set from the wanted alpha L), in
    soils and motors that differ (k_rot, I_sp, M_ch, M0), and one whose net force at the
    start is 0.5 N (its length is 1/0.5 N, not 1/1 N)."""
    want = np.append(targets(6), 3.0)            # 2^6 is past the cap of 32x
    n = want.size
    i = np.arange(n)
    P = nominal_rows(n, k_rot=0.02 + 0.01 * (i % 4), I_sp=2400.0 + 50.0 * (i % 3),
                     M0=400.0 + 20.0 * (i % 5))
    M_ch = 5.0 + 2.0 * (i % 7)
    law = Law(spin, True)
    F = start_drag(law, P, 0.0)
    P.M0[-1] = (F[-1] - 0.5) / P.gs[-1]        # the last row: F - M g s = 0.5 N
    length = (1.0 - P.k_rot) * P.I_sp * P.V_opt * M_ch / (F - P.M0 * P.gs)
    P["alpha"] = want / length
    return law, P, M_ch, want


@pytest.mark.parametrize("spin", ["none", "dynamic"])
def test_burn_rk_doubles_its_steps_at_each_power_of_2_of_alpha_times_the_length(
        spin, monkeypatch):
    # length = (1 - k_rot) I_sp V_opt M_ch / (F - M g s) at the starting drag: the depth
    # of the burn at that drag (burn_closed's C M_ch / net); dynamic spin at rest, which
    # cannot restart (kappa < mu), so its drag is that of omega = 0
    law, P, M_ch, want = burn_rows(spin)
    n = want.size
    seen = record_step_groups(monkeypatch)
    out, ok = burn.burn_rk(law, P, rest(n), P.M0, P.M0 - M_ch)
    np.testing.assert_array_equal(seen[0], counts(burn.N_BURN, 5, want))
    assert ok.dtype == bool and ok.all()
    # the counts are the ones used: each row is _burn_rk at its count
    for k in np.unique(seen[0]):
        rows = np.flatnonzero(seen[0] == k)
        one, ok1, kinked = burn._burn_rk(law, P.take(rows), rest(n).take(rows),
                                         P.M0[rows], P.M0[rows] - M_ch[rows], int(k))
        np.testing.assert_array_equal(out.x[rows], one.x)
        np.testing.assert_array_equal(out.t[rows], one.t)
        assert not kinked.any()
    np.testing.assert_array_equal(out.omega, 0.0)
    np.testing.assert_array_equal(out.V, P.V_opt)


def test_a_burn_whose_net_force_is_not_positive_is_flagged():
    # F - M g s of 0.5 N, exactly 0 and -0.5 N at the start (M0 a power of 2, so that
    # M0 (F / M0) is F): the thrust holding V_opt, (F - M g s)/(1 - k_rot), is positive
    # only in the first; the others' numbers are replaced by the caller
    P = nominal_rows(3, M0=4096.0)
    F = model.poncelet_drag(P.V_opt, P.F0, P.B)
    P["gs"] = (F - np.array([0.5, 0.0, -0.5])) / P.M0
    assert P.M0[1] * P.gs[1] == F[1]
    law = Law("none", True)
    with np.errstate(divide="ignore", invalid="ignore"):
        _, _, ok_closed = burn.burn_closed(law, P, np.zeros(3), P.M0, P.M0 - 1.0)
        P["alpha"] = np.full(3, 0.01)
        _, ok = burn.burn_rk(law, P, rest(3), P.M0, P.M0 - 1.0)
    for got in (ok_closed, ok):
        assert got.dtype == bool
        np.testing.assert_array_equal(got, [True, False, False])


# --------------------------------------------------------------------------
# _burn_spin_steps: N_SPIN steps, doubled while alpha times the depth per step exceeds
# BURN_SPIN_ALPHA_DX
# --------------------------------------------------------------------------

def spin_rows():
    """Rows at each boundary of _burn_spin_steps' count, half where the spin-down's bound
    V I omega / moment is the shorter, half where the burn's length is; one with a
    braking moment of 0.5 N m and one with a net force of 0.5 N, each the shorter."""
    want = targets(7)                        # 2^7 is past the cap of 64x
    n = want.size + 2
    i = np.arange(n)
    P = nominal_rows(n, k_rot=0.02 + 0.01 * (i % 3), I_sp=2400.0 + 50.0 * (i % 3),
                     M0=400.0 + 20.0 * (i % 5))
    omega = 150.0 + 10.0 * (i % 4)
    spin_short = i % 2 == 0
    M_ch = np.where(spin_short, 300.0, 0.05)  # the burn's length long or short
    # row n-2: k_rot so that the braking moment mu F - kappa (F - M g s) is 0.5 N m (and
    # a slow spin, so that V I omega / moment stays the shorter)
    omega[-2] = 2.0
    F = start_drag(Law("dynamic", True), P, omega)
    kappa = (P.mu[-2] * F[-2] - 0.5) / (F[-2] - P.M0[-2] * P.gs[-2])
    P.k_rot[-2] = 2 * kappa / (P.D[-2] + 2 * kappa)
    spin_short[-2], M_ch[-2] = True, 300.0
    # row n-1: M0 so that F - M g s is 0.5 N
    P.M0[-1] = (F[-1] - 0.5) / P.gs[-1]
    spin_short[-1], M_ch[-1] = False, 1e-6
    want = np.append(want, [3.0, 3.0])
    return P, omega, M_ch, spin_short, want


def test_burn_spin_steps_double_at_each_power_of_2_of_alpha_times_the_depth_per_step():
    P, omega, M_ch, spin_short, want = spin_rows()
    law = Law("dynamic", True)
    F = start_drag(law, P, omega)
    net = F - P.M0 * P.gs
    kappa = P.k_rot * P.D / (2 * (1 - P.k_rot))
    moment = P.mu * F - kappa * net          # Eqs. (2)-(4) with R = net / (1 - k_rot)
    span = P.V_opt * P.a * P.mu * P.M0 * omega / moment
    length = (1.0 - P.k_rot) * P.I_sp * P.V_opt * M_ch / net
    assert np.all(moment > 0) and np.all(net > 0)
    assert np.array_equal(span < length, spin_short)   # both bounds are exercised
    np.testing.assert_allclose(moment[-2], 0.5, rtol=1e-6)
    np.testing.assert_allclose(net[-1], 0.5, rtol=1e-6)
    per_step = np.minimum(span, length) / (burn.N_SPIN * burn.BURN_SPIN_ALPHA_DX)
    P["alpha"] = want / per_step
    zero = np.zeros_like(omega)
    steps = burn._burn_spin_steps(law, P, State(zero, zero, zero, omega), P.M0, P.M0 - M_ch)
    np.testing.assert_array_equal(steps, counts(burn.N_SPIN, 6, want))


# --------------------------------------------------------------------------
# The matched burn's paths: closed form, RK4 in M, the spin-down first, the hold
# --------------------------------------------------------------------------

def soft_rows(n, **cols):
    """Rows in soft soil (F0 = 5000 N, B = 2) burning 400 kg of 533: the net force
    F - M g s grows 1.8-fold over the burn, so the RK4 pass of N_BURN steps is 5e-9 off
    the closed form and a row sent down the wrong path shows at the stored 1e-12."""
    return nominal_rows(n, F0=5000.0, B=2.0, **cols)


def assert_path(got, want, other):
    """``got`` is ``want`` (to the ulps of a regrouped block) and ``other``, the path not
    taken, would have differed by over 1e-10 (relative)."""
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=0.0)
    assert np.all(np.abs(other / want - 1.0) > 1e-10)


@pytest.mark.parametrize("spin", ["none", "constant"])
def test_matched_burn_with_a_fixed_spin_is_the_closed_form(spin):
    # whatever the motor's arm (kappa above mu in rows 1 and 2: a dynamic spin would
    # restart), alpha = 0 and a fixed spin make the drag constant
    P = soft_rows(3, k_rot=[0.03, 0.3, 0.3])
    law, M_ch = Law(spin, True), 400.0
    omega = P.omega0 if spin == "constant" else np.zeros(3)
    st = State(P.V_opt.copy(), np.zeros(3), np.zeros(3), omega.copy())
    out, ok = burn.burn_matched(law, P, st, P.M0, P.M0 - M_ch)
    L, T, _ = burn.burn_closed(law, P, omega, P.M0, P.M0 - M_ch)
    rk, _ = burn.burn_rk(law, P, st, P.M0, P.M0 - M_ch)
    assert_path(out.x, L, rk.x)
    assert_path(out.t, T, rk.t)
    np.testing.assert_array_equal(out.omega, omega)
    assert ok.all()


def test_matched_burn_with_routhian_spin_and_a_given_inertia_is_rk4():
    # I given: Routh's omega = mu M V / I falls with M, so the drag is not constant
    P = soft_rows(2)
    P["I"] = np.full(2, 3.0)
    law, st = Law("routh", True), rest(2)
    out, _ = burn.burn_matched(law, P, st, P.M0, P.M0 - 400.0)
    rk, _ = burn.burn_rk(law, P, st, P.M0, P.M0 - 400.0)
    L, _, _ = burn.burn_closed(law, P, np.zeros(2), P.M0, P.M0 - 400.0)
    assert_path(out.x, rk.x, L)


def test_matched_burn_with_dynamic_spin_takes_each_rows_path():
    # 0: at rest, cannot restart (kappa < mu): closed form at omega = 0;
    # 1, 4: spinning (0.5 and 100 rad/s), cannot restart: RK4 in omega to the stop, then
    #       the closed form from there; 2, 3: kappa > mu, spin 0.5 and 0: RK4 in M
    P = soft_rows(5, k_rot=[0.03, 0.03, 0.3, 0.3, 0.03])
    omega = np.array([0.0, 0.5, 0.5, 0.0, 100.0])
    zero = np.zeros(5)
    st = State(P.V_opt.copy(), zero, zero.copy(), omega)
    law, M_stop = Law("dynamic", True), P.M0 - 400.0
    np.testing.assert_array_equal(burn.spin_cannot_rise_in_burn(P), [1, 1, 0, 0, 1])
    out, ok = burn.burn_matched(law, P, st, P.M0, M_stop)
    assert ok.all()
    rk, _ = burn.burn_rk(law, P, st, P.M0, M_stop)
    L, T, _ = burn.burn_closed(law, P, zero, P.M0, M_stop)
    assert_path(out.x[[0]], L[[0]], rk.x[[0]])
    assert_path(out.x[[2, 3]], rk.x[[2, 3]], L[[2, 3]])
    np.testing.assert_array_equal(out.omega[[2, 3]], rk.omega[[2, 3]])
    assert np.all(rk.omega[[2, 3]] > 0)
    down = np.array([1, 4])
    s1, M1 = burn._burn_spin_down(law, P.take(down), st.take(down), P.M0[down], M_stop[down])
    assert np.all(M1 > M_stop[down])              # the spin stops before burn-out
    L1, T1, _ = burn.burn_closed(law, P.take(down), zero[down], M1, M_stop[down])
    assert_path(out.x[down], s1.x + L1, rk.x[down])
    np.testing.assert_allclose(out.t[down], s1.t + T1, rtol=1e-14)
    np.testing.assert_array_equal(out.omega[[0, 1, 4]], 0.0)


def hold_rows():
    """The nominal SPART at the start of a matched burn with dynamic spin: (a) at rest,
    braked (kappa < mu); (b) at 100 rad/s, braked: stops about a quarter into the burn;
    (c) at rest, k_rot so that the spin's acceleration is 0.5 rad/s^2 at the start (the
    net moment grows as the mass falls: it spins up); (d) at 0.5 rad/s, braked: stops
    within the first step."""
    P = nominal_rows(4)
    F = start_drag(Law("dynamic", True), P, 0.0)
    net = F - P.M0 * P.gs
    I = P.a * P.mu * P.M0
    c = 2.0 * (P.mu[2] * F[2] + 0.5 * I[2]) / (net[2] * P.D[2])   # k_rot / (1 - k_rot)
    P.k_rot[2] = c / (1.0 + c)
    zero = np.zeros(4)
    return P, State(P.V_opt.copy(), zero, zero.copy(), np.array([0.0, 100.0, 0.0, 0.5]))


def test_rk4_pass_of_a_matched_burn_holds_a_stopped_spin_and_flags_the_kink():
    P, st = hold_rows()
    law = Law("dynamic", True)
    F = start_drag(law, P, st.omega)
    acc = model.spin_acceleration(P.a * P.mu * P.M0, F, (F - P.M0 * P.gs) / (1 - P.k_rot),
                                  P.mu, P.k_rot, P.D)
    np.testing.assert_allclose(acc[2], 0.5, rtol=1e-9)
    assert acc[0] < 0 and acc[1] < 0 and acc[3] < 0
    M_stop = P.M0 - P.M_ch
    out, ok, kinked = burn._burn_rk(law, P, st, P.M0, M_stop, burn.N_BURN)
    # (a) held throughout: no kink, the spin 0, the depth that of the closed form
    # (RK4's error here is 2e-13); (b), (d) held after their stop: a kink; (c) never held
    np.testing.assert_array_equal(kinked, [False, True, False, True])
    np.testing.assert_array_equal(out.omega[[0, 1, 3]], 0.0)
    assert out.omega[2] > 1.0
    L, T, _ = burn.burn_closed(law, P.take([0]), np.zeros(1), P.M0[:1], M_stop[:1])
    np.testing.assert_allclose(out.x[:1], L, rtol=1e-11)
    np.testing.assert_allclose(out.t[:1], T, rtol=1e-11)
    assert ok.all()
    # burn_rk redoes the kinked rows (b), (d) alone, their stop an end point; (a), (c) stay
    whole, _ = burn.burn_rk(law, P, st, P.M0, M_stop)
    redo, done = burn._burn_switching(law, P.take([1, 3]), st.take([1, 3]), P.M0[[1, 3]],
                                      M_stop[[1, 3]], np.full(2, burn.N_BURN))
    assert done.all()
    for f in ("t", "x", "omega"):
        got, first = getattr(whole, f), getattr(out, f)
        np.testing.assert_array_equal(got[[0, 2]], first[[0, 2]])
        np.testing.assert_array_equal(got[[1, 3]], getattr(redo, f))
    np.testing.assert_array_equal(whole.omega[[1, 3]], 0.0)
    assert abs(whole.x[1] / out.x[1] - 1.0) > 1e-12   # the redo moved it


# --------------------------------------------------------------------------
# coast_steps: N_COAST steps, doubled for each power of 3 of alpha L / COAST_ALPHA_L
# --------------------------------------------------------------------------

def test_coast_steps_double_at_each_power_of_3_of_alpha_times_poncelets_depth():
    from spart_uq.numerics import coast
    want = np.concatenate([[0.5], 3.0 ** np.arange(6) * (1 - EPS),
                           3.0 ** np.arange(6) * (1 + EPS)])      # 3^5 is past the cap
    n = want.size
    i = np.arange(n)
    P = nominal_rows(n, B=5.0 + 5.0 * (i % 3), M0=300.0 + 40.0 * (i % 4))
    # every fifth row: F0 below M g s, so F0' is |F0 - M g s| (a coast that the soil
    # does not stop; its steps are counted all the same)
    P.F0[i % 5 == 1] = 0.5 * P.M0[i % 5 == 1] * P.gs[i % 5 == 1]
    P.F0[-3] = P.M0[-3] * P.gs[-3] + 0.5     # F0' = 0.5 N (not 1 N), at 3^3 (1 + EPS)
    V_hi, v_lo = 100.0 + 30.0 * (i % 6), np.where(i % 2 == 0, 0.0, 20.0)
    F0p = np.abs(P.F0 - P.M0 * P.gs)
    L = P.M0 / (2 * P.B) * np.log((F0p + P.B * V_hi ** 2) / (F0p + P.B * v_lo ** 2))
    P["alpha"] = want * coast.COAST_ALPHA_L / L
    steps = coast.coast_steps(P, P.M0, V_hi, v_lo)
    doublings = np.clip(np.ceil(np.log(np.maximum(want, 1.0)) / np.log(3.0)), 0, 4)
    np.testing.assert_array_equal(steps, coast.N_COAST * 2 ** doublings.astype(int))
    assert steps.dtype.kind == "i"


# --------------------------------------------------------------------------
# mission.py: each row its own mission; the closed-form block's flags and paths
# --------------------------------------------------------------------------

#: one block of rows down every path of the mission: closed form; alpha > 0 (two rows);
#: entry below V_opt, climbing to it at R = 80 kN; entry below V_opt never reached (R
#: cannot beat the drag there, or the propellant is spent first: three rows, so that a
#: wrong broadcast between the two kinds is not overwritten); no propellant; half a
#: kilogram; a spin outlasting the coast to V_opt (dynamic: tier -1); slower and no spin
#: at entry; a soil that holds the burnt-out mass but not the entry mass (NO_STOP)
MIXED = [dict(), dict(alpha=0.003), dict(alpha=0.01), dict(V_ent=40.0, R=8e4),
         dict(V_ent=30.0), dict(V_ent=30.0, M_ch=0.05),
         dict(V_ent=20.0, M_ch=0.05), dict(M_ch=0.0), dict(M_ch=0.5),
         dict(V_ent=50.0, omega0=300.0), dict(omega0=30.0), dict(omega0=0.0),
         dict(F0=5150.0)]


@pytest.mark.parametrize("engine", ["matched", "constant_thrust"])
@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_each_row_of_a_mixed_block_is_its_own_mission(spin, engine):
    # every result is a function of its row alone (rows.py): a block of rows down
    # different paths gives each row the numbers it gets alone, bit for bit
    df = pd.DataFrame([{**model.NOMINAL, **r} for r in MIXED])
    whole = simulate(df, spin=spin, engine=engine)
    for i in range(len(df)):
        alone = simulate(df.iloc[[i]], spin=spin, engine=engine)
        for k in whole.columns:
            np.testing.assert_array_equal(whole[k].to_numpy()[i], alone[k].to_numpy()[0],
                                          err_msg=f"row {i}, {k}")
    want = ["ok"] * (len(MIXED) - 1) + [mission.NO_STOP]
    assert list(whole.status.astype(str)) == want


def test_closed_missions_burn_any_propellant_and_flag_the_entry_masss_coast():
    # rows: M_ch = 0.5 kg, 0 and the nominal 18 kg; F0 between (M0 - M_ch) g s and
    # M0 g s: the soil stops the burnt-out mass, not the entry mass (L_in)
    P = nominal_rows(4, M_ch=[0.5, 0.0, 18.0, 18.0], F0=[27514.68] * 3 + [5150.0])
    P["V_opt"] = model.v_opt_poncelet(P.F0, P.B)
    law = Law("none", True)
    out = mission.solve(law, "matched", P)
    assert out["status"].dtype == np.int8
    np.testing.assert_array_equal(out["status"], [0, 0, 0, mission.STATUS.index(mission.NO_STOP)])
    L, T, _ = burn.burn_closed(law, P, np.zeros(4), P.M0, P.M0 - P.M_ch)
    np.testing.assert_allclose(out["L_ps"][[0, 2]], L[[0, 2]], rtol=1e-15)
    np.testing.assert_allclose(out["T_ps"][[0, 2]], T[[0, 2]], rtol=1e-15)
    assert out["L_ps"][1] == 0.0 and out["T_ps"][1] == 0.0 and out["L_ps"][0] > 0.0
    assert np.isnan(out["L_tot"][3])


def test_a_spin_outlasting_the_coast_to_v_opt_takes_the_general_solver():
    # dynamic spin, alpha = 0, entry 0.01 m/s above V_opt: the spin-down (about 1 ms from
    # 0.5 rad/s) outlasts the coast to V_opt, so the spin is still turning at ignition
    from spart_uq.numerics.kernels import spin_down_at_entry
    law = Law("dynamic", True)
    P = nominal_rows(2, omega0=[0.5, 0.0])
    P["V_opt"] = mission.v_opt_numeric(law, P)
    P["V_ent"] = P.V_opt + 0.01
    tier, _, _ = spin_down_at_entry(P)
    assert tier[0] == -1
    for i in range(2):
        Q = P.take([i])
        out, general = mission.solve(law, "matched", Q), mission._solve_general(law, "matched", Q)
        for k in mission.OUTPUTS:
            np.testing.assert_allclose(out[k], general[k], rtol=1e-15, err_msg=k)
        if i == 0:    # the closed form from the entry, as if the spin had stopped there
            closed = mission._closed_from_rest_of_spin(law, "matched", Q, Q.V_ent, np.zeros(1))
            assert abs(closed["L_tot"][0] / out["L_tot"][0] - 1.0) > 1e-12


# --------------------------------------------------------------------------
# thrust_collocation.py
# --------------------------------------------------------------------------

@pytest.mark.parametrize("spin", [False, True])
def test_fixed_thrust_burn_of_no_rows_is_empty(spin):
    # a block with no row (burn_thrust's selection may be empty) takes no step
    from spart_uq.numerics.thrust_collocation import fixed_thrust_burn
    V, L, fine = fixed_thrust_burn(np.zeros(0), 533.0, 0.94, 19.2, 48.8e3, 9.81, 27514.68,
                                   11.087, 1.2, 599.32, 599.32, spin)
    assert V.shape == L.shape == fine.shape == (0,)
    assert fine.dtype == bool


def _drag_slope(V, F0, B, p, c, Delta, spin):
    """dF/dV of F = F_V (V + Delta)/(p V + c) (F_V = F0 + B V^2), or of F_V alone."""
    FV, dFV = F0 + B * V * V, 2.0 * B * V
    if not spin:
        return dFV
    q = p * V + c
    return (dFV * (V + Delta) + FV) / q - FV * (V + Delta) * p / (q * q)


@pytest.mark.parametrize("spin", [False, True])
def test_relaxation_time_is_the_mass_over_the_drags_slope(spin):
    from spart_uq.numerics.thrust_collocation import relaxation_time
    # rows: the thrust's terminal speed above the start; a start above it; a thrust
    # below F0 (no terminal speed), from 0.1 m/s (under sqrt(1 / B)) and from 0.01 m/s
    # (a slope under 1 N s/m, Poncelet's); from rest (Poncelet's slope 0: NaN)
    M0, gs, F0, B, p, c, Delta = 533.0, 9.81, 27514.68, 11.087, 1.2, 610.0, 599.32
    V0 = np.array([40.0, 120.0, 0.1, 0.01, 0.0])
    P0 = np.array([80e3, 80e3, 1e3, 1e3, 1e3])
    tau = relaxation_time(M0, V0, P0, gs, F0, B, p, c, Delta, spin)
    V_term = np.sqrt(np.maximum(P0 + M0 * gs - F0, 0.0) / B)
    assert V_term[0] > V0[0] and V_term[1] < V0[1] and np.all(V_term[2:] == 0)
    slope = _drag_slope(np.maximum(V0, V_term), F0, B, p, c, Delta, spin)
    want = np.where(slope > 0, M0 / np.where(slope > 0, slope, 1.0), np.nan)
    np.testing.assert_allclose(tau, want, rtol=1e-12)
    if not spin:
        assert 0 < slope[3] < 1 and slope[4] == 0 and np.isnan(tau[4])


def test_the_burns_last_step_ends_at_its_time():
    # burn_mesh's steps (j of the table, then equal ones) are summed in floating point;
    # the last is T - t, so that every row ends at T exactly
    from spart_uq.numerics import thrust_collocation as tc
    k = 40
    T = np.linspace(0.05, 3.0, k)
    V0, M0, m, P0, gs = np.full(k, 50.0), 533.0, 19.2, 48.8e3, 9.81
    consts = [np.full(k, v) for v in (M0, m, P0, gs, 27514.68, 11.087, 1.2, 610.0, 599.32)]
    tau = tc.relaxation_time(consts[0], V0, *consts[2:], True)
    j, hu, n = tc.burn_mesh(T, tau)
    V, t, L, big = V0.copy(), np.zeros(k), np.zeros(k), np.zeros(k)
    tc._numpy_pass(V, t, L, tau, j, hu, T, n, *consts, True, big)
    np.testing.assert_array_equal(t, T)
    summed = np.zeros(k)                    # the steps alone, added up, do not
    for step in range(n.max()):
        summed += np.where(step >= n, 0.0, np.where(step < j, tau * tc.STEPS[min(step, 13)], hu))
    assert np.any(summed != T)


def test_a_matched_burn_needing_negative_thrust_after_the_climb_is_flagged():
    # test_simulate_validation.py's case (Routh's spin with I = 0.01 kg m^2: the drag
    # falls with speed): the climb from 20 m/s reaches V_opt, where the drag is below the
    # weight, so holding V_opt needs R < 0; the row beside it (I = 1) is fine
    rows = pd.DataFrame([{**model.NOMINAL, "V_ent": 20.0, "I": I, "M0": 1000.0, "M_ch": 300.0}
                         for I in (0.01, 1.0)])
    out = simulate(rows, spin="routh", engine="matched")
    assert list(out.status.astype(str)) == [mission.NEG_THRUST, "ok"]


# --------------------------------------------------------------------------
# coast.py
# --------------------------------------------------------------------------

def test_the_coasting_invariant_gives_the_spin_and_holds_it_at_0():
    # (1)-(3) while coasting: I omega - mu M V + mu M g s t is constant, so from (V0, t0,
    # omega0): omega = omega0 + mu M ((V - V0) - g s (t - t0)) / I, and 0 once stopped
    from spart_uq.numerics import coast
    P = nominal_rows(1)
    M = P.M0
    I = P.a * P.mu * M
    s0 = State(np.array([100.0]), np.array([0.2]), np.array([3.0]), np.array([5.0]))
    w = coast._coast_invariant(P, M, s0)
    rate = P.mu[0] * M[0] / I[0]                     # d omega / dV at fixed t [rad/m]
    free = []
    for V, t in [(100.0, 0.2), (99.9, 0.2), (99.5, 0.25), (90.0, 0.3)]:
        free.append(5.0 + rate * ((V - 100.0) - P.gs[0] * (t - 0.2)))
        np.testing.assert_allclose(w(np.array([V]), np.array([t])), [max(free[-1], 0.0)],
                                   rtol=1e-12)
    assert 0.0 < free[2] < 1.0 and free[3] < 0.0     # a slow spin, and a stopped one


def test_poncelet_coasts_stop_only_where_f0_exceeds_the_weight():
    # F0' = F0 - M g s of 0.5 N, exactly 0 (M a power of 2) and -0.5 N: only the first
    # soil stops the penetrator (Poncelet's drag at rest is F0)
    from spart_uq.numerics import coast
    P = nominal_rows(3)
    M = np.full(3, 4096.0)
    P["gs"] = (P.F0 - np.array([0.5, 0.0, -0.5])) / M
    assert P.F0[1] - M[1] * P.gs[1] == 0.0
    G, ok = coast.closed_antiderivative(Law("none", True), P, M, np.zeros(3), np.full(3, 50.0))
    np.testing.assert_array_equal(ok, [True, False, False])
    # and the depth of the first: M/(2B) ln((F0' + B V^2) / F0')
    np.testing.assert_allclose(G.between(np.full(3, 50.0), np.zeros(3))[0],
                               M[0] / (2 * P.B[0]) * np.log1p(P.B[0] * 2500.0 / 0.5), rtol=1e-9)


def test_burn_mesh_counts_steps_in_integers():
    # the kernel takes n as an integer array (numba types it so)
    from spart_uq.numerics import thrust_collocation as tc
    T, tau = np.array([1.0, 0.3, 40.0]), np.array([0.05, 0.2, 0.01])
    j, hu, n = tc.burn_mesh(T, tau)
    assert n.dtype == np.int64 and j.dtype.kind == "i"
    np.testing.assert_array_equal(n, j + np.maximum(np.ceil((T - tau * tc.THETA[j]) / (T / 4)), 1))


def test_the_burns_loops_are_compiled_as_functions_and_only_the_step_inlined():
    # what _kernel registers with numba: the step's functions inlined into the row loop
    # (it vectorises), the loops themselves not (inlining them too multiplied numba's
    # first compilation; docs/benchmarks.md, session 7)
    from spart_uq.numerics import thrust_collocation as tc
    assert {fn.__name__: inline for fn, inline in tc._JITABLE} == {
        "drag_and_slope": True, "_newton": True, "radau_step": True, "_mesh_step": True,
        "_rows_pass": False, "_tile_pass": False}

    def f():
        pass

    def g():
        pass

    n = len(tc._JITABLE)
    try:
        assert tc._jitable(f) is f and tc._jitable(inline=False)(g) is g
        assert tc._JITABLE[n:] == [(f, True), (g, False)]
    finally:
        del tc._JITABLE[n:]
