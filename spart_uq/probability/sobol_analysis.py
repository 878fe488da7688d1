"""Sobol' sensitivity indices from a Saltelli sample, with bootstrap or asymptotic intervals.

A fast re-implementation of :func:`SALib.analyze.sobol.analyze` (SALib 1.6).
The point estimates use SALib's estimators on SALib's normalised output, so
they agree with SALib to rounding. The confidence intervals use SALib's
method: ``num_resamples`` bootstrap replicates, each redrawing the ``N`` rows
with replacement (one set of rows shared by all parameters), and
``norm.ppf(0.5 + conf_level / 2) * std(ddof=1)`` of the replicate estimates.

What makes it fast: a replicate is fully described by how often it draws each
row, so every sum the estimators need over a replicate is a row of
``counts @ features`` with ``counts`` of shape (replicates, N). One block of
replicates costs one ``bincount`` and a few matrix products, instead of a
gather of ``A[r]``, ``B[r]``, ``AB[r, j]`` per parameter and per pair.

The rows are drawn exactly as SALib draws them, one
``rng.integers(N, size=(N, num_resamples))`` array whose column ``b`` is
replicate ``b``. An integer ``seed`` other than 0 therefore gives the same
rows, and the same intervals to rounding, as SALib's ``seed``. Departures
from SALib: ``seed=0`` is honoured (SALib falls back to the global NumPy
state), the global NumPy state is never used, bad input raises
``ValueError``/``TypeError``.  ``problem['groups']`` gives the indices of
groups of parameters, as SALib's ``groups`` does (SALib's grouped tests run
against this analyser in tests/test_sobol_groups.py).  It is not a
drop-in replacement for the call: options are keyword-only, the default
``num_resamples`` is 1000 (SALib's is 100, so a default call gives other
intervals), ``print_to_console`` and ``parallel`` are not accepted, and the
result is a :class:`SobolResult` (:func:`to_salib_dict` gives SALib's dict).

``conf_method="asymptotic"`` gives the delta-method intervals of the same
estimators instead (:mod:`.sobol_asymptotic`, the normal limit of the
bootstrap, as OpenTURNS's asymptotic intervals): no resampling, a few passes
over the sample.

Memory: the resampling rows take ``4 * N * num_resamples`` bytes (int32);
the working arrays of one block of replicates take at most ``_BLOCK_BYTES``.

References
----------
.. [1] Saltelli, A., Annoni, P., Azzini, I., Campolongo, F., Ratto, M. and
   Tarantola, S. (2010). Variance based sensitivity analysis of model output.
   Design and estimator for the total sensitivity index. Computer Physics
   Communications 181(2), 259-270. doi:10.1016/j.cpc.2009.09.018
.. [2] Saltelli, A. (2002). Making best use of model evaluations to compute
   sensitivity indices. Computer Physics Communications 145(2), 280-297.
   doi:10.1016/S0010-4655(02)00280-1
"""

from __future__ import annotations

import contextlib
import numbers
import threading
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import ndtri   # scipy.stats.norm.ppf, to the bit, without scipy.stats

from . import sobol_asymptotic

__all__ = ["CONF_METHODS", "SobolResult", "analyze", "to_salib_dict"]

#: How :func:`analyze` computes its intervals.
CONF_METHODS = ("bootstrap", "asymptotic")

_EPS = np.finfo(float).eps  # SALib's threshold for a zero variance or range
_BLOCK_BYTES = 64 * 2**20  # bound on the working arrays of one bootstrap block [bytes]


