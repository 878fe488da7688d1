"""Delta-method (asymptotic) intervals of the Sobol' analyser (conf_method="asymptotic").

The intervals treat the base points as independent draws, as the bootstrap
does.  So on a Monte Carlo (independent) Saltelli design they must match the
spread of the estimates over independent seeds, and on a scrambled Sobol'
design they must be conservative; both are checked on Ishigami's function.
"""
import numpy as np
import pytest
from SALib.sample import sobol as salib_sample
from SALib.test_functions import Ishigami
from scipy.stats import norm

from spart_uq.probability import analysis
from spart_uq.probability.sobol_analysis import analyze

PROBLEM = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-np.pi, np.pi]] * 3}
Z95 = norm.ppf(0.975)
PAIRS = np.triu_indices(3, 1)


def iid_design(N, rng, D=3, second_order=True):
    """A Saltelli design in SALib's row order (A, AB_1..AB_D, [BA_1..BA_D,] B per base
    point) from independent uniform points on Ishigami's box [-pi, pi]^D."""
    A, B = rng.random((N, D)), rng.random((N, D))
    cols = np.arange(D)
    rows = [A] + [np.where(cols == j, B, A) for j in range(D)]
    if second_order:
        rows += [np.where(cols == j, A, B) for j in range(D)]
    rows.append(B)
    return -np.pi + 2 * np.pi * np.stack(rows, axis=1).reshape(-1, D)


def estimates(design, seeds, N):
    """Estimates and asymptotic half-widths of S1, ST and S2 (the pairs) over seeds."""
    out = {k: [] for k in ("S1", "ST", "S2", "S1_conf", "ST_conf", "S2_conf")}
    for s in seeds:
        r = analyze(PROBLEM, Ishigami.evaluate(design(N, s)), conf_method="asymptotic")
        for k in ("S1", "ST", "S1_conf", "ST_conf"):
            out[k].append(getattr(r, k))
        out["S2"].append(r.S2[PAIRS])
        out["S2_conf"].append(r.S2_conf[PAIRS])
    return {k: np.array(v) for k, v in out.items()}


def sd_ratios(est):
    """The sd that the half-widths imply (mean conf / z) over the sd over seeds."""
    return np.concatenate([est[k + "_conf"].mean(0) / Z95 / est[k].std(0, ddof=1)
                           for k in ("S1", "ST", "S2")])


def test_half_widths_match_the_spread_over_independent_seeds():
    # 100 Monte Carlo designs of 512 base points: the spread over seeds is known to
    # about 1 / sqrt(2 * 99) = 7 %, so a calibrated interval lies within 0.8-1.25
    # (three of those); measured 0.93-1.06
    est = estimates(lambda N, s: iid_design(N, np.random.default_rng(s)), range(100), 512)
    ratios = sd_ratios(est)
    assert ratios.min() > 0.8 and ratios.max() < 1.25, ratios


def test_half_widths_are_conservative_on_a_scrambled_sobol_design():
    # measured 3.0-7.3 at N = 1024 (the error of scrambled Sobol' points falls
    # faster than 1/sqrt(N)); the interval never claims more precision than there is
    est = estimates(lambda N, s: salib_sample.sample(PROBLEM, N, calc_second_order=True,
                                                     scramble=True, seed=s + 1),
                    range(20), 1024)
    ratios = sd_ratios(est)
    assert ratios.min() > 1.0 and ratios.max() < 12.0, ratios


@pytest.mark.parametrize("second_order", [True, False])
def test_half_widths_agree_with_a_long_bootstrap(second_order):
    X = salib_sample.sample(PROBLEM, 2048, calc_second_order=second_order, seed=3)
    Y = Ishigami.evaluate(X)
    boot = analyze(PROBLEM, Y, calc_second_order=second_order, num_resamples=4000, seed=1)
    asy = analyze(PROBLEM, Y, calc_second_order=second_order, conf_method="asymptotic")
    # 4000 resamples estimate a standard deviation to about 1 / sqrt(8000) = 1.1 %
    np.testing.assert_allclose(asy.S1_conf, boot.S1_conf, rtol=0.05)
    np.testing.assert_allclose(asy.ST_conf, boot.ST_conf, rtol=0.05)
    if second_order:
        np.testing.assert_allclose(asy.S2_conf[PAIRS], boot.S2_conf[PAIRS], rtol=0.05)
    else:
        assert asy.S2 is None and asy.S2_conf is None
    for key in ("S1", "ST", "S2"):   # the same point estimates, bit for bit
        a, b = getattr(asy, key), getattr(boot, key)
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)


