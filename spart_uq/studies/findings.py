"""The report's Findings: a few plain sentences generated from a study's numbers.

Each function takes tables a run produced and returns sentences (str); the
report puts them first, before any figure or table, in report.md and
report.html alike.  Every number in them comes from the tables written
beside the report (summary.csv, indices.csv, table1.csv, band.csv), so a
reader can trace each sentence to a cell.
"""
from __future__ import annotations

import numpy as np

#: Drivers named: the fewest inputs whose importance measures (total Sobol'
#: indices, Morris mu*, squared rank correlations) make up this share of the
#: sum over all inputs, and at most MAX_DRIVERS of them.
DRIVER_SHARE = 0.75
MAX_DRIVERS = 3
BAND = "the paper's 8-10 % band"


def unit(output):
    """The unit of an output by the paper's naming: L_* in m, T_* in s, V_* in m/s,
    omega_* in rad/s."""
    return {"L": " m", "T": " s", "V": " m/s", "omega": " rad/s"}.get(output.split("_")[0], "")


def fmt(v, output):
    """A value of ``output`` for a sentence: G in per cent, others with their unit."""
    if output == "G":
        return f"{100 * v:.1f} %"
    return f"{v:.3g}{unit(output)}"


def names(items):
    """'a', 'a and b', 'a, b and c'."""
    items = [str(i) for i in items]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def distribution(summary, output, *, sampled="the sampled inputs"):
    """'G is 2.4 % on average (5-95 %: -0.2 ... 5.9 %).' and, for G, how often it
    lies in the paper's band and below 0 (the fractions of ``sampled``).

    Parameters
    ----------
    summary : DataFrame -- summary.csv: output, statistic, value, low, high.
    output : str -- the output described.
    sampled : str -- what the fractions are of, e.g. 'the sampled soils'.

    Returns
    -------
    str, or '' where the summary has no mean for ``output``.
    """
    s = summary[summary.output == output].set_index("statistic")["value"]
    if "mean" not in s or not np.isfinite(s["mean"]):
        return ""
    if s.get("sd", np.nan) <= 1e-9 * abs(s["mean"]):
        return f"{output} takes one value over every run: {fmt(s['mean'], output)}."
    text = (f"{output} is {fmt(s['mean'], output)} on average (5-95 %: "
            f"{fmt(s['q05'], output)} … {fmt(s['q95'], output)}).")
    if output == "G" and "P(8%<=G<=10%)" in s:
        text += (f" It lies in {BAND} in {100 * s['P(8%<=G<=10%)']:.1f} % of {sampled}"
                 f" and is negative (the spin costs depth) in {100 * s['P(G<0)']:.1f} %.")
    return text


def event(summary, name, describe, *, sampled="the sampled inputs"):
    """'band (0.08 <= G <= 0.1) happens in 0.7 % of the sampled inputs (95 %: ...).'

    ``summary`` holds the event's row ``P`` (its 0/1 indicator's mean, with
    Wilson's interval); returns '' without it.
    """
    s = summary[(summary.output == name) & (summary.statistic == "P")]
    if s.empty:
        return ""
    r = s.iloc[0]
    text = f"{name} ({describe}) happens in {100 * r['value']:.3g} % of {sampled}"
    if np.isfinite(r["low"]) and np.isfinite(r["high"]):
        text += f" (interval {100 * r['low']:.3g} … {100 * r['high']:.3g} %)"
    return text + "."


def pick_drivers(weights):
    """The inputs that drive an output: the fewest, by decreasing weight, whose
    weights make up DRIVER_SHARE of the total (at most MAX_DRIVERS).

    ``weights`` : Series of non-negative importance by input.  Returns a list.
    """
    w = weights.clip(lower=0).sort_values(ascending=False)
    total = w.sum()
    if not np.isfinite(total) or total <= 0:
        return []
    share = w.cumsum() / total
    n = int(np.searchsorted(share.to_numpy(), DRIVER_SHARE) + 1)
    return list(w.index[:min(n, MAX_DRIVERS)])


def drivers(indices, output, key, subject="it"):
    """'b and Delta drive it (total indices 0.59 and 0.20).' from indices.csv.

    ``key`` : 'ST' (Sobol') or 'mu_star' (Morris); ``subject`` : what is driven.
    Returns '' without indices.
    """
    sel = indices[(indices.output == output) & (indices["index"] == key)]
    w = sel.set_index("parameter")["value"].astype(float)
    top = pick_drivers(w)
    if not top:
        return ""
    what = "total indices" if key == "ST" else "mu*"
    vals = names(f"{w[p]:.2f}" if key == "ST" else fmt(w[p], output) for p in top)
    verb = "drives" if len(top) == 1 else "drive"
    return f"{names(top)} {verb} {subject} ({what} {vals})."


