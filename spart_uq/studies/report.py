"""The report layer: figures saved as PNG and report.md, from a StudyResult."""
from __future__ import annotations

import platform
import sys
from importlib import metadata

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..probability.analysis import BOOTSTRAP_MAX, sobol_rows_per_base  # noqa: E402
from . import figures as fg  # noqa: E402
from .config import TABLE1_ROWS, canonical  # noqa: E402
from .methods import REGISTRY  # noqa: E402
from .table1 import PAPER, TOLERANCE  # noqa: E402

PACKAGES = ("spart_uq", "numpy", "scipy", "SALib", "pandas", "seaborn", "joblib", "pyarrow")


def md_table(df, floatfmt="{:.4g}"):
    """A pandas DataFrame as a GitHub markdown table.

    Missing values (NaN, None) are blank cells; whole numbers held as floats
    (counts such as n_runs) print as integers, not as 1.2e+04.
    """
    def cell(v):
        if v is None or v is pd.NA:
            return ""
        if isinstance(v, (float, np.floating)):
            if np.isnan(v):
                return ""
            if v.is_integer() and abs(v) < 1e15:
                return str(int(v))
            return floatfmt.format(v)
        return str(v)
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])


class _Figures:
    """Collects (file, sentence) pairs while saving each figure once."""

    def __init__(self, out_dir):
        self.out_dir, self.items = out_dir, []

    def add(self, name, sentence, draw, *args, **kw):
        fig, ax = plt.subplots(figsize=kw.pop("size", (7, 4.5)))
        try:
            draw(*args, ax=ax, **kw)
            fg.save_figure(ax, self.out_dir / name)
            self.items.append((name, sentence))
        finally:
            plt.close(fig)

    def markdown(self):
        return "\n\n".join(f"![{n}]({n})\n\n{s}" for n, s in self.items)


def write_report(result):
    """Figures and report.md in result.out_dir; returns the report's path."""
    study, out = result.study, result.out_dir
    figs = _Figures(out)
    method = REGISTRY[study.method]
    parts = [f"# Study `{study.name}` ({study.method})", study.description or ""]
    if method.findings is not None:
        parts += ["## Findings", "\n".join(f"- {f}" for f in method.findings(result))]
    parts.append(_settings(result))
    if method.report is not None:
        parts += [section_markdown(sec) for sec in method.report(result)]
    elif study.method == "table1":
        parts += _table1_section(result, figs)
    else:
        parts += _uq_sections(result, figs)
        from .methods._rsa import rsa_sections   # the events' regional sensitivity, if any
        parts += [section_markdown(sec) for sec in rsa_sections(result)]
    parts += ["## Figures", figs.markdown(), _environment(result)]
    path = out / "report.md"
    path.write_text("\n\n".join(p for p in parts if p) + "\n", encoding="utf-8")
    return path


def section_markdown(section):
    """A :class:`~.methods.Section` as markdown: title, text, figures, tables."""
    parts = [f"## {section.title}", section.text]
    parts += [f"![{name}]({name})\n\n{caption}" for name, caption in section.figures]
    parts += [f"{caption}\n\n{md_table(df)}" for caption, df in section.tables]
    return "\n\n".join(p for p in parts if p)


def _settings(result):
    s = result.study
    c = canonical(s)
    lines = ["## What was run", f"- study file: `{s.path}` (copied to `study.toml`)",
             f"- method: **{s.method}** {c['settings']}", f"- root seed: **{s.seed}**",
             f"- model options: {s.model}"]
    if REGISTRY[s.method].chunked:
        lines += [f"- spin-gain twin: {s.gain} (twin: omega0 = 0, k_rot = 0, "
                  f"V_ent / (1 - {s.gain['spinup_speed_loss']}))",
                  f"- outputs analysed: {', '.join(s.outputs)}",
                  "- uncertain inputs: " + "; ".join(f"`{k}` ~ {d.describe()}"
                                                    for k, d in s.inputs.items()),
                  f"- fixed: {s.fixed or 'paper nominal values'}",
                  f"- scenarios: {[dict(x) for x in s.scenarios]}"]
        for name, st in result.runs.items():
            where = (f"backend {st.backend}, jobs {st.jobs}" if st.computed
                     else "nothing to compute")
            lines.append(f"- runs ({name}): {st.n_chunks} chunks, {len(st.computed)} computed, "
                         f"{st.reused} reused from disk, {len(st.recomputed_corrupt)} damaged "
                         f"and recomputed, {len(st.retried)} retried after a worker died; "
                         f"{where}")
    return "\n".join(lines)


