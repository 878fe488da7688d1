"""Tier 1: Poncelet coasting (spin 'none', no engine) against its closed forms.

Depth M/(2B) ln(1 + B V^2/F0') and stop time M/sqrt(B F0') atan(V sqrt(B/F0')),
F0' = F0 - M g sin(theta), with and without gravity.  The solver's closed form,
its RK4 path (alpha = 0 forced through coast_rk) and the solve_ivp reference
must all agree with them.
"""
import math

import numpy as np
import pytest

from spart_uq import model, simulate
from spart_uq.numerics.coast import coast_rk
from spart_uq.numerics.rows import Law, Rows, State
from spart_uq.numerics.reference import reference_mission

CASES = [dict(M0=612.0, V_ent=260.3, theta_deg=90.0), dict(M0=200.0, V_ent=480.0, theta_deg=40.0),
         dict(M0=50.0, V_ent=30.0, theta_deg=90.0, F0=1e4, B=20.0),
         dict(M0=612.0, V_ent=260.3, theta_deg=90.0, B=1e-12)]  # B V^2 / F0' ~ 3e-12


def poncelet(M, V, F0, B, gs):
    F0p = F0 - M * gs
    depth = M / (2 * B) * math.log1p(B * V * V / F0p)
    time = M / math.sqrt(B * F0p) * math.atan(V * math.sqrt(B / F0p))
    return depth, time


@pytest.mark.parametrize("gravity", [True, False])
@pytest.mark.parametrize("case", CASES)
def test_simulate_depth_closed_form(case, gravity):
    p = {**model.NOMINAL, **case, "M_ch": 0.0}
    gs = model.G_EARTH * math.sin(math.radians(p["theta_deg"])) if gravity else 0.0
    depth, _ = poncelet(p["M0"], p["V_ent"], p["F0"], p["B"], gs)
    out = simulate({**case, "M_ch": 0.0}, spin="none", gravity=gravity)
    assert out.status[0] == "ok"
    assert out.L_tot[0] == pytest.approx(depth, rel=1e-12)   # exact formula: round-off only
    assert out.L_in[0] == pytest.approx(depth, rel=1e-12)


@pytest.mark.parametrize("gravity", [True, False])
@pytest.mark.parametrize("case", CASES)
def test_rk_coast_depth_and_stop_time(case, gravity):
    p = {**model.NOMINAL, **case}
    gs = model.G_EARTH * math.sin(math.radians(p["theta_deg"])) if gravity else 0.0
    depth, time = poncelet(p["M0"], p["V_ent"], p["F0"], p["B"], gs)
    P = Rows({k: np.array([float(v)]) for k, v in p.items()})
    P["gs"] = np.array([gs])
    zero = np.zeros(1)
    st, ok = coast_rk(Law("none", gravity), P, P.M0, State(P.V_ent, zero, zero, zero), zero,
                      lambda V, t: None)
    assert ok[0]
    # 1e-6 is the solver's accuracy contract; RK4 in psi = asinh(V/k) does far better here.
    assert st.x[0] == pytest.approx(depth, rel=1e-6)
    assert st.t[0] == pytest.approx(time, rel=1e-6)


@pytest.mark.parametrize("gravity", [True, False])
def test_reference_solver_closed_form(gravity):
    case = CASES[1]
    p = {**model.NOMINAL, **case, "M_ch": 0.0}
    gs = model.G_EARTH * math.sin(math.radians(p["theta_deg"])) if gravity else 0.0
    depth, _ = poncelet(p["M0"], p["V_ent"], p["F0"], p["B"], gs)
    ref = reference_mission(p, V_opt=50.0, spin="none", gravity=gravity)
    assert ref["L_tot"] == pytest.approx(depth, rel=1e-9)


def test_no_stop_when_weight_exceeds_static_drag():
    out = simulate({"M0": [612.0, 5000.0], "M_ch": 0.0, "F0": 27514.68}, spin="none")
    assert list(out.status) == ["ok", out.status[1]]
    assert out.status[1].startswith("no stop")
    assert np.isnan(out.L_tot[1]) and np.isfinite(out.L_tot[0])


@pytest.mark.parametrize("r, s, q", [(-600.0, 0.3, 2500.0),    # the SPART's: complex pair
                                     (-3.0, -10.0, 9.0),        # real pair, at 1 and 9
                                     (0.0, 1.0, 5.0)])          # root at 0, shared below
def test_between_is_the_difference_of_the_antiderivative(r, s, q):
    # Where G(V) is of modest size the plain difference is exact to rounding, so
    # between() (log1p / arctan2 forms) must agree with it on every branch:
    # complex and real roots of the quadratic factor, and a numerator sharing
    # the root (A = 0: the Delta = 0 case) with an interval starting at it.
    from spart_uq.numerics.integrate import rational_antiderivative
    V_lo = np.array([10.0, 12.5, 0.0 if r == 0.0 else 10.0])
    V_hi = np.array([20.0, 40.0, 30.0])
    n2, n1 = 2.0, 3.0
    n0 = 0.0 if r == 0.0 else -1.5
    G = rational_antiderivative(n2, n1, n0, 0.7, np.full(3, r), np.full(3, s), np.full(3, q))
    with np.errstate(divide="ignore", invalid="ignore"):  # log 0 at the shared root
        plain = G(V_hi) - G(V_lo)
        got = G.between(V_hi, V_lo)
    assert np.all(np.isfinite(plain[V_lo > 0])) and np.all(np.isfinite(got))
    ok = V_lo > 0
    assert got[ok] == pytest.approx(plain[ok], rel=1e-12)
    # and against quadrature of the integrand N(V) / (c3 (V - r)(V^2 + sV + q))
    from scipy.integrate import quad
    for i in range(3):
        f = lambda V: (n2 * V * V + n1 * V + n0) / (0.7 * (V - r) * (V * V + s * V + q))  # noqa: E731
        assert got[i] == pytest.approx(quad(f, V_lo[i], V_hi[i], epsabs=0, epsrel=1e-13)[0],
                                       rel=1e-10)
