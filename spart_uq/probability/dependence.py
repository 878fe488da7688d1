"""Dependent inputs: a Gaussian copula given by Spearman rank correlations.

The marginals stay the inputs' own distributions (:mod:`.distributions`);
the copula only moves the unit-cube points that a sampler drew.  A point u
in (0, 1)^d gets normal scores z = Phi^-1(u); with the Cholesky factor L of
the normal scores' correlation matrix R, z' = L z is N(0, R), and
u' = Phi(z') again has uniform marginals, now with the copula's dependence
[1].  The inputs are then ``ppf(u')`` as for independent inputs.

A Gaussian copula is specified here by Spearman's rank correlation r_s,
which a monotone marginal transform leaves unchanged; the normal scores'
Pearson correlation is rho = 2 sin(pi r_s / 6) [2], Eq. (4.4) (for normal
variables r_s = (6 / pi) arcsin(rho / 2)).  A valid set of Spearman values
can convert into a matrix that is not positive definite; that is refused.

References
----------
.. [1] Nelsen, R. B. (2006). An Introduction to Copulas, 2nd ed., Springer,
   Sec. 2.9 (Gaussian copula).
.. [2] Kruskal, W. H. (1958). Ordinal measures of association. Journal of
   the American Statistical Association 53(284), 814-861.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

__all__ = ["GaussianCopula", "make_copula", "spearman_to_pearson", "pearson_to_spearman",
           "rank_correlation"]

_PD_TOL = 1e-10  # smallest eigenvalue of an accepted normal-scores correlation matrix
_EDGE = 1e-12  # as distributions._EDGE: u kept off 0 and 1 so normal scores stay finite


def spearman_to_pearson(r_s):
    """Normal scores' Pearson correlation for a Spearman rank correlation [2].

    Parameters
    ----------
    r_s : array_like
        Spearman rank correlation(s) [-], in [-1, 1].

    Returns
    -------
    ndarray : rho = 2 sin(pi r_s / 6) [-], same shape.
    """
    return 2.0 * np.sin(np.pi * np.asarray(r_s, float) / 6.0)


def pearson_to_spearman(rho):
    """Inverse of :func:`spearman_to_pearson`: r_s = (6 / pi) arcsin(rho / 2)."""
    return 6.0 / np.pi * np.arcsin(np.asarray(rho, float) / 2.0)


@dataclass(frozen=True, eq=False)
class GaussianCopula:
    """A Gaussian copula over the inputs ``names`` (the others stay independent).

    Attributes
    ----------
    names : tuple of str, length d
        All inputs of the study, in sample-column order.
    spearman : ndarray (d, d)
        Target Spearman rank correlations [-] (identity where none was given).
    corr : ndarray (d, d)
        Pearson correlation of the normal scores, 2 sin(pi spearman / 6).
    chol : ndarray (d, d)
        Lower Cholesky factor of ``corr``.
    """

    names: tuple
    spearman: np.ndarray
    corr: np.ndarray
    chol: np.ndarray

    @property
    def pairs(self):
        """The correlated pairs ``(name_i, name_j, r_s)``, i < j, in column order."""
        i, j = np.triu_indices(len(self.names), 1)
        return [(self.names[a], self.names[b], float(self.spearman[a, b]))
                for a, b in zip(i, j) if self.spearman[a, b] != 0.0]

    @property
    def dependent(self):
        """Names of the inputs that are correlated with another one."""
        off = self.spearman - np.eye(len(self.names))
        return tuple(n for n, row in zip(self.names, off) if np.any(row != 0.0))

    def correlate(self, u):
        """Unit-cube points of independent columns -> points with this copula.

        Parameters
        ----------
        u : array_like (n, d)
            Points in [0, 1]^d with independent uniform columns (any sampler's).

        Returns
        -------
        ndarray (n, d) : Phi(L Phi^-1(u)) row by row; uniform marginals, the
        copula's rank correlations.  A column that is correlated with no other
        is returned unchanged (bit for bit).
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != len(self.names):
            raise ValueError(f"u: must have shape (n, {len(self.names)}); got {u.shape}")
        cols = [self.names.index(n) for n in self.dependent]
        out = u.copy()
        if cols:
            z = ndtri(np.clip(u[:, cols], _EDGE, 1.0 - _EDGE))
            L = self.chol[np.ix_(cols, cols)]
            out[:, cols] = ndtr(z @ L.T)
        return out

    def conditional(self, vary):
        """The law of the normal scores ``vary`` given all the others.

        Parameters
        ----------
        vary : sequence of int
            Column numbers of the scores drawn; the rest (``keep``) are given.

        Returns
        -------
        A : ndarray (len(vary), len(keep))
            Regression matrix: E[z_vary | z_keep] = A z_keep.
        C : ndarray (len(vary), len(vary))
            Lower Cholesky factor of Cov[z_vary | z_keep] (the Schur complement).
        keep : ndarray of int
            The given columns, ascending.
        """
        d = len(self.names)
        vary = np.asarray(sorted(vary), dtype=int)
        keep = np.setdiff1d(np.arange(d), vary)
        R = self.corr
        if keep.size == 0:
            return np.zeros((vary.size, 0)), np.linalg.cholesky(R[np.ix_(vary, vary)]), keep
        A = np.linalg.solve(R[np.ix_(keep, keep)], R[np.ix_(keep, vary)]).T
        S = R[np.ix_(vary, vary)] - A @ R[np.ix_(keep, vary)]
        # A variable fully determined by the others has a zero conditional variance;
        # rounding can make it slightly negative, hence the symmetric eigen-square-root.
        w, V = np.linalg.eigh((S + S.T) / 2)
        return A, V * np.sqrt(np.clip(w, 0.0, None)), keep


def rank_correlation(X):
    """Spearman rank correlation matrix of the columns of ``X`` (n, d) [-]."""
    from scipy.stats import rankdata
    ranks = rankdata(np.asarray(X, float), axis=0)
    return np.corrcoef(ranks, rowvar=False).reshape(X.shape[1], X.shape[1])


def make_copula(names, *, spearman=None, matrix=None, matrix_names=None,
                where="dependence"):
    """Build and validate a :class:`GaussianCopula`.

    Parameters
    ----------
    names : sequence of str
        The study's uncertain inputs, in sample-column order.
    spearman : mapping of str to float, optional
        Pairs ``"A,B" -> r_s``: Spearman rank correlations of input pairs [-].
    matrix : sequence of sequences of float, optional
        A full symmetric Spearman matrix with unit diagonal over ``matrix_names``.
    matrix_names : sequence of str, optional
        The inputs of ``matrix``'s rows and columns (required with ``matrix``).
    where : str
        Prefix of error messages (the study file's section).

    Raises
    ------
    ValueError, TypeError
        An unknown input, a pair given twice or of an input with itself, a
        value outside [-1, 1], a matrix that is not square, symmetric or of
        unit diagonal, or a correlation matrix that is not positive definite
        after conversion (the message names the pair that breaks it).
    """
    names = tuple(names)
    if (spearman is None) == (matrix is None):
        raise ValueError(f"{where}: give either 'spearman' (pairs) or 'matrix' with 'names'")
    S = (_from_pairs(names, spearman, where) if spearman is not None
         else _from_matrix(names, matrix, matrix_names, where))
    R = spearman_to_pearson(S)
    np.fill_diagonal(R, 1.0)
    chol = _cholesky(names, R, S, where)
    return GaussianCopula(names, S, R, chol)


def _number(v, at):
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v):
        raise TypeError(f"{at}: must be a finite number; got {v!r}")
    if not -1.0 <= v <= 1.0:
        raise ValueError(f"{at}: a correlation must lie in [-1, 1]; got {v:g}")
    return float(v)


