"""Probability of an event from 0/1 outcomes: exact intervals, stopping rules, design curves.

Pure functions on counts and arrays; the model runs are the caller's.  The
names follow structural reliability: a *failure* is an event of the study
(e.g. L_tot < L_req), P_f its probability and beta = -Phi^-1(P_f) the
reliability index.  FORM and subset simulation are in :mod:`.form` and
:mod:`.subset`.

References
----------
[1] Clopper, C. J., Pearson, E. S. (1934), Biometrika 26, 404-413.
[2] Hanley, J. A., Lippman-Hand, A. (1983), JAMA 249, 1743-1745 ("rule of three").
[3] Saltelli, A. et al. (2008), Global Sensitivity Analysis: The Primer, Wiley,
    Sect. 5.2 (Monte Carlo filtering, regional sensitivity).
"""
from __future__ import annotations

import numbers

import numpy as np
import pandas as pd
from scipy import stats

RELIABILITY_COLUMNS = ["method", "p_f", "low", "high", "beta", "n_runs", "cov", "note"]
CURVE_COLUMNS = ["value", "n_runs", "successes", "p", "low", "high"]
RSA_COLUMNS = ["event", "parameter", "ks", "p_value", "n_in", "n_out"]


def _level(conf_level):
    if isinstance(conf_level, bool) or not isinstance(conf_level, numbers.Real) \
            or not 0 < conf_level < 1:
        raise ValueError(f"conf_level: must be a number in (0, 1), e.g. 0.95; got {conf_level!r}")
    return float(conf_level)


def _counts(k, n):
    k, n = np.asarray(k), np.asarray(n)
    if k.dtype.kind not in "iu" or n.dtype.kind not in "iu":
        raise TypeError("k, n: must be integer counts")
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError("k, n: need 0 <= k <= n and n >= 1")
    return k, n


def clopper_pearson(k, n, *, conf_level=0.95):
    """Exact (Clopper-Pearson) interval of a binomial proportion [1].

    Parameters
    ----------
    k : int or array_like of int -- events observed.
    n : int or array_like of int -- independent trials, >= 1.
    conf_level : float, keyword-only -- two-sided level in (0, 1).

    Returns
    -------
    (low, high) : floats or arrays [-], the Beta-quantile bounds; low = 0 at k = 0
    and high = 1 at k = n exactly.
    """
    k, n = _counts(k, n)
    a = 1.0 - _level(conf_level)
    with np.errstate(invalid="ignore"):
        low = np.where(k == 0, 0.0, stats.beta.ppf(a / 2, np.maximum(k, 1), n - k + 1))
        high = np.where(k == n, 1.0, stats.beta.ppf(1 - a / 2, k + 1, np.maximum(n - k, 1)))
    return (float(low), float(high)) if low.ndim == 0 else (low, high)


