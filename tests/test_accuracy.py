"""Tier 1/3: the vectorised solver against a tight scalar reference.

Every depth and time must be within 1e-6 (relative) of solve_ivp (DOP853,
rtol 1e-11, event location) -- the issue's accuracy contract -- over random
parameter points for every spin law and engine mode.  Points cover entries
above and below V_opt, no propellant, strength attenuation, a given I, a
star-shaped head, inclined paths and spin that lasts into the burn.
"""
import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate

from _reference_check import check

def random_points(seed, n):
    rng = np.random.default_rng(seed)
    p = pd.DataFrame(dict(
        F0=rng.uniform(2e4, 3.5e4, n), B=rng.uniform(9, 13, n), V_ent=rng.uniform(0, 485, n),
        M0=rng.uniform(150, 600, n), mu0=rng.uniform(0.1, 0.3, n), Delta=rng.uniform(400, 800, n),
        a=rng.uniform(0.1, 0.4, n), b=rng.uniform(0.1, 0.3, n), omega0=rng.uniform(0, 500, n),
        alpha=rng.choice([0.0, 0.003], n), theta_deg=rng.uniform(30, 90, n),
        k_rot=rng.uniform(0, 0.05, n), R=rng.uniform(4e4, 8e4, n)))
    p["M_ch"] = p.M0 * rng.uniform(0.02, 0.5, n) * rng.choice([0, 1, 1, 1], n)
    return p


@pytest.mark.parametrize("engine", ["matched", "constant_thrust"])
@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_random_points(spin, engine):
    seed = 10 * ["none", "constant", "routh", "dynamic"].index(spin) + (engine == "matched")
    check(random_points(seed, 8), spin, engine)


@pytest.mark.parametrize("spin", ["routh", "dynamic"])
def test_given_inertia_and_star_head(spin):
    p = random_points(11, 5)
    p["I"], p["b1"], p["omega1"] = 2.5, 0.05, 200.0
    check(p, spin, "matched")


def test_dynamic_spin_lasting_into_the_burn():
    # Entry just above V_opt: the spin is still up when the engine starts and
    # stops during the burn (k_rot < 0.16), the kink the solver must place exactly.
    p = pd.DataFrame(dict(V_ent=[60.0, 80.0, 55.0], omega0=[350.0, 400.0, 100.0],
                          M0=[533.0, 300.0, 450.0], M_ch=[18.0, 60.0, 40.0]))
    check(p, "dynamic", "matched")


def test_dynamic_spin_held_by_strong_motor():
    # k_rot = 0.25 > 0.16: the motor's moment beats friction, the spin grows in the burn.
    p = pd.DataFrame(dict(V_ent=[300.0, 56.0], k_rot=0.25, M0=[533.0, 400.0], M_ch=[18.0, 30.0]))
    check(p, "dynamic", "matched")


def test_without_gravity_and_numeric_v_opt():
    check(random_points(5, 6), "constant", "matched", gravity=False, v_opt="numeric")


def test_dynamic_spin_stopping_inside_a_thrust_burn():
    # Slow entries: the spin is still up at ignition and stops under thrust R.
    # A kink inside a time step once left errors up to 1.6e-5 on these rows;
    # the spin-down is now integrated in omega up to the stop.
    p = pd.DataFrame({
        'F0': [34669.39, 24998.50, 23809.91, 21522.76], 'B': [11.1055, 12.3215, 9.0217, 12.9883],
        'V_ent': [87.1177, 97.6225, 85.8363, 51.9897], 'M0': [541.342, 549.899, 312.409, 214.201],
        'mu0': [0.258, 0.2599, 0.13654, 0.28754], 'Delta': [767.216, 690.129, 456.655, 423.768],
        'a': [0.33724, 0.27927, 0.28855, 0.18927], 'b': [0.1821, 0.16706, 0.21163, 0.29006],
        'omega0': [337.69, 376.21, 191.15, 255.36], 'alpha': [0.003, 0.003, 0.0, 0.0],
        'theta_deg': [55.385, 74.587, 56.527, 42.756], 'k_rot': [0.02332, 0.01989, 0.01846, 0.01464],
        'R': [44078.9, 61186.4, 69051.3, 49957.3], 'M_ch': [129.652, 35.302, 23.222, 15.007]})
    check(p, "dynamic", "constant_thrust")
    check(p, "dynamic", "matched")


def test_dynamic_spin_outlasting_the_motion_near_a_root_of_the_drag():
    # Delta of a few m/s: the spin would outlast the motion, and the drag law
    # (V + Delta) vanishes just below rest.  RK4 through that point once
    # returned a plausible speed from a diverged path: L_in was -539 m and -224 m.
    p = pd.DataFrame({
        'F0': [31310.5, 31952.6], 'B': [11.3254, 9.20319], 'V_ent': [32.3724, 76.2173],
        'M0': [502.659, 496.882], 'M_ch': [154.122, 265.36], 'mu0': [0.232531, 0.160493],
        'Delta': [4.28243, 18.6649], 'a': [0.219551, 0.254289], 'b': [0.192998, 0.232129],
        'omega0': [273.178, 428.261], 'theta_deg': [17.7519, 44.5925], 'omega1': [228.403, 14.678],
        'R': [32613.8, 40533.8]})
    check(p, "dynamic", "matched")


