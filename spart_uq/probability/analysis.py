"""Analyses of a finished sample: Sobol' and Morris indices, summary statistics of G.

All tables are tidy pandas DataFrames; no printing, no global random state.
"""
from __future__ import annotations

import numbers

import numpy as np
import pandas as pd

from .sampling import bootstrap_rng, unit_problem

# SALib, scipy.stats and the Sobol' analyser are imported where they are used: the
# command imports this module before its model runs, and their 0.1-0.2 GiB would
# sit in its memory beside the workers' (docs/benchmarks.md).

GAIN_BAND = (0.08, 0.10)  # the paper's claimed spin gain, 8-10 %
#: Values up to which summary intervals are bootstrapped.  Beyond, the normal
#: interval of the mean and the order-statistic interval of each quantile are
#: as good (n q(1 - q) >= 950 order statistics around q05 at the threshold) and
#: cost one sort instead of 200 resamples of the whole sample, which at 10^6
#: values would dominate the analysis (docs/statistics.md).
BOOTSTRAP_MAX = 20_000
_BOOT_BLOCK = 4_000_000    # resampled values held at once (32 MB)
INDEX_COLUMNS = ["output", "parameter", "parameter_2", "index", "value", "conf"]


def sobol_indices(names, Y, *, output, second_order, num_resamples, conf_level, seed,
                  replicates=1, conf_method="bootstrap"):
    """Tidy S1/ST(/S2) table for one output of a Saltelli design (see sobol_analysis).

    ``conf_method`` (R = 1): "bootstrap", SALib's ``num_resamples`` resamples of
    the base points, or "asymptotic", the delta-method interval of the same
    estimators (:mod:`.sobol_asymptotic`), its normal limit at a thousandth of
    the cost.  Both treat the base points as independent draws.

    ``replicates`` R > 1: Y holds R independently scrambled designs of equal
    size, stacked (:func:`~.sampling.sobol_design`).  Each index is then the
    mean of the R designs' estimates, and ``conf`` the half-width of its
    Student-t interval over them, t(R - 1) sd / sqrt(R): an interval from the
    design's real spread, where the bootstrap (R = 1, ``num_resamples``
    resamples of the base points as if they were independent draws) is
    conservative for scrambled Sobol' points.
    """
    _require_finite(output, Y)   # over all runs, before any split
    if isinstance(replicates, bool) or not isinstance(replicates, numbers.Integral) \
            or replicates < 1:
        raise ValueError(f"replicates: must be an int >= 1; got {replicates!r}")
    if replicates > 1:
        return _over_replicates(
            [sobol_indices(names, Yr, output=output, second_order=second_order,
                           num_resamples=1, conf_level=conf_level, seed=seed)
             for Yr in _replicate_blocks(Y, replicates)], conf_level)
    from . import sobol_analysis
    res = sobol_analysis.analyze(unit_problem(names), np.asarray(Y, float),
                                 calc_second_order=second_order, num_resamples=num_resamples,
                                 conf_level=conf_level, seed=bootstrap_rng(seed, 1),
                                 conf_method=conf_method)
    df = res.to_df()
    df.insert(0, "output", output)
    return df[INDEX_COLUMNS]


def sobol_convergence(names, Y, *, output, second_order, conf_level, seed, n_base,
                      num_resamples=200, steps=4, replicates=1, conf_method="bootstrap"):
    """S1 and ST on the first N/2^k base points of the design, k = steps-1 .. 0.

    SALib's Saltelli design is laid out base point by base point, so a prefix
    of N' (2d + 2) rows is itself the design of N'.  ``replicates`` R > 1:
    the same on each of R stacked designs of n_base base points, combined as
    in :func:`sobol_indices`.  ``conf_method`` as there.
    """
    if replicates > 1:
        return _over_replicates(
            [sobol_convergence(names, Yr, output=output, second_order=second_order,
                               conf_level=conf_level, seed=seed, n_base=n_base,
                               num_resamples=1, steps=steps)
             for Yr in _replicate_blocks(Y, replicates)], conf_level)
    per = sobol_rows_per_base(len(names), second_order)
    rows = []
    for k in range(steps - 1, -1, -1):
        n = n_base >> k
        if n < 16:
            continue
        df = sobol_indices(names, Y[:n * per], output=output, second_order=second_order,
                           num_resamples=num_resamples, conf_level=conf_level, seed=seed,
                           conf_method=conf_method)
        df = df[df["index"].isin(["S1", "ST"])].assign(N=n)
        rows.append(df)
    return pd.concat(rows, ignore_index=True)[["output", "parameter", "index", "N", "value", "conf"]]


