"""Tier 1/3: the accuracy contract outside the paper's nominal ranges.

Points of an independent audit (large k_rot, alpha or omega0, very slow entry),
each once a defect: every depth and time must be within 1e-6 (relative) of the
solve_ivp reference (DOP853, rtol 1e-11, event location), as in
tests/test_accuracy.py.  Where the defect was the reference's own (a frozen spin
or a resting penetrator that never moved again), the reference is also checked
against the auditor's separate solve_ivp integrator of MODEL.md, to 1e-8.
"""
import pandas as pd
import pytest

from spart_uq import model, simulate
from spart_uq.numerics.rows import NO_STOP
from spart_uq.numerics.reference import reference_mission

from _reference_check import check

def test_matched_burn_spin_down_in_strengthening_soil():
    # Dynamic spin falling during a matched burn, alpha = 0.023 /m: alpha x grows
    # by 4.5 over the spin-down; 12 RK4 steps in omega left L_ps 7.4e-6 off.
    p = pd.DataFrame({
        'F0': [16511.574], 'B': [7.3924632], 'mu0': [0.16827610], 'a': [0.27015303],
        'b': [0.15846872], 'Delta': [693.02912], 'omega0': [383.82163], 'V_ent': [7.5488902],
        'M0': [542.99158], 'k_rot': [0.10992080], 'alpha': [0.023272201],
        'theta_deg': [86.243784], 'R': [68449.258], 'omega1': [108.65746], 'M_ch': [251.06673]})
    check(p, "dynamic", "matched", gravity=False)


def test_thrust_spin_down_after_slow_entry():
    # Entry at 20 m/s, fixed thrust: the speed climbs fast while the spin falls.
    # RK4 in omega took its longest time steps there (2.2e-5 off, 2.6e-5 at
    # alpha = 0); the spin-down is now stepped in t and cut where omega = 0.
    row = {'F0': 25474.191, 'B': 10.082145, 'mu0': 0.23960505, 'a': 0.35592029,
           'b': 0.21843641, 'Delta': 667.48710, 'omega0': 580.08610, 'V_ent': 20.143415,
           'M0': 493.39852, 'k_rot': 0.037254455, 'alpha': 0.0098961459, 'theta_deg': 89.136094,
           'R': 78870.823, 'omega1': 159.41608, 'M_ch': 67.215822}
    p = pd.DataFrame([row, {**row, 'alpha': 0.0}])
    check(p, "dynamic", "constant_thrust")


def test_thrust_spin_down_in_test_like_ranges():
    # Entries below 4 m/s, alpha = 0.005: 4.2e-6 and 5.3e-6 off before.
    p = pd.DataFrame({
        'F0': [31681.22967, 31530.23021], 'B': [10.39412, 11.33731], 'V_ent': [1.40424, 3.83223],
        'M0': [354.91889, 441.16838], 'mu0': [0.10533, 0.13203], 'Delta': [600.17902, 749.20498],
        'a': [0.33927, 0.34033], 'b': [0.24272, 0.27564], 'omega0': [402.62693, 267.02102],
        'alpha': [0.005, 0.005], 'theta_deg': [58.32072, 51.34121], 'k_rot': [0.04361, 0.03977],
        'R': [53064.14591, 76280.21819], 'M_ch': [144.51702, 141.76059]})
    for engine in ("matched", "constant_thrust"):
        check(p, "dynamic", engine, gravity=False)


