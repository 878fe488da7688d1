"""Subset simulation for rare events: P_f as a product of conditional probabilities.

Au and Beck's method [1] in the standard normal space of the inputs: plain
Monte Carlo at level 0, then levels b_1 > b_2 > ... of the limit-state
function, each the p0-quantile of the previous level's samples, until a level
reaches g <= 0.  The samples of each level are grown from the previous level's
p0 N best by modified (component-wise) Metropolis chains, all chains stepping
together so that each step is one call of the vectorised model.
P_f = p0^m * P(g <= 0 | level m); its coefficient of variation sums the
levels' squared c.o.v., each with the chains' correlation factor gamma [1,
Eqs. 27-29] (an approximation that ignores the correlation between levels).

References
----------
[1] Au, S.-K., Beck, J. L. (2001), Estimation of small failure probabilities in
    high dimensions by subset simulation, Probabilistic Engineering Mechanics
    16, 263-277.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SubsetResult:
    """p_f [-], cov [-], the levels' thresholds and conditional probabilities, and
    n_runs (limit-state values computed)."""

    p_f: float
    cov: float
    thresholds: tuple
    probabilities: tuple
    n_runs: int
    converged: bool
    message: str


def _gamma(hits, p):
    """Au & Beck's correlation factor of a level's indicator chains, Eq. 29.

    ``hits`` (n_steps, n_chains) bool: whether each chain sample lies in the
    next level.
    """
    ns, nc = hits.shape
    if ns < 2 or p in (0.0, 1.0):
        return 0.0
    x = hits.astype(float)
    r0 = p * (1 - p)
    gamma = 0.0
    for k in range(1, ns):
        rk = np.mean(x[:-k] * x[k:]) - p * p
        gamma += 2 * (1 - k / ns) * rk / r0
    return max(gamma, 0.0)


def _chains(g_u, seeds, g_seeds, b, n_steps, rng, width):
    """Modified Metropolis chains from ``seeds`` (n_c, d), kept in {g <= b}.

    Returns (n_steps, n_c, d) samples and (n_steps, n_c) limit-state values;
    the seeds are the first step.
    """
    nc, d = seeds.shape
    U = np.empty((n_steps, nc, d))
    G = np.empty((n_steps, nc))
    U[0], G[0] = seeds, g_seeds
    for s in range(1, n_steps):
        cur = U[s - 1]
        cand = cur + width * rng.uniform(-1.0, 1.0, size=cur.shape)
        # each component accepted with the ratio of standard normal densities
        ratio = np.exp(0.5 * (cur**2 - cand**2))
        keep = rng.random(cur.shape) < np.minimum(ratio, 1.0)
        cand = np.where(keep, cand, cur)
        moved = keep.any(axis=1)
        g_c = G[s - 1].copy()
        if moved.any():
            g_c[moved] = np.asarray(g_u(cand[moved]), float)
        ok = moved & (g_c <= b)
        U[s] = np.where(ok[:, None], cand, cur)
        G[s] = np.where(ok, g_c, G[s - 1])
    return U, G


def subset_simulation(g_u, d, *, seed, n_per_level=10_000, p0=0.1, max_levels=20, width=1.0):
    """P(g(U) <= 0) for U standard normal in d dimensions, by subset simulation [1].

    Parameters
    ----------
    g_u : callable -- ``g_u(U) -> (n,)`` limit-state values for (n, d) standard normal
        points (failure where <= 0).
    d : int -- dimension.
    seed : int or numpy.random.SeedSequence, keyword-only -- the stream's root.
    n_per_level : int -- samples per level N (p0 N chains of 1/p0 steps).
    p0 : float -- conditional probability of each intermediate level, with p0 N and
        1/p0 integers.
    max_levels : int -- levels before giving up (P_f < p0^max_levels).
    width : float -- half-width of the uniform proposal of each component.

    Returns
    -------
    SubsetResult
    """
    nc = int(round(p0 * n_per_level))
    ns = int(round(1 / p0))
    if not 0 < p0 < 1 or nc * ns != n_per_level:
        raise ValueError(f"p0, n_per_level: need p0 N and 1/p0 whole; got p0={p0}, "
                         f"N={n_per_level}")
    rng = np.random.default_rng(seed)
    U = rng.standard_normal((n_per_level, d))
    G = np.asarray(g_u(U), float)
    n_runs, thresholds, probs, cov2 = n_per_level, [], [], 0.0
    hits_prev = None
    level = 0
    while True:
        G = np.where(np.isfinite(G), G, np.inf)   # a run without a value is no failure
        order = np.argsort(G, kind="stable")
        b = G[order[nc - 1]]
        if b <= 0 or level == max_levels:
            p_last = float(np.mean(G <= 0))
            probs.append(p_last)
            thresholds.append(0.0)
            cov2 += _level_cov2(p_last, n_per_level, hits_prev, G <= 0)
            p_f = float(np.prod(probs[:-1]) * p_last) if probs[:-1] else p_last
            done = bool(b <= 0)
            msg = (f"{level + 1} levels" if done else
                   f"stopped at {max_levels} levels before reaching g <= 0")
            return SubsetResult(p_f, float(np.sqrt(cov2)) if p_last > 0 else np.inf,
                                tuple(thresholds), tuple(probs), n_runs, done, msg)
        p_i = float(np.mean(G <= b))
        thresholds.append(float(b))
        probs.append(p_i)
        cov2 += _level_cov2(p_i, n_per_level, hits_prev, G <= b)
        seeds = order[:nc]
        Uc, Gc = _chains(g_u, U[seeds], G[seeds], b, ns, rng, width)
        n_runs += nc * (ns - 1)
        U, G = Uc.reshape(-1, d), Gc.reshape(-1)
        hits_prev = Uc.shape[:2]
        level += 1


def _level_cov2(p, n, chain_shape, hit):
    """Squared c.o.v. of a level's conditional probability [1, Eq. 28]: (1 - p)/(p N)
    times 1 + gamma for levels grown by chains (shape (n_steps, n_chains))."""
    if p <= 0:
        return np.inf
    gamma = _gamma(hit.reshape(chain_shape), p) if chain_shape is not None else 0.0
    return (1 - p) / (p * n) * (1 + gamma)