@dataclass(frozen=True, eq=False)
class SobolResult:
    """Sobol' indices of one model output, with confidence intervals.

    All indices are fractions of the output variance [-]. A ``*_conf`` value
    is the half-width of the ``conf_level`` interval: ``z * std(ddof=1)`` of
    the bootstrap estimates (NaN when ``num_resamples == 1``), or with
    ``conf_method == "asymptotic"`` ``z`` times the delta-method standard error.

    Attributes
    ----------
    names : tuple of str, length D
        Parameter names, in the order of the sample columns, or the group
        names (in order of first appearance) of a grouped problem.
    S1, S1_conf, ST, ST_conf : ndarray (D,)
        First-order and total-order indices and their interval half-widths.
    S2, S2_conf : ndarray (D, D) or None
        Second-order indices in the upper triangle (``S2[j, k]``, ``j < k``),
        NaN elsewhere as in SALib; None when not computed.
    conf_level : float
        Confidence level of the intervals, in (0, 1).
    num_resamples : int
        Number of bootstrap replicates (0 for asymptotic intervals).
    seed : int or sequence of int or None
        Entropy of the root ``SeedSequence`` of the resampling (the seed
        itself for an integer seed); None when a ``Generator`` was passed.
    S1_resamples, ST_resamples : ndarray (num_resamples, D) or None
        Bootstrap estimates (SALib's ``S1_conf_all``, ``ST_conf_all``) when
        ``keep_resamples=True`` (bootstrap), else None.
    conf_method : {"bootstrap", "asymptotic"}
        How the intervals were computed.
    """

    names: tuple
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    S2: np.ndarray | None
    S2_conf: np.ndarray | None
    conf_level: float
    num_resamples: int
    seed: object = None
    S1_resamples: np.ndarray | None = None
    ST_resamples: np.ndarray | None = None
    conf_method: str = "bootstrap"

    def to_df(self) -> pd.DataFrame:
        """Tidy table, one row per index.

        Returns
        -------
        DataFrame with columns
            ``parameter`` (str), ``parameter_2`` (str for S2 rows, else missing:
            None, or NaN where pandas stores the column as strings, as pandas 3 does),
            ``index`` ("S1", "ST" or "S2"), ``value`` [-], ``conf`` [-]
            (interval half-width at ``conf_level``). Rows: D S1 rows, D ST rows,
            then D(D-1)/2 S2 rows (j < k) when second order was computed.
        """
        rows = [(n, None, key, val, conf)
                for key in ("S1", "ST")
                for n, val, conf in zip(self.names, getattr(self, key),
                                        getattr(self, key + "_conf"))]
        if self.S2 is not None:
            for j, k in zip(*np.triu_indices(len(self.names), 1)):
                rows.append((self.names[j], self.names[k], "S2",
                             self.S2[j, k], self.S2_conf[j, k]))
        columns = ["parameter", "parameter_2", "index", "value", "conf"]
        return pd.DataFrame(rows, columns=columns)


def to_salib_dict(result: SobolResult) -> dict:
    """Return ``result`` as the dict SALib's ``sobol.analyze`` returns.

    Keys ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (ndarray (D,)), plus ``S2``
    and ``S2_conf`` (ndarray (D, D), NaN outside the upper triangle) when
    second order was computed, and ``S1_conf_all``, ``ST_conf_all``
    (ndarray (num_resamples, D)) when resamples were kept. Arrays are copies.
    """
    out = {key: getattr(result, key).copy()
           for key in ("S1", "S1_conf", "ST", "ST_conf")}
    if result.S2 is not None:
        out["S2"] = result.S2.copy()
        out["S2_conf"] = result.S2_conf.copy()
    if result.S1_resamples is not None:
        out["S1_conf_all"] = result.S1_resamples.copy()
        out["ST_conf_all"] = result.ST_resamples.copy()
    return out