def _table1_section(result, figs):
    t = result.tables["table1"]
    checked = t[t.kind == "check"]
    worst = checked.loc[checked.rel_dev.abs().idxmax()]
    misprint = t[t.kind == "misprint"]
    gives = (f"the model gives {misprint.model.iloc[0]:.1f} m" if len(misprint)
             else "no such cell in this run")
    text = [
        "## Table 1: paper against model",
        f"Cells marked `check` must be within {TOLERANCE:.0%} of the paper: "
        f"{int(checked.within_tol.sum())} of {len(checked)} are; the largest deviation is "
        f"{worst.rel_dev:+.1%} ({worst.quantity}, row {worst.row}).  `misprint`: row 4's "
        f"L_in = 6.4 m breaks the trend of its column ({gives}).  "
        "`reported`: L_v0 and row 6, compared but not required to match (see the docs).",
        md_table(t.drop(columns=["M0", "M_ch", "V_ent"]).assign(
            rel_dev=lambda d: (100 * d.rel_dev).round(2)).rename(
            columns={"rel_dev": "rel_dev [%]"}))]
    runs = result.tables["table1_runs"]
    runs = runs[runs.row <= 5]  # row 6 (no launch speed, M0 = 101 kg) is off the curves
    band = _deterministic_band(runs)
    paper = _paper_points(runs.row)
    figs.add("fig1.png", "Fig. 1 of the paper: entry speed (left) and the inertia-only depth "
             "L_in (right) against the propellant mass (rows 1-5), model lines and paper points; row "
             "4's misprinted L_in = 6.4 m stands out.",
             fg.plot_fig1, band, paper=paper)
    figs.add("fig2.png", "Fig. 2 of the paper: total depth L_tot against the propellant mass, "
             "model line and paper points.", fg.plot_band, band,
             paper=paper[paper.output == "L_tot"], output="L_tot")
    figs.add("table1_deviation.png", f"Relative deviation of every cell from the paper, with "
             f"the ±{TOLERANCE:.0%} band shaded.", fg.plot_table1, t)
    return text


def _paper_points(rows):
    """The paper's V_ent, L_in and L_tot per M_ch for Table 1 ``rows`` (long format)."""
    out = []
    for r in rows:
        M0, M_ch, V_ent = TABLE1_ROWS[int(r)]
        out += [(M_ch, "V_ent", V_ent), (M_ch, "L_in", PAPER.loc[r, "L_in"]),
                (M_ch, "L_tot", PAPER.loc[r, "L_tot"])]
    return pd.DataFrame(out, columns=["M_ch", "output", "value"])


def _deterministic_band(runs):
    rows = []
    for _, r in runs.iterrows():
        for o in ("V_ent", "L_in", "L_tot"):
            v = r[o] if o in r else np.nan
            rows.append((r["M_ch"], o, v, v, v))
    return pd.DataFrame(rows, columns=["M_ch", "output", "q05", "q50", "q95"])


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
    "the next by more than its interval says (README); a montecarlo study gives independent "
    "draws.")
MORRIS_SUMMARY_NOTE = (
    "These statistics are over the points of the Morris design. Those lie on a {levels}-level "
    "grid and share all but one coordinate with their neighbours along each trajectory, so "
    "they describe the design, not the distribution of the outputs, and have no intervals; "
    "a montecarlo or sobol study estimates that distribution.")
UNITS_NOTE = "Depths are in m, T_ps in s; G is a ratio (0.024 is a gain of 2.4 %)."
#: What the Sobol' `conf` column is worth (measured on the flagship, README).
SOBOL_CONF_NOTE = (
    "The bootstrap, as SALib's, resamples the base points as if they were independent draws. "
    "Scrambled Sobol' points are spread more evenly than that, so for a smooth output these "
    "intervals are conservative, often by far: on the flagship study the indices varied between "
    "24 seeds of the design 3-100 times less than the half-widths imply. For intervals from the "
    "design's own spread, set `replicates` in [sobol] (16 or more).")

