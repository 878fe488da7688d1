"""The reliability library: exact intervals, MC stopping, FORM, subset simulation,
design curves and regional sensitivity, on limit states with known P_f."""
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq import simulate
from spart_uq.probability import form as F
from spart_uq.probability import reliability as R
from spart_uq.probability import subset as S
from spart_uq.probability.distributions import Distribution

NORMAL = Distribution("normal", (0.0, 1.0))


def linear_g(beta0, w):
    """g = beta0 - w.x / |w| in standard normal x: P_f = Phi(-beta0) exactly, and
    FORM is exact (design point beta0 w/|w|, alpha = w/|w|)."""
    w = np.asarray(w, float)
    return lambda X: beta0 - X @ w / np.linalg.norm(w)


@pytest.mark.parametrize("k,n", [(0, 1), (0, 50), (1, 50), (7, 50), (50, 50), (3, 1000),
                                 (400, 4_000_000), (999, 1000)])
@pytest.mark.parametrize("conf", [0.9, 0.95, 0.99])
def test_clopper_pearson_is_binomtest(k, n, conf):
    ci = stats.binomtest(k, n).proportion_ci(conf, method="exact")
    low, high = R.clopper_pearson(k, n, conf_level=conf)
    assert low == pytest.approx(ci.low, rel=1e-9, abs=1e-300)
    assert high == pytest.approx(ci.high, rel=1e-9)


def test_clopper_pearson_vectorised_and_checked():
    low, high = R.clopper_pearson(np.array([0, 5]), np.array([10, 10]))
    assert low[0] == 0.0 and high[1] == pytest.approx(0.812914, abs=1e-6)
    with pytest.raises(ValueError, match="k, n"):
        R.clopper_pearson(11, 10)
    with pytest.raises(ValueError, match="conf_level"):
        R.clopper_pearson(1, 10, conf_level=1.0)


def test_zero_failure_bound_is_one_sided_exact_and_rule_of_three():
    for n in (10, 1000, 10**6):
        ci = stats.binomtest(0, n, alternative="less").proportion_ci(0.95, method="exact")
        assert R.zero_failure_bound(n) == pytest.approx(ci.high, rel=1e-9)
    assert R.zero_failure_bound(10**6) * 10**6 == pytest.approx(2.9957, abs=1e-4)
    row = R.mc_row(0, 10**6)
    assert row["p_f"] > 0 and row["p_f"] == row["high"] and row["low"] == 0
    assert row["beta"] == pytest.approx(-stats.norm.ppf(row["high"]))
    assert "upper bound" in row["note"]
    with pytest.raises(ValueError, match="n: must be"):
        R.zero_failure_bound(0)


def test_beta_and_its_interval():
    row = R.mc_row(400, 4_000_000)
    assert row["beta"] == pytest.approx(3.7190164854556804, rel=1e-12)   # -Phi^-1(1e-4)
    b_lo, b_hi = R.beta_interval(row["low"], row["high"])
    assert b_lo < row["beta"] < b_hi
    assert row["cov"] == pytest.approx(np.sqrt((1 - 1e-4) / 400))


def test_stop_prefix_decides_on_prefixes():
    # cov <= 0.5 needs 4(1-p) failures: reached at chunk 3 whatever comes later
    assert R.stop_prefix([0, 2, 2, 10], [10] * 4, target_cov=0.5, max_runs=10**6) == 3
    assert R.stop_prefix([0, 0], [10, 10], target_cov=0.5, max_runs=10**6) is None
    assert R.stop_prefix([0, 0, 0], [10, 10, 5], target_cov=0.5, max_runs=25) == 3
    assert R.runs_for_cov(1e-4, 0.05) == pytest.approx(3.9996e6)


def test_monte_carlo_linear_normal_golden():
    g = linear_g(3.0, [1.0, 2.0])
    row = R.monte_carlo(lambda u: g(stats.norm.ppf(u)) <= 0, 2, seed=5, target_cov=0.05)
    exact = stats.norm.cdf(-3.0)
    assert row["low"] < exact < row["high"]
    assert row["cov"] <= 0.05
    # pinned: seed 5, chunks of 65536 runs (numbers move if the sampler or rule does)
    assert (row["n_runs"], row["p_f"]) == (327680, pytest.approx(0.0013336181640625, rel=1e-12))


