"""The calibration's posterior and sampler, pinned where the first pins left survivors.

Written from mutation testing (docs/mutation.md, fourth session, target
``calibration``): every refusal of :func:`~spart_uq.probability.calibration.make_problem`
compared whole; the problem it builds; ``log_prior`` and ``LogPosterior.log_prior``
at the ends of each support and input range; ``predict`` with nothing varying
between tests; the likelihood's bad cells; the checkpoint and a resumed chain; the
sampler's start (the polish, the Laplace covariance, the ball), burn-in, tau, the
convergence rule at its thresholds and the bar, against their definitions on small
problems.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq.probability import calibration as cal
from spart_uq.probability.distributions import make_distribution as md


def uniform(lo, hi):
    return md("x", {"dist": "uniform", "low": lo, "high": hi})


PRI = {"F0": uniform(20000.0, 34000.0)}
TESTS = {"M0": np.array([300.0, 450.0]), "V_ent": np.array([300.0, 320.0])}
OBS = {"L_tot": np.array([50.0, 60.0])}

_LOG_MASS = np.log(stats.norm.cdf(1.0) - stats.norm.cdf(-0.5)) + 0.5 * np.log(2 * np.pi)
_SIG_TAIL = "; use lognormal, uniform or truncnorm on positive values"


@pytest.mark.parametrize("kw, message", [
    ({"likelihood": "cauchy"}, "likelihood: must be one of normal, student_t; got 'cauchy'"),
    ({"nu": 0}, "nu: must be a number > 0; got 0"),
    ({"nu": True}, "nu: must be a number > 0; got True"),
    ({"nu": "4"}, "nu: must be a number > 0; got '4'"),
    ({"nu": float("nan")}, "nu: must be a number > 0; got nan"),
    ({"observed": {}}, "study.outputs: name at least one observed output"),
    ({"observed": {"L_twin": [1.0, 2.0]}},
     "study.outputs: 'L_twin' cannot be observed; allowed: L_in, L_vopt, L_ps, L_v0, L_tot, "
     "T_ps, V_opt, omega_end, G"),
    ({"observed": {"L_tot": []}}, "data: no tests (no data rows)"),
    ({"observed": {"L_tot": [[1.0, 2.0]]}}, "data: no tests (no data rows)"),
    ({"observed": {"L_tot": [np.nan, np.nan]}},
     "data.L_tot: output 'L_tot' has no observation in any test; give it a column with values "
     "or remove it from study.outputs"),
    ({"observed": {"L_tot": [1.0, 2.0], "T_ps": [1.0, 2.0, 3.0]},
      "sigma": {"L_tot": 1.0, "T_ps": 1.0}},
     "data: observed outputs have different lengths [2, 3]"),
    ({"observed": {"L_tot": [1.0, np.nan, 3.0], "T_ps": [1.0, np.nan, np.nan]},
      "sigma": {"L_tot": 1.0, "T_ps": 1.0}, "tests": {}},
     "data: test 2 has no observation of L_tot, T_ps; remove it or give a value"),
    ({"tests": {"colour": [1.0, 2.0]}},
     "data.colour: not an input of simulate nor an observed output"),
    ({"tests": {"F0": [1.0, 2.0]}},
     "data.F0: also a calibrated input [inputs.F0]; an input is measured per test or "
     "calibrated, not both"),
    ({"tests": {"M0": [1.0]}}, "data.M0: needs a finite number in each of the 2 tests"),
    ({"tests": {"M0": [1.0, np.inf]}}, "data.M0: needs a finite number in each of the 2 tests"),
    ({"tests": {"V_ent": [300.0, -5.0]}},
     "data.V_ent: test 2: input 'V_ent' must be finite and in [0, inf); row 1 is -5.0"),
    ({"tests": {"beta_deg": [45.0, 90.0]}},
     "data.beta_deg: test 2: input 'beta_deg' must be finite and in (0, 90); row 1 is 90.0"),
    ({"tests": {"M_ch": [0.0, 600.0]}},
     "data.M_ch: test 2: M_ch must be below M0 (the propellant is part of the mass)"),
    ({"tests": {"M0": [300.0, 10.0]}},
     "data.M_ch: test 2: M_ch must be below M0 (the propellant is part of the mass)"),
    ({"tests": {"M_ch": [0.0, 533.0]}},            # the nominal M0: equal is refused too
     "data.M_ch: test 2: M_ch must be below M0 (the propellant is part of the mass)"),
    ({"tests": {}, "fixed": {"M0": 10.0}},
     "data.M_ch: test 1: M_ch must be below M0 (the propellant is part of the mass)"),
    ({"tests": {"M0": [300.0, 450.0]}, "fixed": {"M_ch": 400.0}},
     "data.M_ch: test 1: M_ch must be below M0 (the propellant is part of the mass)"),
    ({"sigma": {"L_tot": -1.0}},
     "data.sigma_L_tot: test 1: a measurement error must be a number > 0 [unit of L_tot]; got -1"),
    ({"sigma": {"L_tot": [1.0, 0.0]}},
     "data.sigma_L_tot: test 2: a measurement error must be a number > 0 [unit of L_tot]; got 0"),
    ({"sigma": {"L_tot": [1.0, np.nan]}},
     "data.sigma_L_tot: test 2: a measurement error must be a number > 0 [unit of L_tot]; "
     "got nan"),
    ({"sigma": {}},
     "data.sigma_L_tot: the measurement error of L_tot is missing; give sigma_L_tot in [data] "
     "(a number or a column) or [inputs.sigma_L_tot]"),
    ({"priors": dict(PRI, sigma_L_tot=uniform(0.1, 5.0))},
     "data.sigma_L_tot: given, and also [inputs.sigma_L_tot]; give one"),
    ({"priors": dict(PRI, sigma_L_tot=md("s", {"dist": "normal", "mean": 1.0, "sd": 0.5})),
      "sigma": {}},
     "inputs.sigma_L_tot: a measurement error must be > 0; its prior normal(mean=1, sd=0.5) "
     "reaches -inf" + _SIG_TAIL),
    ({"priors": dict(PRI, sigma_L_tot=uniform(-1.0, 5.0)), "sigma": {}},
     "inputs.sigma_L_tot: a measurement error must be > 0; its prior uniform(low=-1, high=5) "
     "reaches -1" + _SIG_TAIL),
    ({"priors": dict(PRI, sigma_T_ps=uniform(0.1, 5.0))},
     "inputs.sigma_T_ps: no observed output 'T_ps' to be its measurement error"),
    ({"priors": dict(PRI, colour=uniform(0.1, 5.0))}, "inputs.colour: not an input of simulate"),
    ({"priors": {}}, "inputs: name at least one input to calibrate, e.g. [inputs.F0]"),
])
def test_make_problem_messages_whole(kw, message):
    args = dict(priors=PRI, tests=TESTS, observed=OBS, sigma={"L_tot": 1.0}) | kw
    with pytest.raises(ValueError) as e:
        cal.make_problem(args.pop("priors"), args.pop("tests"), args.pop("observed"),
                         args.pop("sigma"), **args)
    assert str(e.value) == message


def test_make_problem_builds_every_field():
    ln = md("s", {"dist": "lognormal", "mu": 0.0, "sigma": 0.5})      # support from 0: allowed
    pri = {"sigma_T_ps": uniform(0.0, 1.0), "B": uniform(8.0, 14.0), "sigma_L_tot": ln,
           "F0": PRI["F0"], "nu": uniform(0.5, 0.6)}
    obs = {"L_tot": [50, 60, np.nan], "T_ps": [np.nan, 0.5, 0.6], "V_opt": [1, 2, 3]}
    tests = {"M0": [300, 450, 500], "M_ch": [0, 0, 10]}
    # a sigma where its output is not observed is not read: NaN or 0 are taken as 1
    sigma = {"L_tot": "sigma_L_tot", "V_opt": [0.5, 0.25, 2.0], "T_ps": None}
    gain = {"twin_drag": "poncelet"}
    p = cal.make_problem(pri, tests, obs, sigma, fixed={"D": 0.2}, likelihood="student_t",
                         nu=3, model_options={"spin": "none"}, gain=gain)
    assert p.names == ("B", "F0", "nu", "sigma_T_ps", "sigma_L_tot")
    assert p.priors == (pri["B"], pri["F0"], pri["nu"], pri["sigma_T_ps"], ln)
    assert p.model_names == ("B", "F0", "nu") and p.n_tests == 3
    assert list(p.tests) == ["M0", "M_ch"] and list(p.observed) == ["L_tot", "T_ps", "V_opt"]
    for k in p.tests:
        assert p.tests[k].dtype == np.float64
        np.testing.assert_array_equal(p.tests[k], tests[k])
    for k in p.observed:
        assert p.observed[k].dtype == np.float64
        np.testing.assert_array_equal(p.observed[k], obs[k])
    assert p.sigma["L_tot"] == "sigma_L_tot" and p.sigma["T_ps"] == "sigma_T_ps"
    np.testing.assert_array_equal(p.sigma["V_opt"], [0.5, 0.25, 2.0])
    assert p.fixed == {"D": 0.2} and p.model == {"spin": "none"} and p.gain == gain
    assert p.gain is not gain and p.likelihood == "student_t"
    assert p.nu == 3.0 and type(p.nu) is float
    q = cal.make_problem(PRI, {}, {"L_tot": [50.0, np.nan], "T_ps": [np.nan, 1.0]},
                         {"L_tot": [2.0, np.nan], "T_ps": [0.0, 0.5]})
    np.testing.assert_array_equal(q.sigma["L_tot"], [2.0, 1.0])
    np.testing.assert_array_equal(q.sigma["T_ps"], [1.0, 0.5])
    assert (q.likelihood, q.nu, q.model, q.gain, q.fixed, q.tests) == (
        "normal", 4.0, {}, None, {}, {})


@pytest.mark.parametrize("spec, x, want", [
    # every support closed at both ends, open just outside
    ({"dist": "uniform", "low": 1.0, "high": 3.0},
     [np.nextafter(1.0, 0.0), 1.0, 2.0, 3.0, np.nextafter(3.0, 4.0)],
     [-np.inf, -np.log(2.0), -np.log(2.0), -np.log(2.0), -np.inf]),
    ({"dist": "triangular", "low": 1.0, "mode": 1.5, "high": 3.0},
     [1.0, 1.25, 1.5, 2.25, 3.0, 3.5],
     [-np.inf, np.log(0.5), 0.0, np.log(0.5), -np.inf, -np.inf]),
    # the mode at an end: the peak, 2 / (high - low), at that end (was NaN at high)
    ({"dist": "triangular", "low": 1.0, "mode": 1.0, "high": 3.0},
     [np.nextafter(1.0, 0.0), 1.0, 2.0, 3.0], [-np.inf, 0.0, np.log(0.5), -np.inf]),
    ({"dist": "triangular", "low": 1.0, "mode": 3.0, "high": 3.0},
     [1.0, 2.0, 3.0, np.nextafter(3.0, 4.0)], [-np.inf, np.log(0.5), 0.0, -np.inf]),
    ({"dist": "truncnorm", "mean": 2.0, "sd": 1.0, "low": 1.5, "high": 3.0},
     [np.nextafter(1.5, 0.0), 1.5, 3.0, np.nextafter(3.0, 4.0)],
     [-np.inf, -0.125 - _LOG_MASS, -0.5 - _LOG_MASS, -np.inf]),
    ({"dist": "lognormal", "mu": 0.5, "sigma": 0.3}, [-1.0, 0.0, 1.0, np.exp(0.5)],
     [-np.inf, -np.inf, -0.5 * (0.5 / 0.3) ** 2 - np.log(0.3) - 0.5 * np.log(2 * np.pi),
      -np.log(0.3) - 0.5 * np.log(2 * np.pi) - 0.5]),
    ({"dist": "normal", "mean": 2.0, "sd": 0.4}, [-np.inf, -1e150, 2.0, 2.4],
     [-np.inf, -3.125e300, -np.log(0.4) - 0.5 * np.log(2 * np.pi),
      -0.5 - np.log(0.4) - 0.5 * np.log(2 * np.pi)]),
])
def test_log_prior_at_the_ends_of_each_support(spec, x, want):
    d = md("x", spec)
    with np.errstate(all="raise"):
        got = cal.log_prior(d, np.array(x))
    np.testing.assert_allclose(got, want, rtol=1e-10)
    assert got.dtype == np.float64
    # integers are densities at those values, and a scalar gives a 0-d array
    assert cal.log_prior(d, 2) == pytest.approx(cal.log_prior(d, np.array([2.0]))[0], rel=1e-15)


def test_log_posterior_s_prior_at_the_ends_of_each_input_range():
    wide = md("x", {"dist": "normal", "mean": 0.0, "sd": 100.0})
    names = ("beta_deg", "theta_deg", "M_ch", "k_rot", "sigma_L_tot")
    pri = {k: wide for k in names[:-1]} | {"sigma_L_tot": uniform(-1.0, 1.0)}
    problem = cal.CalibrationProblem(names, tuple(pri[k] for k in names), {}, {},
                                     {"L_tot": np.ones(1)}, {"L_tot": "sigma_L_tot"})
    lp = cal.LogPosterior(problem)
    inside = [45.0, 0.0, 1.0, 0.5, 0.5]
    rows, finite = [inside], [True]
    # (column, value, inside the range?): beta_deg (0, 90), theta_deg [-90, 90], M_ch [0, inf),
    # k_rot [0, 1); sigma_ has no range of its own, only its prior's support
    for j, v, ok in [(0, 0.0, False), (0, 90.0, False), (0, 1e-9, True), (1, -90.0, True),
                     (1, 90.0, True), (1, 90.5, False), (2, 0.0, True), (2, -1e-9, False),
                     (3, 0.0, True), (3, 1.0, False), (4, -0.5, True), (4, 1.5, False)]:
        rows.append(inside[:j] + [v] + inside[j + 1:])
        finite.append(ok)
    got = lp.log_prior(np.array(rows))
    np.testing.assert_array_equal(np.isfinite(got), finite)
    want = [sum(float(cal.log_prior(d, x)) for d, x in zip(problem.priors, r))
            for r in np.array(rows)[finite]]
    np.testing.assert_allclose(got[finite], want, rtol=1e-14)
    assert (got[~np.array(finite)] == -np.inf).all()
    assert lp.log_prior(inside).shape == (1,)          # one row as a 1-d array
    assert lp.n_evals == 0                             # the prior alone is not an evaluation


def test_predict_where_nothing_varies_between_tests():
    from spart_uq import model, simulate
    # only the measurement error calibrated, no per-test input: the nominal model in each cell
    problem = cal.make_problem({"sigma_L_tot": uniform(0.5, 2.0)}, {},
                               {"L_tot": [50.0, 60.0], "T_ps": [1.0, np.nan]},
                               {"T_ps": 0.1}, fixed={"F0": 30000.0})
    out = cal.predict(problem, np.array([[1.0], [1.5], [0.7]]))
    ref = simulate({**model.NOMINAL, "F0": 30000.0})
    assert sorted(out) == ["L_tot", "T_ps", "ok"]
    for o in ("L_tot", "T_ps"):
        assert out[o].shape == (3, 2)
        np.testing.assert_allclose(out[o], ref[o].iloc[0], rtol=1e-13)
    assert out["ok"].dtype == bool and out["ok"].all() and out["ok"].shape == (3, 2)
    # one row of theta as a 1-d array
    np.testing.assert_array_equal(cal.predict(problem, [1.0])["L_tot"], out["L_tot"][:1])
    lp = cal.LogPosterior(problem)
    ll = lp.log_likelihood(np.array([[1.0], [2.0]]))
    r = (np.array([50.0, 60.0]) - ref["L_tot"].iloc[0]) / np.array([[1.0], [2.0]])
    t = (1.0 - ref["T_ps"].iloc[0]) / 0.1
    want = (-0.5 * r * r - 0.5 * np.log(2 * np.pi) - np.log([[1.0], [2.0]])).sum(axis=1) + (
        -0.5 * t * t - 0.5 * np.log(2 * np.pi) - np.log(0.1))
    np.testing.assert_allclose(ll, want, rtol=1e-12)
    assert lp.counts() == {"walker evaluations": 2, "outside the prior or a range": 0,
                           "failed model runs (status not ok)": 0, "model runs": 4}


# --- mcmc.py: the checkpoint, the transform ----------------------------------------------------

def test_checkpoint_sha_is_of_the_sorted_fingerprint_and_segments_of_any_lengths(tmp_path):
    import hashlib
    import json

    from spart_uq.probability import mcmc
    a = mcmc.Checkpoint(tmp_path, {"seed": 1, "walkers": 8, "data": [1, 2]})
    b = mcmc.Checkpoint(tmp_path, {"data": [1, 2], "walkers": 8, "seed": 1})
    want = hashlib.sha256(b'{"data": [1, 2], "seed": 1, "walkers": 8}').hexdigest()
    assert a.sha == b.sha == want
    assert json.dumps(b.fingerprint) == '{"data": [1, 2], "walkers": 8, "seed": 1}'
    rs = np.random.RandomState(1).get_state()
    pos = np.random.default_rng(1).random((9, 2, 1))
    for first, stop in ((0, 3), (3, 5), (5, 9)):        # three segments of 3, 2 and 4 steps
        a.save(first, pos[first:stop], np.full((stop - first, 2), float(first)), np.ones(2), rs)
    p, lp, acc, _ = b.load()                           # the other key order reads them
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(lp[:, 0], [0, 0, 0, 3, 3, 5, 5, 5, 5])
    np.testing.assert_array_equal(acc, [3.0, 3.0])


def test_checkpoint_makes_its_folders_and_writes_the_manifest_s_text(tmp_path):
    from spart_uq.probability import mcmc
    folder = tmp_path / "out" / "calibration" / "chain"
    store = mcmc.Checkpoint(folder, {"seed": 3})
    rs = np.random.RandomState(1).get_state()
    store.save(0, np.zeros((1, 2, 1)), np.zeros((1, 2)), np.zeros(2), rs)
    assert (folder / "manifest.json").read_bytes() == (
        b'{\n "sha256": "' + store.sha.encode() + b'",\n "fingerprint": {\n  "seed": 3\n }\n}')
    with np.load(folder / "segment-00000000.npz") as z:
        assert sorted(z.files) == ["accepted", "log_prob", "positions", "rs_cached", "rs_gauss",
                                   "rs_key", "rs_pos"]
        assert z["rs_key"].dtype == np.uint32


def test_prior_transform_of_a_plain_posterior_warns_nowhere_it_is_minus_inf():
    import warnings

    from spart_uq.probability import mcmc

    class Walled:               # no log_likelihood: the transform takes log p - log prior
        def __call__(self, x):
            return np.where(x[:, 0] > 0, -np.inf, -0.5 * (x * x).sum(axis=1))

        def log_prior(self, x):
            return np.where(np.atleast_2d(x)[:, 0] > 0, -np.inf, 0.0)
    zt = mcmc.PriorTransform(Walled(), (md("a", {"dist": "normal", "mean": 0.0, "sd": 1.0}),))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = zt(np.array([[1.0], [-2.0]]))
    np.testing.assert_array_equal(out, [-np.inf, -4.0])


def test_read_posterior_of_integer_columns_is_float(tmp_path):
    import pandas as pd
    path = tmp_path / "posterior.parquet"
    pd.DataFrame({"walker": [0, 1], "F0": [1, 2], "M0": [3, 4]}).to_parquet(path)
    data = cal.read_posterior(path)
    assert data.dtype == np.float64
    np.testing.assert_array_equal(data, [[1.0, 3.0], [2.0, 4.0]])


class Counted:
    """log N(x; (1, -0.5), diag(0.25, 4)) over rows; counts the calls and rows."""

    def __init__(self):
        self.calls = self.rows = 0

    def __call__(self, x):
        x = np.atleast_2d(x)
        self.calls += 1
        self.rows += x.shape[0]
        return -0.5 * (((x - [1.0, -0.5]) / [0.5, 2.0]) ** 2).sum(axis=1)


#: 8 walkers' start, integers (a float copy of them starts the same chain)
INIT = np.array([[1, 0], [0, -1], [2, 1], [1, -2], [0, 0], [2, -1], [1, 1], [1, -1]])


@pytest.mark.filterwarnings("ignore:More chains:UserWarning")   # arviz, on a chain this short
def test_a_resumed_chain_reads_its_log_probabilities_and_calls_nothing_twice(tmp_path, capsys):
    import re

    from spart_uq.probability import mcmc
    lp = Counted()
    kw = dict(seed=5, target_ess=10**6, moves="stretch")
    whole = mcmc.run_chain(lp, ("a", "b"), INIT.astype(float), max_steps=14, progress=False, **kw)
    assert (lp.calls, lp.rows) == (1 + 2 * 14, 8 + 8 * 14)   # the start, then a half a call
    assert capsys.readouterr().err == ""
    # stopped after step 10, where walker 2 had moved and is then held at step 11: resumed
    # with the log-probabilities of another step, it would move or keep the wrong one
    part = mcmc.run_chain(lp, ("a", "b"), INIT, folder=tmp_path, max_steps=10, **kw)
    err = capsys.readouterr().err
    assert re.search(r"(^|\r)calibration:  *\d+%\|", err) and "10/10 [" in err
    np.testing.assert_array_equal(part.positions, whole.positions[:10])   # integers as floats
    moved = np.any(np.diff(whole.positions, axis=0) != 0, axis=2)
    assert moved[8, 2] and not moved[9, 2]
    lp.calls = lp.rows = 0
    resumed = mcmc.run_chain(lp, ("a", "b"), None, folder=tmp_path, max_steps=14, **kw)
    err = capsys.readouterr().err        # the bar goes on from the stored steps, and is cleared
    assert "14/14 [" in err and "step/s]" in err and not err.endswith("\n")
    assert (lp.calls, lp.rows) == (2 * 4, 8 * 4)            # the stored log-probabilities read
    assert resumed.resumed_at == 10
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.log_prob, whole.log_prob)
    np.testing.assert_array_equal(resumed.accepted, whole.accepted)
    np.testing.assert_array_equal(whole.log_prob, lp(whole.positions.reshape(-1, 2)).reshape(14, 8))
    # not converged: the full table on the chain after its burn-in
    assert whole.burn > 0
    pd.testing.assert_frame_equal(whole.diagnostics,
                                  mcmc.diagnose(("a", "b"), whole.positions, whole.burn, 10**6)[0])
    # in other coordinates: the positions mapped, the sampler's own kept beside them
    mapped = mcmc.run_chain(lp, ("a", "b"), INIT, max_steps=14, progress=False,
                            to_x=lambda z: 2.0 * z + 1.0, **kw)
    np.testing.assert_array_equal(mapped.coords, whole.positions)
    np.testing.assert_array_equal(mapped.positions, 2.0 * whole.positions + 1.0)
    assert whole.coords is None


# --- mcmc.py: the start ----------------------------------------------------------------------

#: -log p = z A z / 2: a Hessian with one eigenvalue below 1 (capped) and one above
A = np.array([[4.0, 1.0], [1.0, 0.5]])


def quadratic(x):
    x = np.atleast_2d(x)
    return -0.5 * np.einsum("ij,jk,ik->i", x, A, x)


def test_laplace_cov_is_the_inverse_hessian_each_direction_capped_at_1():
    import warnings

    from spart_uq.probability import mcmc
    lam, V = np.linalg.eigh(A)
    assert lam[0] < 1 < lam[1]
    z = np.array([0.3, -0.2])
    shifted = lambda x: quadratic(np.atleast_2d(x) - z)       # noqa: E731
    np.testing.assert_allclose(mcmc._laplace_cov(shifted, lambda t: t, z, 2),
                               (V / np.maximum(lam, 1.0)) @ V.T, rtol=1e-7, atol=1e-9)
    # in units of a spread: x = 2 + 3 z, so the Hessian in z is 9 A
    lam9, V9 = np.linalg.eigh(9 * A)
    np.testing.assert_allclose(mcmc._laplace_cov(lambda x: quadratic(x - 2.0),
                                                 lambda t: 2.0 + 3.0 * t, np.zeros(2), 2),
                               (V9 / np.maximum(lam9, 1.0)) @ V9.T, rtol=1e-7, atol=1e-9)

    def walled(x):        # a wall between 1 and 2 steps above z_0 = 0: only the 2-step second
        # difference in z_0 leaves it, so the first row and column are the prior spread
        x = np.atleast_2d(x)
        return np.where(x[:, 0] > 1.5e-3, -np.inf, -0.5 * (4.0 * x[:, 0] ** 2 + 4.0 * x[:, 1] ** 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cov = mcmc._laplace_cov(walled, lambda t: t, np.zeros(2), 2)
    np.testing.assert_allclose(cov, [[1.0, 0.0], [0.0, 0.25]], rtol=1e-7, atol=1e-12)

    def shelf(x):         # a wall one step above z_1 = 0: a cross difference is inf - inf
        x = np.atleast_2d(x)
        return np.where(x[:, 1] > 5e-4, -np.inf, -0.5 * (4.0 * x[:, 0] ** 2 + 4.0 * x[:, 1] ** 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cov = mcmc._laplace_cov(shelf, lambda t: t, np.zeros(2), 2)
    np.testing.assert_array_equal(cov, np.eye(2))


def test_draw_ball_is_its_definition_and_shrinks_for_the_walkers_outside():
    from spart_uq.probability import mcmc
    z, cov = np.array([0.5, -0.25]), np.array([[0.5, 0.1], [0.1, 0.2]])
    x_of = lambda t: 1.0 + 2.0 * t          # noqa: E731
    inside = lambda x: np.where(np.atleast_2d(x)[:, 0] < 2.1, 0.0, -np.inf)   # noqa: E731
    got = mcmc._draw_ball(inside, x_of, z, cov, 6, np.random.default_rng(4))
    rng, L = np.random.default_rng(4), np.linalg.cholesky(cov + 1e-12 * np.eye(2))
    want, todo, shrink = np.empty((6, 2)), np.arange(6), 1.0
    rounds = 0
    while todo.size:
        pts = x_of(z + shrink * rng.standard_normal((todo.size, 2)) @ L.T)
        ok = pts[:, 0] < 2.1
        want[todo[ok]] = pts[ok]
        todo, shrink, rounds = todo[~ok], shrink * 0.7, rounds + 1
    assert rounds >= 3          # walkers redrawn in a ball shrunk twice over (0.7, then 0.49)
    np.testing.assert_array_equal(got, want)


def test_draw_ball_gives_up_after_50_rounds():
    from spart_uq.probability import mcmc
    calls = []

    def nowhere(x):
        calls.append(len(x))
        return np.full(len(x), -np.inf)
    with pytest.raises(ValueError) as e:
        mcmc._draw_ball(nowhere, lambda t: t, np.zeros(2), np.eye(2), 3, np.random.default_rng(0))
    assert str(e.value) == ("inputs: cannot place the walkers around the posterior mode inside "
                            "the priors' supports")
    assert calls == [3] * 50


class Shifted:
    """log N(x; mu, diag(0.25, 4)), -inf where |x_0| > 5 (a uniform prior's support)."""

    def __init__(self, mu):
        self.mu, self.sizes = np.asarray(mu), []

    def __call__(self, x):
        x = np.atleast_2d(x)
        self.sizes.append(len(x))
        out = -0.5 * (((x - self.mu) / [0.5, 2.0]) ** 2).sum(axis=1)
        return np.where(np.abs(x[:, 0]) <= 5.0, out, -np.inf)


START_PRIORS = (md("a", {"dist": "uniform", "low": -5.0, "high": 5.0}),
                md("b", {"dist": "normal", "mean": 0.0, "sd": 4.0}))


@pytest.mark.parametrize("mu, walkers, candidates, first", [
    ((1.0, -0.5), 8, None, [2048]), ((1.0, -0.5), 40, None, [2560]),
    ((1.0, -0.5), 80, None, [4096, 1024]), ((7.0, -0.5), 8, 300, [300])])
def test_start_walkers_polish_the_best_draw_to_the_mode_or_a_bound(monkeypatch, mu, walkers,
                                                                 candidates, first):
    from spart_uq.probability import mcmc
    seen, laplace = {}, mcmc._laplace_cov

    def spy(logpost, x_of, z, d):
        seen.update(z=z, x=x_of(z), center=x_of(np.zeros(d)), scale=x_of(np.ones(d)) - x_of(0))
        return laplace(logpost, x_of, z, d)
    monkeypatch.setattr(mcmc, "_laplace_cov", spy)
    lp = Shifted(mu)
    w = mcmc.start_walkers(lp, START_PRIORS, walkers, seed=3, candidates=candidates)
    assert w.shape == (walkers, 2) and np.isfinite(lp(w)).all()
    assert lp.sizes[:len(first)] == first        # the prior draws, in blocks of 4096 rows
    ppf = [p.ppf([0.5, 0.8413, 0.1587]) for p in START_PRIORS]
    np.testing.assert_allclose(seen["center"], [q[0] for q in ppf], atol=1e-15)
    np.testing.assert_allclose(seen["scale"], [(q[1] - q[2]) / 2 for q in ppf], rtol=1e-14)
    if mu[0] < 5:
        np.testing.assert_allclose(seen["x"], mu, atol=1e-5)
    else:      # the mode is outside the support: L-BFGS-B stops 2 h inside its bound
        assert seen["z"][0] == pytest.approx(5.0 / seen["scale"][0] - 2e-4, rel=1e-12)
        np.testing.assert_allclose(seen["x"][1], mu[1], atol=1e-5)


def test_log_likelihood_is_minus_inf_only_for_the_rows_with_a_bad_observed_cell():
    # two outputs; the second test's L_tot is not observed, so its cells are never read
    problem = cal.make_problem(PRI, TESTS, {"L_tot": [50.0, np.nan], "T_ps": [1.0, 2.0]},
                               {"L_tot": 2.0, "T_ps": [0.5, 0.25]})
    theta = np.zeros((6, 1))
    L = np.array([[51.0, np.nan], [51.0, 7.0], [np.inf, 7.0], [51.0, 7.0], [51.0, 7.0],
                  [np.nan, 7.0]])
    T = np.array([[1.5, 2.5], [1.5, 2.5], [1.5, 2.5], [1.5, np.nan], [1.5, 2.5], [1.5, 2.5]])
    ok = np.array([[True, True], [True, False], [True, True], [True, True], [False, True],
                   [True, True]])
    got = cal.log_likelihood(problem, theta, {"L_tot": L, "T_ps": T, "ok": ok})
    # row 0: NaN where L_tot is unobserved; row 1: not ok where only T_ps is observed
    # (bad); row 2: L_tot infinite; row 3: T_ps not finite (only the last output bad);
    # row 4: not ok in the first test; row 5: L_tot NaN where observed (only the first bad)
    c = -0.5 * np.log(2 * np.pi)
    want0 = (c - 0.125 - np.log(2.0)) + (c - 0.5 - np.log(0.5)) + (c - 2.0 - np.log(0.25))
    np.testing.assert_allclose(got[0], want0, rtol=1e-14)
    np.testing.assert_array_equal(got[1:], [-np.inf] * 5)


@pytest.mark.parametrize("nu", [5.0, 2.5, 1.0])
def test_student_t_density_of_any_nu(nu):
    # nu = 3 (the other tests) hides a changed gamma term: Gamma(2) = Gamma(1)
    problem = cal.make_problem(PRI, TESTS, OBS, {"L_tot": 1.0}, likelihood="student_t", nu=nu)
    r = np.array([-3.0, 0.0, 0.5, 40.0])
    np.testing.assert_allclose(cal._log_density(r, problem), stats.t(nu).logpdf(r), rtol=1e-13)


def test_predict_passes_the_model_s_options_and_takes_spin_gain_only_for_g(monkeypatch):
    from spart_uq import simulate
    from spart_uq.probability.gain import spin_gain
    opts = {"spin": "none", "v_opt": "numeric", "gravity": False}
    p = cal.make_problem(PRI, TESTS, OBS, {"L_tot": 1.0}, model_options=opts,
                         gain={"twin_drag": "poncelet"})
    theta = np.array([[26000.0], [30000.0]])
    want = [simulate({**TESTS, "F0": f}, **opts)["L_tot"].to_numpy() for f in theta[:, 0]]
    assert not np.allclose(want, [simulate({**TESTS, "F0": f})["L_tot"].to_numpy()
                                  for f in theta[:, 0]], rtol=1e-3)
    with monkeypatch.context() as m:       # gain given, but G not observed: simulate alone
        m.setattr(cal, "spin_gain", lambda *a, **k: 1 / 0)
        np.testing.assert_allclose(cal.predict(p, theta)["L_tot"], want, rtol=1e-12)
    g = spin_gain({**TESTS, "F0": 26000.0}, twin_drag="poncelet", **opts)
    assert not np.allclose(g["G"], spin_gain({**TESTS, "F0": 26000.0})["G"], rtol=1e-3)
    pg = cal.make_problem(PRI, TESTS, {"G": [1.0, 1.1]}, {"G": 0.1}, model_options=opts,
                          gain={"twin_drag": "poncelet"})
    np.testing.assert_allclose(cal.predict(pg, theta[:1])["G"][0], g["G"], rtol=1e-12)


def test_failed_model_runs_are_counted_over_calls(monkeypatch):
    def fake(problem, theta):       # the model run of a row with F0 > 30000 fails
        bad = theta[:, [0]] > 30000.0
        return {"L_tot": np.broadcast_to(theta[:, [0]] * 0 + 50.0, (len(theta), 2)),
                "ok": np.broadcast_to(~bad, (len(theta), 2))}
    monkeypatch.setattr(cal, "predict", fake)
    lp = cal.LogPosterior(cal.make_problem(PRI, TESTS, OBS, {"L_tot": 1.0}))
    lp(np.array([[25000.0], [31000.0], [35000.0]]))        # one failed, one outside
    lp(np.array([[32000.0], [33000.0]]))                   # two failed
    assert lp.counts() == {"walker evaluations": 5, "outside the prior or a range": 1,
                           "failed model runs (status not ok)": 3, "model runs": 8}


class Walled:
    """log N(x; mu, diag(0.25, 4)) inside uniform(-4, 6) for x_0, and x_0 <= wall."""

    def __init__(self, mu, wall=np.inf):
        self.mu, self.wall = np.asarray(mu), wall

    def __call__(self, x):
        x = np.atleast_2d(x)
        out = -0.5 * (((x - self.mu) / [0.5, 2.0]) ** 2).sum(axis=1)
        inside = (x[:, 0] >= -4.0) & (x[:, 0] <= 6.0) & (x[:, 0] <= self.wall)
        return np.where(inside, out, -np.inf)


#: priors centred at 1 (not 0: a centre added rather than taken away shows), spreads 3.413, 4
OFF_CENTRE = (md("a", {"dist": "uniform", "low": -4.0, "high": 6.0}),
              md("b", {"dist": "normal", "mean": 1.0, "sd": 4.0}))


@pytest.mark.parametrize("mu, wall, z_map", [
    ((1.5, -0.5), np.inf, [0.14649868, -0.37506935]),       # inside: the mode
    ((8.0, -0.5), np.inf, [1.4647868151, -0.37506877]),     # past the upper bound: 2 h inside
    ((-6.0, 2.0), np.inf, [-1.4647868151, 0.25004713]),     # past the lower bound
    # a wall inside the support (failed model runs past x_0 = 3): the polish stops at it,
    # its steps past the wall given 1e300 and a zero gradient there (pinned, where it stops)
    ((4.0, -0.5), 3.0, [0.58399876, -0.25641272]),
    # a mode just past a wall: the polish comes within h of it, where the centre is finite
    # and a difference step is not (that gradient entry taken as 0)
    ((2.6, -0.5), 2.4, [0.41018951, -0.37506935]),
])
def test_start_walkers_polish_off_centre_priors_to_pinned_points(monkeypatch, mu, wall, z_map):
    from spart_uq.probability import mcmc
    seen, laplace = {}, mcmc._laplace_cov

    def spy(logpost, x_of, z, d):
        seen["z"] = z
        return laplace(logpost, x_of, z, d)
    monkeypatch.setattr(mcmc, "_laplace_cov", spy)
    w = mcmc.start_walkers(Walled(mu, wall), OFF_CENTRE, 8, seed=3)
    assert np.isfinite(Walled(mu, wall)(w)).all()
    np.testing.assert_allclose(seen["z"], z_map, rtol=1e-7)
    if wall < 6:
        assert wall - 0.01 < 1.0 + 3.413 * seen["z"][0] <= wall


@pytest.mark.slow      # 200 L-BFGS-B iterations: 0.5 to 2.5 s on the shared 2-core machine
def test_start_walkers_polish_stops_after_200_iterations(monkeypatch):
    import scipy.optimize

    from spart_uq.probability import mcmc
    # an ill-conditioned Gaussian in 10 dimensions (condition number 1e6): L-BFGS-B would
    # take more than 200 iterations
    d = 10
    Q, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((d, d)))
    A = (Q * np.logspace(0, 6, d)) @ Q.T

    def logpost(x):
        x = np.atleast_2d(x) - 0.3
        return -0.5 * np.einsum("ij,jk,ik->i", x, A, x)
    runs, minimize = [], scipy.optimize.minimize

    def spy(*a, **k):
        runs.append(minimize(*a, **k))
        return runs[-1]
    monkeypatch.setattr(scipy.optimize, "minimize", spy)
    pri = tuple(md("x", {"dist": "normal", "mean": 0.0, "sd": 1.0}) for _ in range(d))
    mcmc.start_walkers(logpost, pri, 8, seed=1, candidates=64)
    assert runs[0].nit == 200 and "ITERATIONS REACHED LIMIT" in runs[0].message