@pytest.mark.parametrize("spin, engine, gravity, row", [
    ("none", "constant_thrust", False, {
        'F0': 24551.824, 'B': 7.5134593, 'mu0': 0.28264611, 'a': 0.16356839, 'b': 0.16615862,
        'Delta': 742.01908, 'omega0': 357.42942, 'V_ent': 498.36807, 'M0': 577.60332,
        'k_rot': 0.25508890, 'alpha': 0.027582104, 'theta_deg': 75.974127, 'R': 35350.876,
        'omega1': 117.47411, 'M_ch': 24.124442}),
    ("constant", "matched", True, {
        'F0': 19954.585, 'B': 11.242857, 'mu0': 0.19568938, 'a': 0.38290188, 'b': 0.12344724,
        'Delta': 844.60279, 'omega0': 298.30309, 'V_ent': 477.49073, 'M0': 456.26084,
        'k_rot': 0.24041122, 'alpha': 0.029837609, 'theta_deg': 52.880794, 'R': 33496.028,
        'omega1': 177.02006, 'M_ch': 0.0}),
    ("routh", "matched", False, {
        'F0': 19136.751, 'B': 7.6630835, 'mu0': 0.066940001, 'a': 0.31201889, 'b': 0.12804009,
        'Delta': 771.34833, 'omega0': 392.40018, 'V_ent': 440.57489, 'M0': 484.54852,
        'k_rot': 0.29271175, 'alpha': 0.022031179, 'theta_deg': 66.204196, 'R': 68742.179,
        'omega1': 28.607333, 'M_ch': 0.0}),
])
def test_coast_in_fast_strengthening_soil(spin, engine, gravity, row):
    # alpha = 0.02-0.03 /m from 440-500 m/s: alpha L = 2-2.8 over the coast; 24
    # RK4 steps in psi left 1.3-2.0e-6 (the count now grows with alpha L).
    check(pd.DataFrame([row]), spin, engine, gravity=gravity)


# fixed thrust, k_rot = 0.26: the penetrator stalls, spins up at rest, moves again
STALL_RESTART = {
    'F0': 22406.586814186674, 'B': 8.960575838149339, 'mu0': 0.15121671997037933,
    'a': 0.1982747736123336, 'b': 0.2399169494805952, 'Delta': 572.9200893221296,
    'omega0': 352.9964675715034, 'V_ent': 76.52673942200875, 'M0': 440.7680557014254,
    'k_rot': 0.2573013216116424, 'alpha': 0.021082514672623832, 'theta_deg': 48.4886724702864,
    'R': 37551.46234911252, 'omega1': 120.86611669411651, 'M_ch': 131.39033571140018}


def test_reference_moves_a_resting_penetrator_again():
    # The reference never released a penetrator at rest: L_ps 35.720 m.  The
    # auditor's integrator (rtol 1e-13) gives 36.4424837 m.
    out = simulate(pd.DataFrame([STALL_RESTART]), spin="dynamic", engine="constant_thrust",
                   gravity=False)
    ref = reference_mission(STALL_RESTART, V_opt=out.V_opt.iloc[0], spin="dynamic",
                            engine="constant_thrust", gravity=False)
    assert ref["L_ps"] == pytest.approx(36.4424837048, rel=1e-8)
    assert ref["L_v0"] == pytest.approx(0.0211371548807, rel=1e-6)


def test_thrust_stall_and_restart():
    # The stall and the restart were kinks inside time steps (L_ps -0.57 %); the
    # second row (5.3e-3 off) stalls and restarts at a larger depth.
    second = {'F0': 36086.523, 'B': 6.3192672, 'mu0': 0.22873011, 'a': 0.28306492,
              'b': 0.25026760, 'Delta': 347.27617, 'omega0': 540.21052, 'V_ent': 144.40733,
              'M0': 598.02735, 'k_rot': 0.28093566, 'alpha': 0.0, 'theta_deg': 36.915236,
              'R': 32477.576, 'omega1': 59.953442, 'M_ch': 389.77802}
    check(pd.DataFrame([STALL_RESTART]), "dynamic", "constant_thrust", gravity=False)
    check(pd.DataFrame([second]), "dynamic", "constant_thrust")