def test_form_exact_on_linear_normal():
    w = np.array([1.0, 2.0, -0.5])
    res = F.form(linear_g(3.0, w), [NORMAL] * 3, names=["a", "b", "c"])
    assert res.converged and "converged" in res.message
    assert res.beta == pytest.approx(3.0, abs=1e-8)
    assert res.p_f == pytest.approx(stats.norm.cdf(-3.0), rel=1e-7)
    np.testing.assert_allclose(res.alpha, w / np.linalg.norm(w), atol=1e-7)
    np.testing.assert_allclose(res.x_star, 3.0 * w / np.linalg.norm(w), atol=1e-7)
    dp = res.design_point()
    assert list(dp.columns) == ["parameter", "x_star", "u_star", "alpha", "importance"]
    assert dp["importance"].sum() == pytest.approx(1.0)


@pytest.mark.parametrize("method", ["hlrf", "slsqp"])
def test_form_both_searches_agree(method):
    U1, L = Distribution("uniform", (0.0, 1.0)), Distribution("lognormal", (0.0, 0.25))
    res = F.form(lambda X: 2.2 - X[:, 0] - X[:, 1], [U1, L], method=method)
    assert res.converged and method.upper()[:5] in res.message.upper() or method == "hlrf"
    assert res.beta == pytest.approx(1.5798336504488377, rel=1e-6)
    res = F.form(linear_g(3.0, [1.0, 2.0]), [NORMAL] * 2, method=method, u0=[0.5, 0.5])
    assert res.beta == pytest.approx(3.0, abs=1e-7)
    with pytest.raises(ValueError, match="method"):
        F.form(linear_g(3.0, [1.0]), [NORMAL], method="newton")


def test_form_physical_units_through_the_inputs_ppf():
    # X ~ Normal(10, 2): failure X >= 16 is u >= 3; the design point is x = 16
    res = F.form(lambda X: 16.0 - X[:, 0], [Distribution("normal", (10.0, 2.0))])
    assert res.beta == pytest.approx(3.0, abs=1e-7)
    assert res.x_star[0] == pytest.approx(16.0, abs=1e-6)
    # the origin in the failure domain: beta negative, P_f above 1/2
    res = F.form(lambda X: X[:, 0] - 12.0, [Distribution("normal", (10.0, 2.0))])
    assert res.beta == pytest.approx(-1.0, abs=1e-7) and res.p_f > 0.5


def test_form_golden_nonlinear():
    U1, L = Distribution("uniform", (0.0, 1.0)), Distribution("lognormal", (0.0, 0.25))
    res = F.form(lambda X: 2.2 - X[:, 0] - X[:, 1], [U1, L])
    assert res.converged
    assert res.beta == pytest.approx(1.5798336504488377, rel=1e-6)
    np.testing.assert_allclose(res.alpha**2, [0.356792, 0.643208], atol=1e-5)


def test_form_says_when_it_did_not_converge():
    g = lambda X: np.where(X[:, 0] > 1.0, np.nan, 3.0 - X[:, 0])  # noqa: E731
    res = F.form(g, [NORMAL])
    assert not res.converged and "NaN" in res.message
    res = F.form(linear_g(3.0, [1.0, 1.0]), [NORMAL] * 2, max_iter=1, tol=1e-300)
    assert not res.converged and "did not converge in 1" in res.message
    res = F.form(lambda X: 1.0 + 0 * X[:, 0], [NORMAL])
    assert not res.converged and "zero gradient" in res.message


def test_subset_linear_analytic():
    beta0 = 4.0   # P_f = 3.17e-5
    g = linear_g(beta0, [1.0, 1.0, 1.0])
    exact = stats.norm.cdf(-beta0)
    ests = [S.subset_simulation(g, 3, seed=np.random.SeedSequence(s), n_per_level=2000)
            for s in range(8)]
    p = np.array([e.p_f for e in ests])
    cov = np.mean([e.cov for e in ests])
    # the mean of 8 estimates within 3 standard errors (from the reported c.o.v.)
    assert abs(p.mean() - exact) < 3 * cov * exact / np.sqrt(8)
    assert all(e.converged and len(e.probabilities) == 5 for e in ests)
    assert 0.1 < cov < 0.6


