"""Each method's part of the report: its sections (figures, tables, notes) and findings.

``<method>_report(result) -> list[Section]`` saves the method's figures in
``result.out_dir`` and returns its sections; ``<method>_findings(result) ->
list[str]`` its plain sentences.  :func:`~.report.write_report` renders them
with the settings into report.md and report.html (:mod:`.render`).
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pyarrow as pa  # noqa: E402

from ..cores import usable_cores  # noqa: E402
from . import figures as fg  # noqa: E402
from . import findings as fd  # noqa: E402
from . import notes  # noqa: E402
from .config import TABLE1_ROWS  # noqa: E402
from .methods import Section  # noqa: E402
from .render import fmt_fixed, fmt_number  # noqa: E402
from .table1 import PAPER, TOLERANCE  # noqa: E402


_deferred = []   # figures asked for inside drawn_together(), drawn on leaving it


def figure(out_dir, name, caption, draw, *args, size=(7, 4.5), **kw):
    """Draw one figure with ``draw(*args, ax=ax, **kw)``, save it as ``out_dir/name``.

    Inside :func:`drawn_together` it is only noted, and drawn on leaving it.
    Returns the (name, caption) pair a :class:`Section` lists.
    """
    job = (out_dir / name, draw, args, kw, size)
    if _deferred:
        _deferred[-1].append(job)
    else:
        _draw(job)
    return name, caption


def _draw(job):
    path, draw, args, kw, size = job
    fig, ax = plt.subplots(figsize=size)
    try:
        draw(*args, ax=ax, **kw)
        fg.save_figure(ax, path)
    finally:
        plt.close(fig)


@contextlib.contextmanager
def drawn_together(processes):
    """The figures that :func:`figure` is asked for in this block are drawn on
    leaving it, by this process and up to ``processes - 1`` forked copies of it
    (None: as many as this process may use, as ``--jobs``).

    A report's figures are independent, and drawing and compressing them is
    a large share of a small study's wall time.  Forked children start at
    once with matplotlib, seaborn and the data already loaded (nothing is
    pickled); this process and its children take the next figure from a shared
    counter until none is left.  One child for two processes, not two: each
    child's resident memory counts the pages it shares with this process.
    Serial where fork is not available, for one process or a single figure.
    An error in any figure is raised here.
    """
    _deferred.append([])
    try:
        yield
        jobs = _deferred[-1]
    finally:
        _deferred.pop()
    cores = usable_cores()
    processes = min(cores if processes is None else int(processes), len(jobs), cores)
    if processes < 2 or "fork" not in mp.get_all_start_methods():
        for job in jobs:
            _draw(job)
        return
    # Arrow's allocator (mimalloc) keeps the pages the analysis freed (a large study's
    # columns) for reuse; a forked child would count them in its memory too
    pa.default_memory_pool().release_unused()
    context = mp.get_context("fork")
    _forked[:] = [jobs, context.Value("i", 0)]   # inherited by the children, not pickled
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns of fork in a process with threads (BLAS's, tqdm's
            # monitor): the children only draw with Agg and write files, then exit
            warnings.simplefilter("ignore", DeprecationWarning)
            with context.Pool(processes - 1, initializer=_quiet_child) as pool:
                children = [pool.apply_async(_draw_next) for _ in range(processes - 1)]
                _draw_next()
                for child in children:
                    child.get()
    finally:
        _forked.clear()


_forked = []   # [jobs, shared counter of the next job] while drawn_together draws


def _draw_next():
    """Draw the next job of :data:`_forked` until none is left."""
    jobs, counter = _forked
    while True:
        with counter.get_lock():
            i = counter.value
            counter.value += 1
        if i >= len(jobs):
            return
        _draw(jobs[i])


def _quiet_child():
    """Ctrl-C and SIGTERM are the parent's to handle: it ends the children."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


# -- table1 -------------------------------------------------------------------------

