"""A second, independent estimate of a calibration's posterior: importance sampling.

Prior draws weighted by their likelihood estimate the posterior's means and
sds with no Markov chain at all; Kish's effective sample size of the weights,
(sum w)^2 / sum w^2, says how many draws they are worth.  Agreement with the
MCMC within both Monte Carlo errors is evidence that the chain found the whole
posterior (a second mode missed by the walkers shows up here).

Where the data pin the posterior to a small part of the priors, the prior
draws are worth fewer than :data:`MIN_ESS`; :func:`adaptive_sample` then
estimates it again by population Monte Carlo (Cappe et al. 2004), still
without the chain: in the priors' normal scores, a defensive mixture of a
normal fitted to the best prior draws and the prior itself, refitted to its
own weighted draws for a few rounds; the last round's draws are the estimate.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

MIN_SAMPLES = 10**6
BLOCK = 16384          # prior draws per block (one model call each; its own child stream)
Z_AGREE = 3.5          # |difference| / combined error below which an estimate agrees
MIN_ESS = 100          # fewer effective draws: the check is inconclusive
_PURPOSE, _IS = 16, 3  # spawn keys (calibration.py, mcmc.py use 16, 0-2)
# The adaptive stage (population Monte Carlo), where the prior draws' ESS < MIN_ESS:
ADAPT_TOP = 1000       # best prior draws that place its first proposal
ADAPT_ROUNDS = 4       # rounds that refit the proposal to its own weighted draws
ADAPT_SAMPLES = 2**16  # draws per fitting round
FINAL_SAMPLES = 2**18  # draws of the last round, the estimate
DEFENSIVE = 0.1        # the prior's share of each proposal: bounded weights
INFLATE = 1.5          # proposal sd / the weighted draws' sd
_PMC = 7               # spawn key of its blocks


def _block(logpost, priors, seed, b, n):
    """Block b: (n, d) prior draws and their log-likelihoods (log posterior - log prior)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_PURPOSE, _IS, b)))
    u = rng.random((n, len(priors)))
    x = np.column_stack([p.ppf(u[:, j]) for j, p in enumerate(priors)])
    with np.errstate(invalid="ignore"):
        ll = logpost(x) - logpost.log_prior(x)
    return x, np.where(np.isfinite(ll), ll, -np.inf)


def importance_sample(logpost, priors, n=MIN_SAMPLES, *, seed, mapper=map, progress=False):
    """(draws (n, d), log-weights (n,)) from the priors, in blocks of :data:`BLOCK`.

    Block b has its own child stream of ``seed``, so ``mapper`` (e.g. a process
    pool's map) gives the same draws however the blocks are shared out.
    """
    sizes = [min(BLOCK, n - s) for s in range(0, n, BLOCK)]
    job = _Job(logpost, tuple(priors), seed)
    parts = list(_progress(mapper(job, list(enumerate(sizes))), len(sizes), progress))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


class _Job:
    """A picklable block task for a process pool's map."""

    def __init__(self, logpost, priors, seed):
        self.logpost, self.priors, self.seed = logpost, priors, seed

    def __call__(self, item):
        b, n = item
        return _block(self.logpost, self.priors, self.seed, b, n)


def _progress(it, total, progress):
    from tqdm.auto import tqdm
    return tqdm(it, total=total, desc="importance check", unit="block", disable=not progress,
                leave=False)


def weighted_moments(x, logw):
    """(mean (d,), sd (d,), se_mean (d,), se_sd (d,), ess) of weighted draws.

    The errors use Kish's ESS: se(mean) = sd / sqrt(ESS), se(sd) =
    sd sqrt((kurtosis - 1) / (4 ESS)) (the delta method for the sd).
    """
    if not np.isfinite(logw).any():
        nan = np.full(x.shape[1], np.nan)
        return nan, nan, nan, nan, 0.0
    w = np.exp(logw - logw.max())
    w /= w.sum()
    ess = 1.0 / np.sum(w * w)
    mean = w @ x
    dev = x - mean
    var = w @ (dev * dev)
    kurt = (w @ dev ** 4) / var ** 2
    sd = np.sqrt(var)
    return mean, sd, sd / np.sqrt(ess), sd * np.sqrt(np.maximum(kurt - 1, 0) / (4 * ess)), ess


def compare(names, mcmc, x, logw):
    """The check's table: per parameter the MCMC's and importance sampling's mean and
    sd with their Monte Carlo errors, the z-scores of the differences and ``agrees``.

    ``mcmc`` is a DataFrame with columns parameter, mean, sd, mcse_mean, mcse_sd.
    Returns (table, ess).
    """
    m = mcmc.set_index("parameter").loc[list(names)]
    mean, sd, se_m, se_s, ess = weighted_moments(x, logw)
    z_mean = (m["mean"].to_numpy() - mean) / np.hypot(m["mcse_mean"].to_numpy(), se_m)
    z_sd = (m["sd"].to_numpy() - sd) / np.hypot(m["mcse_sd"].to_numpy(), se_s)
    table = pd.DataFrame({
        "parameter": list(names), "mcmc_mean": m["mean"].to_numpy(), "is_mean": mean,
        "mcmc_mcse_mean": m["mcse_mean"].to_numpy(), "is_se_mean": se_m, "z_mean": z_mean,
        "mcmc_sd": m["sd"].to_numpy(), "is_sd": sd, "mcmc_mcse_sd": m["mcse_sd"].to_numpy(),
        "is_se_sd": se_s, "z_sd": z_sd})
    table["agrees"] = (np.abs(z_mean) < Z_AGREE) & (np.abs(z_sd) < Z_AGREE)
    return table, float(ess)