def test_subset_nonlinear_analytic_and_against_plain_mc():
    # failure |u|^2 >= r^2 in 2-D: P_f = exp(-r^2 / 2) exactly; r^2 = 2 ln 1000 gives 1e-3
    r2 = 2 * np.log(1000.0)
    g = lambda U: r2 - (U**2).sum(axis=1)  # noqa: E731
    ests = [S.subset_simulation(g, 2, seed=np.random.SeedSequence(100 + s), n_per_level=2000)
            for s in range(8)]
    p = np.array([e.p_f for e in ests])
    sd_mean = np.mean([e.cov for e in ests]) * 1e-3 / np.sqrt(8)
    assert abs(p.mean() - 1e-3) < 3 * sd_mean
    mc = R.monte_carlo(lambda u: g(stats.norm.ppf(u)) <= 0, 2, seed=7, target_cov=0.05)
    assert mc["low"] < 1e-3 < mc["high"]
    assert abs(p.mean() - mc["p_f"]) < 3 * np.hypot(sd_mean, mc["cov"] * mc["p_f"])


def test_subset_golden_and_seeded():
    g = linear_g(3.0, [1.0, 2.0])
    a = S.subset_simulation(g, 2, seed=np.random.SeedSequence(1), n_per_level=2000)
    b = S.subset_simulation(g, 2, seed=np.random.SeedSequence(1), n_per_level=2000)
    assert a == b
    assert a.p_f == pytest.approx(0.0017650000000000003, rel=1e-12)
    assert a.n_runs == 2000 + 2 * 1800
    assert a.cov == pytest.approx(0.1723655409405059, rel=1e-9)
    with pytest.raises(ValueError, match="p0"):
        S.subset_simulation(g, 2, seed=1, n_per_level=2005)


def test_design_curve_and_required_value():
    values = [10.0, 20.0, 30.0, 40.0]
    curve = R.design_curve(values, [500, 900, 980, 1000], 1000)
    assert list(curve.columns) == R.CURVE_COLUMNS
    req = R.required_value(curve, 0.95)
    # p crosses 0.95 between 20 (0.90) and 30 (0.98): 20 + 0.05/0.08 * 10
    assert req["value"] == pytest.approx(26.25)
    assert req["low"] <= req["value"] <= req["high"] <= 40.0
    assert req["reached"]
    never = R.required_value(R.design_curve(values, [1, 2, 3, 4], 1000), 0.95)
    assert np.isnan(never["value"]) and "not reached" in never["note"]
    with pytest.raises(ValueError, match="target"):
        R.required_value(curve, 1.0)


def test_grid_values():
    np.testing.assert_allclose(R.grid_values({"low": 1, "high": 3, "n": 3}), [1, 2, 3])
    np.testing.assert_allclose(R.grid_values([3, 1.5]), [1.5, 3])
    for bad, msg in (({"low": 3, "high": 1, "n": 3}, "low must be < high"),
                     ({"low": 1, "high": 3}, "exactly low, high, n"),
                     ([1, 1], "distinct"), ("x", "list of numbers")):
        with pytest.raises((ValueError, TypeError), match=msg):
            R.grid_values(bad)


def test_design_curve_monotone_in_propellant():
    # more propellant, deeper: on common random numbers the success count cannot fall
    rng = np.random.default_rng(3)
    soil = {"F0": rng.uniform(22000, 33000, 4000), "B": rng.uniform(8.87, 13.3, 4000)}
    m_ch = np.linspace(0.0, 60.0, 7)
    k = [int((simulate({**soil, "M0": 533.0, "M_ch": m, "V_ent": 280.2})["L_tot"]
              >= 150.0).sum()) for m in m_ch]
    curve = R.design_curve(m_ch, k, 4000)
    assert np.all(np.diff(curve["p"]) >= 0) and curve["p"].iloc[0] < curve["p"].iloc[-1]


def test_regional_sensitivity():
    rng = np.random.default_rng(0)
    X = pd.DataFrame({"x1": rng.random(3000), "x2": rng.random(3000)})
    inside = X["x1"].to_numpy() > 0.7
    t = R.regional_sensitivity(X, inside, event="hi")
    assert list(t.columns) == R.RSA_COLUMNS
    a, b = t.set_index("parameter").loc["x1"], t.set_index("parameter").loc["x2"]
    assert a["ks"] == pytest.approx(1.0) and a["p_value"] < 1e-100
    assert b["ks"] < 0.1 and b["p_value"] > 0.001
    assert (a["n_in"], a["n_out"]) == (int(inside.sum()), 3000 - int(inside.sum()))
    empty = R.regional_sensitivity(X, np.zeros(3000, bool), event="none")
    assert empty["ks"].isna().all()