def _replicate_blocks(Y, replicates):
    """The R equal blocks of a stacked replicated design's output."""
    Y = np.asarray(Y, float)
    if Y.shape[0] % replicates:
        raise ValueError(f"replicates: {Y.shape[0]} runs do not split into {replicates} "
                         "equal designs")
    return np.split(Y, replicates)


def _over_replicates(tables, conf_level):
    """One index table from the same table of R independent designs: the mean of
    each value, and the half-width t(R - 1) sd / sqrt(R) of its interval."""
    values = np.stack([t["value"].to_numpy() for t in tables])
    R = values.shape[0]
    out = tables[0].copy()
    out["value"] = values.mean(axis=0)
    from scipy.special import stdtrit   # scipy.stats.t.ppf's own function, see summarize
    half = stdtrit(R - 1, 0.5 + conf_level / 2) / np.sqrt(R)
    out["conf"] = half * values.std(axis=0, ddof=1)
    return out


def sobol_rows_per_base(d, second_order):
    """Rows per base point of SALib's Saltelli design: A, AB_1..AB_d, (BA_1..BA_d,) B."""
    return 2 * d + 2 if second_order else d + 2


def morris_indices(names, X_unit, Y, *, output, levels, num_resamples, conf_level, seed):
    """Tidy mu, mu_star, sigma table (SALib's morris.analyze on the unit cube).

    SALib draws its bootstrap from a Generator seeded here, never the global state.
    """
    _require_finite(output, Y)
    if np.shape(Y) != (np.shape(X_unit)[0],):
        raise ValueError(f"output {output!r}: Y must hold one value per row of the design "
                         f"({np.shape(X_unit)[0]}); got shape {np.shape(Y)}")
    int_seed = int(bootstrap_rng(seed, 2).integers(1, 2**31 - 1))
    from SALib.analyze import morris as salib_morris
    res = salib_morris.analyze(unit_problem(names), np.asarray(X_unit, float),
                               np.asarray(Y, float), num_resamples=num_resamples,
                               conf_level=conf_level, num_levels=levels, seed=int_seed)
    rows = []
    for j, name in enumerate(names):
        for key, conf in (("mu", None), ("mu_star", "mu_star_conf"), ("sigma", None)):
            rows.append((output, name, np.nan, key, float(res[key][j]),
                         float(res[conf][j]) if conf else np.nan))
    return pd.DataFrame(rows, columns=INDEX_COLUMNS)


def _require_finite(output, Y):
    bad = ~np.isfinite(np.asarray(Y, float))
    if bad.any():
        raise ValueError(f"output {output!r} has {int(bad.sum())} runs without a value "
                         "(their status is not 'ok'); sensitivity indices need every run: "
                         "narrow the input ranges (see samples.parquet, column status)")


