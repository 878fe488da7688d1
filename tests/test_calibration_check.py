"""The importance-sampling check's adaptive stage (issue 15, "Checks that it is right").

Where the prior draws are worth fewer than importance.MIN_ESS draws (a posterior
narrow against its priors), population Monte Carlo fitted to those same draws, with
no use of the chain, estimates the posterior again.  A linear-Gaussian problem
whose posterior is known in closed form, with data so precise that the prior draws
are worth almost nothing, checks it.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import _linear_problem
from spart_uq.probability import calibration as cal
from spart_uq.probability import importance
from spart_uq.probability.distributions import make_distribution as md

X = np.linspace(-1.0, 1.0, 12)
NOISE = 0.01                      # precise data: the posterior is ~0.3 % of the priors' width
PRIOR = (md("t0", {"dist": "uniform", "low": -3.0, "high": 3.0}),
         md("t1", {"dist": "lognormal", "mu": 0.5, "sigma": 0.5}))


def Linear(y):
    """The linear problem (tests/_linear_problem.py) with this file's design and priors."""
    return _linear_problem.Linear(y, X, NOISE, PRIOR)


def _problem():
    rng = np.random.default_rng(3)
    return Linear(0.4 + 1.6 * X + rng.normal(0, NOISE, X.size))


@pytest.fixture(scope="module")
def stages():
    lp = _problem()
    x, logw = importance.importance_sample(lp, PRIOR, 100_000, seed=7)
    x2, lw2, rounds = importance.adaptive_sample(lp, PRIOR, x, logw, seed=7)
    return lp, (x, logw), (x2, lw2, rounds)


def test_the_prior_draws_are_inconclusive_and_the_adaptive_stage_is_not(stages):
    lp, (x, logw), (x2, lw2, rounds) = stages
    assert importance.weighted_moments(x, logw)[4] < importance.MIN_ESS
    mean, sd, se_m, se_s, ess = importance.weighted_moments(x2, lw2)
    assert rounds == importance.ADAPT_ROUNDS + 1 and len(x2) == importance.FINAL_SAMPLES
    assert ess > 0.2 * len(x2)       # the fitted proposal is near the posterior
    exact_mean, exact_cov = lp.least_squares()
    assert np.all(np.abs(mean - exact_mean) < 4 * se_m), (mean, exact_mean, se_m)
    assert np.all(np.abs(sd - np.sqrt(np.diag(exact_cov))) < 4 * se_s)
    # golden: the seeded estimate itself is pinned
    np.testing.assert_allclose(mean, GOLDEN_MEAN, rtol=1e-10)
    assert ess == pytest.approx(GOLDEN_ESS, rel=1e-10)


GOLDEN_MEAN = [0.39894957365886374, 1.603150141063093]
GOLDEN_ESS = 163166.33469114674


def test_the_same_seed_gives_the_same_draws_however_the_blocks_are_mapped(stages):
    lp, (x, logw), (x2, lw2, _) = stages
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(2) as pool:
        x3, lw3, _ = importance.adaptive_sample(lp, PRIOR, x, logw, seed=7, mapper=pool.map)
    np.testing.assert_array_equal(x3, x2)
    np.testing.assert_array_equal(lw3, lw2)


def _summary(mean, sd, se):
    return pd.DataFrame({"parameter": ["t0", "t1"], "mean": mean, "sd": sd,
                         "mcse_mean": se, "mcse_sd": se})


def test_the_adaptive_check_agrees_with_the_truth_and_catches_a_wrong_chain(stages):
    lp, _, (x2, lw2, _) = stages
    exact_mean, exact_cov = lp.least_squares()
    sd = np.sqrt(np.diag(exact_cov))
    table, ess = importance.compare(("t0", "t1"), _summary(exact_mean, sd, sd / 100), x2, lw2)
    assert table["agrees"].all()
    how = "adaptive importance sampling"
    assert importance.verdict(table, ess, len(x2), how).startswith("Agrees: importance "
                                                                    "sampling (adaptive")
    wrong = _summary(exact_mean + 5 * sd, sd, sd / 100)
    table, ess = importance.compare(("t0", "t1"), wrong, x2, lw2)
    assert not table["agrees"].any()
    assert importance.verdict(table, ess, len(x2), how).startswith("Disagrees on t0, t1")


def test_no_finite_likelihood_is_refused():
    lp = _problem()
    x = np.zeros((10, 2))
    with pytest.raises(ValueError, match="no prior draw has a finite likelihood"):
        importance.adaptive_sample(lp, PRIOR, x, np.full(10, -np.inf), seed=1)


@pytest.mark.slow
def test_the_study_check_uses_the_adaptive_stage_and_says_so(monkeypatch):
    """The real model on 4 precise tests: the prior draws are too few, the table's
    estimate is 'adaptive' and the verdict names it; it agrees with the exact
    answer's neighbourhood (a wrong chain summary is caught)."""
    from spart_uq import simulate
    from spart_uq.studies.methods import _calibration_run as runmod
    tests = {"M0": np.array([300.0, 450.0, 533.0, 612.0]),
             "M_ch": np.array([0.0, 30.0, 18.0, 0.0]),
             "V_ent": np.array([300.0, 320.0, 280.2, 260.3])}
    y = simulate({**tests, "F0": 26000.0, "B": 11.5})["L_tot"].to_numpy()
    pri = {"F0": md("F0", {"dist": "uniform", "low": 20000.0, "high": 34000.0}),
           "B": md("B", {"dist": "uniform", "low": 8.0, "high": 14.0})}
    p = cal.make_problem(pri, tests, {"L_tot": y}, {"L_tot": 0.05})
    monkeypatch.setattr(importance, "MIN_SAMPLES", 20_000)
    x, logw = importance.importance_sample(cal.LogPosterior(p), p.priors, 20_000, seed=3)
    m, sd, *_ = importance.weighted_moments(*importance.adaptive_sample(
        cal.LogPosterior(p), p.priors, x, logw, seed=3)[:2])
    good = pd.DataFrame({"parameter": ["F0", "B"], "mean": m, "sd": sd,
                         "mcse_mean": sd / 50, "mcse_sd": sd / 50})
    table, ess, n, how = runmod.is_check(p, good, 3, {"jobs": 1, "progress": False})
    assert list(table["estimate"]) == ["adaptive", "adaptive"] and n == importance.FINAL_SAMPLES
    assert ess > 1000 and table["agrees"].all()
    assert "adaptive importance sampling" in how and "worth" in how
    assert importance.verdict(table, ess, n, how).startswith("Agrees")
    bad = good.assign(mean=good["mean"] + 10 * good["sd"])
    assert not runmod.is_check(p, bad, 3, {"jobs": 1, "progress": False})[0]["agrees"].any()
