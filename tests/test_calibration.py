"""Calibration library: priors, the problem's checks, the likelihood, posterior resampling.

The log densities are checked against scipy's; the likelihood against a hand
computation on the model's own outputs; every refusal of make_problem names
its field.  The sampler is tested in test_calibration_sampler.py, the study
method in test_calibration_study.py.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq import simulate
from spart_uq.probability import calibration as cal
from spart_uq.probability.distributions import make_distribution as md

PRIORS = {
    "uniform": (md("x", {"dist": "uniform", "low": 1.0, "high": 3.0}), stats.uniform(1, 2)),
    "triangular": (md("x", {"dist": "triangular", "low": 1.0, "mode": 1.5, "high": 3.0}),
                   stats.triang(0.25, 1, 2)),
    "normal": (md("x", {"dist": "normal", "mean": 2.0, "sd": 0.4}), stats.norm(2, 0.4)),
    "truncnorm": (md("x", {"dist": "truncnorm", "mean": 2.0, "sd": 1.0, "low": 1.5, "high": 3.0}),
                  stats.truncnorm(-0.5, 1.0, 2.0, 1.0)),
    "lognormal": (md("x", {"dist": "lognormal", "mu": 0.5, "sigma": 0.3}),
                  stats.lognorm(0.3, scale=np.exp(0.5))),
}


@pytest.mark.parametrize("name", PRIORS)
def test_log_prior_equals_scipy_inside_and_minus_inf_outside(name):
    d, law = PRIORS[name]
    x = np.linspace(-1.0, 5.0, 601)
    ours, ref = cal.log_prior(d, x), law.logpdf(x)
    inside = np.isfinite(ref)
    np.testing.assert_allclose(ours[inside], ref[inside], rtol=1e-12, atol=1e-12)
    assert np.all(ours[~inside] == -np.inf)
    mean, sd = cal.prior_moments(d)
    assert (mean, sd) == pytest.approx((law.mean(), law.std()), rel=1e-12)


# -- a small problem on the real model ------------------------------------------------

TRUE = {"F0": 26000.0, "B": 11.5}
TESTS = {"M0": np.array([300.0, 450.0, 533.0, 612.0]), "M_ch": np.array([0.0, 30.0, 18.0, 0.0]),
         "V_ent": np.array([300.0, 320.0, 280.2, 260.3])}


GOLDEN_L_TOT = [52.71198765288466, 161.1544167270469, 140.57146049848436, 103.58914390403869]
GOLDEN_LP = -21.397032673122553


def _priors():
    return {"F0": md("F0", {"dist": "uniform", "low": 20000.0, "high": 34000.0}),
            "B": md("B", {"dist": "uniform", "low": 8.0, "high": 14.0})}


def _observed():
    return simulate({**TESTS, **TRUE})["L_tot"].to_numpy().copy()


def test_log_likelihood_is_the_normal_density_of_the_residuals():
    y = _observed() + np.array([0.5, -1.0, 0.25, 2.0])
    p = cal.make_problem(_priors(), TESTS, {"L_tot": y}, {"L_tot": 1.5})
    lp = cal.LogPosterior(p)
    theta = np.array([[26000.0, 11.5], [25000.0, 12.0]])
    model = np.vstack([simulate({**TESTS, "F0": f, "B": b})["L_tot"].to_numpy()
                       for f, b in theta])
    want = stats.norm(model, 1.5).logpdf(y).sum(axis=1) + np.log(1 / 14000) + np.log(1 / 6)
    np.testing.assert_allclose(lp(theta), want, rtol=1e-12)
    # golden values: the depths at the truth and the log-posterior away from it
    # (they move if the model or the likelihood does)
    np.testing.assert_allclose(_observed(), GOLDEN_L_TOT, rtol=1e-10)
    assert lp(theta)[1] == pytest.approx(GOLDEN_LP, abs=1e-8)


def test_student_t_and_unobserved_cells_and_unknown_sigma():
    y = _observed()
    y[1] = np.nan  # L_tot not observed in test 2, only its burn time
    res = simulate({**TESTS, **TRUE})
    t = np.full(4, np.nan)
    t[1] = res["T_ps"].iloc[1] + 0.01
    pri = dict(_priors(), sigma_L_tot=md("s", {"dist": "uniform", "low": 0.1, "high": 5.0}))
    p = cal.make_problem(pri, TESTS, {"L_tot": y, "T_ps": t}, {"T_ps": 0.05},
                         likelihood="student_t", nu=3.0)
    assert p.names == ("F0", "B", "sigma_L_tot")
    theta = np.array([[26000.0, 11.5, 2.0]])
    r = (y - res["L_tot"].to_numpy()) / 2.0
    want = (np.nansum(stats.t(3.0).logpdf(r) - np.log(2.0)) + stats.t(3.0).logpdf(0.2)
            - np.log(0.05) + np.log(1 / 14000 / 6 / 4.9))
    assert cal.LogPosterior(p)(theta)[0] == pytest.approx(want, rel=1e-12)


def test_outside_the_prior_or_a_failed_run_is_minus_inf_and_counted():
    p = cal.make_problem(_priors(), TESTS, {"L_tot": _observed()}, {"L_tot": 1.0})
    lp = cal.LogPosterior(p)
    out = lp(np.array([[19000.0, 11.0], [26000.0, 11.5]]))
    assert out[0] == -np.inf and np.isfinite(out[1])
    assert lp.counts()["outside the prior or a range"] == 1
    assert lp.counts()["model runs"] == 4  # one walker's four tests


@pytest.mark.parametrize("kw, match", [
    ({"observed": {"L_tot": [np.nan] * 4}}, "has no observation in any test"),
    ({"observed": {"L_twin": [1.0] * 4}}, "cannot be observed"),
    ({"observed": {"L_tot": []}}, "no data rows"),
    ({"sigma": {"L_tot": -1.0}}, "must be a number > 0"),
    ({"sigma": {}}, "measurement error of L_tot is missing"),
    ({"tests": dict(TESTS, V_ent=np.array([300.0, -5.0, 280.0, 260.0]))}, "data.V_ent: test 2"),
    ({"tests": dict(TESTS, F0=np.ones(4))}, "also a calibrated input"),
    ({"tests": dict(TESTS, colour=np.ones(4))}, "data.colour: not an input"),
    ({"tests": dict(TESTS, M_ch=np.array([0.0, 500.0, 0.0, 0.0]))}, "M_ch must be below M0"),
    ({"likelihood": "cauchy"}, "likelihood: must be one of"),
])
def test_make_problem_refuses_by_name(kw, match):
    args = {"priors": _priors(), "tests": TESTS, "observed": {"L_tot": _observed()},
            "sigma": {"L_tot": 1.0}}
    kw = dict(kw)  # a copy: the parameter itself is reused when the test runs again
    extra = {k: kw.pop(k) for k in list(kw) if k in ("likelihood",)}
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        cal.make_problem(**args, **extra)


def test_a_test_with_no_observation_is_refused():
    y = _observed()
    t = y.copy()
    t[2] = np.nan
    y[2] = np.nan
    with pytest.raises(ValueError, match="test 3 has no observation"):
        cal.make_problem(_priors(), TESTS, {"L_tot": y, "T_ps": t},
                         {"L_tot": 1.0, "T_ps": 0.1})


def test_unknown_sigma_needs_a_positive_prior():
    pri = dict(_priors(), sigma_L_tot=md("s", {"dist": "normal", "mean": 1.0, "sd": 0.5}))
    with pytest.raises(ValueError, match="inputs.sigma_L_tot: a measurement error must be > 0"):
        cal.make_problem(pri, TESTS, {"L_tot": _observed()}, {})


def test_posterior_rows_resample_joint_draws_seeded_and_by_block(tmp_path):
    rng = np.random.default_rng(0)
    draws = pd.DataFrame({"walker": 0, "step": np.arange(500), "F0": rng.normal(size=500)})
    draws["B"] = 2 * draws["F0"] + 1  # a perfectly correlated pair
    draws["log_posterior"] = 0.0
    path = tmp_path / "posterior.parquet"
    draws.to_parquet(path)
    rows = cal.posterior_rows(path, ["F0", "B"], 0, 10000, seed=7)
    np.testing.assert_array_equal(rows[:, 1], 2 * rows[:, 0] + 1)  # joint draws kept
    part = cal.posterior_rows(path, ["F0", "B"], 4000, 9000, seed=7)
    np.testing.assert_array_equal(part, rows[4000:9000])  # any range alone
    assert not np.array_equal(cal.posterior_rows(path, ["F0"], 0, 100, seed=8), rows[:100, :1])
    # golden: the resampling itself is pinned
    assert rows[0, 0] == pytest.approx(draws["F0"].iloc[_first_index(7)], abs=0)
    with pytest.raises(ValueError, match="has no draws of 'mu0'"):
        cal.posterior_rows(path, ["mu0"], 0, 1, seed=0)


def _first_index(seed):
    ss = np.random.SeedSequence(seed, spawn_key=(16, 9, 0))
    return int(np.random.default_rng(ss).integers(0, 500, 4096)[0])


def test_an_observed_spin_gain_runs_spin_gain_with_the_gas_inputs():
    """G observed: the likelihood comes from spin_gain's G (thrust loss with a
    calibrated gas input nu), one call over walkers x tests."""
    from spart_uq.probability.gain import spin_gain
    gain = {"twin_drag": "poncelet", "thrust_loss": True, "spinup_speed_loss": 0.05}
    pri = {"b": md("b", {"dist": "uniform", "low": 0.1, "high": 0.3}),
           "nu": md("nu", {"dist": "uniform", "low": 0.5, "high": 0.67})}
    g = spin_gain({**TESTS, "b": 0.2, "nu": 0.585}, **gain)["G"].to_numpy()
    p = cal.make_problem(pri, TESTS, {"G": g + 0.001}, {"G": 0.01}, gain=gain)
    theta = np.array([[0.2, 0.585], [0.25, 0.6]])
    want = [stats.norm(spin_gain({**TESTS, "b": b, "nu": nu}, **gain)["G"], 0.01)
            .logpdf(g + 0.001).sum() + np.log(1 / 0.2 / 0.17) for b, nu in theta]
    np.testing.assert_allclose(cal.LogPosterior(p)(theta), want, rtol=1e-12)