def _delta_by_finite_differences(Y, D):
    """An independent delta method: the estimators as functions of the means of
    per-base-point features, differentiated numerically, against the features'
    covariance.  Returns the standard errors of S1, ST and S2 (pairs)."""
    Y = (Y - Y.mean()) / Y.std()
    rows = Y.reshape(-1, 2 * D + 2)
    A, AB, BA, B = rows[:, 0], rows[:, 1:D + 1], rows[:, D + 1:2 * D + 1], rows[:, -1]
    j, k = PAIRS
    feats = np.column_stack([A, B, A**2, B**2, B[:, None] * (AB - A[:, None]),
                             0.5 * (A[:, None] - AB) ** 2, BA[:, j] * AB[:, k] - (A * B)[:, None]])

    def indices(m):
        var = (m[2] + m[3]) / 2 - ((m[0] + m[1]) / 2) ** 2
        S1, ST, V = m[4:4 + D] / var, m[4 + D:4 + 2 * D] / var, m[4 + 2 * D:] / var
        return np.concatenate([S1, ST, V - S1[j] - S1[k]])
    m0, h = feats.mean(0), 1e-6
    grad = np.array([(indices(m0 + h * e) - indices(m0 - h * e)) / (2 * h)
                     for e in np.eye(m0.size)])          # (features, indices)
    cov = np.cov(feats, rowvar=False)
    return np.sqrt(np.einsum("fi,fg,gi->i", grad, cov, grad) / rows.shape[0])


def test_half_widths_are_the_delta_method_of_the_estimators():
    Y = Ishigami.evaluate(iid_design(1000, np.random.default_rng(7)))
    r = analyze(PROBLEM, Y, conf_method="asymptotic", conf_level=0.9)
    se = _delta_by_finite_differences(Y, 3)
    ours = np.concatenate([r.S1_conf, r.ST_conf, r.S2_conf[PAIRS]]) / norm.ppf(0.95)
    np.testing.assert_allclose(ours, se, rtol=1e-6)


# Golden values: Ishigami on the independent design of iid_design(1024, default_rng(2026)),
# computed by this code on 2026-12-17 and checked against the finite-difference delta
# method above; a change of estimator, normalisation or quantile moves them.
GOLDEN = {
    "S1": [0.2711789255931391, 0.4121718960513899, 0.01726395272153616],
    "S1_conf": [0.05539690809519121, 0.05186248000235238, 0.05089474774844661],
    "ST_conf": [0.08300552625188742, 0.03878629991036408, 0.02418264992031911],
    "S2_conf": [0.07412166149328889, 0.0918851078430524, 0.07115105031145653],
}


def test_golden_values():
    Y = Ishigami.evaluate(iid_design(1024, np.random.default_rng(2026)))
    r = analyze(PROBLEM, Y, conf_method="asymptotic")
    np.testing.assert_allclose(r.S1, GOLDEN["S1"], rtol=1e-10)
    np.testing.assert_allclose(r.S1_conf, GOLDEN["S1_conf"], rtol=1e-10)
    np.testing.assert_allclose(r.ST_conf, GOLDEN["ST_conf"], rtol=1e-10)
    np.testing.assert_allclose(r.S2_conf[PAIRS], GOLDEN["S2_conf"], rtol=1e-10)
    assert r.conf_method == "asymptotic" and r.num_resamples == 0
    assert r.S1_resamples is None


def test_no_randomness_is_used():
    Y = Ishigami.evaluate(iid_design(256, np.random.default_rng(1)))
    a = analyze(PROBLEM, Y, conf_method="asymptotic", seed=1)
    b = analyze(PROBLEM, Y, conf_method="asymptotic", seed=2)
    assert np.array_equal(a.S1_conf, b.S1_conf) and np.array_equal(a.S2_conf, b.S2_conf,
                                                                    equal_nan=True)
    assert a.seed == 1 and b.seed == 2


def test_constant_output_gives_zero_indices_and_half_widths():
    with pytest.warns(RuntimeWarning, match="constant"):
        r = analyze(PROBLEM, np.full(8 * 64, 3.0), conf_method="asymptotic")
    for key in ("S1", "S1_conf", "ST", "ST_conf"):
        assert np.array_equal(getattr(r, key), np.zeros(3))
    assert np.array_equal(r.S2_conf[PAIRS], np.zeros(3))


def test_bad_conf_method_is_named():
    with pytest.raises(ValueError, match="conf_method must be one of 'bootstrap', "
                                         "'asymptotic', got 'delta'"):
        analyze(PROBLEM, np.ones(8 * 16), conf_method="delta")


def test_analysis_tables_take_the_method():
    Y = Ishigami.evaluate(iid_design(512, np.random.default_rng(3)))
    kw = dict(output="Y", second_order=True, num_resamples=100, conf_level=0.95, seed=5)
    asy = analysis.sobol_indices(["x1", "x2", "x3"], Y, conf_method="asymptotic", **kw)
    boot = analysis.sobol_indices(["x1", "x2", "x3"], Y, **kw)
    assert asy["value"].equals(boot["value"])
    direct = analyze(PROBLEM, Y, conf_method="asymptotic")
    np.testing.assert_array_equal(asy["conf"].to_numpy()[:3], direct.S1_conf)
    conv = analysis.sobol_convergence(["x1", "x2", "x3"], Y, n_base=512, conf_method="asymptotic",
                                      **{k: v for k, v in kw.items() if k != "num_resamples"})
    last = conv[conv["N"] == 512].set_index(["parameter", "index"])["conf"]
    np.testing.assert_array_equal(last.xs("S1", level="index").to_numpy(), direct.S1_conf)