def table1_report(result):
    """The Table 1 section: the cells beside the paper's, Fig. 1, Fig. 2, deviations."""
    t, out = result.tables["table1"], result.out_dir
    misprint = t[t.kind == "misprint"]
    gives = (f"the model gives {misprint.model.iloc[0]:.1f} m" if len(misprint)
             else "no such cell in this run")
    text = (f"Cells marked `check` must be within {TOLERANCE:.0%} of the paper. `misprint`: "
            f"row 4's L_in = 6.4 m breaks the trend of its column ({gives}). `reported`: "
            "L_v0 and row 6, compared but not required to match (see the docs).")
    shown = t.drop(columns=["M0", "M_ch", "V_ent"]).assign(
        rel_dev=lambda d: 100 * d.rel_dev).rename(columns={"rel_dev": "rel_dev [%]"})
    runs = result.tables["table1_runs"]
    runs = runs[runs.row <= 5]  # row 6 (no launch speed, M0 = 101 kg) is off the curves
    band, paper = _deterministic_band(runs), paper_points(runs.row)
    figs = [
        figure(out, "fig1.png", "Fig. 1 of the paper: entry speed (left) and the inertia-only "
               "depth L_in (right) against the propellant mass (rows 1-5), model lines and "
               "paper points; row 4's misprinted L_in = 6.4 m stands out.",
               fg.plot_fig1, band, paper=paper),
        figure(out, "fig2.png", "Fig. 2 of the paper: total depth L_tot against the propellant "
               "mass, model line and paper points.", fg.plot_band, band,
               paper=paper[paper.output == "L_tot"], output="L_tot"),
        figure(out, "table1_deviation.png", "Relative deviation of every cell from the paper, "
               f"with the ±{TOLERANCE:.0%} band shaded.", fg.plot_table1, t)]
    return [Section("Table 1: paper against model", text, figs,
                    [("Every cell of Table 1 (depths in m, T_ps in s).", shown)])]


def table1_findings(result):
    """Two sentences: how many checked cells match, and the misprint."""
    return fd.table1(result.tables["table1"], TOLERANCE)


def paper_points(rows):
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


# -- sampling methods: sobol, morris, montecarlo -----------------------------------------

def sobol_report(result):
    """Sections of a Sobol' study: distributions, variants, indices, bands, run status,
    and the realised rank correlations of [dependence]."""
    from .given_data import rank_sections
    return _sampling_report(result, _sobol_indices) + rank_sections(result)


def morris_report(result):
    """Sections of a Morris screening."""
    return _sampling_report(result, _morris_indices)


def montecarlo_report(result):
    """Sections of a Monte Carlo study (no indices; the events' regional sensitivity)."""
    from .given_data import indices_section, rank_sections
    from .methods._rsa import rsa_sections
    return (_sampling_report(result, indices_section) + rank_sections(result)
            + rsa_sections(result))


def sobol_findings(result):
    """Per output its distribution and the inputs with the largest total indices."""
    return fd.uq(result.study, result.tables, result.sample, index_key="ST")


def morris_findings(result):
    """Per output the inputs with the largest mu*."""
    return fd.uq(result.study, result.tables, result.sample, index_key="mu_star")


def montecarlo_findings(result):
    """Per output its distribution and the inputs it follows most (rank correlation),
    and by the given-data delta where it was computed."""
    from .given_data import findings
    return fd.uq(result.study, result.tables, result.sample) + findings(result)


def _sampling_report(result, indices):
    s, tables = result.study, result.tables
    out = [_summary_section(result)]
    if len(result.variants) > 1:
        out.append(_variants_section(result))
    if indices is not None and "indices" in tables:
        out.append(indices(result))
    top = _top_two(result)
    if s.needs_gain and result.sample is not None and top:
        out[-1].figures.append(figure(
            result.out_dir, "gain_vs_inputs.png", "Spin gain against its two most influential "
            f"inputs, {top[0]} and {top[1]}{_sample_note(result, averaged=True)}.",
            fg.plot_gain_vs_inputs, result.sample, top[0], top[1]))
    if "band" in tables:
        out.append(_band_section(result))
    out.append(Section("Run status", tables=[("Runs by status.", tables["status_counts"])]))
    return out


def _summary_section(result):
    s, sample, out = result.study, result.sample, result.out_dir
    text = notes.summary_note(s)
    pooled = notes.pooled(s)
    if pooled:
        text += (f"\n\nThese statistics are pooled over {pooled}; the quantiles of each "
                 "scenario are in the bands below.")
    figs = []
    if s.needs_gain and sample is not None:
        of = _sample_note(result)
        figs += [figure(out, "depth_distributions.png", "Distribution of the total depth of "
                        "the spinning SPART and of its non-spinning twin over the sampled "
                        f"inputs{of}.", fg.plot_depth_distributions, sample),
                 figure(out, "gain_ecdf.png", "Empirical CDF of the spin gain G; the paper's "
                        f"8-10 % band is shaded{of}.", fg.plot_gain_ecdf, sample)]
    table = summary_table(result.tables["summary"])
    return Section("Summary statistics", text, figs,
                   [("Each output's statistics: the point value over every run and the "
                     "interval (`low` … `high` in summary.csv).", table)])