def analyze(problem, Y, *, calc_second_order=True, num_resamples=1000,
            conf_level=0.95, seed=None, keep_resamples=False,
            conf_method="bootstrap") -> SobolResult:
    """Sobol' indices of ``Y`` sampled by ``SALib.sample.sobol.sample``.

    Parameters
    ----------
    problem : dict
        SALib problem: ``num_vars`` (int >= 1) and ``names`` (distinct str),
        and optionally ``groups`` (one group name per parameter; None for
        none). D below is the number of parameters, or of groups.
    Y : array_like (N * (2D + 2),) or (N * (D + 2),)
        Model output in SALib's sampler order, any unit; the second length
        when ``calc_second_order=False``. Must be finite.
    calc_second_order : bool, optional
        Whether ``Y`` holds the BA rows and S2 is wanted. Default True.
    num_resamples : int, optional
        Bootstrap replicates, >= 1 (1 gives NaN intervals). Default 1000.
    conf_level : float, optional
        Confidence level of the intervals, in (0, 1). Default 0.95.
    seed : None, int, numpy.random.SeedSequence or numpy.random.Generator
        Seed of the bootstrap; a Generator is used (and advanced) as is.
    keep_resamples : bool, optional
        Store the bootstrap estimates of S1 and ST in the result.
    conf_method : {"bootstrap", "asymptotic"}, optional
        "bootstrap" (default): SALib's, ``num_resamples`` replicates.
        "asymptotic": delta-method intervals (:mod:`.sobol_asymptotic`);
        ``num_resamples``, ``seed`` and ``keep_resamples`` are then not used
        (the seed is still checked and recorded).

    Returns
    -------
    SobolResult
    """
    names = _check_problem(problem)
    D = len(names)
    Y = _check_output(Y, D, calc_second_order=calc_second_order)
    _check_options(num_resamples=num_resamples, conf_level=conf_level,
                   conf_method=conf_method)
    rng, root_seed = _as_generator(seed)

    A, B, AB, BA = _separate_output_values(_normalise(Y), D, calc_second_order)
    N = A.size
    S1, ST, S2 = _point_estimates(A, B, AB, BA)
    z = ndtri(0.5 + conf_level / 2)
    if conf_method == "asymptotic":
        return _asymptotic_result(A, B, AB, BA, (S1, ST, S2), z, names=names,
                                  conf_level=conf_level, seed=root_seed)

    # Same draw as SALib: column b of r holds the rows of replicate b.
    r = rng.integers(N, size=(N, num_resamples), dtype=_index_dtype(N))
    spread = _resampled_spread(A, B, r)
    if spread <= _EPS:
        _warn_constant("Y is constant over the A and B rows (of the sample or of "
                       "every bootstrap replicate); those indices are set to 0, "
                       "as SALib does.", stacklevel=3)
    S1_b, ST_b, S2_b = _bootstrap_estimates(A, B, AB, BA, r, flat=spread <= _EPS)

    S1_conf, ST_conf = _conf(S1_b, z), _conf(ST_b, z)
    if spread == 0.0:  # SALib's `var_diff` rule, applied to S1 and ST only
        S1_conf, ST_conf = np.zeros(D), np.zeros(D)
    S2_conf = None
    if S2 is not None:
        S2_conf = np.full((D, D), np.nan)
        S2_conf[np.triu_indices(D, 1)] = _conf(S2_b, z)
    return SobolResult(
        names=names, S1=S1, S1_conf=S1_conf, ST=ST, ST_conf=ST_conf, S2=S2,
        S2_conf=S2_conf, conf_level=float(conf_level),
        num_resamples=int(num_resamples), seed=root_seed,
        S1_resamples=S1_b if keep_resamples else None,
        ST_resamples=ST_b if keep_resamples else None)


_quiet = threading.local()   # .on: this thread's analyses do not warn of a constant Y


@contextlib.contextmanager
def constant_output_quiet():
    """In this block, and in this thread only, :func:`analyze` does not warn that
    Y is constant (its indices are still set to 0).

    What ``warnings.catch_warnings`` with a filter would do, without changing the
    process's warning filters, which are one list for every thread: a study's
    analyses run in two threads at once (``studies.methods._common``), and one
    leaving its block would restore the filters under the other.
    """
    before = getattr(_quiet, "on", False)
    _quiet.on = True
    try:
        yield
    finally:
        _quiet.on = before


def _warn_constant(message, stacklevel):
    if not getattr(_quiet, "on", False):
        warnings.warn(message, RuntimeWarning, stacklevel=stacklevel)


