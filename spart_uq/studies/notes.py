"""The report's explanatory notes: what the intervals and indices of each method mean.

The reasoning behind them is in docs/statistics.md; these are the sentences a
reader of one report needs beside its tables.
"""
from __future__ import annotations

from ..probability.analysis import BOOTSTRAP_MAX, sobol_rows_per_base
from .dependence import factors

SUMMARY_NOTE = (
    f"`low` and `high` bound a {{:.0%}} interval: bootstrap percentiles (200 resamples, a fixed "
    f"count) where the output has up to {BOOTSTRAP_MAX:,} values; beyond, the normal interval of "
    "the mean and the distribution-free order-statistic interval of each quantile. "
    "Probabilities have Wilson intervals.")
POOLED_SUMMARY_NOTE = (
    "The {k} scenarios share one design (common random numbers: run j of a scenario takes design "
    "row j), so a row's {k} runs are alike and only the {N:,} rows are independent. `low` and "
    "`high` bound a {conf:.0%} interval that treats the rows as the units (cluster-robust, from "
    "the spread between rows): the normal interval of the mean, Woodruff's interval of each "
    "quantile and Wilson's of each probability at the rows' effective sample size.")
LHS_NOTE = (
    "Latin hypercube points are not independent draws, and these intervals assume they are: "
    "for the mean and other smooth statistics they are conservative (in a one-off check on a "
    "mc_gain-like study over 12 seeds, 8-18 times the seeds' spread for the mean, about 2 "
    "times for the median).")


SOBOL_SUMMARY_NOTE = (
    "Point values are taken on every run. A Saltelli design's runs are not independent draws: "
    "the {per} runs of each of its {N:,} base points share coordinates. So `low` and `high` "
    "bound a {conf:.0%} interval that treats the base points as the independent units "
    "(cluster-robust, from the spread between base points): the normal interval of the mean, "
    "Woodruff's interval of each quantile and Wilson's of each probability, at the sample size "
    "that independent draws would need for the same precision. The scrambled Sobol' base "
    "points are not independent draws either: the interval of a smooth statistic such as the "
    "mean is conservative, but the probability of a narrow band can vary from one design to "
    "the next by more than its interval says (docs/statistics.md); a montecarlo study gives "
    "independent draws.")
MORRIS_SUMMARY_NOTE = (
    "These statistics are over the points of the Morris design. Those lie on a {levels}-level "
    "grid and share all but one coordinate with their neighbours along each trajectory, so "
    "they describe the design, not the distribution of the outputs, and have no intervals; "
    "a montecarlo or sobol study estimates that distribution.")
UNITS_NOTE = "Depths are in m, T_ps in s; G is a ratio (0.024 is a gain of 2.4 %)."
#: What the Sobol' `conf` column is worth (measured on the flagship: docs/statistics.md).
SOBOL_CONF_NOTE = (
    "The bootstrap, as SALib's, resamples the base points as if they were independent draws. "
    "Scrambled Sobol' points are spread more evenly than that, so for a smooth output these "
    "intervals are conservative, often by far: on the flagship study the indices varied between "
    "24 seeds of the design 3-100 times less than the half-widths imply. For intervals from the "
    "design's own spread, set `replicates` in [sobol] (16 or more).")

#: The same for conf_method = "asymptotic" (measured: tests/test_sobol_asymptotic.py,
#: docs/sobol_intervals.md).
ASYMPTOTIC_CONF_NOTE = (
    "Like the bootstrap it treats the base points as independent draws, and it gives the "
    "same half-widths as a 1000-resample bootstrap to within a few per cent (on the flagship "
    "0.96-1.08 times, median 0.99). Scrambled Sobol' points "
    "are spread more evenly than independent draws, so for a smooth output these intervals "
    "are conservative, often by far. For intervals from the design's own spread, set "
    "`replicates` in [sobol] (16 or more).")


def indices_note(study):
    """What the `conf` column of a Sobol' or Morris study's indices is worth."""
    s = study.settings
    if study.method == "morris":
        step = s["levels"] / (2 * (s["levels"] - 1))
        return ("mu, mu_star and sigma are statistics of the elementary effects on the unit cube: "
                "the change of the output per unit change of an input's quantile u (for a "
                "uniform input, per its whole range), each measured over a grid step of "
                f"{step:.4g} in u. They are in the output's unit. `conf` is the half-width of "
                f"mu_star's {s['conf_level']:.0%} bootstrap interval ({s['num_resamples']} "
                "resamples of the trajectories).")
    if s["replicates"] > 1:
        return (f"Each index is the mean of its estimates on {s['replicates']} independently "
                f"scrambled designs of {s['N']:,} base points, and `conf` the half-width of its "
                f"{s['conf_level']:.0%} Student-t interval over them (t with "
                f"{s['replicates'] - 1} degrees of freedom): the designs' real spread. With "
                "fewer than about 16 replicates the interval is itself rough, and too narrow "
                "where a few scrambles are far off (docs/statistics.md).")
    if s.get("conf_method") == "asymptotic":
        return (f"`conf` is the half-width of each index's {s['conf_level']:.0%} asymptotic "
                "interval: the delta method of the estimator, the normal limit of the "
                f"bootstrap (`conf_method = \"asymptotic\"`). {ASYMPTOTIC_CONF_NOTE}")
    return (f"`conf` is the half-width of each index's {s['conf_level']:.0%} bootstrap interval "
            f"({s['num_resamples']} resamples of the base points). {SOBOL_CONF_NOTE}")


def summary_note(study):
    """How the summary's `low` and `high` were made, for the study's design."""
    s = study.settings
    if study.method == "sobol":
        note = SOBOL_SUMMARY_NOTE.format(
            per=sobol_rows_per_base(len(factors(study)), s["second_order"]),
            N=s["N"] * s["replicates"],
            conf=s["conf_level"])
    elif study.method == "morris":
        note = MORRIS_SUMMARY_NOTE.format(levels=s["levels"])
    elif len(study.scenarios) > 1:
        note = POOLED_SUMMARY_NOTE.format(k=len(study.scenarios), N=s["N"],
                                          conf=s["conf_level"])
    else:
        note = SUMMARY_NOTE.format(s.get("conf_level", 0.95))
    if study.method == "montecarlo" and s.get("sampling") == "lhs":
        note = f"{note} {LHS_NOTE}"
    return f"{note} {UNITS_NOTE}"


def constant_note(tables):
    """A line for the outputs that take one value over every run, if any: an sd
    within 1e-9 of the mean (rounding: one seen at 1.4e-14 m on 47.7 m)."""
    summ = tables.get("summary")
    if summ is None:
        return []
    stat = summ.pivot_table(index="output", columns="statistic", values="value", sort=False)
    if not {"sd", "mean"} <= set(stat.columns):
        return []
    flat = [str(o) for o, sd, mean in zip(stat.index, stat["sd"], stat["mean"])
            if sd <= 1e-9 * abs(mean)]
    if not flat:
        return []
    return [f"{', '.join(flat)} {'takes' if len(flat) == 1 else 'take'} one value over every "
            f"run (sd within 1e-9 of the mean): {'its' if len(flat) == 1 else 'their'} indices "
            "are 0 by convention and say nothing about the inputs."]


def pooled(study):
    """'the 5 scenarios, Table 1 rows 1, 2, ...' for a study of several scenarios, else ''."""
    scen = study.scenarios
    if len(scen) < 2:
        return ""
    rows = [str(x["row"]) for x in scen if "row" in x]
    named = f", Table 1 rows {', '.join(rows)}" if len(rows) == len(scen) else ""
    return f"the {len(scen)} scenarios{named}"