def verdict(table, ess, n, how=None):
    """One sentence on the check's outcome; ``how`` names the estimate (default:
    n prior draws)."""
    how = how or f"{n:,} prior draws"
    if ess < MIN_ESS:
        return (f"Inconclusive: the estimate ({how}) is worth only {ess:.0f} effective "
                f"draws (< {MIN_ESS}) under the likelihood; the posterior is too narrow "
                "against its proposal for importance sampling to check it.")
    bad = table.loc[~table["agrees"], "parameter"].tolist()
    if not bad:
        return (f"Agrees: importance sampling ({how}; ESS {ess:.0f}) gives every "
                f"posterior mean and sd within {Z_AGREE} combined Monte Carlo errors of the "
                "MCMC's.")
    return (f"Disagrees on {', '.join(bad)}: importance sampling ({how}; ESS "
            f"{ess:.0f}) differs from the MCMC by more than {Z_AGREE} combined Monte Carlo "
            "errors; the chain may have missed part of the posterior (a second mode?).")


# -- the adaptive stage ---------------------------------------------------------------

def adaptive_sample(logpost, priors, x, logw, *, seed, mapper=map, progress=False):
    """Population Monte Carlo from the prior draws' best: (draws, log-weights, rounds).

    Parameters
    ----------
    logpost : LogPosterior-like -- vectorised, with ``log_prior``.
    priors : sequence of Distribution.
    x, logw : the prior stage's draws (n, d) and log-weights (:func:`importance_sample`).
    seed : int -- the study seed; round r's block b has its own child stream.
    mapper, progress : as :func:`importance_sample`.

    Returns
    -------
    (draws (FINAL_SAMPLES, d) in the parameters' units, log-weights, rounds made).

    Raises ValueError where no prior draw has a finite likelihood.
    """
    from .mcmc import PriorTransform
    zt = PriorTransform(logpost, tuple(priors))
    top = np.argsort(logw)[::-1][:ADAPT_TOP]
    if not np.isfinite(logw[top[0]]):
        raise ValueError("importance check: no prior draw has a finite likelihood")
    z0 = _scores(priors, x[top], zt)
    mean, cov = z0.mean(axis=0), np.cov(z0.T).reshape(len(priors), len(priors))
    for r in range(ADAPT_ROUNDS + 1):
        n = FINAL_SAMPLES if r == ADAPT_ROUNDS else ADAPT_SAMPLES
        z, lw = _pmc_round(zt, mean, cov * INFLATE**2, n, seed, r, mapper, progress)
        if r < ADAPT_ROUNDS:
            mean, cov = _weighted_normal(z, lw, cov)
    return zt.to_x(z), lw, ADAPT_ROUNDS + 1


def _scores(priors, x, zt):
    """Normal scores of parameter rows, by bisection on the priors' quantile functions."""
    from scipy.special import ndtri
    lo, hi = np.zeros(x.shape), np.ones(x.shape)
    for _ in range(60):  # 2^-60: the bisection's u to double precision
        mid = (lo + hi) / 2
        below = np.column_stack([p.ppf(mid[:, j]) for j, p in enumerate(priors)]) < x
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return ndtri(np.clip((lo + hi) / 2, 1e-15, 1 - 1e-15))


def _weighted_normal(z, lw, previous):
    """(mean, covariance) of weighted draws, falling back to ``previous`` if degenerate."""
    w = np.exp(lw - lw.max())
    w /= w.sum()
    mean = w @ z
    dev = z - mean
    cov = (w[:, None] * dev).T @ dev
    if not np.all(np.isfinite(cov)) or np.linalg.eigvalsh(cov).min() <= 0:
        return mean, previous
    return mean, cov


def _pmc_round(zt, mean, cov, n, seed, r, mapper, progress):
    sizes = [min(BLOCK, n - s) for s in range(0, n, BLOCK)]
    job = _PmcJob(zt, mean, cov, seed, r)
    parts = list(_progress(mapper(job, list(enumerate(sizes))), len(sizes), progress))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


class _PmcJob:
    """Block b of round r: draws of the mixture (1 - DEFENSIVE) N(mean, cov) +
    DEFENSIVE N(0, I) in normal scores, and their log-weights target / proposal."""

    def __init__(self, zt, mean, cov, seed, r):
        self.zt, self.mean, self.seed, self.r = zt, mean, seed, r
        self.L = np.linalg.cholesky(cov + 1e-12 * np.eye(len(mean)))

    def __call__(self, item):
        b, n = item
        ss = np.random.SeedSequence(self.seed, spawn_key=(_PURPOSE, _PMC, self.r, b))
        rng = np.random.default_rng(ss)
        d = len(self.mean)
        e = rng.standard_normal((n, d))
        fitted = rng.random(n) >= DEFENSIVE
        z = np.where(fitted[:, None], self.mean + e @ self.L.T, e)
        with np.errstate(invalid="ignore", divide="ignore"):
            target = self.zt(z)
            y = np.linalg.solve(self.L, (z - self.mean).T).T
            log_fit = (-0.5 * (y * y).sum(axis=1) - np.log(np.diag(self.L)).sum()
                       - 0.5 * d * np.log(2 * np.pi))
            log_prior = -0.5 * (z * z).sum(axis=1) - 0.5 * d * np.log(2 * np.pi)
            log_q = np.logaddexp(np.log1p(-DEFENSIVE) + log_fit, np.log(DEFENSIVE) + log_prior)
            lw = target - 0.5 * d * np.log(2 * np.pi) - log_q
        return z, np.where(np.isfinite(lw), lw, -np.inf)