def test_long_matched_burn_in_strengthening_soil():
    # A 500 m burn with alpha = 0.0073 /m: the attenuation factor nearly doubles
    # within the burn; 24 RK4 steps in M left 1.3e-6, the per-row count fixes it.
    p = pd.DataFrame({
        'F0': [23265.7], 'B': [12.8988], 'V_ent': [110.746], 'M0': [588.626], 'M_ch': [371.847],
        'mu0': [0.176039], 'Delta': [411.922], 'a': [0.205172], 'b': [0.202674],
        'omega0': [332.035], 'alpha': [0.00728365], 'theta_deg': [31.3912], 'omega1': [214.292],
        'R': [38116.9]})
    for spin in ("dynamic", "constant"):
        check(p, spin, "matched")


def test_fixed_thrust_that_stalls_the_penetrator():
    # Strengthening soil (alpha > 0) outgrows a fixed thrust R: the penetrator
    # comes to rest during the burn and stays there (the reference holds it at
    # V = 0 too, by an event; before, solve_ivp drove it backwards: L_v0 -878 m).
    p = pd.DataFrame({
        'F0': [28476.37, 32632.54], 'B': [11.3738, 11.9184], 'V_ent': [301.546, 293.900],
        'M0': [589.715, 541.022], 'mu0': [0.27845, 0.27112], 'Delta': [652.047, 581.054],
        'a': [0.2073, 0.3726], 'b': [0.20179, 0.18464], 'omega0': [421.21, 222.66],
        'alpha': [0.003, 0.003], 'theta_deg': [68.066, 57.964], 'k_rot': [0.04963, 0.01529],
        'R': [43661.7, 47376.0], 'M_ch': [289.412, 237.572]})
    out = simulate(p, spin="none", engine="constant_thrust")
    assert (out.L_v0 == 0).all()   # at rest when the motor burns out
    for spin in ("none", "dynamic"):
        check(p, spin, "constant_thrust")


def test_stall_in_fast_strengthening_soil():
    # alpha = 0.019 /m: the stop is sharp; a kink inside a time step left 1.5e-5
    # (64x the steps were needed); the burn's end is now integrated in V to the stop.
    p = pd.DataFrame({
        'F0': [30843.10], 'B': [9.1576], 'V_ent': [216.218], 'M0': [544.588], 'M_ch': [192.693],
        'mu0': [0.1838], 'Delta': [599.232], 'a': [0.2698], 'b': [0.1694], 'omega0': [374.64],
        'alpha': [0.0193], 'theta_deg': [80.966], 'omega1': [266.90], 'R': [31248.06]})
    out = simulate(p, spin="dynamic", engine="constant_thrust")
    assert out.L_v0.iloc[0] == 0
    for spin in ("dynamic", "constant", "none"):
        check(p, spin, "constant_thrust")


def test_climb_that_barely_fails_to_reach_v_opt():
    # Entry below V_opt, full thrust R barely above the drag at V_opt in
    # strengthening soil: the net force vanishes on the way and V_opt is never
    # reached.  The climb in V (dt/dV singular there) once saw it reached; a
    # check in time now decides (the whole burn is then at full thrust).
    p = pd.DataFrame({'F0': [28599.99], 'B': [10.482931], 'V_ent': [41.107579],
                      'M0': [548.788717], 'mu0': [0.193907], 'Delta': [654.3701],
                      'a': [0.363165], 'b': [0.149364], 'omega0': [189.740984], 'alpha': [0.003],
                      'theta_deg': [81.501643], 'k_rot': [0.041935], 'R': [61473.036964],
                      'M_ch': [193.634803]})
    check(p, "none", "matched")


def test_climb_that_stalls_in_strengthening_soil():
    # Entry at 15 m/s, full thrust cannot reach V_opt and the soil (alpha = 0.01)
    # then stops the penetrator.  Integrated freely past the stop, the speed of
    # a spinning head diverges and once "crossed" V_opt: L_ps came out -35 m.
    p = pd.DataFrame({'F0': [35508.54], 'B': [13.4948], 'V_ent': [15.0887], 'M0': [803.826],
                      'mu0': [0.2149], 'Delta': [744.040], 'a': [0.1869], 'b': [0.0932],
                      'omega0': [571.974], 'alpha': [0.01], 'theta_deg': [40.6485],
                      'k_rot': [0.1761], 'R': [51482.71], 'I_sp': [2487.912], 'M_ch': [230.288]})
    out = simulate(p, spin="dynamic", engine="matched")
    assert out.L_v0.iloc[0] == 0 and out.L_ps.iloc[0] > 0
    check(p, "dynamic", "matched")


def test_climb_with_the_spin_stopping_on_the_way():
    # Dynamic spin still up in a climb from 39 m/s (no gravity): its stop inside
    # a time step left 1.4e-6; the climb now takes the spin to its stop in omega
    # first.  The second row reaches V_opt while the spin still falls, so it
    # must not (taking it anyway once gave 1.6e-2).
    p = pd.DataFrame({
        'F0': [26329.6, 24647.3], 'B': [12.0013, 12.2867], 'V_ent': [39.2251, 20.0382],
        'M0': [519.541, 313.887], 'M_ch': [33.2911, 15.269], 'mu0': [0.182027, 0.175068],
        'Delta': [584.874, 375.837], 'a': [0.245949, 0.246298], 'b': [0.224885, 0.186107],
        'omega0': [330.346, 276.854], 'alpha': [0.0, 0.0169933], 'theta_deg': [38.3732, 44.6075],
        'b1': [0.0, 0.01], 'omega1': [197.784, 50.4349], 'R': [53665.2, 63495.5]})
    check(p, "dynamic", "matched", gravity=False)
