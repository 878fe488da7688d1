"""The calibration's sampler, moves, importance check and given-data indices on tiny problems.

Written from mutation testing (docs/mutation.md, target ``calibration``): the
calibration test files check the sampler by long runs (marked slow, and left out
of the mutation run); here each piece is checked against its definition on a
problem of a few walkers and steps, with its streams pinned: the moves' proposals
and Hastings factors, the chain's start, segments, checkpoint and resumption, the
convergence table, the importance check's weights, moments, table and verdicts,
and the given-data indices against SALib called directly.  Every message whole.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq.probability import given_data, importance, mcmc, moves
from spart_uq.probability.distributions import Distribution
from spart_uq.probability.distributions import make_distribution as md

STD = Distribution("normal", (0.0, 1.0))


class Gauss:
    """log N(x; mu, diag(sd^2)) over rows, with a N(0, 10^2) log prior (LogPosterior-like)."""

    def __init__(self, mu=(1.0, -0.5), sd=(0.5, 2.0)):
        self.mu, self.sd = np.asarray(mu), np.asarray(sd)
        self.priors = tuple(md(f"p{j}", {"dist": "normal", "mean": 0.0, "sd": 10.0})
                            for j in range(self.mu.size))
        self.calls = 0

    def log_prior(self, x):
        x = np.atleast_2d(x)
        return (stats.norm(0.0, 10.0).logpdf(x)).sum(axis=1)

    def log_likelihood(self, x):
        x = np.atleast_2d(x)
        return (-0.5 * ((x - self.mu) / self.sd) ** 2).sum(axis=1)

    def __call__(self, x):
        self.calls += 1
        return self.log_likelihood(x) + self.log_prior(x)


# --- moves.py ----------------------------------------------------------------------------

def test_make_moves_by_name():
    import emcee
    mv = emcee.moves
    assert isinstance(moves.make_moves("stretch"), mv.StretchMove)
    assert type(moves.make_moves("de")) is mv.DEMove
    assert isinstance(moves.make_moves("kde"), mv.KDEMove)
    (de, w1), (snook, w2) = moves.make_moves("de-snooker")
    assert type(de) is mv.DEMove and type(snook).__name__ == "SnookerMove" and w1 == w2 == 0.5
    assert type(moves.make_moves("independence")).__name__ == "IndependenceMove"
    with pytest.raises(ValueError) as e:
        moves.make_moves("walk")
    assert str(e.value) == ("calibration.moves: must be one of independence, de, de-snooker, "
                            "stretch, kde; got 'walk'")


def held_half(seed=0, n=9, d=3):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((4, d)), [rng.standard_normal((n // 2, d)),
                                         rng.standard_normal((n - n // 2, d)) + 1.0]


@pytest.mark.parametrize("nu, scale", [(5.0, 1.0), (3.0, 0.5)])
def test_independence_proposal_is_a_student_t_fitted_to_the_held_half(nu, scale):
    s, c = held_half()
    mv = moves.independence_move() if (nu, scale) == (5.0, 1.0) else moves.independence_move(
        nu=nu, scale=scale)
    q, f = mv.get_proposal(s, c, np.random.RandomState(4))
    held = np.concatenate(c)
    m, d = held.mean(axis=0), s.shape[1]
    cov = np.cov(held.T) * scale ** 2
    L = np.linalg.cholesky(cov + 1e-12 * np.trace(cov) / d * np.eye(d))
    rs = np.random.RandomState(4)
    e, g = rs.randn(4, d), rs.chisquare(nu, size=4)
    want = m + (e @ L.T) / np.sqrt(g / nu)[:, None]
    np.testing.assert_allclose(q, want, rtol=1e-12)

    def log_q(x):
        y = np.linalg.solve(L, (x - m).T).T
        return -0.5 * (nu + d) * np.log1p((y * y).sum(axis=1) / nu)
    np.testing.assert_allclose(f, log_q(s) - log_q(q), rtol=1e-12)


def test_independence_move_of_a_collapsed_half_stays():
    s = np.arange(6.0).reshape(2, 3)
    q, f = moves.independence_move().get_proposal(s, [np.ones((3, 3)), np.ones((2, 3))],
                                                  np.random.RandomState(0))
    np.testing.assert_array_equal(q, s)
    np.testing.assert_array_equal(f, np.zeros(2))
    assert q is not s


@pytest.mark.parametrize("gamma", [1.7, 0.9])
def test_snooker_proposal_is_its_definition(gamma):
    s, c = held_half(1)
    mv = moves.snooker_move() if gamma == 1.7 else moves.snooker_move(gamma=gamma)
    q, f = mv.get_proposal(s, c, np.random.RandomState(5))
    held = np.concatenate(c)
    pick = np.argsort(np.random.RandomState(5).rand(4, held.shape[0]), axis=1)[:, :3]
    want_q, want_f = [], []
    for x, (a, b, k) in zip(s, pick):
        z, z1, z2 = held[a], held[b], held[k]
        u = (x - z) / np.linalg.norm(x - z)
        xq = x + gamma * (u @ (z1 - z2)) * u
        want_q.append(xq)
        want_f.append((s.shape[1] - 1) * np.log(np.linalg.norm(xq - z) / np.linalg.norm(x - z)))
    np.testing.assert_allclose(q, want_q, rtol=1e-12)
    np.testing.assert_allclose(f, want_f, rtol=1e-10, atol=1e-14)


# --- mcmc.py: streams, start, convergence, checkpoint --------------------------------------

def test_emcee_state_is_the_seed_s_child_stream_1():
    want = np.random.RandomState(np.random.MT19937(
        np.random.SeedSequence(9, spawn_key=(16, 1)))).get_state()
    got = mcmc.emcee_random_state(9)
    assert got[0] == want[0] and got[2:] == want[2:]
    np.testing.assert_array_equal(got[1], want[1])


def test_burn_in_is_three_taus_at_most_half():
    import emcee
    rng = np.random.default_rng(2)
    pos = np.cumsum(rng.standard_normal((200, 6, 2)), axis=0) * 0.05 + rng.standard_normal(
        (200, 6, 2))
    tau = emcee.autocorr.integrated_time(pos, c=5, tol=0, quiet=True)
    assert mcmc.burn_in(pos) == int(min(100, np.ceil(3 * tau.max())))
    assert mcmc.burn_in(pos[:3]) == 0
    walk = np.cumsum(rng.standard_normal((40, 6, 1)), axis=0)
    tau = emcee.autocorr.integrated_time(walk, c=5, tol=0, quiet=True)
    assert mcmc.burn_in(walk) == int(min(20, np.ceil(3 * tau.max()))) > 3


@pytest.mark.slow
def test_diagnose_full_table_and_rule():
    rng = np.random.default_rng(3)
    pos = rng.standard_normal((600, 8, 2))        # white noise: tau ~ 1, converged
    table, ok = mcmc.diagnose(("a", "b"), pos, 100, 1000)
    assert list(table.columns) == ["parameter", "tau", "r_hat", "ess_bulk", "ess_tail",
                                   "mcse_mean", "mcse_sd", "steps_over_tau"]
    assert table["parameter"].tolist() == ["a", "b"]
    np.testing.assert_allclose(table["steps_over_tau"], 500 / table["tau"], rtol=1e-12)
    np.testing.assert_allclose(table["mcse_sd"], mcmc._mcse_sd(pos[100:]), rtol=1e-12)
    assert ok and (table["ess_bulk"] >= 1000).all()
    # the same chain asks for more effective draws than it has: not converged
    table, ok = mcmc.diagnose(("a", "b"), pos, 100, 10**6)
    assert not ok and not table.isna().any().any()
    table, ok = mcmc.diagnose(("a", "b"), pos, 100, 10**6, full=False)
    assert not ok and not table.isna().any().any()


def test_mcse_sd_is_its_definition():
    az = mcmc._arviz()
    kept = np.random.default_rng(4).standard_normal((300, 6, 2)) * [1.0, 3.0] + [0.0, 5.0]
    dev = kept - kept.mean(axis=(0, 1))
    for j in range(2):
        sq = dev[:, :, j] ** 2
        var, kurt = sq.mean(), (sq * sq).mean() / sq.mean() ** 2
        ess = az.ess(sq.T, method="mean")
        assert mcmc._mcse_sd(kept)[j] == pytest.approx(
            np.sqrt(var) * np.sqrt((kurt - 1) / (4 * ess)), rel=1e-12)


def test_checkpoint_round_trip_and_a_foreign_folder(tmp_path):
    store = mcmc.Checkpoint(tmp_path / "ck", {"seed": 1, "path": tmp_path})
    assert store.load() == (None, None, None, None)
    rs = np.random.RandomState(3).get_state()
    pos = np.random.default_rng(0).random((5, 4, 2))
    store.save(0, pos[:3], np.ones((3, 4)), np.array([1, 0, 2, 3]), rs)
    store.save(3, pos[3:], np.zeros((2, 4)), np.array([0, 1, 1, 1]), rs)
    man = json.loads((tmp_path / "ck" / "manifest.json").read_text(encoding="utf-8"))
    assert man == {"sha256": store.sha, "fingerprint": {"seed": 1, "path": str(tmp_path)}}
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == [
        "manifest.json", "segment-00000000.npz", "segment-00000003.npz"]
    p, lp, acc, state = mcmc.Checkpoint(tmp_path / "ck", {"seed": 1, "path": tmp_path}).load()
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(lp, np.r_[np.ones((3, 4)), np.zeros((2, 4))])
    np.testing.assert_array_equal(acc, [1, 1, 3, 4])
    assert state[0] == "MT19937" and state[2:] == rs[2:]
    np.testing.assert_array_equal(state[1], rs[1])
    # a missing middle segment ends the chain there
    (tmp_path / "ck" / "segment-00000000.npz").rename(tmp_path / "ck" / "other.npz")
    assert mcmc.Checkpoint(tmp_path / "ck", {"seed": 1, "path": tmp_path}).load()[0] is None
    with pytest.raises(mcmc.CheckpointMismatch) as e:
        mcmc.Checkpoint(tmp_path / "ck", {"seed": 2}).load()
    assert str(e.value) == (f"{tmp_path / 'ck'} holds the chain of another calibration (other "
                            "data, priors, walkers, model or seed); use --fresh to start over "
                            "or another --out")
    (tmp_path / "ck" / "manifest.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(mcmc.CheckpointMismatch):
        mcmc.Checkpoint(tmp_path / "ck", {"seed": 1, "path": tmp_path}).load()
    assert not list((tmp_path / "ck").glob("*.tmp-*"))


def test_prior_transform_maps_scores_and_adds_their_density():
    pri = (md("a", {"dist": "normal", "mean": 2.0, "sd": 3.0}),
           md("b", {"dist": "lognormal", "mu": 0.5, "sigma": 0.2}),
           md("c", {"dist": "uniform", "low": 1.0, "high": 5.0}))
    lp = Gauss(mu=(1.0, 2.0, 3.0), sd=(1.0, 1.0, 1.0))
    zt = mcmc.PriorTransform(lp, pri)
    z = np.array([[0.5, -1.0, 0.3], [0.0, 0.2, -2.0]])
    x = zt.to_x(z)
    np.testing.assert_allclose(x[:, 0], 2.0 + 3.0 * z[:, 0], rtol=1e-15)
    np.testing.assert_allclose(x[:, 1], np.exp(0.5 + 0.2 * z[:, 1]), rtol=1e-15)
    np.testing.assert_allclose(x[:, 2], 1.0 + 4.0 * stats.norm.cdf(z[:, 2]), rtol=1e-12)
    want = lp.log_likelihood(x) - 0.5 * (z * z).sum(axis=1)
    np.testing.assert_allclose(zt(z), want, rtol=1e-12)
    np.testing.assert_array_equal(zt.log_prior(z), -0.5 * (z * z).sum(axis=1))
    assert zt.standard_priors() == (STD, STD, STD)
    # without log_likelihood: log p - log prior, a NaN made -inf

    class Plain:
        def __call__(self, x):
            return np.where(x[:, 0] > 4.0, np.nan, lp(x))

        def log_prior(self, x):
            return lp.log_prior(x)
    zt = mcmc.PriorTransform(Plain(), pri)
    z = np.array([[0.5, -1.0, 0.3], [1.0, 0.2, -2.0]])       # x_a = 3.5, 5.0
    out = zt(z)
    assert out[1] == -np.inf
    assert out[0] == pytest.approx(want[0], rel=1e-12)


def start_problem():
    return Gauss(), (md("a", {"dist": "uniform", "low": -5.0, "high": 5.0}),
                     md("b", {"dist": "normal", "mean": 0.0, "sd": 4.0}))


def test_start_walkers_sit_around_the_mode_seeded():
    lp, pri = start_problem()
    w = mcmc.start_walkers(lp, pri, 16, seed=3)
    assert w.shape == (16, 2) and np.isfinite(lp(w)).all()
    np.testing.assert_array_equal(w, mcmc.start_walkers(lp, pri, 16, seed=3))
    assert not np.array_equal(w, mcmc.start_walkers(lp, pri, 16, seed=4))
    np.testing.assert_allclose(w.mean(axis=0), [1.0, -0.5], atol=1.5)
    np.testing.assert_allclose(w[0], START_0, rtol=1e-8)


START_0 = [1.3650588979302838, -1.9052059948815532]


def test_start_walkers_refuses_a_posterior_that_is_nowhere_finite():
    lp, pri = start_problem()
    with pytest.raises(ValueError) as e:
        mcmc.start_walkers(lambda x: np.full(len(x), -np.inf), pri, 8, seed=1, candidates=50)
    assert str(e.value) == ("inputs: none of 50 draws of the priors gives a finite likelihood "
                            "(every model run failed or left a range); check the priors, the "
                            "data and the measurement errors")


def test_a_short_chain_resumes_bitwise_and_reports_the_full_table(tmp_path):
    lp, pri = start_problem()
    init = mcmc.start_walkers(lp, pri, 8, seed=2)
    kw = dict(seed=2, max_steps=30, target_ess=10**6, progress=False, moves="de")
    whole = mcmc.run_chain(lp, ("a", "b"), init, **kw)
    assert (whole.steps, whole.converged, whole.resumed_at) == (30, False, 0)
    assert whole.positions.shape == (30, 8, 2) and whole.log_prob.shape == (30, 8)
    assert whole.coords is None and whole.names == ("a", "b")
    assert not whole.diagnostics.isna().any().any()
    assert 0 < whole.acceptance <= 1
    assert whole.acceptance == pytest.approx(whole.accepted.mean() / 30, rel=1e-15)
    np.testing.assert_array_equal(whole.log_prob, lp(whole.positions.reshape(-1, 2)).reshape(30, 8))
    part = mcmc.run_chain(lp, ("a", "b"), init, folder=tmp_path, **dict(kw, max_steps=20))
    resumed = mcmc.run_chain(lp, ("a", "b"), lambda: 1 / 0, folder=tmp_path, **kw)
    assert part.steps == 20 and resumed.resumed_at == 20
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.accepted, whole.accepted)
    np.testing.assert_allclose(whole.positions[-1, 0], CHAIN_LAST, rtol=1e-10)


CHAIN_LAST = [0.47243683200242265, -1.5078331076895515]


# --- importance.py --------------------------------------------------------------------------

def test_weighted_moments_are_their_definitions():
    rng = np.random.default_rng(5)
    x, logw = rng.standard_normal((400, 2)) * [1.0, 2.0], rng.standard_normal(400) + 700.0
    mean, sd, se_m, se_s, ess = importance.weighted_moments(x, logw)
    w = np.exp(logw - logw.max())
    w /= w.sum()
    m = w @ x
    var = w @ (x - m) ** 2
    kurt = (w @ (x - m) ** 4) / var ** 2
    e = 1 / (w @ w)
    np.testing.assert_allclose(mean, m, rtol=1e-12)
    np.testing.assert_allclose(sd, np.sqrt(var), rtol=1e-12)
    np.testing.assert_allclose(se_m, np.sqrt(var / e), rtol=1e-12)
    np.testing.assert_allclose(se_s, np.sqrt(var) * np.sqrt((kurt - 1) / (4 * e)), rtol=1e-12)
    assert ess == pytest.approx(e, rel=1e-12)
    out = importance.weighted_moments(x, np.full(400, -np.inf))
    assert all(np.isnan(a).all() for a in out[:4]) and out[4] == 0.0


def test_compare_table_and_its_verdicts_whole():
    rng = np.random.default_rng(6)
    x, logw = rng.standard_normal((2000, 2)), np.zeros(2000)
    mean, sd, se_m, se_s, ess = importance.weighted_moments(x, logw)
    mc = pd.DataFrame({"parameter": ["b", "a"], "mean": [mean[1], mean[0] + 10 * se_m[0]],
                       "sd": [sd[1], sd[0]], "mcse_mean": [0.0, 0.0], "mcse_sd": [0.0, 0.0]})
    table, e = importance.compare(("a", "b"), mc, x, logw)
    assert list(table.columns) == ["parameter", "mcmc_mean", "is_mean", "mcmc_mcse_mean",
                                   "is_se_mean", "z_mean", "mcmc_sd", "is_sd", "mcmc_mcse_sd",
                                   "is_se_sd", "z_sd", "agrees"]
    np.testing.assert_allclose(table["z_mean"], [10.0, 0.0], atol=1e-9)
    assert table["agrees"].tolist() == [False, True] and e == pytest.approx(2000.0)
    assert importance.verdict(table, e, 2000) == (
        "Disagrees on a: importance sampling (2,000 prior draws; ESS 2000) differs from the "
        "MCMC by more than 3.5 combined Monte Carlo errors; the chain may have missed part of "
        "the posterior (a second mode?).")
    table["agrees"] = True
    assert importance.verdict(table, e, 2000, how="PMC") == (
        "Agrees: importance sampling (PMC; ESS 2000) gives every posterior mean and sd within "
        "3.5 combined Monte Carlo errors of the MCMC's.")
    assert importance.verdict(table, 99.6, 10**6) == (
        "Inconclusive: the estimate (1,000,000 prior draws) is worth only 100 effective draws "
        "(< 100) under the likelihood; the posterior is too narrow against its proposal for "
        "importance sampling to check it.")
    # z of exactly Z_AGREE does not agree
    mc.loc[1, "mean"] = mean[0] + importance.Z_AGREE * se_m[0]
    table, _ = importance.compare(("a", "b"), mc, x, logw)
    assert table["z_mean"].iloc[0] == pytest.approx(importance.Z_AGREE, rel=1e-12)


def test_prior_draws_come_in_blocks_of_their_own_streams():
    lp = Gauss()
    x, logw = importance.importance_sample(lp, lp.priors, importance.BLOCK + 5, seed=3)
    assert x.shape == (importance.BLOCK + 5, 2)
    for b, (lo, hi) in enumerate([(0, importance.BLOCK), (importance.BLOCK, importance.BLOCK + 5)]):
        u = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(16, 3, b))).random(
            (hi - lo, 2))
        want = np.column_stack([p.ppf(u[:, j]) for j, p in enumerate(lp.priors)])
        np.testing.assert_array_equal(x[lo:hi], want)
    np.testing.assert_allclose(logw, lp.log_likelihood(x), rtol=1e-12)
    assert lp.calls == 2


def test_the_block_log_weight_of_a_failed_run_is_minus_inf():
    class Failing(Gauss):
        def __call__(self, x):
            return np.where(x[:, 0] > 0, np.nan, super().__call__(x))
    lp = Failing()
    x, logw = importance.importance_sample(lp, lp.priors, 50, seed=1)
    assert (logw[x[:, 0] > 0] == -np.inf).all() and np.isfinite(logw[x[:, 0] <= 0]).all()


def test_scores_invert_the_priors_quantiles():
    pri = (md("a", {"dist": "normal", "mean": 2.0, "sd": 3.0}),
           md("b", {"dist": "uniform", "low": 1.0, "high": 5.0}))
    x = np.array([[2.0, 1.5], [8.0, 4.9], [-4.0, 3.0]])
    z = importance._scores(pri, x, None)
    np.testing.assert_allclose(z[:, 0], (x[:, 0] - 2.0) / 3.0, atol=1e-9)
    np.testing.assert_allclose(z[:, 1], stats.norm.ppf((x[:, 1] - 1.0) / 4.0), atol=1e-9)


def test_weighted_normal_and_its_fallback():
    rng = np.random.default_rng(7)
    z, lw = rng.standard_normal((300, 2)), rng.standard_normal(300)
    w = np.exp(lw - lw.max())
    w /= w.sum()
    m = w @ z
    mean, cov = importance._weighted_normal(z, lw, None)
    np.testing.assert_allclose(mean, m, rtol=1e-12)
    np.testing.assert_allclose(cov, (w[:, None] * (z - m)).T @ (z - m), rtol=1e-12)
    prev = np.eye(2) * 7.0
    lw = np.full(300, -np.inf)
    lw[4] = 0.0                          # all the weight on one draw: a zero covariance
    mean, cov = importance._weighted_normal(z, lw, prev)
    np.testing.assert_array_equal(mean, z[4])
    assert cov is prev


def test_a_pmc_block_is_the_defensive_mixture():
    lp = Gauss()
    zt = mcmc.PriorTransform(lp, lp.priors)
    mean, cov = np.array([0.1, -0.05]), np.array([[0.01, 0.002], [0.002, 0.04]])
    z, lw = importance._PmcJob(zt, mean, cov, 5, 2)((3, 64))
    rng = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(16, 7, 2, 3)))
    e = rng.standard_normal((64, 2))
    fitted = rng.random(64) >= 0.1
    L = np.linalg.cholesky(cov + 1e-12 * np.eye(2))
    np.testing.assert_array_equal(z, np.where(fitted[:, None], mean + e @ L.T, e))
    fit = stats.multivariate_normal(mean, L @ L.T).logpdf(z)
    prior = stats.multivariate_normal(np.zeros(2), np.eye(2)).logpdf(z)
    q = np.logaddexp(np.log(0.9) + fit, np.log(0.1) + prior)
    np.testing.assert_allclose(lw, zt(z) - np.log(2 * np.pi) - q, rtol=1e-10)


def test_adaptive_sample_refuses_no_finite_likelihood_whole():
    lp = Gauss()
    with pytest.raises(ValueError) as e:
        importance.adaptive_sample(lp, lp.priors, np.zeros((5, 2)), np.full(5, -np.inf), seed=1)
    assert str(e.value) == "importance check: no prior draw has a finite likelihood"


# --- given_data.py --------------------------------------------------------------------------

def given_sample(n=300, seed=8):
    rng = np.random.default_rng(seed)
    X = rng.random((n, 2))
    return X, X[:, 0] + 0.3 * X[:, 1] ** 2


def test_given_data_indices_are_salib_s_with_the_seeds_drawn_in_order():
    from SALib.analyze import delta, pawn, rbd_fast
    X, Y = given_sample()
    df = given_data.given_data_indices(["a", "b"], X, Y, output="L", num_resamples=4,
                                       conf_level=0.9, slices=5, seed=11)
    assert list(df.columns) == given_data.COLUMNS
    rng = np.random.default_rng(11)
    seeds = [int(rng.integers(1, 2**31 - 1)) for _ in range(3)]
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0]] * 2}
    # record=True: delta.analyze puts a "once" filter ahead of the "ignore" (SALib's
    # own warnings.simplefilter("once")), so its bias notice would reach pytest's summary
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("ignore")
        d = delta.analyze(problem, X, Y, num_resamples=4, conf_level=0.9, seed=seeds[0],
                          method="delta", print_to_console=False)
        p = pawn.analyze(problem, X, Y, S=5, seed=seeds[1])
        r = rbd_fast.analyze(problem, X, Y, M=5, num_resamples=4, conf_level=0.9, seed=seeds[2])
    want = pd.DataFrame({
        "output": "L", "parameter": ["a", "b"] * 4, "parameter_2": [None] * 8,
        "index": ["delta"] * 2 + ["PAWN"] * 2 + ["PAWN_max"] * 2 + ["S1_RBD"] * 2,
        "value": np.r_[d["delta_balanced"], p["median"], p["maximum"], r["S1"]],
        "conf": np.r_[d["delta_balanced_conf"], [np.nan] * 4, r["S1_conf"]]})
    pd.testing.assert_frame_equal(df, want, check_exact=False, rtol=1e-12)


@pytest.mark.slow
def test_given_data_defaults_and_one_method():
    X, Y = given_sample(200)
    ref = given_data.given_data_indices(["a", "b"], X, Y, output="L", methods=given_data.METHODS,
                                        num_resamples=20, conf_level=0.95, slices=10, seed=3)
    pd.testing.assert_frame_equal(given_data.given_data_indices(["a", "b"], X, Y, output="L",
                                                                seed=3), ref)
    one = given_data.given_data_indices(["a", "b"], X, Y, output="L", methods=["pawn"], seed=3)
    assert one["index"].tolist() == ["PAWN", "PAWN", "PAWN_max", "PAWN_max"]


def test_given_data_leaves_the_global_state_and_filters_and_prints_nothing(capsys):
    X, Y = given_sample(200)
    np.random.seed(5)
    state = np.random.get_state()[1].copy()
    filters = list(warnings.filters)
    given_data.given_data_indices(["a", "b"], X, Y, output="L", num_resamples=3, seed=1)
    np.testing.assert_array_equal(np.random.get_state()[1], state)
    assert list(warnings.filters) == filters
    assert capsys.readouterr().out == ""


def test_given_data_calls_take_turns_in_threads_with_the_same_indices():
    """Two threads at once (a study's analyses may run so): each call holds the lock
    while SALib changes the process's state, and the indices are the serial ones."""
    import threading
    X, Y = given_sample(200)

    def call():
        return given_data.given_data_indices(["a", "b"], X, Y, output="L", methods=["pawn"],
                                             num_resamples=3, seed=1)
    serial = call()
    with given_data._salib_side_effects():
        assert given_data._SALIB.locked()
    assert not given_data._SALIB.locked()
    got = [None, None]

    def run(k):
        got[k] = call()
    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for frame in got:
        pd.testing.assert_frame_equal(frame, serial)


@pytest.mark.parametrize("X, Y, kw, message", [
    (np.zeros((5, 3)), np.zeros(5), {}, "X must be (n, 2) and Y (n,); got (5, 3) and (5,)"),
    (np.zeros((5, 2)), np.zeros((5, 1)), {}, "X must be (n, 2) and Y (n,); got (5, 2) and (5, 1)"),
    (np.zeros((5, 2)), np.array([0, 1, np.inf, np.nan, 2.0]), {},
     "output 'L': 2 values are NaN or infinite; given-data indices need a finite output for "
     "every run"),
    (np.zeros((5, 2)), np.zeros(5), {"methods": ["pawn", "sobol"]},
     "methods: unknown 'sobol'; allowed: delta, pawn, rbd_fast"),
])
def test_given_data_messages_whole(X, Y, kw, message):
    with pytest.raises(ValueError) as e:
        given_data.given_data_indices(["a", "b"], X, Y, output="L", seed=1, **kw)
    assert str(e.value) == message


# --- calibration.py -------------------------------------------------------------------------

def test_truncated_normal_prior_with_its_own_spread():
    from spart_uq.probability import calibration as cal
    d = md("x", {"dist": "truncnorm", "mean": 2.0, "sd": 0.5, "low": 1.5, "high": 3.5})
    law = stats.truncnorm(-1.0, 3.0, 2.0, 0.5)
    x = np.linspace(1.6, 3.4, 7)
    np.testing.assert_allclose(cal.log_prior(d, x), law.logpdf(x), rtol=1e-12)
    assert cal.prior_moments(d) == pytest.approx((law.mean(), law.std()), rel=1e-12)


@pytest.mark.parametrize("name, values, first", [
    ("theta_deg", [-90.0, 90.0, 91.0], 2),       # [-90, 90], both ends in
    ("theta_deg", [0.0, -91.0, 90.0], 1),
    ("beta_deg", [45.0, 90.0, 0.0], 1),          # (0, 90), both ends out
    ("beta_deg", [45.0, 0.0, 90.0], 1),
    ("M_ch", [0.0, -1.0], 1),                    # [0, inf)
])
def test_first_test_outside_a_range(name, values, first):
    from spart_uq.probability import calibration as cal
    assert cal._first_outside(name, np.array(values)) == first


def test_log_posterior_counts_and_its_likelihood_alone():
    from spart_uq import simulate
    from spart_uq.probability import calibration as cal
    tests = {"M0": np.array([300.0, 450.0]), "V_ent": np.array([300.0, 320.0])}
    y = simulate({**tests, "F0": 26000.0})["L_tot"].to_numpy() + 0.5
    pri = {"F0": md("F0", {"dist": "uniform", "low": 20000.0, "high": 34000.0})}
    lp = cal.LogPosterior(cal.make_problem(pri, tests, {"L_tot": y}, {"L_tot": 1.0}))
    theta = np.array([[25000.0], [19000.0], [27000.0]])
    ll = lp.log_likelihood(theta)
    assert ll[1] == -np.inf
    with np.errstate(invalid="ignore"):
        lik = lp(theta) - lp.log_prior(theta)
    np.testing.assert_allclose(ll[[0, 2]], lik[[0, 2]], rtol=1e-12)
    assert lp.counts() == {"walker evaluations": 6, "outside the prior or a range": 2,
                           "failed model runs (status not ok)": 0, "model runs": 8}


def test_prior_draws_without_a_warning_where_both_densities_are_minus_inf(capsys):
    class Walled(Gauss):
        def log_prior(self, x):
            return np.where(np.atleast_2d(x)[:, 0] > 0, -np.inf, super().log_prior(x))

        def __call__(self, x):
            return self.log_likelihood(x) + self.log_prior(x)
    lp = Walled()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        x, logw = importance.importance_sample(lp, lp.priors, 64, seed=2)
    assert (logw[x[:, 0] > 0] == -np.inf).all()
    assert capsys.readouterr().err == ""        # no progress bar unless asked


def test_weighted_moments_of_light_tailed_draws():
    # uniform draws: kurtosis 1.8 < 2, so the sd's error uses kurtosis - 1 < 1 as it is
    x = np.linspace(0.0, 1.0, 1001)[:, None]
    mean, sd, se_m, se_s, ess = importance.weighted_moments(x, np.zeros(1001))
    dev = x[:, 0] - x.mean()
    kurt = np.mean(dev ** 4) / np.mean(dev ** 2) ** 2
    assert kurt < 2
    assert se_s[0] == pytest.approx(sd[0] * np.sqrt((kurt - 1) / (4 * 1001)), rel=1e-10)


def test_resampled_rows_are_their_blocks_streams():
    from spart_uq.probability import calibration as cal
    draws = np.arange(30.0).reshape(15, 2)
    idx = np.concatenate([np.random.default_rng(np.random.SeedSequence(4, spawn_key=(16, 9, b)))
                          .integers(0, 15, 4096) for b in range(3)])
    for start, stop in ((0, 5), (4090, 4100), (4095, 4097), (4096, 8193), (5000, 5001),
                        (8191, 8192), (10, 10)):
        np.testing.assert_array_equal(cal.resample_rows(draws, start, stop, seed=4),
                                      draws[idx[start:stop]])


def test_read_posterior_columns_and_messages_whole(tmp_path):
    from spart_uq.probability import calibration as cal
    path = tmp_path / "posterior.parquet"
    pd.DataFrame({"walker": [0, 1], "step": [0, 0], "F0": [1, 2], "B": [3.0, 4.0],
                  "log_posterior": [0.0, -1.0]}).to_parquet(path)
    data = cal.read_posterior(path)
    assert data.dtype == np.float64
    np.testing.assert_array_equal(data, [[1.0, 3.0], [2.0, 4.0]])
    np.testing.assert_array_equal(cal.read_posterior(path, ["B"]), [[3.0], [4.0]])
    with pytest.raises(ValueError) as e:
        cal.read_posterior(path, ["mu0"])
    assert str(e.value) == f"posterior.file: {path} has no draws of 'mu0'; it holds F0, B"
    one = tmp_path / "one.parquet"
    pd.DataFrame({"F0": [1.5]}).to_parquet(one)
    np.testing.assert_array_equal(cal.read_posterior(one), [[1.5]])
    empty = tmp_path / "empty.parquet"
    pd.DataFrame({"F0": np.zeros(0)}).to_parquet(empty)
    with pytest.raises(ValueError) as e:
        cal.read_posterior(empty)
    assert str(e.value) == f"posterior.file: {empty} holds no draws"
    with pytest.raises(ValueError) as e:
        cal.read_posterior(empty, [])
    assert str(e.value) == f"posterior.file: {empty} holds no draws"
    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet", encoding="utf-8")
    with pytest.raises(ValueError) as e:
        cal.read_posterior(bad)
    assert str(e.value).startswith(f"posterior.file: cannot read {bad}: ")


# --- the run's options, the transform's edges, the adaptive stage on a small budget ------------

@pytest.mark.slow
def test_run_chain_defaults_calls_and_bar(tmp_path, capsys):
    import emcee
    lp, pri = start_problem()
    init = mcmc.start_walkers(lp, pri, 8, seed=2)
    lp.calls = 0
    ref = mcmc.run_chain(lp, ("a", "b"), lambda: init, seed=2, max_steps=12, target_ess=10**6)
    assert lp.calls == 2 * 12 + 1          # one vectorised call per half-ensemble step
    err = capsys.readouterr().err
    assert "calibration" in err and "/12" in err
    obj = mcmc.run_chain(lp, ("a", "b"), init, seed=2, max_steps=12, target_ess=10**6,
                         progress=False, moves=emcee.moves.StretchMove())
    named = mcmc.run_chain(lp, ("a", "b"), init, seed=2, max_steps=12, target_ess=10**6,
                           progress=False, moves="stretch")
    np.testing.assert_array_equal(ref.positions, named.positions)
    np.testing.assert_array_equal(obj.positions, named.positions)
    assert capsys.readouterr().err == ""
    none = mcmc.run_chain(lp, ("a", "b"), init, seed=2, max_steps=0, target_ess=10, progress=False)
    assert (none.steps, none.burn, none.converged) == (0, 0, False)


@pytest.mark.slow
def test_a_resumed_chain_keeps_its_segments_and_refuses_another_fingerprint(tmp_path):
    lp, pri = start_problem()
    init = mcmc.start_walkers(lp, pri, 8, seed=2)
    kw = dict(seed=2, target_ess=10**6, progress=False, moves="de", fingerprint={"k": 1})
    mcmc.run_chain(lp, ("a", "b"), init, folder=tmp_path, max_steps=20, **kw)
    resumed = mcmc.run_chain(lp, ("a", "b"), init, folder=tmp_path, max_steps=260, **kw)
    assert sorted(p.name for p in tmp_path.glob("segment-*.npz")) == [
        "segment-00000000.npz", "segment-00000020.npz", "segment-00000250.npz"]
    whole = mcmc.run_chain(lp, ("a", "b"), init, max_steps=260, **kw)
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    with pytest.raises(mcmc.CheckpointMismatch):
        mcmc.run_chain(lp, ("a", "b"), init, folder=tmp_path, max_steps=270,
                       **dict(kw, fingerprint={"k": 2}))


def test_scores_map_3d_arrays_and_the_far_tails():
    pri = (md("a", {"dist": "normal", "mean": 2.0, "sd": 3.0}),
           md("b", {"dist": "lognormal", "mu": 0.5, "sigma": 0.2}),
           md("c", {"dist": "uniform", "low": 1.0, "high": 5.0}))
    zt = mcmc.PriorTransform(Gauss(mu=(0.0, 0.0, 0.0), sd=(1.0, 1.0, 1.0)), pri)
    z = np.random.default_rng(9).standard_normal((2, 3, 3))
    x = zt.to_x(z)
    np.testing.assert_array_equal(x.reshape(-1, 3), zt.to_x(z.reshape(-1, 3)))
    far = zt.to_x(np.array([[9.0, -9.0, 0.0]]))   # Phi(9) rounds to 1: closed forms only
    assert far[0, 0] == 2.0 + 27.0 and far[0, 1] == pytest.approx(np.exp(0.5 - 1.8), rel=1e-15)


def test_prior_transform_takes_the_likelihood_itself_not_a_difference():
    class Heavy(Gauss):
        def log_prior(self, x):
            return np.full(np.atleast_2d(x).shape[0], -1e12)

        def __call__(self, x):
            return self.log_likelihood(x) + self.log_prior(x)
    lp = Heavy()
    zt = mcmc.PriorTransform(lp, (STD, STD))
    z = np.array([[0.3, -0.2]])
    assert zt(z)[0] == (lp.log_likelihood(z) - 0.5 * (z * z).sum(axis=1))[0]


def test_importance_scores_clip_the_far_tails():
    from scipy.special import ndtri
    pri = (md("a", {"dist": "normal", "mean": 0.0, "sd": 1.0}),)
    z = importance._scores(pri, np.array([[-20.0], [20.0]]), None)
    np.testing.assert_array_equal(z[:, 0], [ndtri(1e-15), ndtri(1 - 1e-15)])


def test_weighted_normal_of_large_log_weights():
    rng = np.random.default_rng(7)
    z, lw = rng.standard_normal((300, 2)), rng.standard_normal(300)
    a = importance._weighted_normal(z, lw, None)
    b = importance._weighted_normal(z, lw + 400.0, None)
    np.testing.assert_allclose(b[0], a[0], rtol=1e-12)
    np.testing.assert_allclose(b[1], a[1], rtol=1e-12)


def test_compare_scales_the_sd_difference_and_a_verdict_at_min_ess():
    rng = np.random.default_rng(6)
    x, logw = rng.standard_normal((2000, 2)), np.zeros(2000)
    mean, sd, se_m, se_s, ess = importance.weighted_moments(x, logw)
    mc = pd.DataFrame({"parameter": ["a", "b"], "mean": mean, "sd": sd + 2 * se_s,
                       "mcse_mean": [0.0, 0.0], "mcse_sd": [0.0, 0.0]})
    table, e = importance.compare(("a", "b"), mc, x, logw)
    np.testing.assert_allclose(table["z_sd"], [2.0, 2.0], rtol=1e-9)
    assert importance.verdict(table, float(importance.MIN_ESS), 10).startswith("Agrees")


def test_pmc_block_of_a_failed_run_has_weight_zero():
    class Failing(Gauss):
        def log_likelihood(self, x):
            return np.where(np.atleast_2d(x)[:, 0] > 0, np.nan, super().log_likelihood(x))
    lp = Failing()
    zt = mcmc.PriorTransform(lp, lp.priors)
    z, lw = importance._PmcJob(zt, np.zeros(2), np.eye(2), 5, 0)((0, 64))
    bad = zt.to_x(z)[:, 0] > 0
    assert bad.any() and (lw[bad] == -np.inf).all() and np.isfinite(lw[~bad]).all()


def test_adaptive_sample_on_a_small_budget(monkeypatch, capsys):
    monkeypatch.setattr(importance, "BLOCK", 64)
    monkeypatch.setattr(importance, "ADAPT_TOP", 10)
    monkeypatch.setattr(importance, "ADAPT_SAMPLES", 100)
    monkeypatch.setattr(importance, "FINAL_SAMPLES", 150)
    lp = Gauss()
    x = np.random.default_rng(1).standard_normal((50, 2))
    logw = np.full(50, -np.inf)
    logw[7] = 0.0                        # one finite draw is enough to start from
    z, lw, rounds = importance.adaptive_sample(lp, lp.priors, x, logw, seed=3)
    assert z.shape == (150, 2) and lw.shape == (150,) and rounds == importance.ADAPT_ROUNDS + 1
    assert capsys.readouterr().err == ""
