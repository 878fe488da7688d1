"""A second, independent estimate of a calibration's posterior: importance sampling.

Prior draws weighted by their likelihood estimate the posterior's means and
sds with no Markov chain at all; Kish's effective sample size of the weights,
(sum w)^2 / sum w^2, says how many draws they are worth.  Agreement with the
MCMC within both Monte Carlo errors is evidence that the chain found the whole
posterior (a second mode missed by the walkers shows up here).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

MIN_SAMPLES = 10**6
BLOCK = 16384          # prior draws per block (one model call each; its own child stream)
Z_AGREE = 3.5          # |difference| / combined error below which an estimate agrees
MIN_ESS = 100          # fewer effective draws: the check is inconclusive
_PURPOSE, _IS = 16, 3  # spawn keys (calibration.py, mcmc.py use 16, 0-2)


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


def verdict(table, ess, n):
    """One sentence on the check's outcome."""
    if ess < MIN_ESS:
        return (f"Inconclusive: the {n:,} prior draws are worth only {ess:.0f} effective "
                f"draws (< {MIN_ESS}) under the likelihood; the posterior is too narrow "
                "against the priors for importance sampling to check it.")
    bad = table.loc[~table["agrees"], "parameter"].tolist()
    if not bad:
        return (f"Agrees: importance sampling ({n:,} prior draws, ESS {ess:.0f}) gives every "
                f"posterior mean and sd within {Z_AGREE} combined Monte Carlo errors of the "
                "MCMC's.")
    return (f"Disagrees on {', '.join(bad)}: importance sampling ({n:,} prior draws, ESS "
            f"{ess:.0f}) differs from the MCMC by more than {Z_AGREE} combined Monte Carlo "
            "errors; the chain may have missed part of the posterior (a second mode?).")