def exact_move():
    """Independent draws from the target of Counted, always accepted: a chain of iid rows."""
    import emcee
    mu, sd = np.array([1.0, -0.5]), np.array([0.5, 2.0])
    logp = lambda x: -0.5 * (((x - mu) / sd) ** 2).sum(axis=1)     # noqa: E731

    def propose(x0, random):
        q = mu + sd * random.randn(*x0.shape)
        return q, logp(x0) - logp(q)
    return emcee.moves.MHMove(propose)


def test_a_chain_converged_when_stopped_resumes_to_no_new_steps(tmp_path, capsys):
    from spart_uq.probability import mcmc
    lp = Counted()
    kw = dict(seed=5, progress=False, folder=tmp_path, moves=exact_move())
    first = mcmc.run_chain(lp, ("a", "b"), INIT, max_steps=250, target_ess=10**6,
                           **dict(kw, progress=True))
    assert first.steps == 250 and not first.converged
    tau = mcmc._tau(first.positions[first.burn:]).max()     # the bar's last postfix
    assert f"acc=1.00, tau={tau:.0f}]" in capsys.readouterr().err
    calls = lp.calls
    again = mcmc.run_chain(lp, ("a", "b"), None, max_steps=500, target_ess=100, **kw)
    assert again.converged and again.steps == 250 and lp.calls == calls   # checked as read
    np.testing.assert_array_equal(again.positions, first.positions)
    assert again.burn == mcmc.burn_in(first.positions) > 0
    pd.testing.assert_frame_equal(again.diagnostics, mcmc.diagnose(("a", "b"), first.positions,
                                                                   again.burn, 100)[0])
    # run in one go with the small target: it stops at the check after its first segment
    once = mcmc.run_chain(lp, ("a", "b"), INIT, max_steps=500, target_ess=100,
                          **dict(kw, folder=None))
    assert once.converged and once.steps == 250
    np.testing.assert_array_equal(once.positions, first.positions)


