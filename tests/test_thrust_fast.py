"""The fixed-thrust engine by Radau IIA collocation (spart_uq/numerics/thrust_collocation.py).

Every depth and time within 1e-6 (relative) of the solve_ivp reference (DOP853,
rtol 1e-11, event location) over the benchmark's range (benchmarks/bench_simulate.py)
for every spin law, with and without gravity, inclined, and at the edges where
the burn is not collocation's (stall, restart, spin stopping in the burn) or
starts at rest (Table 1 row 6, V_ent = 0).  Golden values pin the numbers; the
numba kernel gives numpy's bit for bit.
"""
import math
import sys
import pathlib

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate
from spart_uq.numerics import kernels, thrust, thrust_collocation as tc
from spart_uq.numerics.integrate import radau_collocation

from spart_uq.numerics.reference import reference_mission

from _reference_check import DEPTHS, check

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_simulate import sample  # noqa: E402


def bench_rows(n, seed):
    return pd.DataFrame(sample(n, seed=seed))


def rk4_rows(monkeypatch):
    """A list that collects how many rows each RK4 burn takes (collocation takes the rest)."""
    seen, rk4 = [], thrust._burn_thrust_rk4

    def counting(law, P, st, *args):
        seen.append(st.V.size)
        return rk4(law, P, st, *args)
    monkeypatch.setattr(thrust, "_burn_thrust_rk4", counting)
    return seen


@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_benchmark_range_against_the_reference(spin, monkeypatch):
    seen = rk4_rows(monkeypatch)
    check(bench_rows(6, seed=100 + len(spin)), spin, "constant_thrust")
    assert sum(seen) == 0     # every burn by collocation: none stalls, no spin restarts


def check_without_gravity(p, spin, monkeypatch):
    """Against the reference where it runs; where it does not (without gravity and at
    omega = 0 the speed settles on a constant terminal speed, and the reference's
    extremum events fire until it gives up), against the RK4 burn, itself held to
    the reference in tests/test_accuracy.py."""
    out = simulate(p, spin=spin, engine="constant_thrust", gravity=False)
    monkeypatch.setattr(thrust, "USE_COLLOCATION", False)
    old = simulate(p, spin=spin, engine="constant_thrust", gravity=False)
    monkeypatch.setattr(thrust, "USE_COLLOCATION", True)
    for i in range(len(p)):
        try:
            ref = reference_mission(p.iloc[i].to_dict(), V_opt=out.V_opt.iloc[i], spin=spin,
                                    engine="constant_thrust", gravity=False)
        except RuntimeError:
            ref = old.iloc[i]
        for k in DEPTHS:
            assert out[k].iloc[i] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (i, k)


@pytest.mark.parametrize("spin", ["none", "constant", "dynamic"])
def test_without_gravity_inclined_and_numeric_v_opt(spin, monkeypatch):
    p = bench_rows(4, seed=7)
    check_without_gravity(p, spin, monkeypatch)
    p["theta_deg"], p["R"], p["k_rot"] = [30.0, 55.0, 75.0, 15.0], [40e3, 60e3, 75e3, 52e3], 0.05
    check(p, spin, "constant_thrust")
    if spin != "none":
        check(p.iloc[:2], spin, "constant_thrust", v_opt="numeric")


def test_star_head_and_routh_with_given_inertia():
    p = bench_rows(3, seed=11)
    p["b1"], p["omega1"] = 0.05, 200.0
    check(p, "constant", "constant_thrust")
    p["I"] = 2.5        # Routh with a given I: the drag changes with the mass (RK4's)
    check(p, "routh", "constant_thrust")


def test_row_6_and_slow_entries_start_the_burn_at_entry():
    # V_ent = 0 (Table 1 row 6) and entries below V_opt: ignition at entry, the
    # burn by collocation from there where the thrust moves the penetrator from rest.
    p = pd.DataFrame(dict(V_ent=[0.0, 10.0, 30.0, 45.0], M0=[178.0, 400.0, 300.0, 612.0],
                          M_ch=[123.0, 100.0, 60.0, 200.0], R=[50.3e3, 40e3, 70e3, 50.3e3],
                          theta_deg=[90.0, 45.0, 60.0, 90.0]))
    for spin in ("none", "constant", "routh", "dynamic"):
        out = check(p, spin, "constant_thrust")
        assert (out.L_vopt == 0).all() and (out.L_ps > 0).all()


def test_stall_restart_and_zero_propellant_take_their_paths(monkeypatch):
    # R below the drag at rest: the penetrator stalls in the burn (RK4 with the
    # stall as an end point); k_rot = 0.25 spins a dynamic head up again (a
    # restart: RK4); no propellant: the coasts alone.
    p = pd.DataFrame(dict(V_ent=[300.0, 300.0, 280.0], R=[20e3, 50.3e3, 50.3e3],
                          k_rot=[0.03, 0.25, 0.03], M_ch=[100.0, 60.0, 0.0],
                          M0=[400.0, 300.0, 533.0]))
    out = check(p.iloc[[0]], "constant", "constant_thrust")
    assert out.L_v0.iloc[0] == 0                         # at rest at burn-out
    check(p.iloc[[1, 2]], "dynamic", "constant_thrust")
    check(p.iloc[[2]], "none", "constant_thrust")
    seen = rk4_rows(monkeypatch)
    simulate(p, spin="constant", engine="constant_thrust")
    assert seen == [1]       # the stall; the other rows by collocation or without a burn