def summary_table(summary):
    """summary.csv for reading: output, statistic, value, interval as 'low … high'."""
    def interval(lo, hi):
        return "" if pd.isna(lo) or pd.isna(hi) else f"{fmt_number(lo)} … {fmt_number(hi)}"
    return pd.DataFrame({"output": summary.output, "statistic": summary.statistic,
                         "value": [fmt_number(v) for v in summary.value],
                         "interval": [interval(a, b) for a, b in zip(summary.low,
                                                                     summary.high)]})


def _sobol_indices(result):
    s, ind, out = result.study, result.tables["indices"], result.out_dir
    figs, tables, lines = [], [], [notes.indices_note(s), *notes.constant_note(result.tables)]
    for o in s.outputs:
        sel = ind[ind.output == o]
        figs.append(figure(out, f"sobol_{o}.png", f"First-order (S1) and total (ST) Sobol' "
                           f"indices of {o} with their confidence intervals.",
                           fg.plot_sobol_indices, ind, o))
        if s.settings["second_order"] and len(s.names) > 1:  # pairs exist
            figs.append(figure(out, f"s2_{o}.png", f"Second-order Sobol' indices of {o}: the "
                               "interaction of each pair of inputs.", fg.plot_s2_heatmap, ind,
                               o, size=(6, 5)))
        if "convergence" in result.tables:
            figs.append(figure(out, f"convergence_{o}.png", _convergence_caption(s, o),
                               fg.plot_convergence, result.tables["convergence"], o))
        tables.append((f"Sobol' indices of {o}: first order (S1) and total (ST), each ± the "
                       "half-width of its interval (`conf`).", sobol_table(sel)))
        keep, n = fd.significant_pairs(sel)
        if len(keep):
            tables.append((f"The {len(keep)} of the {n} second-order indices (S2) of {o} whose "
                           f"interval excludes 0 (all {n} are in indices.csv).",
                           s2_table(keep)))
        elif n:
            lines.append(f"None of the {n} second-order indices (S2) of {o} exceeds its "
                         "interval; all are in indices.csv.")
    lines += _other_variants(result)
    return Section("Sensitivity indices", "\n\n".join(lines), figs, tables)


def _convergence_caption(study, o):
    bands = _convergence_bands(study.settings)
    return (f"Convergence of the Sobol' indices of {o} as the number of base samples N "
            "grows. Each N is a prefix of the same design, so the curves are not independent "
            f"estimates; the bands are {bands}")


def _convergence_bands(settings):
    """What the bands of a convergence figure are."""
    if settings["replicates"] > 1:
        return "the replicates' t intervals."
    if settings.get("conf_method") == "asymptotic":
        return "asymptotic (delta-method) intervals, conservative for Sobol' points."
    return "bootstrap intervals (200 resamples), conservative for Sobol' points."


def _pm(value, conf):
    return fmt_fixed(value) if pd.isna(conf) else f"{fmt_fixed(value)} ± {fmt_fixed(conf)}"


def sobol_table(sel):
    """S1 and ST of one output by input, as 'value ± conf' with three decimals."""
    first = sel[sel["index"] == "S1"].set_index("parameter")
    total = sel[sel["index"] == "ST"].set_index("parameter")
    return pd.DataFrame({"input": list(first.index),
                         "S1": [_pm(first.value[p], first.conf[p]) for p in first.index],
                         "ST": [_pm(total.value[p], total.conf[p]) for p in first.index]})


def s2_table(rows):
    """The given S2 rows as pair and 'value ± conf'."""
    return pd.DataFrame({"pair": [f"{a} × {b}" for a, b in zip(rows.parameter,
                                                               rows.parameter_2)],
                         "S2": [_pm(v, c) for v, c in zip(rows.value, rows.conf)]})