# --- mcmc.py: burn-in, tau, the diagnostics' rule at its thresholds, the bar -------------------

def test_burn_in_from_four_steps_and_capped_at_half(monkeypatch):
    from spart_uq.probability import mcmc
    taus = []
    monkeypatch.setattr(mcmc, "_tau", lambda p: np.array(taus[-1]))
    for n, tau, want in ((3, [5.0], 0), (4, [0.2, 1.0], 2), (5, [0.5], 2), (5, [0.3], 1),
                         (40, [4.0], 12), (40, [10.0], 20), (41, [np.nan, 10.0], 20)):
        taus.append(tau)     # ceil(3 tau), at most half of the steps, from 4 steps on
        assert mcmc.burn_in(np.zeros((n, 2, len(tau)))) == want


def test_tau_of_a_parameter_not_yet_moved_is_quiet(caplog, capsys):
    import warnings

    from spart_uq.probability import mcmc
    pos = np.random.default_rng(3).standard_normal((30, 4, 2))
    pos[:, :, 0] = 0.0                      # every walker still at its start
    walk = np.cumsum(np.random.default_rng(4).standard_normal((40, 6, 1)), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tau = mcmc._tau(pos)
        mcmc._tau(walk)                     # shorter than 50 tau: emcee would log that
    assert np.isnan(tau[0]) and np.isfinite(tau[1])
    assert caplog.records == [] and capsys.readouterr().err == ""


class _Fake:
    """An arviz function's result: .to_array().to_numpy() gives the values."""

    def __init__(self, values):
        self.values = np.asarray(values, float)

    def to_array(self):
        return self

    def to_numpy(self):
        return self.values


@pytest.mark.parametrize("over_tau, r_hat, ess, ok", [
    (50.0, 1.01 - 1e-12, 100.0, True), (50.0 - 1e-9, 1.0, 100.0, False),
    (60.0, 1.01, 150.0, False), (60.0, 1.0, 100.0 - 1e-9, False)])
def test_diagnose_rule_at_its_thresholds(monkeypatch, over_tau, r_hat, ess, ok):
    from spart_uq.probability import mcmc
    az = mcmc._arviz()
    kept = np.random.default_rng(5).standard_normal((100, 4, 2))
    monkeypatch.setattr(mcmc, "_tau", lambda p: np.full(2, p.shape[0] / over_tau))
    monkeypatch.setattr(az, "rhat", lambda ds, **k: _Fake([r_hat, 1.0]))
    real_ess = az.ess            # still called by _mcse_sd on arrays
    monkeypatch.setattr(az, "ess", lambda ds, **k: real_ess(ds, **k) if isinstance(
        ds, np.ndarray) else _Fake([ess, 1e6]))
    for full in (True, False):
        table, verdict = mcmc.diagnose(("a", "b"), kept, 0, 100, full=full)
        assert verdict is ok
        np.testing.assert_allclose(table["steps_over_tau"], over_tau, rtol=1e-12)
        # stopped at the first criterion that fails: the later columns left NaN
        assert table["r_hat"].isna().all() == (not full and over_tau < 50)
        assert table["ess_bulk"].isna().all() == (not full and (over_tau < 50 or r_hat >= 1.01))


def test_diagnose_columns_are_arviz_s_and_nan_floats_when_stopped_early():
    from spart_uq.probability import mcmc
    az = mcmc._arviz()
    pos = np.random.default_rng(6).standard_normal((80, 6, 2)) * [1.0, 2.0]
    table, _ = mcmc.diagnose(("a", "b"), pos, 20, 10)
    ds = az.convert_to_dataset({k: pos[20:, :, j].T for j, k in enumerate("ab")})
    for col, f, method in (("r_hat", az.rhat, "rank"), ("ess_bulk", az.ess, "bulk"),
                           ("ess_tail", az.ess, "tail"), ("mcse_mean", az.mcse, "mean")):
        np.testing.assert_allclose(table[col], f(ds, method=method).to_array().to_numpy(),
                                   rtol=1e-12)
    walk = np.cumsum(np.random.default_rng(7).standard_normal((40, 6, 1)), axis=0)
    table, ok = mcmc.diagnose(("a",), walk, 0, 10, full=False)     # 40 steps < 50 tau
    assert not ok
    for col in ("r_hat", "ess_bulk", "ess_tail", "mcse_mean", "mcse_sd"):
        assert table[col].dtype == np.float64 and table[col].isna().all()


def test_mcse_sd_of_light_tailed_draws():
    from spart_uq.probability import mcmc
    az = mcmc._arviz()
    kept = np.random.default_rng(8).random((300, 6, 1))       # uniform: kurtosis 1.8 < 2
    sq = (kept[:, :, 0] - kept.mean()) ** 2
    kurt = (sq * sq).mean() / sq.mean() ** 2
    assert kurt < 2
    want = np.sqrt(sq.mean()) * np.sqrt((kurt - 1) / (4 * az.ess(sq.T, method="mean")))
    assert mcmc._mcse_sd(kept)[0] == pytest.approx(want, rel=1e-12)