def test_dynamic_spin_still_up_at_ignition_is_rk4s():
    # Slow entries keep the spin up into the burn: its stop is an end point (RK4).
    p = pd.DataFrame(dict(V_ent=[87.1, 60.0], omega0=[337.7, 400.0], M0=[541.3, 300.0],
                          M_ch=[129.7, 60.0], theta_deg=[55.4, 90.0]))
    check(p, "dynamic", "constant_thrust")


# Three rows of the benchmark's sample (seed 2026): (L_ps, L_v0, L_tot, T_ps) per spin law.
GOLDEN = {
    "constant": [(384.4892260482267, 6.829841830754108, 452.7729659823572, 7.303371992555303),
                 (835.7469628187032, 9.160616074772813, 933.5614785878614, 16.634073821067247),
                 (533.5955639889037, 11.292997309606172, 636.7517100044278, 11.279225737811567)],
    "dynamic": [(375.6339767022321, 6.417383149402916, 442.25563429457424, 7.303371992555303),
                (813.6929836469164, 8.529288216733656, 909.0668785796954, 16.634073821067247),
                (526.1403782756938, 10.87189460096064, 627.7672313512256, 11.279225737811567)],
    "none": [(370.0625673211638, 6.212947841164082, 433.63700806764166, 7.303371992555303),
             (800.4862073886962, 8.230610736017699, 892.0064227977573, 16.634073821067247),
             (520.0540258472205, 10.59856803562227, 618.1247524877344, 11.279225737811567)],
}


@pytest.mark.parametrize("spin", sorted(GOLDEN))
def test_golden_values(spin):
    out = simulate(bench_rows(3, seed=2026), spin=spin, engine="constant_thrust")
    got = out[["L_ps", "L_v0", "L_tot", "T_ps"]].to_numpy()
    np.testing.assert_allclose(got, np.array(GOLDEN[spin]), rtol=1e-12)


def test_golden_values_are_the_references():
    check(bench_rows(3, seed=2026), "constant", "constant_thrust")


@pytest.mark.parametrize("spin", ["none", "constant", "dynamic"])
def test_numba_kernel_gives_numpys_numbers_and_any_chunking_the_same(spin, monkeypatch):
    p = bench_rows(700, seed=5)
    p["theta_deg"] = np.where(np.arange(700) % 7 == 0, 40.0, 90.0)
    fast = simulate(p, spin=spin, engine="constant_thrust")
    assert kernels.available()
    monkeypatch.setattr(kernels, "USE_NUMBA", False)
    slow = simulate(p, spin=spin, engine="constant_thrust")
    monkeypatch.setattr(kernels, "USE_NUMBA", True)
    pd.testing.assert_frame_equal(fast, slow, check_exact=True)
    pd.testing.assert_frame_equal(simulate(p, spin=spin, engine="constant_thrust",
                                           chunk_size=97), fast, check_exact=True)


def test_the_old_rk4_burn_agrees_and_is_another_code(monkeypatch):
    p = bench_rows(40, seed=3)
    new = simulate(p, engine="constant_thrust")
    monkeypatch.setattr(thrust, "USE_COLLOCATION", False)
    old = simulate(p, engine="constant_thrust")
    np.testing.assert_allclose(new.L_tot, old.L_tot, rtol=2e-7)
    assert not np.array_equal(new.L_tot, old.L_tot)      # the collocation did run


def test_radau_constants_are_the_collocation_of_its_nodes():
    c, A, b = radau_collocation(3)
    np.testing.assert_allclose(c, [tc.C1, tc.C2, 1.0], rtol=1e-14)
    ours = np.array([[tc.A11, tc.A12, tc.A13], [tc.A21, tc.A22, tc.A23],
                     [tc.A31, tc.A32, tc.A33]])
    np.testing.assert_allclose(A, ours, atol=1e-14)
    np.testing.assert_allclose(b, ours[-1], atol=1e-14)
    assert ours[-1].sum() == pytest.approx(1.0, abs=1e-15)


def test_the_mesh_ends_at_T_with_a_bounded_number_of_steps():
    T = np.array([1e-4, 0.3, 2.0, 8.0, 22.0, 200.0])
    tau = np.full(6, 0.4)
    j, hu, n = tc.burn_mesh(T, tau)
    assert (n >= tc.N_MIN).all() and (n <= len(tc.STEPS) + tc.N_MIN).all()
    ends = tau * tc.THETA[j] + (n - j) * hu
    np.testing.assert_allclose(ends, T, rtol=1e-12)
    assert (hu <= T / tc.N_MIN * (1 + 1e-12)).all()
    assert tc.STEPS[0] == pytest.approx(-tc.KAPPA * math.log1p(-tc.FIRST_STEP / tc.KAPPA))


def test_a_row_whose_newton_iteration_fails_takes_rk4(monkeypatch):
    p = bench_rows(5, seed=9)
    want = simulate(p, engine="constant_thrust")
    monkeypatch.setattr(tc, "NEWTON_TOL", -1.0)         # no row passes the check
    monkeypatch.setattr(thrust, "USE_COLLOCATION", True)
    got = simulate(p, engine="constant_thrust")
    np.testing.assert_allclose(got.L_tot, want.L_tot, rtol=2e-7)
    assert not np.array_equal(got.L_tot, want.L_tot)