def _asymptotic_result(A, B, AB, BA, estimates, z, *, names, conf_level, seed):
    """The SobolResult of :func:`analyze` with delta-method intervals."""
    S1, ST, S2 = estimates
    D = len(names)
    spread = float(np.ptp(np.r_[A, B]))
    if spread <= _EPS:
        _warn_constant("Y is constant over the A and B rows; those indices are set to 0, "
                       "as SALib does.", stacklevel=4)
    # zero half-widths where the pooled variance is <= eps (the indices are 0 there)
    S1_conf, ST_conf, S2_pairs = sobol_asymptotic.half_widths(A, B, AB, BA, z, _pair_chunks)
    S2_conf = None
    if S2 is not None:
        S2_conf = np.full((D, D), np.nan)
        S2_conf[np.triu_indices(D, 1)] = S2_pairs
    return SobolResult(names=names, S1=S1, S1_conf=S1_conf, ST=ST, ST_conf=ST_conf,
                       S2=S2, S2_conf=S2_conf, conf_level=float(conf_level),
                       num_resamples=0, seed=seed, conf_method="asymptotic")


# --- validation -----------------------------------------------------------------

def _check_problem(problem) -> tuple:
    """Return the names of a SALib problem dict's factors, validated.

    The factors are the parameters, or with ``problem['groups']`` (one group
    name per parameter) the distinct groups in order of first appearance, as
    SALib's ``extract_group_names``: a grouped Saltelli sample moves a
    group's columns together, so its output holds one AB (and BA) block per
    group and the indices are the groups'.
    """
    if not isinstance(problem, Mapping):
        raise TypeError(f"problem must be a dict, got {type(problem).__name__}")
    for key in ("num_vars", "names"):
        if key not in problem:
            raise ValueError(f"problem has no {key!r} entry")
    D = problem["num_vars"]
    if isinstance(D, bool) or not isinstance(D, numbers.Integral) or D < 1:
        raise ValueError(f"problem['num_vars'] must be an int >= 1, got {D!r}")
    names = tuple(problem["names"])
    if len(names) != D:
        raise ValueError(f"problem['names'] has {len(names)} entries but "
                         f"problem['num_vars'] is {D}")
    if len(set(names)) != D:
        raise ValueError(f"problem['names'] must be distinct, got {names}")
    groups = problem.get("groups")
    if groups is None:
        return names
    if isinstance(groups, str) or len(groups) != D or not all(
            isinstance(g, str) and g for g in groups):
        raise ValueError(f"problem['groups'] must list one group name (str) per parameter "
                         f"({D}), got {groups!r}")
    return tuple(dict.fromkeys(groups))


def _check_output(Y, D, *, calc_second_order) -> np.ndarray:
    """Return ``Y`` as a finite float64 vector whose length fits D."""
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim != 1:
        raise ValueError(f"Y must be 1-D, got shape {Y.shape}")
    step, label = (2 * D + 2, "2*D+2") if calc_second_order else (D + 2, "D+2")
    if Y.size == 0 or Y.size % step:
        other = D + 2 if calc_second_order else 2 * D + 2
        hint = (f"; it is a multiple of {other}: does calc_second_order="
                f"{calc_second_order} match the sampler?"
                if Y.size and Y.size % other == 0 else "")
        raise ValueError(f"Y has length {Y.size}; with D={D} and calc_second_"
                         f"order={calc_second_order} it must be a positive "
                         f"multiple of {label} = {step}{hint}")
    n_nan, n_inf = int(np.isnan(Y).sum()), int(np.isinf(Y).sum())
    if n_nan or n_inf:
        raise ValueError(f"Y must be finite, but it holds {n_nan} NaN and "
                         f"{n_inf} infinite values out of {Y.size}")
    return Y