# matched burn, k_rot = 0.16 with gravity: the net moment turns positive mid-burn
SPIN_RESTART = {
    'F0': 16196.820733910645, 'B': 15.32226592047617, 'mu0': 0.17352255891473606,
    'a': 0.21037144890912254, 'b': 0.29230195640804035, 'Delta': 521.8740395971975,
    'omega0': 547.2882971367325, 'V_ent': 405.42873193723557, 'M0': 592.4419439379371,
    'k_rot': 0.1607273325621771, 'alpha': 0.0, 'theta_deg': 63.909921821158505,
    'R': 56134.203811755855, 'b1': 0.11118347301449405, 'omega1': 189.62805387100127,
    'M_ch': 333.7044697178871}


def test_reference_restarts_a_frozen_spin():
    # The reference froze the spin for good: L_ps 886.112 m; the auditor's
    # integrator gives 888.358619 m.
    out = simulate(pd.DataFrame([SPIN_RESTART]), spin="dynamic")
    ref = reference_mission(SPIN_RESTART, V_opt=out.V_opt.iloc[0], spin="dynamic")
    assert ref["L_ps"] == pytest.approx(888.358618794, rel=1e-8)
    assert ref["T_ps"] == pytest.approx(27.3234119614, rel=1e-8)


def test_matched_burn_spin_restart():
    # The restart was a kink inside an RK4 step in M: 2.3e-6 off (L_v0 4.9e-6).
    check(pd.DataFrame([SPIN_RESTART]), "dynamic", "matched")


def test_thrust_spin_restart():
    # Spin frozen at ignition under a fixed thrust with k_rot = 0.19-0.25: the
    # drag falls with the speed and the motor's moment restarts the spin; the
    # restart inside a time step left L_v0 5e-6 off.
    p = pd.DataFrame({
        'F0': [35681.082, 26454.356], 'B': [15.337017, 14.561963],
        'mu0': [0.13227070, 0.23161902], 'a': [0.24879026, 0.21786444],
        'b': [0.13904607, 0.17930851], 'Delta': [623.57758, 548.33085],
        'omega0': [480.93379, 7.1354842], 'V_ent': [488.99524, 257.99562],
        'M0': [368.87722, 244.24933], 'k_rot': [0.18727592, 0.24779223],
        'alpha': [0.027834817, 0.0], 'theta_deg': [34.709295, 62.064422],
        'R': [70962.127, 43529.584], 'b1': [0.029794772, 0.0],
        'omega1': [86.359802, 75.865187], 'M_ch': [32.133310, 89.234597]})
    check(p.iloc[[0]], "dynamic", "constant_thrust")
    check(p.iloc[[1]], "dynamic", "constant_thrust", gravity=False)


def test_reference_sees_a_climb_that_peaks_just_above_v_opt():
    # Full thrust from 14.5 m/s in strengthening soil: the speed peaks 0.08 %
    # above V_opt, inside one solve_ivp step, and the reference missed the
    # crossing (T_ps 9.33 s instead of 7.21 s, then the downward crossing after
    # the peak): the speed's extrema are now events.  The auditor's
    # integrator gives T_ps 7.2121993 s.
    p = pd.DataFrame({
        'F0': [30371.459], 'B': [10.211903], 'V_ent': [14.458412], 'M0': [550.63536],
        'mu0': [0.11802155], 'Delta': [658.06347], 'a': [0.39116380], 'b': [0.22734734],
        'omega0': [213.42358], 'alpha': [0.005], 'theta_deg': [48.839261], 'k_rot': [0.014499708],
        'R': [71523.665], 'M_ch': [254.77505]})
    out = check(p, "none", "matched")
    ref = reference_mission(p.iloc[0].to_dict(), V_opt=out.V_opt.iloc[0], spin="none")
    assert ref["T_ps"] == pytest.approx(7.2121993, rel=1e-7)


