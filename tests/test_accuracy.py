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
from spart_uq.numerics.reference import reference_mission

DEPTHS = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps"]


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


def check(points, spin, engine, **kw):
    out = simulate(points, spin=spin, engine=engine, **kw)
    for i in range(len(points)):
        ref = reference_mission(points.iloc[i].to_dict(), V_opt=out.V_opt.iloc[i], spin=spin,
                                engine=engine, gravity=kw.get("gravity", True))
        assert out.status.iloc[i] == "ok"
        for k in DEPTHS:
            assert out[k].iloc[i] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (i, k)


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