def _check_options(*, num_resamples, conf_level, conf_method="bootstrap") -> None:
    """Validate the interval options of :func:`analyze`."""
    if conf_method not in CONF_METHODS:
        raise ValueError(f"conf_method must be one of {', '.join(map(repr, CONF_METHODS))}, "
                         f"got {conf_method!r}")
    if (isinstance(num_resamples, bool)
            or not isinstance(num_resamples, numbers.Integral)
            or num_resamples < 1):
        raise ValueError(f"num_resamples must be an int >= 1, got {num_resamples!r}")
    if (not isinstance(conf_level, numbers.Real)
            or not 0.0 < conf_level < 1.0):
        raise ValueError(f"conf_level must be a number in (0, 1), got {conf_level!r}")


def _as_generator(seed):
    """Return ``(Generator, root seed entropy or None)`` for ``seed``."""
    if isinstance(seed, np.random.Generator):
        return seed, None
    if isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed), seed.entropy
    if seed is not None and (isinstance(seed, bool)
                             or not isinstance(seed, numbers.Integral)):
        raise TypeError("seed must be None, an int, a numpy.random.SeedSequence "
                        f"or a numpy.random.Generator, got {type(seed).__name__}")
    if seed is not None and seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed}")
    # default_rng(int) seeds through SeedSequence(int), so this is the same
    # stream; building it here lets a seed=None run record its fresh entropy.
    seq = np.random.SeedSequence(seed)
    return np.random.default_rng(seq), seq.entropy


# --- estimators ---------------------------------------------------------------

def _normalise(Y) -> np.ndarray:
    """Centre and scale ``Y`` to unit (population) variance, as SALib does.

    A constant ``Y`` is only centred: SALib divides 0 by 0 there and its
    estimators then return 0, which the zero-variance rule reproduces.
    """
    centred = Y - Y.mean()
    std = Y.std()
    return centred / std if std > 0 else centred


def _separate_output_values(Y, D, calc_second_order):
    """Split ``Y`` into the sampler's blocks, as SALib's function of that name.

    Returns
    -------
    A, B : ndarray (N,)
    AB : ndarray (N, D)
        ``AB[:, j]`` is the output with column j of A taken from B.
    BA : ndarray (N, D) or None
        ``BA[:, j]`` is the output with column j of B taken from A.
    """
    step = 2 * D + 2 if calc_second_order else D + 2
    rows = Y.reshape(-1, step)  # one row per base point, in sampler order
    A, AB, B = rows[:, 0], rows[:, 1:D + 1], rows[:, step - 1]
    BA = rows[:, D + 1:2 * D + 1] if calc_second_order else None
    return (np.ascontiguousarray(A), np.ascontiguousarray(B),
            np.ascontiguousarray(AB), None if BA is None else np.ascontiguousarray(BA))


def _ratio(num, var):
    """``num / var``, 0 where ``var <= eps``, as SALib's estimators divide."""
    num, var = np.broadcast_arrays(np.asarray(num, float), np.asarray(var, float))
    return np.divide(num, var, out=np.zeros(num.shape), where=var > _EPS)


