"""Shapley effects for dependent inputs (Song, Nelson & Staum 2016, exact permutations).

The Shapley effect of input i shares the output variance among the inputs as
the Shapley value of a cooperative game [1], [2]: with the cost
c(J) = E[Var(Y | X_-J)] of a set J of inputs,

    Sh_i = sum over J not holding i of  |J|! (d - |J| - 1)! / d!  (c(J + i) - c(J)) / Var(Y)

([1], Eq. (11); every permutation is counted, which for d inputs is the sum
over the 2^d - 1 subsets).  The effects are non-negative, sum to one and stay
meaningful for correlated inputs; for independent inputs S1_i <= Sh_i <= ST_i.

Estimator ([1], Algorithm 1 with exact permutations): c(J) for each of the
2^d - 2 proper subsets J is estimated from ``n_outer`` draws of X_-J, each
with ``n_inner`` draws of X_J from its conditional law given X_-J, as the mean
of the inner sample variances; Var(Y) = c(all) from ``n_total`` independent
draws.  [1], Sec. 5.1 recommends ``n_inner = 3`` when the permutations are
exact.  Conditional sampling is exact under a Gaussian copula
(:class:`~.dependence.GaussianCopula`): the normal scores of X_J given those
of X_-J are Gaussian with the Schur complement's covariance.

Intervals: each subset's cost is a mean of independent inner variances, and
the subsets are estimated from independent streams, so a bootstrap replicate
redraws the outer points (the same draw numbers in every subset's block: row r
of all blocks together is one of n_outer i.i.d. tuples) and the total-variance
draws with replacement, and recomputes every effect; ``conf`` is ``z * std(ddof=1)`` of
the replicates, as SALib states its intervals.

The design is laid out block by block (block 0 the total-variance draws, block
b the subset with bit mask b) and each block comes from its own child stream of
the seed, so any range of rows can be generated alone (:meth:`ShapleyDesign.rows`).

References
----------
.. [1] Song, E., Nelson, B. L. and Staum, J. (2016). Shapley effects for
   global sensitivity analysis: theory and computation. SIAM/ASA Journal on
   Uncertainty Quantification 4(1), 1060-1083. doi:10.1137/15M1048070
.. [2] Owen, A. B. (2014). Sobol' indices and Shapley value. SIAM/ASA Journal
   on Uncertainty Quantification 2(1), 245-251. doi:10.1137/130936233
.. [3] Iooss, B. and Prieur, C. (2019). Shapley effects for sensitivity
   analysis with correlated inputs: comparisons with Sobol' indices, numerical
   estimation and applications. International Journal for Uncertainty
   Quantification 9(5), 493-514. doi:10.1615/Int.J.UncertaintyQuantification.2019028372
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import ndtr
from scipy.stats import norm

from .sampling import bootstrap_rng, child_seed

__all__ = ["ShapleyDesign", "ShapleyResult", "analyze", "shapley_effects", "shapley_weights"]

#: Spawn key of the design's streams (this feature's issue number, clear of
#: sampling.py's keys 0-4).
_SHAPLEY = 17
MAX_INPUTS = 12  # 2^12 subsets: beyond, exact permutations cost too many runs


def _positive_int(v, name, lo=1):
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
        raise ValueError(f"{name}: must be an integer >= {lo}; got {v!r}")
    return int(v)


@dataclass(frozen=True, eq=False)
class ShapleyDesign:
    """The unit-cube points of a Shapley estimate, generated block by block.

    Parameters
    ----------
    corr : ndarray (d, d)
        Pearson correlation of the inputs' normal scores (the copula's
        ``corr``; the identity for independent inputs).
    n_outer, n_inner, n_total : int
        Outer draws per subset, inner draws per outer one (>= 2), and draws
        for the total variance.
    seed : int
        Study seed; block b comes from ``SeedSequence(seed, spawn_key=(17, b))``.
    """

    corr: np.ndarray
    n_outer: int
    n_inner: int
    n_total: int
    seed: int

    def __post_init__(self):
        R = np.asarray(self.corr, float)
        if R.ndim != 2 or R.shape[0] != R.shape[1] or not 1 <= R.shape[0] <= MAX_INPUTS:
            raise ValueError(f"corr: must be a square matrix of 1..{MAX_INPUTS} inputs; "
                             f"got shape {R.shape}")
        _positive_int(self.n_outer, "n_outer", 2)
        _positive_int(self.n_inner, "n_inner", 2)
        _positive_int(self.n_total, "n_total", 2)
        object.__setattr__(self, "corr", R)

    @property
    def d(self):
        return self.corr.shape[0]

    @property
    def block_rows(self):
        """Rows of one subset's block."""
        return self.n_outer * self.n_inner

    @property
    def n_blocks(self):
        """Block 0 (total variance) and one block per proper subset."""
        return 2 ** self.d - 1

    @property
    def n_rows(self):
        return self.n_total + (self.n_blocks - 1) * self.block_rows

    def block_start(self, b):
        return 0 if b == 0 else self.n_total + (b - 1) * self.block_rows

    def block(self, b):
        """Unit points (rows, d) of block b: 0 the total draws, else subset mask b."""
        rng = np.random.default_rng(child_seed(self.seed, _SHAPLEY, b))
        L = np.linalg.cholesky(self.corr)
        if b == 0:
            return ndtr(rng.standard_normal((self.n_total, self.d)) @ L.T)
        vary = [i for i in range(self.d) if b >> i & 1]
        from .dependence import GaussianCopula
        A, C, keep = GaussianCopula(tuple(range(self.d)), None, self.corr, L).conditional(vary)
        z = rng.standard_normal((self.n_outer, self.d)) @ L.T        # outer: X_-J
        e = rng.standard_normal((self.n_outer, self.n_inner, len(vary)))
        Z = np.repeat(z[:, None, :], self.n_inner, axis=1)
        Z[:, :, vary] = (z[:, keep] @ A.T)[:, None, :] + e @ C.T     # inner: X_J | X_-J
        return ndtr(Z.reshape(-1, self.d))

    def rows(self, start, stop):
        """Rows start..stop-1 of the whole design, (stop - start, d) in [0, 1]."""
        first = self._block_of(start)
        last = self._block_of(max(start, stop - 1))
        parts = [self.block(b) for b in range(first, last + 1)]
        rows = np.concatenate(parts) if parts else np.zeros((0, self.d))
        off = start - self.block_start(first)
        return rows[off:off + (stop - start)]

    def _block_of(self, r):
        return 0 if r < self.n_total else 1 + (r - self.n_total) // self.block_rows