def summarize(values, *, output, conf_level=0.95, num_resamples=200, seed=0, group=1,
              intervals=True, clusters=None, indicator=False):
    """Statistics of one output: n, mean, sd, 5/50/95 % quantiles with intervals.

    Point values are taken on every finite value.  Intervals, for independent
    values (``group=1``): bootstrap percentile intervals (``num_resamples``
    replicates, drawn in blocks so memory stays bounded) for up to
    BOOTSTRAP_MAX values; beyond, the mean's normal interval and the
    distribution-free order-statistic interval of each quantile, which a
    bootstrap of that size would only reproduce at great cost.  For the spin
    gain G also P(8 % <= G <= 10 %) and P(G < 0) with Wilson intervals.

    ``group`` > 1: the values come in consecutive groups of that many, and
    only the groups are independent -- a Saltelli design, whose 2d + 2 runs
    of a base point share coordinates.  The intervals are then the
    cluster-robust ones of survey sampling (:func:`_clustered`), from the
    spread between groups.  ``clusters``: instead, the (n,) non-negative int
    label of each value's independent unit, e.g. the design row of each run
    where several scenarios share one design (their runs of a row are alike).
    ``intervals=False`` (values that are no sample of a distribution, such as
    a Morris design's grid) gives NaN low and high.  ``indicator``: the values are
    an event's 0/1 indicator; a row ``P`` gives its probability with Wilson's interval.
    Returns a tidy DataFrame: output, statistic, value, low, high.
    """
    v = np.asarray(values, float)
    if v.ndim != 1:
        raise ValueError(f"values: must be 1-D, one per run; got shape {v.shape}")
    if not (isinstance(conf_level, numbers.Real) and 0 < conf_level < 1):
        raise ValueError(f"conf_level: must be in (0, 1), e.g. 0.95; got {conf_level!r}")
    if isinstance(group, bool) or not isinstance(group, numbers.Integral) or group < 1:
        raise ValueError(f"group: must be an int >= 1; got {group!r}")
    n_all, ok = v.size, np.isfinite(v)
    clustered = group > 1 or clusters is not None
    # labels only where they are used: for independent values they would be an array
    # as large as the values themselves, for nothing
    labels = None
    if clusters is not None:
        labels = np.asarray(clusters)
        if labels.shape != v.shape or labels.dtype.kind not in "iu" or \
                (labels.size and labels.min() < 0):
            raise ValueError(f"clusters: must be {v.shape} non-negative integers, one per value")
    elif clustered:
        labels = np.arange(n_all) // group
    if not ok.all():   # no copy of 10^7 values where every run has one
        v = v[ok]
        labels = None if labels is None else labels[ok]
    rows = [(output, "n_runs", n_all, np.nan, np.nan), (output, "n_ok", v.size, np.nan, np.nan)]
    if v.size == 0:
        return pd.DataFrame(rows, columns=["output", "statistic", "value", "low", "high"])
    # scipy.stats.norm.ppf is ndtri, to the bit; scipy.special imports much faster
    # than scipy.stats, which a library user's first call would otherwise wait for
    from scipy.special import ndtri
    z = ndtri(0.5 + conf_level / 2)
    qs = {"q05": 0.05, "q50": 0.5, "q95": 0.95}
    # mean and sd first: std's temporary (a copy of the values) is freed before the
    # selection's copy is made, not held beside it
    point = {"mean": v.mean(), "sd": v.std(ddof=1) if v.size > 1 else np.nan}
    order_stats = intervals and not clustered and v.size > BOOTSTRAP_MAX
    if order_stats:   # one selection for the quantiles and their intervals' ranks
        ranks = _order_ranks(v.size, qs, z)
        quantiles, selected = _select(v, list(qs.values()), ranks)
    else:             # one selection for the three quantiles, the same values as three calls
        quantiles = np.quantile(v, list(qs.values()))
    point.update(zip(qs, quantiles))
    if not intervals:
        ci = {}
    elif clustered:
        ci = _clustered(v, labels, qs, z, point)
    elif not order_stats:
        ci = _bootstrap(v, qs, conf_level, num_resamples, seed)
    else:
        ci = _asymptotic(v, qs, z, point, selected)
    rows += [(output, k, point[k], *ci.get(k, (np.nan, np.nan))) for k in point]
    probabilities = ((("P(8%<=G<=10%)", (v >= GAIN_BAND[0]) & (v <= GAIN_BAND[1])),
                      ("P(G<0)", v < 0)) if output == "G" else
                     (("P", v == 1.0),) if indicator else ())
    for name, hit in probabilities:
        p = hit.mean()
        if not intervals:
            ci_p = (np.nan, np.nan)
        elif clustered:
            ci_p = _wilson(p, _effective_n(hit, labels), z)
        else:
            ci_p = _wilson(p, v.size, z)
        rows.append((output, name, p, *ci_p))
    return pd.DataFrame(rows, columns=["output", "statistic", "value", "low", "high"])


def _group_se(x, labels):
    """Standard error of mean(x) when the groups ``labels`` are the independent units.

    The linearised (ratio-estimator) variance of survey sampling, which also
    serves groups of unequal size (runs without a value are left out):
    with group sums S_g, sizes n_g and m = sum S / sum n, the variance is
    G / (G - 1) sum_g (S_g - m n_g)^2 / (sum n)^2 over G groups.  For groups
    of one it is the usual sd / sqrt(n) (up to n / (n - 1)).
    """
    counts = np.bincount(labels)
    keep = counts > 0
    sums, counts = np.bincount(labels, weights=x)[keep], counts[keep]
    G, total = counts.size, counts.sum()
    if G < 2:
        return np.nan
    resid = sums - (sums.sum() / total) * counts
    return float(np.sqrt(G / (G - 1) * np.dot(resid, resid)) / total)