def _known(name, names, at):
    if name not in names:
        raise ValueError(f"{at}: {name!r} is not an uncertain input of the study; "
                         f"allowed: {', '.join(names)}")
    return names.index(name)


def _from_pairs(names, pairs, where):
    if not isinstance(pairs, dict) or not pairs:
        raise TypeError(f"{where}.spearman: must be a table of pairs, e.g. "
                        '{ "F0,B" = 0.7 }')
    S, seen = np.eye(len(names)), set()
    for key, v in pairs.items():
        at = f'{where}.spearman."{key}"'
        parts = [p.strip() for p in str(key).split(",")]
        if len(parts) != 2 or not all(parts):
            raise ValueError(f'{at}: a pair is two input names with a comma, e.g. "F0,B"')
        i, j = (_known(p, names, at) for p in parts)
        if i == j:
            raise ValueError(f"{at}: an input's correlation with itself is 1; name two inputs")
        if frozenset((i, j)) in seen:
            raise ValueError(f"{at}: the pair {names[i]}, {names[j]} is given twice")
        seen.add(frozenset((i, j)))
        S[i, j] = S[j, i] = _number(v, at)
    return S


def _from_matrix(names, matrix, matrix_names, where):
    if matrix_names is None:
        raise ValueError(f"{where}.names: missing; 'matrix' needs the inputs of its rows")
    if (not isinstance(matrix_names, (list, tuple))
            or not all(isinstance(n, str) for n in matrix_names)):
        raise TypeError(f"{where}.names: must be a list of input names")
    idx = [_known(n, names, f"{where}.names") for n in matrix_names]
    if len(set(idx)) != len(idx):
        raise ValueError(f"{where}.names: an input is listed twice")
    k = len(idx)
    if (not isinstance(matrix, (list, tuple)) or len(matrix) != k
            or not all(isinstance(r, (list, tuple)) and len(r) == k for r in matrix)):
        raise ValueError(f"{where}.matrix: must be a {k} x {k} list of rows, one per name")
    M = np.array([[_number(v, f"{where}.matrix[{a}][{b}]") for b, v in enumerate(row)]
                  for a, row in enumerate(matrix)])
    for a in range(k):
        if M[a, a] != 1.0:
            raise ValueError(f"{where}.matrix[{a}][{a}]: the diagonal must be 1; got {M[a, a]:g}")
        for b in range(a + 1, k):
            if M[a, b] != M[b, a]:
                raise ValueError(f"{where}.matrix: not symmetric at {matrix_names[a]}, "
                                 f"{matrix_names[b]} ({M[a, b]:g} against {M[b, a]:g})")
    S = np.eye(len(names))
    S[np.ix_(idx, idx)] = M
    return S