#: The same for conf_method = "asymptotic" (measured: tests/test_sobol_asymptotic.py, README).
ASYMPTOTIC_CONF_NOTE = (
    "Like the bootstrap it treats the base points as independent draws, and it gives the "
    "same half-widths as a 1000-resample bootstrap to within a few per cent (on the flagship 0.96-1.08 times, median 0.99). Scrambled Sobol' points "
    "are spread more evenly than independent draws, so for a smooth output these intervals "
    "are conservative, often by far. For intervals from the design's own spread, set "
    "`replicates` in [sobol] (16 or more).")


def _indices_note(study):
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
                "where a few scrambles are far off (README).")
    if s.get("conf_method") == "asymptotic":
        return (f"`conf` is the half-width of each index's {s['conf_level']:.0%} asymptotic "
                "interval: the delta method of the estimator, the normal limit of the "
                f"bootstrap (`conf_method = \"asymptotic\"`). {ASYMPTOTIC_CONF_NOTE}")
    return (f"`conf` is the half-width of each index's {s['conf_level']:.0%} bootstrap interval "
            f"({s['num_resamples']} resamples of the base points). {SOBOL_CONF_NOTE}")


def _summary_note(study):
    s = study.settings
    if study.method == "sobol":
        note = SOBOL_SUMMARY_NOTE.format(
            per=sobol_rows_per_base(len(study.names), s["second_order"]),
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


def _uq_sections(result, figs):
    s, tables = result.study, result.tables
    text = ["## Summary statistics", md_table(tables["summary"]),
            _summary_note(s)]
    pooled = _pooled(s)
    if pooled:
        text.append(f"These statistics are pooled over {pooled}; the quantiles of each "
                    "scenario are in the bands below.")
    if len(result.variants) > 1:
        text += ["## How the 8-10 % claim depends on the modelling choices", _variants(result)]
    if "indices" in tables:
        text += ["## Sensitivity indices", md_table(tables["indices"]), _indices_note(s)]
        text += _constant_note(tables)
        if len(result.variants) > 1:
            others = ", ".join(f"`variants/{v[0]}/indices.csv`" for v in result.variants[1:])
            text.append(f"These are the indices of the base variant, `{result.variants[0][0]}`; "
                        f"the other variants' are in {others}.")
    text += ["## Run status", md_table(tables["status_counts"])]
    sample = result.sample
    of = _sample_note(result)
    if s.needs_gain and sample is not None:
        figs.add("depth_distributions.png", "Distribution of the total depth of the spinning "
                 f"SPART and of its non-spinning twin over the sampled inputs{of}.",
                 fg.plot_depth_distributions, sample)
        figs.add("gain_ecdf.png", "Empirical CDF of the spin gain G; the paper's 8-10 % band is "
                 f"shaded{of}.", fg.plot_gain_ecdf, sample)
    ind = tables.get("indices")
    for o in s.outputs:
        if s.method == "sobol":
            figs.add(f"sobol_{o}.png", f"First-order (S1) and total (ST) Sobol' indices of {o} "
                     "with their confidence intervals.", fg.plot_sobol_indices, ind, o)
            if s.settings["second_order"] and len(s.names) > 1:  # pairs exist
                figs.add(f"s2_{o}.png", f"Second-order Sobol' indices of {o}: the interaction "
                         "of each pair of inputs.", fg.plot_s2_heatmap, ind, o, size=(6, 5))
            if "convergence" in tables:
                figs.add(f"convergence_{o}.png", f"Convergence of the Sobol' indices of {o} as "
                         "the number of base samples N grows. Each N is a prefix of the same "
                         "design, so the curves are not independent estimates; the bands are "
                         + _convergence_bands(s.settings), fg.plot_convergence,
                         tables["convergence"], o)
        elif s.method == "morris":
            figs.add(f"morris_{o}.png", f"Morris screening of {o}: mean absolute elementary "
                     "effect mu* against its spread sigma.", fg.plot_morris, ind, o)
    top = _top_two(result)
    if s.needs_gain and sample is not None and top:
        figs.add("gain_vs_inputs.png", f"Spin gain against its two most influential inputs, "
                 f"{top[0]} and {top[1]}{_sample_note(result, averaged=True)}.",
                 fg.plot_gain_vs_inputs, sample, top[0], top[1])
    if "band" in tables:
        b = tables["band"]
        paper = _paper_points(sorted({sc["row"] for sc in s.scenarios if sc.get("row")}))
        figs.add("fig1_band.png", "Fig. 1 as bands: 5-95 % range and median of V_ent and of "
                 "L_in over M_ch, the paper's points on top.", fg.plot_fig1, b, paper=paper)
        figs.add("fig2_band.png", "Fig. 2 as a band: 5-95 % range and median of L_tot over "
                 "M_ch, the paper's points on top.", fg.plot_band, b,
                 paper=paper[paper.output == "L_tot"], output="L_tot")
        text += ["## Bands over M_ch", md_table(b)]
    return text


def _convergence_bands(settings):
    """What the bands of a convergence figure are."""
    if settings["replicates"] > 1:
        return "the replicates' t intervals."
    if settings.get("conf_method") == "asymptotic":
        return "asymptotic (delta-method) intervals, conservative for Sobol' points."
    return "bootstrap intervals (200 resamples), conservative for Sobol' points."


def _constant_note(tables):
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


def _pooled(study):
    """'the 5 scenarios, Table 1 rows 1, 2, ...' for a study of several scenarios, else ''."""
    scen = study.scenarios
    if len(scen) < 2:
        return ""
    rows = [str(x["row"]) for x in scen if "row" in x]
    named = f", Table 1 rows {', '.join(rows)}" if len(rows) == len(scen) else ""
    return f"the {len(scen)} scenarios{named}"


def _sample_note(result, averaged=False):
    """What the figures drawn from result.sample cover, when it is not every run.

    ``averaged``: the figure draws each input point once, with G averaged over
    the scenarios (:func:`~.figures.plot_gain_vs_inputs`)."""
    sample, summary, parts = result.sample, result.tables.get("summary"), []
    n = summary[summary.statistic == "n_runs"].value if summary is not None else ()
    n_runs = int(n.iloc[0]) if len(n) else None
    if sample is not None and n_runs is not None and len(sample) < n_runs:
        parts.append(f"the first {len(sample):,} of the {n_runs:,} runs")
    pooled = _pooled(result.study)
    if pooled:
        parts.append(f"G at each input point averaged over {pooled}" if averaged
                     else f"pooled over {pooled}")
    if result.study.method == "morris":
        parts.append(f"the points of the Morris design, on a {result.study.settings['levels']}"
                     "-level grid: not a sample of the inputs' distribution")
    return f" ({'; '.join(parts)})" if parts else ""


def _top_two(result):
    s, ind = result.study, result.tables.get("indices")
    if ind is not None and "G" in s.outputs:
        key = "ST" if s.method == "sobol" else "mu_star"
        sel = ind[(ind.output == "G") & (ind["index"] == key)].sort_values("value")
        return list(sel.parameter.iloc[::-1][:2]) if len(sel) >= 2 else None
    names = s.names
    if result.sample is None or len(names) < 2 or "G" not in result.sample:
        return None
    corr = result.sample[names].corrwith(result.sample["G"], method="spearman").abs()
    return list(corr.sort_values(ascending=False).index[:2])


def _variants(result):
    rows = []
    for name, mdl, gain, summary in result.variants:
        g = summary[summary.output == "G"].set_index("statistic")["value"] \
            if "G" in set(summary.output) else None
        if g is None:
            continue
        rows.append((name, mdl["spin"], gain["twin_drag"], gain["thrust_loss"],
                     100 * g["mean"], 100 * g["q05"], 100 * g["q95"],
                     g["P(8%<=G<=10%)"], g["P(G<0)"]))
    df = pd.DataFrame(rows, columns=["variant", "spin", "twin_drag", "thrust_loss",
                                     "mean G [%]", "G q05 [%]", "G q95 [%]", "P(8-10 %)",
                                     "P(G<0)"])
    df.to_csv(result.out_dir / "variants.csv", index=False)
    result.tables["variants"] = df
    return ("Each variant is the same Sobol' design under other modelling choices; G is the "
            "pairwise gain over the non-spinning twin.\n\n" + md_table(df))


def _environment(result):
    vers = []
    for p in PACKAGES:
        try:
            vers.append(f"{p} {metadata.version(p)}")
        except metadata.PackageNotFoundError:
            vers.append(f"{p} (not installed)")
    times = ", ".join(f"{k} {v:.2f}" for k, v in result.timings.items())
    return "\n".join(["## Environment", f"- Python {sys.version.split()[0]} on "
                      f"{platform.platform()}", "- " + ", ".join(vers), f"- timings: {times}"])