def _clustered(v, labels, qs, z, point):
    """Cluster-robust intervals: the mean's normal interval with the between-group
    standard error, and Woodruff's interval of each quantile -- the quantiles at
    q -+ z se(F(x_q)), the se of the empirical CDF at the quantile taken
    between groups as well."""
    se = _group_se(v, labels)
    out = {"mean": (point["mean"] - z * se, point["mean"] + z * se)}
    for k, q in qs.items():
        se_f = _group_se((v <= point[k]).astype(float), labels)
        if np.isfinite(se_f):
            out[k] = tuple(np.quantile(v, [max(q - z * se_f, 0.0), min(q + z * se_f, 1.0)]))
    return out


def _effective_n(hit, labels):
    """The sample size that independent draws would need for the precision that the
    grouped indicators ``hit`` give of P(hit): p (1 - p) / se^2, between the number
    of groups and of values (the number of groups where p is 0 or 1)."""
    n, G = hit.size, np.unique(labels).size
    p = hit.mean()
    if p in (0.0, 1.0):
        return G
    se = _group_se(hit.astype(float), labels)
    return float(np.clip(p * (1 - p) / se**2, G, n)) if se > 0 else n


def _bootstrap(v, qs, conf_level, num_resamples, seed):
    rng = bootstrap_rng(seed, 3, v.size)
    per_block = max(1, _BOOT_BLOCK // v.size)
    means, quants = [], []
    for start in range(0, num_resamples, per_block):
        res = v[rng.integers(0, v.size, size=(min(per_block, num_resamples - start), v.size))]
        means.append(res.mean(axis=1))
        quants.append(np.quantile(res, list(qs.values()), axis=1).T)
    means, quants = np.concatenate(means), np.concatenate(quants)
    tail = (1 - conf_level) / 2
    out = {"mean": tuple(np.quantile(means, [tail, 1 - tail]))}
    for j, k in enumerate(qs):
        out[k] = tuple(np.quantile(quants[:, j], [tail, 1 - tail]))
    return out


def _order_ranks(n, qs, z):
    """{quantile: (low rank, high rank)}: the order statistics (0-based) that bound
    each quantile's distribution-free interval."""
    ranks = {}
    for k, q in qs.items():
        half = z * np.sqrt(n * q * (1 - q))
        ranks[k] = (int(max(np.floor(n * q - half), 0)), int(min(np.ceil(n * q + half), n - 1)))
    return ranks


def _select(v, quantiles, ranks):
    """``np.quantile(v, quantiles)`` and ``v`` partitioned at those quantiles' and at
    ``ranks``' order statistics: both from one selection.

    A selection of many values costs as much as a pass over them all, and a
    summary needed two (numpy's quantile, then the ranks).  The quantiles are
    numpy's own 'linear' rule, computed as numpy
    computes it (virtual index (n - 1) q, its floor and the next order statistic,
    then numpy's lerp), so the values are the same bit for bit (tested).  For
    finite values, n >= 2 and 0 <= q < 1, as in :func:`summarize`.
    """
    n = v.size
    virtual = (n - 1) * np.asarray(quantiles, float)
    below = np.floor(virtual)
    lo, hi = below.astype(np.intp), (below + 1).astype(np.intp)
    at = np.array([r for pair in ranks.values() for r in pair], dtype=np.intp)
    kth = np.unique(np.concatenate((lo, hi, at)))
    s = np.partition(v, kth)
    a, b, t = s[lo], s[hi], virtual - below
    diff = b - a
    out = a + diff * t
    np.subtract(b, diff * (1 - t), out=out, where=t >= 0.5)
    return out, s


def _asymptotic(v, qs, z, point, selected=None):
    """The mean's normal interval and each quantile's order-statistic interval;
    ``selected``: ``v`` partitioned at those ranks already (:func:`_select`)."""
    n = v.size
    out = {"mean": (point["mean"] - z * point["sd"] / np.sqrt(n),
                    point["mean"] + z * point["sd"] / np.sqrt(n))}
    ranks = _order_ranks(n, qs, z)
    # the order statistics by selection, not a full sort
    s = selected if selected is not None else _select(v, [], ranks)[1]
    for k, (lo, hi) in ranks.items():
        out[k] = (s[lo], s[hi])
    return out


def _wilson(p, n, z):
    """Wilson's interval of a proportion p observed on n independent draws.

    Its end at 0 (p = 0) or 1 (p = 1) is exact: centre - half would leave
    rounding there (1e-20 for no hit in 12,000).
    """
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo = 0.0 if p <= 0 else max(centre - half, 0.0)
    hi = 1.0 if p >= 1 else min(centre + half, 1.0)
    return lo, hi