def _morris_indices(result):
    s, ind, out = result.study, result.tables["indices"], result.out_dir
    figs, tables = [], []
    for o in s.outputs:
        figs.append(figure(out, f"morris_{o}.png", f"Morris screening of {o}: mean absolute "
                           "elementary effect mu* against its spread sigma.", fg.plot_morris,
                           ind, o))
        sel = ind[ind.output == o]
        piv = sel.pivot_table(index="parameter", columns="index", values="value", sort=False)
        conf = sel[sel["index"] == "mu_star"].set_index("parameter").conf
        tables.append((f"Elementary effects of {o} (in its unit): mu* ± the half-width of its "
                       "interval, mu and sigma.", pd.DataFrame({
                           "input": list(piv.index),
                           "mu*": [f"{fmt_number(piv.mu_star[p])} ± {fmt_number(conf[p])}"
                                   for p in piv.index],
                           "mu": [fmt_number(piv.mu[p]) for p in piv.index],
                           "sigma": [fmt_number(piv.sigma[p]) for p in piv.index]})))
    text = "\n\n".join([notes.indices_note(s), *notes.constant_note(result.tables),
                        *_other_variants(result)])
    return Section("Sensitivity indices", text, figs, tables)


def _other_variants(result):
    if len(result.variants) < 2:
        return []
    others = ", ".join(f"`variants/{v[0]}/indices.csv`" for v in result.variants[1:])
    return [f"These are the indices of the base variant, `{result.variants[0][0]}`; "
            f"the other variants' are in {others}."]


def _variants_section(result):
    rows = []
    for name, mdl, gain, summary in result.variants:
        if "G" not in set(summary.output):
            continue
        g = summary[summary.output == "G"].set_index("statistic")["value"]
        rows.append((name, mdl["spin"], gain["twin_drag"], gain["thrust_loss"],
                     100 * g["mean"], 100 * g["q05"], 100 * g["q95"],
                     g["P(8%<=G<=10%)"], g["P(G<0)"]))
    df = pd.DataFrame(rows, columns=["variant", "spin", "twin_drag", "thrust_loss",
                                     "mean G [%]", "G q05 [%]", "G q95 [%]", "P(8-10 %)",
                                     "P(G<0)"])
    df.to_csv(result.out_dir / "variants.csv", index=False)
    result.tables["variants"] = df
    return Section("How the 8-10 % claim depends on the modelling choices",
                   "Each variant is the same design under other modelling choices; G is the "
                   "pairwise gain over the non-spinning twin.",
                   tables=[("G under each variant (variants.csv).", df)])


def _band_section(result):
    s, b, out = result.study, result.tables["band"], result.out_dir
    paper = paper_points(sorted({sc["row"] for sc in s.scenarios if sc.get("row")}))
    figs = [figure(out, "fig1_band.png", "Fig. 1 as bands: 5-95 % range and median of V_ent "
                   "and of L_in over M_ch, the paper's points on top.", fg.plot_fig1, b,
                   paper=paper),
            figure(out, "fig2_band.png", "Fig. 2 as a band: 5-95 % range and median of L_tot "
                   "over M_ch, the paper's points on top.", fg.plot_band, b,
                   paper=paper[paper.output == "L_tot"], output="L_tot")]
    return Section("Bands over M_ch", "", figs,
                   [("5, 50 and 95 % quantiles of each output per scenario (band.csv).", b)])


def _sample_note(result, averaged=False):
    """What the figures drawn from result.sample cover, when it is not every run.

    ``averaged``: the figure draws each input point once, with G averaged over
    the scenarios (:func:`~.figures.plot_gain_vs_inputs`)."""
    sample, summary, parts = result.sample, result.tables.get("summary"), []
    n = summary[summary.statistic == "n_runs"].value if summary is not None else ()
    n_runs = int(n.iloc[0]) if len(n) else None
    if sample is not None and n_runs is not None and len(sample) < n_runs:
        parts.append(f"the first {len(sample):,} of the {n_runs:,} runs")
    pooled = notes.pooled(result.study)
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
        sel = sel[sel.parameter.isin(s.names)]   # a group's index names no sample column
        if len(sel) >= 2 or s.method != "montecarlo":   # montecarlo: given-data indices
            return list(sel.parameter.iloc[::-1][:2]) if len(sel) >= 2 else None
    names = s.names
    if result.sample is None or len(names) < 2 or "G" not in result.sample:
        return None
    corr = fd.rank_correlations(result.sample, names, "G").abs()
    return list(corr.sort_values(ascending=False).index[:2])