def shapley_weights(d):
    """Matrix W (d, 2^d) with Sh = W @ c / Var(Y) for costs c over the subset masks.

    ``c[mask]`` is the cost of the subset whose bits are set; c[0] = 0 and
    c[2^d - 1] = Var(Y).  Entry (i, mask) is +w(|J|) where mask = J + i and
    -w(|J|) where mask = J, with w(s) = s! (d - s - 1)! / d! ([1], Eq. (11)).
    """
    d = _positive_int(d, "d")
    W = np.zeros((d, 2 ** d))
    for mask in range(2 ** d):
        size = bin(mask).count("1")
        for i in range(d):
            if mask >> i & 1:
                continue
            w = math.factorial(size) * math.factorial(d - size - 1) / math.factorial(d)
            W[i, mask | 1 << i] += w
            W[i, mask] -= w
    return W


@dataclass(frozen=True, eq=False)
class ShapleyResult:
    """Shapley effects of one or more outputs, with bootstrap intervals.

    Attributes
    ----------
    names : tuple of str (d,)
    outputs : tuple of str (k,)
    Sh, conf : ndarray (k, d)
        Effects [-] (each row sums to one) and interval half-widths at ``conf_level``.
    variance : ndarray (k,)
        Var(Y) estimated from the total-variance draws [output unit squared].
    conf_level : float
    num_resamples : int
    resamples : ndarray (num_resamples, k, d)
    """

    names: tuple
    outputs: tuple
    Sh: np.ndarray
    conf: np.ndarray
    variance: np.ndarray
    conf_level: float
    num_resamples: int
    resamples: np.ndarray

    def to_df(self):
        """Tidy table: output, parameter, parameter_2 (None), index ('Sh'), value, conf."""
        rows = [(o, n, None, "Sh", float(self.Sh[a, j]), float(self.conf[a, j]))
                for a, o in enumerate(self.outputs) for j, n in enumerate(self.names)]
        return pd.DataFrame(rows, columns=["output", "parameter", "parameter_2", "index",
                                           "value", "conf"])


def analyze(design, names, Y, *, outputs=None, num_resamples=200, conf_level=0.95, seed=None):
    """Shapley effects from the model outputs on a :class:`ShapleyDesign`.

    Parameters
    ----------
    design : ShapleyDesign
    names : sequence of str (d,)
    Y : array_like (design.n_rows,) or (design.n_rows, k)
        Outputs in the design's row order, finite.
    outputs : sequence of str (k,), optional
        Output names (default "Y", "Y1", ...).
    num_resamples : int
        Bootstrap replicates (>= 2).
    conf_level : float in (0, 1)
    seed : int, optional
        Seed of the bootstrap (a child stream of it is used); default the design's.

    Returns
    -------
    ShapleyResult
    """
    names, Y, outputs = _check(design, names, Y, outputs, num_resamples, conf_level)
    rng = bootstrap_rng(design.seed if seed is None else seed, _SHAPLEY)
    d, k, m = design.d, Y.shape[1], 2 ** design.d
    total = Y[:design.n_total]
    inner = Y[design.n_total:].reshape(m - 2, design.n_outer, design.n_inner, k)
    v = inner.var(axis=2, ddof=1)                  # inner variances (subsets, n_outer, k)
    c = np.zeros((m, k))
    c[1:-1] = v.mean(axis=1)
    c[-1] = total.var(axis=0, ddof=1)
    # Row r of every subset's block together is one draw of an i.i.d. sequence of
    # tuples (the blocks are independent), so one resampling of r serves all blocks.
    c_b = np.zeros((num_resamples, m, k))
    counts = _counts(design.n_outer, num_resamples, rng)
    c_b[:, 1:-1] = (counts @ v.transpose(1, 0, 2).reshape(design.n_outer, -1)
                    ).reshape(num_resamples, m - 2, k) / design.n_outer
    c_b[:, -1] = _boot_variance(total, num_resamples, rng)
    W = shapley_weights(d)
    Sh = (W @ c / c[-1]).T                                 # (k, d)
    Sh_b = np.einsum("im,rmk->rki", W, c_b) / c_b[:, -1][:, :, None]
    z = norm.ppf(0.5 + conf_level / 2)
    return ShapleyResult(names, outputs, Sh, z * Sh_b.std(axis=0, ddof=1), c[-1],
                         float(conf_level), int(num_resamples), Sh_b)