def zero_failure_bound(n, *, conf_level=0.95):
    """One-sided upper bound of P_f after n runs without a failure [2].

    1 - (1 - conf_level)^(1/n), about 3/n at 95 % ("rule of three").  It is the
    Clopper-Pearson upper bound at k = 0 for a one-sided level.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n: must be an int >= 1; got {n!r}")
    return float(-np.expm1(np.log1p(-_level(conf_level)) / n))


def beta_index(p):
    """Reliability index beta = -Phi^-1(p) [-] (inf at p = 0, -inf at p = 1)."""
    return -stats.norm.ppf(p)


def mc_cov(k, n):
    """Coefficient of variation of the Monte Carlo estimate k/n: sqrt((1 - p) / (n p)).

    inf where k = 0 (no estimate yet).
    """
    k, n = _counts(k, n)
    with np.errstate(divide="ignore"):
        p = k / n
        return np.where(k > 0, np.sqrt((1 - p) / np.maximum(n * p, 1e-300)), np.inf)


def runs_for_cov(p, target_cov):
    """Runs a Monte Carlo estimate of P = p needs for the c.o.v. target_cov: (1 - p) / (p cov^2)."""
    return float((1.0 - p) / (p * target_cov**2))


def stop_prefix(failures, rows, *, target_cov, max_runs):
    """The first prefix of chunks whose estimate meets the stopping rule.

    Deciding on prefixes in chunk order, not on whatever chunks finished first,
    makes the stopping point (and so every number) the same for any worker
    count and for resumed runs.

    Parameters
    ----------
    failures, rows : (m,) array_like of int -- failures and runs of chunks 0..m-1.
    target_cov : float, keyword-only -- stop once c.o.v. <= target_cov (with a failure).
    max_runs : int, keyword-only -- or once this many runs are done.

    Returns
    -------
    int or None: the number of chunks to keep, or None if no prefix qualifies yet.
    """
    k = np.cumsum(np.asarray(failures, dtype=np.int64))
    n = np.cumsum(np.asarray(rows, dtype=np.int64))
    if n.size == 0:
        return None
    done = (mc_cov(k, n) <= target_cov) | (n >= max_runs)
    hit = np.flatnonzero(done)
    return int(hit[0]) + 1 if hit.size else None


def mc_row(k, n, *, conf_level=0.95, method="mc"):
    """One row of reliability.csv from k failures in n independent runs.

    With k = 0 the row reports the one-sided upper bound (:func:`zero_failure_bound`)
    as p_f and high, low = 0 and beta the matching lower bound, and says so in ``note``.
    beta's interval is the image of P_f's: beta is decreasing in P_f.
    """
    k, n = int(k), int(n)
    if k == 0:
        up = zero_failure_bound(n, conf_level=conf_level)
        return {"method": method, "p_f": up, "low": 0.0, "high": up, "beta": beta_index(up),
                "n_runs": n, "cov": np.nan,
                "note": f"no failure in {n} runs: p_f is the one-sided {conf_level:.0%} upper "
                        "bound, beta a lower bound"}
    low, high = clopper_pearson(k, n, conf_level=conf_level)
    p = k / n
    return {"method": method, "p_f": p, "low": low, "high": high, "beta": beta_index(p),
            "n_runs": n, "cov": float(mc_cov(k, n)),
            "note": f"{k} failures; Clopper-Pearson {conf_level:.0%} interval"}


def beta_interval(low, high):
    """beta's interval from P_f's (low, high): (-Phi^-1(high), -Phi^-1(low))."""
    return float(beta_index(high)), float(beta_index(low))


def monte_carlo(indicator, d, *, seed, target_cov=0.05, max_runs=10_000_000,
                chunk_rows=65536, conf_level=0.95):
    """Plain Monte Carlo of P(event) in one process, chunk by chunk, with the stopping rule.

    ``indicator(u) -> (n,) bool`` maps unit points u in [0, 1)^d to the event;
    chunk i holds runs i*chunk_rows.. of the endless design of
    :func:`~.sampling.random_rows`, so the result is that of the chunked study.
    Returns the :func:`mc_row` dict.
    """
    from .sampling import random_rows
    failures, rows, i = [], [], 0
    while True:
        start = i * chunk_rows
        stop = min(start + chunk_rows, max_runs)
        hit = np.asarray(indicator(random_rows(d, start, stop, seed=seed)), bool)
        failures.append(int(hit.sum()))
        rows.append(stop - start)
        m = stop_prefix(failures, rows, target_cov=target_cov, max_runs=max_runs)
        if m is not None:
            return mc_row(sum(failures[:m]), sum(rows[:m]), conf_level=conf_level)
        i += 1


def grid_values(spec, where="design.values"):
    """The design values: a list of numbers, or ``{low, high, n}`` evenly spaced.

    Returns a sorted (m,) float array of distinct values; ValueError naming ``where``.
    """
    if isinstance(spec, dict):
        extra = sorted(set(spec) - {"low", "high", "n"})
        if extra or set(spec) != {"low", "high", "n"}:
            raise ValueError(f"{where}: a table needs exactly low, high, n; got "
                             f"{', '.join(sorted(spec))}")
        lo, hi, n = spec["low"], spec["high"], spec["n"]
        for k, v in (("low", lo), ("high", hi)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise TypeError(f"{where}.{k}: must be a finite number; got {v!r}")
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ValueError(f"{where}.n: must be an int >= 2; got {n!r}")
        if not lo < hi:
            raise ValueError(f"{where}: low must be < high; got low={lo:g}, high={hi:g}")
        return np.linspace(float(lo), float(hi), n)
    if not isinstance(spec, list) or len(spec) < 1 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
            for v in spec):
        raise TypeError(f"{where}: must be a list of numbers or {{low, high, n}}; got {spec!r}")
    v = np.asarray(spec, float)
    if np.unique(v).size != v.size:
        raise ValueError(f"{where}: values must be distinct")
    return np.sort(v)


def design_curve(values, successes, n, *, conf_level=0.95):
    """P(success) at each design value with its Clopper-Pearson interval.

    Parameters
    ----------
    values : (m,) array_like -- the design variable's values (units of the variable).
    successes : (m,) array_like of int -- runs in the success event at each value.
    n : (m,) array_like of int or int -- runs at each value (the same draws: common
        random numbers, so neighbouring values differ by the design, not by noise).

    Returns
    -------
    DataFrame with :data:`CURVE_COLUMNS`.
    """
    values = np.asarray(values, float)
    k = np.asarray(successes)
    n = np.broadcast_to(np.asarray(n), k.shape)
    low, high = clopper_pearson(k, n, conf_level=conf_level)
    return pd.DataFrame({"value": values, "n_runs": n, "successes": k, "p": k / n,
                         "low": np.atleast_1d(low), "high": np.atleast_1d(high)})


def _first_crossing(x, y, target):
    """Smallest x where the piecewise-linear curve (x, y) reaches target, NaN if never.

    The first grid point at or above target, interpolated linearly with the one before.
    """
    above = np.flatnonzero(y >= target)
    if above.size == 0:
        return np.nan
    j = int(above[0])
    if j == 0:
        return float(x[0])
    x0, x1, y0, y1 = x[j - 1], x[j], y[j - 1], y[j]
    return float(x0 + (target - y0) * (x1 - x0) / (y1 - y0))


def required_value(curve, target):
    """The smallest design value whose P(success) reaches ``target``, with an interval.

    The estimate is where the curve crosses the target; the interval runs from
    where the upper band crosses it (the most optimistic value) to where the
    lower band does (the value that reaches the target with the stated
    confidence).  Between grid values the curve and its bands are read
    linearly.  NaN where the curve (or a band) never reaches the target on the
    grid; ``note`` says so.

    Returns
    -------
    dict: target, value, low, high, reached (bool), note.
    """
    if isinstance(target, bool) or not isinstance(target, numbers.Real) or not 0 < target < 1:
        raise ValueError(f"target: must be a number in (0, 1), e.g. 0.95; got {target!r}")
    x = curve["value"].to_numpy(float)
    est = _first_crossing(x, curve["p"].to_numpy(float), target)
    low = _first_crossing(x, curve["high"].to_numpy(float), target)
    high = _first_crossing(x, curve["low"].to_numpy(float), target)
    if np.isnan(low):
        note = "the target is not reached on the grid, even by the upper band: extend values"
    elif np.isnan(est):
        note = "only the upper band reaches the target on the grid: extend values or run more"
    elif np.isnan(high):
        note = "the lower band does not reach the target on the grid: the upper end is open"
    elif curve["p"].iloc[0] >= target:
        note = "the first value already reaches the target: lower the grid's start"
    else:
        note = "read linearly between grid values"
    return {"target": float(target), "value": est, "low": low, "high": high,
            "reached": bool(np.isfinite(est)), "note": note}


def regional_sensitivity(inputs, inside, *, event):
    """Monte Carlo filtering [3]: each input's two-sample Kolmogorov-Smirnov distance
    between the runs inside and outside an event, with its p-value.

    Parameters
    ----------
    inputs : DataFrame (n, d) or mapping name -> (n,) -- the sampled input values.
    inside : (n,) array_like of bool -- the event's indicator for each run.
    event : str, keyword-only -- the event's name, for the table.

    Returns
    -------
    DataFrame with :data:`RSA_COLUMNS`, one row per input in the given order;
    ks and p_value NaN where the event is empty or certain.
    """
    inside = np.asarray(inside, bool)
    rows = []
    n_in = int(inside.sum())
    n_out = inside.size - n_in
    for name in inputs:
        x = np.asarray(inputs[name], float)
        if x.shape != inside.shape:
            raise ValueError(f"inputs[{name!r}]: {x.shape} values for {inside.shape} indicators")
        if n_in == 0 or n_out == 0:
            ks, p = np.nan, np.nan
        else:
            # the exact distribution costs O(n_in n_out); beyond 10^6 pairs the
            # asymptotic one agrees to the digits a report shows
            how = "exact" if n_in * n_out <= 1_000_000 else "asymp"
            res = stats.ks_2samp(x[inside], x[~inside], method=how)
            ks, p = float(res.statistic), float(res.pvalue)
        rows.append((event, name, ks, p, n_in, n_out))
    return pd.DataFrame(rows, columns=RSA_COLUMNS)
