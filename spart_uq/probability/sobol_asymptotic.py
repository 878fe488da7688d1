"""Delta-method (asymptotic) intervals of the Sobol' estimators of :mod:`.sobol_analysis`.

Every estimator there is a ratio of means over the ``N`` base points,
``T = mean(f) / var`` with ``var`` the pooled variance of the A and B rows,
and the base points are treated as independent draws, as the bootstrap does.
The delta method linearises ``T`` about the means: the estimate's error is
the mean of the influence values

    psi_i = (f_i - T v_i) / var,     v_i = (A_i^2 + B_i^2) / 2 - m (A_i + B_i),

``m`` the pooled mean of A and B (``v_i`` is the influence of one base point
on ``var``, up to a constant), so the standard error is ``sd(psi) / sqrt(N)``
and the half-width ``z sd(psi) / sqrt(N)``.  S2 = V_jk / var - S1_j - S1_k
has the influence values of V_jk / var less those of S1_j and S1_k.  This is
the normal limit that the bootstrap's spread converges to ([1], [2]), so the
half-widths agree with a many-resample bootstrap to within its sampling noise,
at the cost of a few passes over the sample instead of ``num_resamples``; it is
what OpenTURNS's ``setUseAsymptoticDistribution(True)`` gives for its
estimators.  Like the bootstrap, it is conservative on a scrambled Sobol'
design, whose base points are spread more evenly than independent draws.

References
----------
.. [1] Janon, A., Klein, T., Lagnoux, A., Nodet, M. and Prieur, C. (2014).
   Asymptotic normality and efficiency of two Sobol index estimators.
   ESAIM: Probability and Statistics 18, 342-364. doi:10.1051/ps/2013040
.. [2] van der Vaart, A. W. (1998). Asymptotic Statistics, ch. 3 (the delta
   method) and ch. 23 (the bootstrap). Cambridge University Press.
"""
from __future__ import annotations

import numpy as np

_EPS = np.finfo(float).eps  # SALib's threshold for a zero variance, as sobol_analysis's


def half_widths(A, B, AB, BA, z, pair_chunks):
    """Half-widths ``z * se`` of S1, ST (and S2) by the delta method.

    Parameters
    ----------
    A, B : ndarray (N,)
        Normalised output of the A and B rows, one per base point [-].
    AB : ndarray (N, D)
        Output with column j of A taken from B.
    BA : ndarray (N, D) or None
        Output with column j of B taken from A (second order), or None.
    z : float
        Normal quantile of the interval, ``norm.ppf(0.5 + conf_level / 2)``.
    pair_chunks : callable
        ``pair_chunks(D, N)`` yields ``(slice of pair numbers, j, k)`` in
        SALib's pair order, in memory-bounded chunks.

    Returns
    -------
    S1_conf, ST_conf : ndarray (D,)
    S2_conf : ndarray (D(D-1)/2,) in SALib's pair order, or None
        Zero where the pooled variance is at most machine epsilon (the
        indices are 0 there, as in SALib).
    """
    N, D = AB.shape
    m = 0.5 * (A.mean() + B.mean())
    # not np.dot: BLAS threads cost more than they give at this size
    var = 0.5 * (np.einsum("i,i->", A, A) + np.einsum("i,i->", B, B)) / N - m * m
    if not var > _EPS:
        zeros = np.zeros(D)
        return zeros, zeros.copy(), None if BA is None else np.zeros(D * (D - 1) // 2)
    scale = z / (var * np.sqrt(N))
    # columns: v, S1 numerators, twice the ST numerators; then centred
    F = np.empty((N, 2 * D + 1))
    F[:, 0] = 0.5 * (A * A + B * B) - m * (A + B)
    np.multiply(B[:, None], AB - A[:, None], out=F[:, 1:D + 1])
    np.square(A[:, None] - AB, out=F[:, D + 1:])   # twice the ST numerators
    means = F.mean(axis=0)
    F -= means
    T = means[1:] / var                  # S1 and 2 ST, unclipped
    F[:, 1:] -= F[:, :1] * T             # numerator k less T_k v: var psi_k (2 var psi_k)
    sd = _sd(F[:, 1:])
    S1_conf, ST_conf = scale * sd[:D], 0.5 * scale * sd[D:]
    if BA is None:
        return S1_conf, ST_conf, None
    S2_conf = np.empty(D * (D - 1) // 2)
    AxB = A * B
    for p, j, k in pair_chunks(D, N):
        f = BA[:, j] * AB[:, k] - AxB[:, None]
        mean = f.mean(axis=0)
        f -= mean
        f -= F[:, :1] * (mean / var)      # psi of V_jk / var (times var) ...
        f -= F[:, 1 + j] + F[:, 1 + k]    # ... less those of S1_j and S1_k
        S2_conf[p] = scale * _sd(f)
    return S1_conf, ST_conf, S2_conf


def _sd(x):
    """Standard deviation (ddof 1) of each column of ``x`` (N, k), whose columns
    have mean zero already."""
    return np.sqrt(np.einsum("ij,ij->j", x, x) / max(x.shape[0] - 1, 1))