def _counts(n, R, rng):
    """(R, n) float: times each of n rows is drawn by each of R resamples."""
    idx = rng.integers(n, size=(R, n)) + n * np.arange(R)[:, None]
    return np.bincount(idx.ravel(), minlength=R * n).reshape(R, n).astype(float)


def _boot_variance(y, R, rng):
    """Sample variances (R, k) of R bootstrap resamples of the rows of y (n, k)."""
    n = y.shape[0]
    w = _counts(n, R, rng) / n
    mu = y.mean(axis=0)
    yc = y - mu                                  # centred first: no cancellation
    m1, m2 = w @ yc, w @ yc ** 2
    return (m2 - m1 ** 2) * n / (n - 1)


def _check(design, names, Y, outputs, num_resamples, conf_level):
    if not isinstance(design, ShapleyDesign):
        raise TypeError(f"design: must be a ShapleyDesign; got {type(design).__name__}")
    names = tuple(names)
    if len(names) != design.d:
        raise ValueError(f"names: {len(names)} names for a design of {design.d} inputs")
    Y = np.asarray(Y, float)
    Y = Y[:, None] if Y.ndim == 1 else Y
    if Y.ndim != 2 or Y.shape[0] != design.n_rows:
        raise ValueError(f"Y: must have {design.n_rows} rows (the design's); got shape "
                         f"{np.shape(Y)}")
    bad = int((~np.isfinite(Y)).sum())
    if bad:
        raise ValueError(f"Y: {bad} values are NaN or infinite; Shapley effects need a "
                         "finite output at every point")
    if outputs is None:
        outputs = ("Y",) if Y.shape[1] == 1 else tuple(f"Y{j}" for j in range(Y.shape[1]))
    outputs = tuple(outputs)
    if len(outputs) != Y.shape[1]:
        raise ValueError(f"outputs: {len(outputs)} names for {Y.shape[1]} output columns")
    _positive_int(num_resamples, "num_resamples", 2)
    if (isinstance(conf_level, bool) or not isinstance(conf_level, numbers.Real)
            or not 0 < conf_level < 1):
        raise ValueError(f"conf_level: must be a number in (0, 1); got {conf_level!r}")
    return names, Y, outputs


def shapley_effects(f, dists, *, names, corr=None, n_outer=4096, n_inner=3, n_total=None,
                    outputs=None, num_resamples=200, conf_level=0.95, seed=0,
                    batch_rows=2 ** 17):
    """Shapley effects of a vectorised model, design to analysis in one call.

    Parameters
    ----------
    f : callable
        ``f(X) -> Y``: X (n, d) in the inputs' physical units, in ``names``
        order; Y (n,) or (n, k).
    dists : sequence of Distribution (d,)
        The marginals (:class:`~.distributions.Distribution`).
    names : sequence of str (d,)
    corr : ndarray (d, d), optional
        Normal scores' correlation (a copula's ``corr``); default independent.
    n_outer, n_inner, n_total : int
        See :class:`ShapleyDesign`; ``n_total`` defaults to n_outer * n_inner.
    batch_rows : int
        Rows per call of ``f``.
    Other parameters as :func:`analyze`.
    """
    d = len(dists)
    corr = np.eye(d) if corr is None else corr
    design = ShapleyDesign(corr, n_outer, n_inner, n_total or n_outer * n_inner, seed)
    parts = []
    for start in range(0, design.n_rows, batch_rows):
        u = design.rows(start, min(start + batch_rows, design.n_rows))
        X = np.column_stack([dist.ppf(u[:, j]) for j, dist in enumerate(dists)])
        Yb = np.asarray(f(X), float)
        parts.append(Yb[:, None] if Yb.ndim == 1 else Yb)
    return analyze(design, names, np.concatenate(parts), outputs=outputs,
                   num_resamples=num_resamples, conf_level=conf_level, seed=seed)
