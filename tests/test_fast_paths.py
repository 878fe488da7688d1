"""The fast numerical paths: the drag cubic's root, Gauss collocation and the
dynamic spin-down, each against an independent or converged computation.
"""
import numpy as np
import pandas as pd
import pytest

from spart_uq import model, simulate
from spart_uq.numerics import integrate
from spart_uq.numerics.integrate import collocate, cubic_factor, gauss_collocation, rk4
from spart_uq.numerics.rows import Law, Rows, State, drag, inertia
from spart_uq.numerics.spin_down import SPIN_TIERS, spin_down, spin_down_is_smooth, spin_down_tier
from spart_uq.numerics.reference import reference_mission

DEPTHS = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps"]


# --------------------------------------------------------------------------
# The drag cubic
# --------------------------------------------------------------------------

def log_uniform(rng, lo, hi, n):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


def test_cubic_root_at_rounding_level_over_a_wide_sweep(monkeypatch):
    # Far outside the paper's ranges (Delta << sqrt(F0/B), M g s ~ F0/2) Newton
    # from -Delta is far from its basin; those rows must take the closed form.
    rng = np.random.default_rng(0)
    n = 200_000
    F0, B, M = log_uniform(rng, 1e3, 1e6, n), log_uniform(rng, 0.1, 100, n), log_uniform(rng, 1, 5e3, n)
    D = np.where(rng.random(n) < 0.05, 0.0, log_uniform(rng, 1, 3000, n))
    gs, b = rng.uniform(0, 9.81, n), rng.uniform(0, 1, n)
    c = D + b * log_uniform(rng, 0.01, 1, n) * rng.uniform(0, 1000, n)
    a2, a1, a0 = D, (F0 - M * gs * (1 + b)) / B, (F0 * D - M * gs * c) / B
    closed_rows = []
    real = integrate._cubic_root_closed
    monkeypatch.setattr(integrate, "_cubic_root_closed",
                        lambda *a: closed_rows.append(len(a[0])) or real(*a))
    with np.errstate(all="ignore"):
        r, s, q = cubic_factor(a2, a1, a0, -D)
    size = np.abs(r) ** 3 + np.abs(a2) * r * r + np.abs(a1 * r) + np.abs(a0)
    residual = np.abs(((r + a2) * r + a1) * r + a0) / size
    assert np.max(residual) < 1e-14
    assert closed_rows and closed_rows[0] > 1000   # the fallback was needed, and taken
    # and the quadratic factor reproduces the cubic
    V = 1.7
    lhs = ((V + a2) * V + a1) * V + a0
    assert np.allclose((V - r) * (V * V + s * V + q), lhs, rtol=1e-9,
                       atol=1e-12 * np.max(np.abs(lhs)))


@pytest.mark.parametrize("roots", [(-3.0, 1.0, 2.0), (-5.0, -5.0, 1.0), (0.5, 0.5, 0.5)])
def test_closed_root_three_real_roots(roots):
    a2, a1, a0 = -sum(roots), roots[0] * roots[1] + roots[0] * roots[2] + roots[1] * roots[2], \
        -roots[0] * roots[1] * roots[2]
    r = integrate._cubic_root_closed(np.array([a2]), np.array([a1]), np.array([a0]))
    assert min(abs(r[0] - x) for x in roots) < 1e-6


def test_closed_root_one_real_root():
    # (V + 2)(V^2 + 2V + 5): V^3 + 4V^2 + 9V + 10
    r = integrate._cubic_root_closed(np.array([4.0]), np.array([9.0]), np.array([10.0]))
    assert r[0] == pytest.approx(-2.0, abs=1e-13)


def test_closed_mission_with_extreme_gravity_matches_reference():
    # Delta = 19 m/s and M g = 11 kN against F0 = 21 kN: six Newton steps from
    # -Delta (the former solver) were still far from the root: L_in was 99 % off.
    rows = pd.DataFrame(dict(F0=[2.097e4], B=[2.69], Delta=[18.77], M0=[1138.6], M_ch=[100.0],
                             b=[0.96], a=[0.023], omega0=[260.0], V_ent=[300.0]))
    out = simulate(rows, spin="constant")
    ref = reference_mission(rows.iloc[0].to_dict(), V_opt=out.V_opt.iloc[0], spin="constant",
                            engine="matched")
    assert out.status.iloc[0] == "ok"
    for k in DEPTHS:
        assert out[k].iloc[0] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), k


# --------------------------------------------------------------------------
# Gauss collocation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("s", [2, 5, 6])
def test_gauss_collocation_table_is_exact_for_polynomials(s):
    c, A, b = gauss_collocation(s)
    for deg in range(2 * s):
        assert b @ c ** deg == pytest.approx(1.0 / (deg + 1), rel=1e-13, abs=1e-15)
    for deg in range(s):    # stage integrals are exact to degree s - 1
        np.testing.assert_allclose(A @ c ** deg, c ** (deg + 1) / (deg + 1), rtol=1e-12,
                                   atol=1e-15)


def test_collocate_solves_a_nonlinear_ode():
    # y' = -y^2, y(0) = y0: y(1) = y0 / (1 + y0); weak coupling for small y0
    y0, table = np.array([0.05, 0.1, 0.2]), gauss_collocation(6)
    Y, F = collocate(lambda Y: -Y * Y, y0, np.ones(3), table, 12)
    y1 = y0 + F.T @ table[2]
    np.testing.assert_allclose(y1, y0 / (1 + y0), rtol=1e-12)


# --------------------------------------------------------------------------
# The dynamic spin-down
# --------------------------------------------------------------------------