def rank_correlations(sample, inputs, output):
    """Spearman's rank correlation of each input with ``output`` over ``sample``
    (a DataFrame), the rows where ``output`` is missing left out: a Series by input.

    The values of ``sample[inputs].corrwith(sample[output], method="spearman")``,
    with each column ranked once rather than once per pair (scipy's spearmanr,
    which pandas calls, ranks both columns of every pair).  Where
    an input has missing values, pandas' pairwise rule is used as it is.
    """
    inputs = list(inputs)
    if sample[inputs].isna().to_numpy().any():
        return sample[inputs].corrwith(sample[output], method="spearman")
    kept = sample[output].notna()
    if kept.all():   # each column's ranks over every row, shared by the outputs
        ranks = ranks_of(sample, inputs + [output])
        return ranks[inputs].corrwith(ranks[output])
    ranks = sample.loc[kept, inputs + [output]].rank()
    return ranks[inputs].corrwith(ranks[output])


_ranked: list = []   # [sample, {column: its ranks}] of the last sample ranked


def ranks_of(sample, columns):
    """``sample[columns].rank()``, each column's ranks kept for the next call on
    the same sample: a report asks for the rank correlations of its one figure
    sample (100,000 runs) with each output in turn, and the run ranks them
    ahead, while its model runs go on (``methods._common``).  The sample is held
    with its ranks, so ``is`` cannot match another frame that took its place in
    memory; it is not changed after the analysis made it.  A column's ranks are
    the same alone as beside others (pandas ranks each column by itself)."""
    if not (_ranked and _ranked[0] is sample):
        _ranked[:] = [sample, {}]
    kept = _ranked[1]
    import pandas as pd
    for c in dict.fromkeys(columns):
        if c not in kept:
            values = sample[c].to_numpy()
            ranks = _average_ranks(values)
            kept[c] = (pd.Series(ranks, index=sample.index) if ranks is not None
                       else sample[c].rank())
    return pd.DataFrame({c: kept[c] for c in columns}, copy=False)


def _average_ranks(values):
    """pandas' ``rank()`` (ties averaged, from 1) of a numeric column without NaN, by
    numpy's argsort, or None for any other column (pandas ranks it then).

    The same values as pandas' (the average of k tied ranks from s + 1 is
    (2s + k + 1) / 2, a half-integer, exact in floats; the order of tied values
    among themselves does not matter, so numpy's default sort, faster than its
    stable one, serves), and numpy sorts without the interpreter's lock: a
    report's ranks are taken in a thread while the command dispatches its chunks
    (``methods._common.EarlySample``), which pandas' ranking held up
    (docs/benchmarks.md).
    """
    if values.dtype.kind not in "fiu" or values.size == 0 or \
            (values.dtype.kind == "f" and np.isnan(values).any()):
        return None
    order = np.argsort(values)
    ordered = values[order]
    starts = np.flatnonzero(np.concatenate(([True], ordered[1:] != ordered[:-1])))
    ends = np.append(starts[1:], values.size)
    ranks = np.empty(values.size)
    ranks[order] = np.repeat((starts + ends + 1) / 2.0, ends - starts)
    return ranks


def correlates(sample, inputs, output):
    """Drivers of a plain Monte Carlo study, by Spearman's rank correlation on ``sample``."""
    if sample is None or output not in sample or len(inputs) < 1:
        return ""
    rho = rank_correlations(sample, inputs, output).dropna()
    top = pick_drivers(rho**2)
    if not top:
        return ""
    vals = names(f"{rho[p]:+.2f}" for p in top)
    return f"It follows {names(top)} most closely (rank correlations {vals})."


def variants(rows):
    """One sentence over the modelling variants: the range of the mean of G.

    ``rows`` : DataFrame of variants.csv (variant, mean G [%], G q95 [%], ...).
    """
    if rows is None or len(rows) < 2:
        return ""
    lo, hi = rows.loc[rows["mean G [%]"].idxmin()], rows.loc[rows["mean G [%]"].idxmax()]
    text = (f"Across the {len(rows)} modelling variants the mean of G ranges from "
            f"{lo['mean G [%]']:.1f} % ({lo.variant}) to {hi['mean G [%]']:.1f} % "
            f"({hi.variant}).")
    reach = rows[rows["G q95 [%]"] >= 8]
    if reach.empty:
        text += f" In none of them does even the 95 % quantile reach {BAND}."
    return text