def _cholesky(names, R, S, where):
    """Cholesky factor of R; if R is not positive definite, name the inputs that break it.

    The culprit is the smallest set of inputs whose own correlation matrix is
    not positive definite: a pair at +-1, else a triple, and so on.
    """
    # A margin above 0: a matrix that is singular in exact arithmetic (a pair at
    # +-1) can pass LAPACK's Cholesky after rounding, with a useless factor.
    if np.linalg.eigvalsh(R)[0] > _PD_TOL:
        return np.linalg.cholesky(R)
    from itertools import combinations
    dep = [k for k in range(len(names)) if np.any(np.delete(S[k], k) != 0.0)]
    for size in range(2, len(dep) + 1):
        for idx in combinations(dep, size):
            sub = R[np.ix_(idx, idx)]
            if np.linalg.eigvalsh(sub)[0] > _PD_TOL:
                continue
            pairs = ", ".join(f"{names[a]},{names[b]} = {S[a, b]:g}"
                              for a, b in combinations(idx, 2) if S[a, b] != 0.0)
            if size == 2:
                raise ValueError(f'{where}: the pair "{pairs}" makes one input a function '
                                 "of the other (the normal scores' matrix is not positive "
                                 "definite); use a rank correlation strictly inside (-1, 1)")
            raise ValueError(
                f"{where}: the rank correlations of {', '.join(names[k] for k in idx)} "
                f"({pairs}) are not consistent: the normal scores' matrix "
                "(rho = 2 sin(pi r_s / 6)) is not positive definite; weaken one of these pairs")
    raise ValueError(f"{where}: the correlation matrix is not positive definite")