def wide_rows(seed, n):
    rng = np.random.default_rng(seed)
    P = Rows({k: np.full(n, float(v)) for k, v in model.NOMINAL.items()})
    P.update(V_ent=rng.uniform(40, 485, n), Delta=rng.uniform(0, 800, n),
             omega0=rng.uniform(50, 450, n), F0=rng.uniform(1.5e4, 4e4, n),
             B=rng.uniform(5, 20, n), M0=rng.uniform(100, 700, n), a=rng.uniform(0.1, 0.4, n),
             b=rng.uniform(0.05, 0.4, n), I=np.full(n, np.nan))
    P["mu"] = model.friction_arm(P.mu0, P.D, np.deg2rad(P.beta_deg))
    P["gs"] = np.full(n, model.G_EARTH)
    P["V_opt"] = model.v_opt_poncelet(P.F0, P.B)
    return P


def test_spin_down_against_converged_rk4_where_it_is_used():
    P = wide_rows(7, 4000)
    tier = spin_down_tier(P, P.M0, P.V_opt)
    smooth = tier >= 0
    assert 0.5 < smooth.mean() < 0.97      # both kinds of rows are in the sweep
    assert set(np.unique(tier)) == {-1} | set(range(len(SPIN_TIERS)))  # every tier is used
    P, tier = P.take(smooth), tier[smooth]
    n, M = len(P.F0), P.M0
    I, law = inertia(P, M), Law("dynamic", True)

    def rhs(w, y):  # Eqs. (1)-(3) in omega, as the general solver has them
        V, t, x = y
        F = drag(law, P, V, w, x)
        dt = -I / (P.mu * F)
        return I / (P.mu * M) * (1.0 - M * P.gs / F), dt, V * dt

    V_r, t_r, x_r = rk4(rhs, P.omega0, np.zeros(n), (P.V_ent, np.zeros(n), np.zeros(n)), 1000)
    st = State(P.V_ent, np.zeros(n), np.zeros(n), P.omega0)
    V, t, x = spin_down(P, M, st, tier)
    assert np.max(np.abs(V / V_r - 1)) < 1e-9
    assert np.max(np.abs(t / t_r - 1)) < 5e-8
    assert np.max(np.abs(x / x_r - 1)) < 2e-8
    # the tier computed inside (from st) is the same choice
    np.testing.assert_array_equal(np.stack(spin_down(P, M, st)), np.stack((V, t, x)))
    # the cheaper tier is a computation of its own (its rows' numbers differ
    # from the dearer tier's), and the dearer tier is accurate on every row
    first = tier == 0
    V6, t6, x6 = spin_down(P, M, st, np.full(n, len(SPIN_TIERS) - 1))
    assert not np.array_equal(t6[first], t[first])
    assert np.max(np.abs(t6 / t_r - 1)) < 5e-8 and np.max(np.abs(x6 / x_r - 1)) < 2e-8


def test_dynamic_missions_on_both_paths_match_reference():
    rng = np.random.default_rng(3)
    n = 14
    p = pd.DataFrame(dict(V_ent=rng.uniform(70, 485, n), Delta=rng.uniform(50, 800, n),
                          omega0=rng.uniform(50, 450, n), M0=rng.uniform(150, 600, n),
                          a=rng.uniform(0.1, 0.4, n), b=rng.uniform(0.1, 0.3, n),
                          theta_deg=rng.uniform(30, 90, n), k_rot=rng.uniform(0, 0.05, n)))
    p["M_ch"] = p.M0 * rng.uniform(0.02, 0.5, n)
    P = Rows({k: np.asarray(p[k], float) if k in p else np.full(n, float(v))
              for k, v in model.NOMINAL.items()})
    P.update(I=np.full(n, np.nan), mu=model.friction_arm(P.mu0, P.D, np.deg2rad(P.beta_deg)),
             gs=model.G_EARTH * np.sin(np.deg2rad(P.theta_deg)))
    smooth = spin_down_is_smooth(P, P.M0, model.v_opt_poncelet(P.F0, P.B))
    assert smooth.any() and not smooth.all()   # collocation rows and general-path rows
    out = simulate(p, spin="dynamic")
    for i in range(n):
        ref = reference_mission(p.iloc[i].to_dict(), V_opt=out.V_opt.iloc[i], spin="dynamic",
                                engine="matched")
        assert out.status.iloc[i] == "ok"
        for k in DEPTHS:
            assert out[k].iloc[i] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (i, k)


@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_no_propellant_takes_the_same_path_under_either_engine(spin):
    # M_ch = 0: the engine never fires, so constant_thrust's mission is matched's
    # coast, taken by the same closed forms (it went through the fixed-thrust RK4
    # machinery, 7x slower for dynamic spin); rows with propellant are unaffected.
    rng = np.random.default_rng(5)
    n = 400
    p = pd.DataFrame({"V_ent": rng.uniform(60, 480, n), "M0": rng.uniform(180, 600, n),
                      "omega0": rng.uniform(250, 450, n), "F0": rng.uniform(22e3, 33e3, n)})
    p["M_ch"] = np.where(np.arange(n) % 2 == 0, 0.0, 0.1 * p.M0)
    a = simulate(p, spin=spin, engine="matched")
    c = simulate(p, spin=spin, engine="constant_thrust")
    dry = p.M_ch.to_numpy() == 0
    assert a[dry].equals(c[dry])
    assert (c.T_ps[~dry] > 0).all() and not np.allclose(a.L_ps[~dry], c.L_ps[~dry])
    alone = simulate(p[~dry], spin=spin, engine="constant_thrust").reset_index(drop=True)
    assert alone.equals(c[~dry].reset_index(drop=True))