def test_fixed_thrust_stall_in_a_long_burn():
    # Thrust below the drag at rest: the penetrator stalls about 1-2 s into a
    # 12-30 s burn.  A guard of the step count (it now also follows the time to
    # the stall and the attenuation factor): steps per the whole burn, without
    # the stall redone at 4x as before, left 2.5e-7 to 1e-6.
    p = pd.DataFrame({
        'F0': [20360.810, 38322.913], 'B': [11.713538, 6.8337679],
        'mu0': [0.15047928, 0.28398753], 'a': [0.25116271, 0.37293908],
        'b': [0.22108845, 0.25857289], 'Delta': [402.43230, 643.18543],
        'omega0': [37.704862, 416.93610], 'V_ent': [494.96576, 260.77442],
        'M0': [558.21731, 538.33903], 'k_rot': [0.11460128, 0.27520479],
        'alpha': [0.0097708653, 0.0], 'theta_deg': [73.983985, 56.848960],
        'R': [31180.126, 32002.215], 'omega1': [25.738397, 33.882818],
        'M_ch': [217.62788, 371.46459]})
    check(p.iloc[[0]], "none", "constant_thrust", gravity=False)
    check(p.iloc[[1]], "routh", "constant_thrust", gravity=False)


@pytest.mark.parametrize("engine", ["matched", "constant_thrust"])
@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_negligible_dynamic_drag(spin, engine):
    # B V^2 << F0 (B = 1e-10 and 1e-22 N s^2/m^2): the coasting antiderivative
    # is huge (M/(2B) ln F0 ~ 1e26 m), and its difference at two speeds lost
    # every digit: 1e-5 off at 1e-10 with M_ch = 0, and L_tot = 0 m, or -179 m,
    # with status 'ok' below 1e-14 (helper-12's audit).  The depth is now the
    # log1p / arctan2 form of the difference (between()).  Fast paths (entry
    # above a fixed V_opt of 50 m/s) and general ones (V_opt = sqrt(F0/B) far
    # above entry, so the engine climbs), with and without an engine.
    rows = [{"B": B, "M0": 533.0, "M_ch": m_ch, "V_ent": V}
            for B in (1e-10, 1e-22) for m_ch in (0.0, 18.0) for V in (280.2, 30.0)]
    check(pd.DataFrame(rows), spin, engine, v_opt=50.0)
    check(pd.DataFrame(rows[:4]), spin, engine)


@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_negligible_dynamic_drag_in_strengthening_soil(spin):
    # The coast's step count doubles with alpha times Poncelet's depth L; L was
    # taken as the log of a ratio within 1e-21 of 1, so 0 m at B = 1e-22, and
    # too few steps left L_tot 3e-4 off at alpha = 0.01 /m.  Now between().
    rows = [{"B": B, "alpha": 0.01, "M0": 533.0, "M_ch": 0.0, "V_ent": 280.2}
            for B in (1e-16, 1e-22)]
    check(pd.DataFrame(rows), spin, "matched")


@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
@pytest.mark.parametrize("engine", ["matched", "constant_thrust"])
def test_a_soil_too_weak_to_stop_a_heavy_spinning_penetrator(spin, engine):
    # helper-15's sweep: 13 t against F0 = 333 N.  With dynamic spin and fixed thrust
    # the coast before the burn ended at x = -inf, the burn's RK4 step count became
    # NaN and numpy raised "Integers to negative integer powers are not allowed",
    # losing the whole call; now the row is flagged like the others.
    row = {"M0": 13251.667, "F0": 333.346, "B": 0.020893, "M_ch": 11454.24, "V_ent": 1617.04,
           "omega0": 33843.0, "theta_deg": 90.0, "Delta": 0.0050810, "a": 1.8826, "b": 0.0,
           "mu0": 1.213, "alpha": 0.0, "b1": 0.034908, "omega1": 0.8131, "D": 0.023182,
           "beta_deg": 62.7, "k_rot": 0.42604, "I_sp": 292.974, "R": 637.643}
    nominal = {k: float(v) for k, v in model.NOMINAL.items() if k in row}
    out = simulate(pd.DataFrame([row, nominal]), spin=spin, engine=engine)
    assert list(out.status) == [NO_STOP, "ok"]
    assert out.iloc[0][["L_in", "L_tot"]].isna().all() and out.L_tot.iloc[1] > 0