def failures(status_counts):
    """A sentence on runs without a value, or '' where every run is ok."""
    if status_counts is None or status_counts.empty:
        return ""
    counts = status_counts.set_index("status")["count"]
    bad = counts.drop("ok", errors="ignore")
    if bad.sum() == 0:
        return ""
    what = ", ".join(f"{k}: {v:,}" for k, v in bad.items())
    return f"{bad.sum():,} of the {counts.sum():,} runs have no value ({what})."


def band(table, output="L_tot"):
    """How the median of ``output`` moves over M_ch in band.csv, or ''."""
    if table is None or output not in set(table.output):
        return ""
    b = table[table.output == output].groupby("M_ch")["q50"].mean().sort_index()
    if len(b) < 2:
        return ""
    return (f"Over M_ch = {b.index[0]:g} … {b.index[-1]:g} kg the median {output} goes from "
            f"{fmt(b.iloc[0], output)} to {fmt(b.iloc[-1], output)}.")


def table1(t, tolerance):
    """The Table 1 reproduction in two sentences, from table1.csv."""
    checked = t[t.kind == "check"]
    worst = checked.loc[checked.rel_dev.abs().idxmax()]
    text = [f"The model reproduces {int(checked.within_tol.sum())} of the {len(checked)} "
            f"checked cells of the paper's Table 1 within {tolerance:.0%}; the largest "
            f"deviation is {worst.rel_dev:+.1%} ({worst.quantity}, row {worst.row})."]
    mis = t[t.kind == "misprint"]
    for _, r in mis.iterrows():
        text.append(f"Row {r.row}'s {r.quantity} = {r.paper:g} m breaks its column's trend: "
                    f"the model gives {r.model:.1f} m, a misprint of the paper.")
    return text


def uq(study, tables, sample, *, index_key=None, sampled="the sampled inputs"):
    """Findings of a sampling study (sobol, morris, montecarlo): per output its
    distribution and drivers, then the variants, the band and failed runs.

    Parameters
    ----------
    study : Study -- outputs and input names.
    tables : dict of DataFrame -- summary, indices, variants, band, status_counts.
    sample : DataFrame or None -- runs for rank correlations (montecarlo).
    index_key : {'ST', 'mu_star', None} -- the importance measure in indices.
    sampled : str -- what the fractions of G are of.

    Returns
    -------
    list of str -- one paragraph per output, then one per further finding.
    """
    out = []
    summary, ind = tables.get("summary"), tables.get("indices")
    events = getattr(study, "events", {}) or {}
    for o in study.outputs:
        if o in events and summary is not None:
            text = event(summary, o, events[o].describe(), sampled=sampled)
            if text and ind is not None and index_key == "ST":
                text += " " + drivers(ind, o, index_key)
            if text:
                out.append(text)
            continue
        if index_key == "mu_star":   # a Morris design's points sample no distribution
            if ind is not None:
                out.append(drivers(ind, o, index_key, subject=f"{o} most"))
            continue
        parts = [distribution(summary, o, sampled=sampled)] if summary is not None else []
        if parts and parts[0] and "takes one value" not in parts[0]:
            if ind is not None and index_key:
                parts.append(drivers(ind, o, index_key))
            elif index_key is None:
                parts.append(correlates(sample, study.names, o))
        text = " ".join(p for p in parts if p)
        if text:
            out.append(text)
    out += [variants(tables.get("variants")), band(tables.get("band")),
            failures(tables.get("status_counts"))]
    return [s for s in out if s]


def significant_pairs(indices):
    """The S2 rows whose interval excludes 0, and the count of all S2 rows.

    An index is a share of the variance, of order 1: one within 1e-9 of 0 is the
    rounding of a difference of equal sums (3.9e-17 where an input acts on
    nothing), whatever its interval, and is not kept.
    """
    s2 = indices[indices["index"] == "S2"]
    keep = s2[(s2.value.abs() > s2.conf.fillna(np.inf)) & (s2.value.abs() > 1e-9)]
    return keep, len(s2)


__all__ = ["uq", "table1", "significant_pairs", "pick_drivers", "distribution", "drivers",
           "correlates", "variants", "failures", "band", "unit", "fmt"]