def _pair_chunks(D, N):
    """Yield ``(slice of pair numbers, j, k)`` over the pairs j < k of D,
    in SALib's order, in chunks whose (N, pairs) products fit ``_BLOCK_BYTES``."""
    j, k = np.triu_indices(D, 1)
    size = max(1, _BLOCK_BYTES // (8 * N))
    for p0 in range(0, j.size, size):
        p = slice(p0, min(p0 + size, j.size))
        yield p, j[p], k[p]


def _point_estimates(A, B, AB, BA):
    """First-, total- and second-order indices of one (normalised) sample.

    ``var`` is the variance of A and B pooled, as in SALib. S1 is [1],
    Table 2 (b); ST is Jansen's estimator, [1], Table 2 (f); S2 follows [2]:
    ``mean(BA_j * AB_k - A * B) / var - S1_j - S1_k``.

    Returns S1 (D,), ST (D,), and S2 (D, D) NaN outside ``j < k``, or None.
    """
    var = np.var(np.r_[A, B])
    S1 = _ratio(np.mean(B[:, None] * (AB - A[:, None]), axis=0), var)
    ST = _ratio(0.5 * np.mean((A[:, None] - AB) ** 2, axis=0), var)
    if BA is None:
        return S1, ST, None
    D = AB.shape[1]
    S2 = np.full((D, D), np.nan)
    for _, j, k in _pair_chunks(D, A.size):
        V = _ratio(np.mean(BA[:, j] * AB[:, k] - (A * B)[:, None], axis=0), var)
        S2[j, k] = V - S1[j] - S1[k]
    return S1, ST, S2


# --- bootstrap ------------------------------------------------------------------

def _index_dtype(N):
    """int32 rows when they fit: same stream as SALib's int64 draw, half the memory."""
    return np.int32 if N <= np.iinfo(np.int32).max else np.int64


def _resampled_spread(A, B, r) -> float:
    """Range of A and B over the rows any replicate draws.

    Equals SALib's ``np.ptp(np.r_[A[r], B[r]])`` without the gather.
    """
    used = np.zeros(A.size, dtype=bool)
    used[r.ravel()] = True
    return float(np.ptp(np.r_[A[used], B[used]]))


def _replicate_counts(rows, N) -> np.ndarray:
    """Counts (nb, N) float64: ``[b, i]`` = times replicate b draws row i.

    ``rows`` is (N, nb): column b holds the rows drawn by replicate b.
    """
    nb = rows.shape[1]
    flat = rows.T + N * np.arange(nb)[:, None]  # row i of replicate b -> b*N + i
    return np.bincount(flat.ravel(), minlength=nb * N).reshape(nb, N).astype(np.float64)


def _bootstrap_estimates(A, B, AB, BA, r, *, flat):
    """Estimates of every bootstrap replicate (column of ``r``).

    The same estimators as :func:`_point_estimates` on ``A[r[:, b]]``, ...,
    computed from replicate means ``counts @ features / N``. The pooled
    variance of a replicate is ``mean(y**2) - mean(y)**2``: ``Y`` is
    normalised, so this loses no precision that matters for an interval.
    ``flat`` (A and B constant over the drawn rows) gives zeros, as in SALib.

    Returns S1_b (R, D), ST_b (R, D), S2_b (R, D(D-1)/2) or None.
    """
    N, R = r.shape
    D = AB.shape[1]
    S1_b, ST_b = np.zeros((R, D)), np.zeros((R, D))
    S2_b = None if BA is None else np.zeros((R, D * (D - 1) // 2))
    if flat:
        return S1_b, ST_b, S2_b
    features = np.column_stack([A, B, A**2, B**2,
                                B[:, None] * (AB - A[:, None]),  # S1 numerator
                                0.5 * (A[:, None] - AB) ** 2])   # ST numerator
    # Replicates per block: its flat indices, int and float counts are 24 bytes/row.
    block = max(1, _BLOCK_BYTES // (24 * N))
    for b0 in range(0, R, block):
        b = slice(b0, min(b0 + block, R))
        counts = _replicate_counts(r[:, b], N)
        m = counts @ features / N
        var = ((m[:, 2] + m[:, 3]) / 2 - ((m[:, 0] + m[:, 1]) / 2) ** 2)[:, None]
        S1_b[b] = _ratio(m[:, 4:4 + D], var)
        ST_b[b] = _ratio(m[:, 4 + D:], var)
        if S2_b is None:
            continue
        for p, j, k in _pair_chunks(D, N):
            V = _ratio(counts @ (BA[:, j] * AB[:, k] - (A * B)[:, None]) / N, var)
            S2_b[b, p] = V - S1_b[b][:, j] - S1_b[b][:, k]
    return S1_b, ST_b, S2_b


def _conf(estimates, z) -> np.ndarray:
    """Half-widths ``z * std(ddof=1)`` over replicates (axis 0); NaN for one."""
    if estimates.shape[0] < 2:
        return np.full(estimates.shape[1:], np.nan)
    return z * estimates.std(axis=0, ddof=1)
