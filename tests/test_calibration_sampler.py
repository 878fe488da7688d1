"""The sampler: credible-interval coverage, an uninformed parameter, reproducibility,
resuming, and the importance-sampling check.

A linear-Gaussian model (conjugate: its posterior is known in closed form) runs
the many chains of the coverage test in seconds; the real model runs the
recovery / uninformed-parameter test and the golden numbers.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from _linear_problem import NOISE, PRIOR, X, Linear
from spart_uq import simulate
from spart_uq.probability import calibration as cal
from spart_uq.probability import importance, mcmc
from spart_uq.probability.distributions import make_distribution as md


def _chain(logpost, seed, steps=250, walkers=8, **kw):
    start = mcmc.start_walkers(logpost, PRIOR, walkers, seed=seed)
    return mcmc.run_chain(logpost, ("t0", "t1"), start, seed=seed, max_steps=steps,
                          target_ess=10**9, progress=False, **kw)


@pytest.mark.slow
def test_credible_intervals_cover_the_truth_at_the_nominal_rate():
    """40 data sets from truths drawn from the prior: each 90 % interval of t0 and
    t1 covers its truth; 80 intervals, a 99.9 % binomial band around 72."""
    rng = np.random.default_rng(11)
    hits = []
    for k in range(40):
        truth = np.array([rng.normal(0, 2), rng.normal(1, 2)])
        y = truth[0] + truth[1] * X + rng.normal(0, NOISE, X.size)
        ch = _chain(Linear(y), seed=k)
        kept = ch.positions[ch.burn:].reshape(-1, 2)
        lo, hi = np.quantile(kept, [0.05, 0.95], axis=0)
        hits += list((lo <= truth) & (truth <= hi))
    n, lo_k, hi_k = len(hits), *stats.binom(80, 0.9).ppf([0.0005, 0.9995])
    assert lo_k <= sum(hits) <= hi_k, (sum(hits), n)
    assert sum(hits) == 73  # golden: the seeded test itself is pinned


@pytest.mark.slow
def test_chain_matches_the_conjugate_posterior_and_a_pinned_golden_chain():
    rng = np.random.default_rng(5)
    y = 0.3 + 1.7 * X + rng.normal(0, NOISE, X.size)
    lp = Linear(y)
    ch = _chain(lp, seed=3, steps=1000)
    kept = ch.positions[ch.burn:].reshape(-1, 2)
    mean, cov = lp.exact()
    # within 4 Monte Carlo errors (8000 draws worth about 8000 / tau, tau < 30)
    assert np.all(np.abs(kept.mean(axis=0) - mean) < 4 * np.sqrt(np.diag(cov) * 30 / kept.shape[0]))
    np.testing.assert_allclose(kept.std(axis=0), np.sqrt(np.diag(cov)), rtol=0.1)
    # golden: the seeded chain's last position of walker 0 and its burn-in
    np.testing.assert_allclose(ch.positions[-1, 0], GOLDEN_LAST, rtol=1e-12)
    assert ch.burn == GOLDEN_BURN


GOLDEN_LAST = [0.36694021399412813, 1.7928113229958282]
GOLDEN_BURN = 86


@pytest.mark.slow
def test_resumed_chain_equals_an_uninterrupted_one(tmp_path):
    rng = np.random.default_rng(6)
    lp = Linear(0.3 + 1.7 * X + rng.normal(0, NOISE, X.size))
    fp = {"case": 1}
    whole = _chain(lp, seed=9, steps=750, folder=tmp_path / "a", fingerprint=fp)
    _chain(lp, seed=9, steps=250, folder=tmp_path / "b", fingerprint=fp)   # "killed" at 250
    resumed = _chain(lp, seed=9, steps=750, folder=tmp_path / "b", fingerprint=fp)
    assert resumed.resumed_at == 250
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.log_prob, whole.log_prob)
    np.testing.assert_array_equal(resumed.accepted, whole.accepted)
    # a lost last segment (killed while writing it) is computed again, identically
    (tmp_path / "a" / "segment-00000500.npz").unlink()
    again = _chain(lp, seed=9, steps=750, folder=tmp_path / "a", fingerprint=fp)
    assert again.resumed_at == 500
    np.testing.assert_array_equal(again.positions, whole.positions)
    with pytest.raises(mcmc.CheckpointMismatch, match="another calibration"):
        _chain(lp, seed=9, steps=750, folder=tmp_path / "a", fingerprint={"case": 2})


@pytest.mark.slow
def test_importance_check_agrees_with_the_chain():
    rng = np.random.default_rng(8)
    lp = Linear(0.3 + 1.7 * X + rng.normal(0, NOISE, X.size))
    ch = _chain(lp, seed=4, steps=1000)
    kept = ch.positions[ch.burn:]
    d = ch.diagnostics
    summary = d.assign(mean=kept.mean(axis=(0, 1)), sd=kept.std(axis=(0, 1)))
    x, logw = importance.importance_sample(lp, PRIOR, 200_000, seed=1)
    table, ess = importance.compare(("t0", "t1"), summary, x, logw)
    assert ess > 1000 and table["agrees"].all()
    mean, cov = lp.exact()
    np.testing.assert_allclose(table["is_mean"], mean, atol=5 * table["is_se_mean"].max())
    assert importance.verdict(table, ess, 200_000).startswith("Agrees")
    # a chain stuck away from the posterior is caught
    wrong = summary.assign(mean=summary["mean"] + 10 * summary["sd"])
    assert not importance.compare(("t0", "t1"), wrong, x, logw)[0]["agrees"].any()


# -- the real model ------------------------------------------------------------------

TESTS = {"M0": np.array([300.0, 450.0, 533.0, 612.0]), "M_ch": np.array([0.0, 30.0, 18.0, 0.0]),
         "V_ent": np.array([300.0, 320.0, 280.2, 260.3])}


@pytest.mark.slow
def test_real_model_recovers_the_soil_and_returns_the_prior_of_mu0():
    """Under constant spin mu0 enters no depth: its posterior is its prior (sd ratio 1);
    F0 and B, which the depths inform, are recovered within their 90 % intervals."""
    truth = {"F0": 26000.0, "B": 11.5}
    y = simulate({**TESTS, **truth})["L_tot"].to_numpy() + np.array([0.4, -0.8, 0.3, 0.6])
    pri = {"F0": md("F0", {"dist": "uniform", "low": 20000.0, "high": 34000.0}),
           "B": md("B", {"dist": "uniform", "low": 8.0, "high": 14.0}),
           "mu0": md("mu0", {"dist": "uniform", "low": 0.1, "high": 0.3})}
    p = cal.make_problem(pri, TESTS, {"L_tot": y}, {"L_tot": 1.0})
    lp = cal.LogPosterior(p)
    ch = mcmc.run_chain(lp, p.names, mcmc.start_walkers(lp, p.priors, 8, seed=2), seed=2,
                        max_steps=500, target_ess=10**9, progress=False)
    kept = ch.positions[ch.burn:].reshape(-1, 3)
    lo, hi = np.quantile(kept, [0.05, 0.95], axis=0)
    assert lo[0] <= truth["F0"] <= hi[0] and lo[1] <= truth["B"] <= hi[1]
    prior_mean, prior_sd = cal.prior_moments(pri["mu0"])
    assert kept[:, 2].std() / prior_sd == pytest.approx(1.0, abs=0.15)
    assert abs(kept[:, 2].mean() - prior_mean) < 0.3 * prior_sd
    assert kept[:, 0].std() / cal.prior_moments(pri["F0"])[1] < 0.5   # F0 informed
    # golden: the seeded chain on the real model is pinned
    np.testing.assert_allclose(ch.positions[-1, 0], GOLDEN_REAL, rtol=1e-9)


GOLDEN_REAL = [26489.33197597791, 11.372301241336709, 0.20090492187662984]


@pytest.mark.slow
def test_walking_the_normal_scores_gives_the_same_posterior():
    """mcmc.PriorTransform: the chain in z = Phi^-1(F(x)), mapped back, is the posterior."""
    rng = np.random.default_rng(12)
    lp = Linear(0.3 + 1.7 * X + rng.normal(0, NOISE, X.size))
    pt = mcmc.PriorTransform(lp, PRIOR)
    np.testing.assert_allclose(pt.to_x(np.zeros(2)), [0.0, 1.0], atol=1e-12)  # the medians
    start = mcmc.start_walkers(pt, pt.standard_priors(), 8, seed=1)
    ch = mcmc.run_chain(pt, ("t0", "t1"), start, seed=1, max_steps=1000, target_ess=10**9,
                        progress=False, to_x=pt.to_x)
    kept = ch.positions[ch.burn:].reshape(-1, 2)
    mean, cov = lp.exact()
    assert np.all(np.abs(kept.mean(axis=0) - mean) < 4 * np.sqrt(np.diag(cov) * 30 / len(kept)))
    np.testing.assert_allclose(kept.std(axis=0), np.sqrt(np.diag(cov)), rtol=0.1)
    np.testing.assert_allclose(pt.to_x(ch.coords), ch.positions, rtol=0, atol=0)
