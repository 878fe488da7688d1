"""Figures of the uncertainty studies: depth spread, spin gain, sensitivity, bands.

Every ``plot_*`` function takes a tidy :class:`pandas.DataFrame` and an
optional matplotlib ``ax``, draws on it with seaborn (matplotlib where seaborn
has no such plot), and returns the ``ax``. With ``ax=None`` a new
:class:`matplotlib.figure.Figure` is made without pyplot, so no global figure
state is touched and any backend (Agg included) works. Nothing here reads or
writes files except :func:`save_figure`, which the report layer calls.

Fractions (spin gain ``G``, Table 1's ``rel_dev``) are stored as fractions
[-] and shown in percent. Axis labels carry the unit of each quantity from
:data:`UNITS` (names as in MODEL.md and :func:`spart_uq.simulate`).

Bad input raises ``ValueError`` naming the missing column or the offending
value, or ``TypeError`` for a table that is not a DataFrame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

__all__ = [
    "UNITS", "plot_depth_distributions", "plot_gain_ecdf", "plot_sobol_indices",
    "plot_s2_heatmap", "plot_morris", "plot_convergence", "plot_gain_vs_inputs",
    "plot_band", "plot_fig1", "plot_table1", "save_figure",
]

#: Unit of each named input or output, for axis labels.
UNITS = {
    "L_in": "m", "L_vopt": "m", "L_ps": "m", "L_v0": "m", "L_tot": "m",
    "L_spin": "m", "L_twin": "m", "T_ps": "s", "V_opt": "m/s", "V_ent": "m/s",
    "omega_end": "rad/s", "G": "-", "D": "m", "beta_deg": "deg", "M0": "kg",
    "M_ch": "kg", "omega0": "rad/s", "theta_deg": "deg", "F0": "N",
    "B": "N s²/m²", "mu0": "-", "a": "m", "b": "-", "Delta": "m/s",
    "alpha": "1/m", "b1": "m", "omega1": "rad/s", "I_sp": "N s/kg",
    "k_rot": "-", "R": "N", "I": "kg m²", "nu": "-", "alpha_crit": "-",
    "k": "-",
}

#: Table 1's quantities in the paper's order.
TABLE1_QUANTITIES = ("L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps")

_HEXBIN_ROWS = 20_000  # above this many points plot_gain_vs_inputs bins them
_FIGSIZE = (6.4, 4.8)  # size of a figure made when ax is None [in]


# ---------------------------------------------------------------- helpers

def _new_ax(ax):
    """Return ``ax``, or the Axes of a new pyplot-free Figure when it is None."""
    if ax is None:
        ax = Figure(figsize=_FIGSIZE).add_subplot()
    return ax


def _require(df, columns, name):
    """Raise unless ``df`` is a DataFrame holding every one of ``columns``."""
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas.DataFrame, got {type(df).__name__}")
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ValueError(f"{name} is missing column(s) {', '.join(map(repr, missing))}; "
                         f"it has {list(df.columns)}")


def _label(name, scale=""):
    """Axis label ``name [unit]``, e.g. ``L_tot [m]``; ``scale`` overrides the unit."""
    return f"{name} [{scale or UNITS.get(name, '-')}]"


def _select(indices, output, kinds, name="indices"):
    """Rows of ``indices`` for ``output`` whose ``index`` is one of ``kinds``."""
    rows = indices[(indices["output"] == output) & indices["index"].isin(kinds)]
    if rows.empty:
        raise ValueError(f"{name} has no {'/'.join(kinds)} rows for output {output!r}; "
                         f"outputs present: {sorted(map(str, indices['output'].unique()))}")
    return rows


def _bars(ax, order, hue_order):
    """Yield (patch, category, hue level) for the bars of a seaborn barplot on ``ax``.

    seaborn 0.13 draws one BarContainer per hue level (in ``hue_order``, each level
    present in the data) and leaves out bars without data, so each bar's category is
    found from its centre: dodge offsets stay within half a category step.
    """
    for level, container in zip(hue_order, ax.containers):
        for patch in container:
            pos = int(round(patch.get_x() + patch.get_width() / 2))
            yield patch, order[pos], level


def _finite(series, name):
    """Finite values of ``series`` as floats; ValueError when none is left."""
    values = pd.to_numeric(series, errors="coerce").astype(float)
    values = values[np.isfinite(values)]
    if values.empty:
        raise ValueError(f"column {name!r} has no finite values")
    return values


# ---------------------------------------------------------------- depth and gain

def plot_depth_distributions(samples, ax=None):
    """Overlaid histograms and KDEs of the spinning SPART's and the twin's depth.

    Parameters
    ----------
    samples : pandas.DataFrame
        Columns ``L_spin`` and ``L_twin`` [m], total depth of the spinning SPART
        and of its non-spinning twin (MODEL.md, "Spin gain"); NaN rows (no depth)
        are dropped per column.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(samples, ["L_spin", "L_twin"], "samples")
    names = {"L_spin": "spinning SPART", "L_twin": "non-spinning twin"}
    long = pd.concat([pd.DataFrame({"depth": _finite(samples[c], c), "design": label})
                      for c, label in names.items()], ignore_index=True)
    # A KDE needs a spread in every group; without one show the histograms only.
    kde = bool((long.groupby("design")["depth"].nunique() > 1).all())
    ax = _new_ax(ax)
    sns.histplot(data=long, x="depth", hue="design", hue_order=list(names.values()),
                 stat="density", common_norm=False, element="step", kde=kde, ax=ax)
    ax.set_xlabel("total depth L_tot [m]")
    ax.set_ylabel("density [1/m]")
    return ax


def plot_gain_ecdf(samples, ax=None, band=(0.08, 0.10)):
    """ECDF of the spin gain G in percent, with the claimed band and G = 0 marked.

    Parameters
    ----------
    samples : pandas.DataFrame
        Column ``G`` [-], spin gain L_tot(spin) / L_tot(twin) - 1 (MODEL.md); NaN dropped.
    ax : matplotlib.axes.Axes, optional
    band : (float, float)
        Lower and upper edge of the shaded band [-], the paper's claimed 8-10 %.

    Returns
    -------
    matplotlib.axes.Axes
        The legend gives the share of samples in the band (edges included) and below 0.
    """
    _require(samples, ["G"], "samples")
    lo, hi = _check_band(band)
    G = _finite(samples["G"], "G")
    p_band = float(((G >= lo) & (G <= hi)).mean())
    p_neg = float((G < 0).mean())
    ax = _new_ax(ax)
    sns.ecdfplot(x=100 * G, ax=ax, label=f"ECDF of G (n = {G.size})")
    ax.axvspan(100 * lo, 100 * hi, color="tab:green", alpha=0.2,
               label=f"P({100 * lo:g}–{100 * hi:g} %) = {p_band:.3f}")
    ax.axvline(0.0, color="k", linestyle="--", linewidth=1, label=f"P(G < 0) = {p_neg:.3f}")
    ax.set_xlabel("spin gain G [%]")
    ax.set_ylabel("cumulative proportion [-]")
    ax.legend(loc="best")
    return ax


def _check_band(band):
    """(lo, hi) as floats with lo < hi, both finite."""
    try:
        lo, hi = (float(v) for v in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be two numbers (lo, hi), got {band!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"band must be finite with lo < hi, got {band!r}")
    return lo, hi


def plot_gain_vs_inputs(samples, x, y, ax=None):
    """The inputs ``x`` and ``y`` of each sample, coloured by its spin gain G [%].

    Parameters
    ----------
    samples : pandas.DataFrame
        Columns ``x``, ``y`` (input values, units in :data:`UNITS`) and ``G`` [-].
        Rows with a NaN in any of the three are dropped.
    x, y : str
        Names of the two input columns.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
        A scatter plot, or a hexbin of the mean G per cell above 20 000 rows; a
        colorbar labelled in percent is added to the figure.
    """
    _require(samples, [x, y, "G"], "samples")
    if x == y:
        raise ValueError(f"x and y must name two different columns, got {x!r} twice")
    data = samples[[x, y, "G"]].apply(pd.to_numeric, errors="coerce")
    data = data[np.isfinite(data).all(axis=1)]
    if data.empty:
        raise ValueError(f"samples has no row with finite {x!r}, {y!r} and 'G'")
    gain = 100 * data["G"].to_numpy()
    lo, hi = gain.min(), gain.max()
    if lo == hi:  # one colour; widen so the colorbar has a range
        lo, hi = lo - 0.5, hi + 0.5
    norm, cmap = Normalize(lo, hi), "viridis"
    ax = _new_ax(ax)
    if len(data) > _HEXBIN_ROWS:
        ax.hexbin(data[x], data[y], C=gain, reduce_C_function=np.mean, gridsize=40,
                  cmap=cmap, norm=norm, mincnt=1)
    else:
        sns.scatterplot(x=data[x].to_numpy(), y=data[y].to_numpy(), hue=gain, hue_norm=norm,
                        palette=cmap, s=12, linewidth=0, legend=False, ax=ax)
    ax.figure.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="spin gain G [%]")
    ax.set_xlabel(_label(x))
    ax.set_ylabel(_label(y))
    return ax


# ---------------------------------------------------------------- sensitivity

_INDEX_COLUMNS = ["output", "parameter", "parameter_2", "index", "value", "conf"]


def plot_sobol_indices(indices, output, ax=None):
    """Bars of first-order (S1) and total (ST) Sobol' indices per parameter.

    Parameters
    ----------
    indices : pandas.DataFrame
        Tidy indices with columns ``output``, ``parameter``, ``parameter_2``,
        ``index`` (``S1``, ``ST``, ``S2``, ...), ``value`` [-] and ``conf`` [-]
        (half-width of the confidence interval; NaN draws no error bar).
    output : str
        Which output's rows to draw.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(indices, _INDEX_COLUMNS, "indices")
    rows = _select(indices, output, ["S1", "ST"])
    order = list(pd.unique(rows["parameter"]))
    hue_order = [k for k in ("S1", "ST") if (rows["index"] == k).any()]
    ax = _new_ax(ax)
    sns.barplot(data=rows, x="parameter", y="value", hue="index", order=order,
                hue_order=hue_order, errorbar=None, ax=ax)
    conf = rows.set_index(["parameter", "index"])["conf"].astype(float)
    conf = conf[~conf.index.duplicated()]
    for patch, param, kind in _bars(ax, order, hue_order):
        half = conf.get((param, kind), np.nan)
        if np.isfinite(half):
            ax.errorbar(patch.get_x() + patch.get_width() / 2, patch.get_height(),
                        yerr=half, color="k", capsize=3, linewidth=1)
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xlabel("parameter")
    ax.set_ylabel("Sobol' index [-]")
    ax.set_title(f"Sobol' indices of {output}")
    return ax


def plot_s2_heatmap(indices, output, ax=None):
    """Annotated heatmap of the second-order indices S2 of one output.

    Parameters
    ----------
    indices : pandas.DataFrame
        As for :func:`plot_sobol_indices`; the ``S2`` rows, one per pair
        (``parameter``, ``parameter_2``), fill a symmetric matrix whose diagonal
        and missing pairs stay blank.
    output : str
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(indices, ["output", "parameter", "parameter_2", "index", "value"], "indices")
    rows = _select(indices, output, ["S2"])
    rows = rows[rows["parameter_2"].notna()]
    if rows.empty:
        raise ValueError(f"indices has S2 rows for {output!r} but none names parameter_2")
    names = list(pd.unique(pd.concat([rows["parameter"], rows["parameter_2"]])))
    matrix = pd.DataFrame(np.nan, index=names, columns=names)
    for p, q, v in rows[["parameter", "parameter_2", "value"]].itertuples(index=False):
        matrix.loc[p, q] = matrix.loc[q, p] = float(v)
    ax = _new_ax(ax)
    # a colour scale symmetric about 0 (S2 estimates can be slightly negative);
    # limits rather than seaborn's center=, whose recentred colormap calls a
    # deprecated matplotlib method
    vrange = float(np.nanmax(np.abs(matrix.to_numpy()))) or 1.0
    sns.heatmap(matrix, annot=True, fmt=".2f", cmap="vlag", vmin=-vrange, vmax=vrange,
                square=True, mask=matrix.isna(), cbar_kws={"label": "S2 [-]"}, ax=ax)
    ax.set_xlabel("parameter")
    ax.set_ylabel("parameter")
    ax.set_title(f"second-order Sobol' indices of {output}")
    return ax


def plot_morris(indices, output, ax=None):
    """Morris screening: mu* (with its interval) against sigma, one labelled point per parameter.

    Points too close together to label (:func:`_label_groups`) are named, group
    by group, to the right of the axes.

    Parameters
    ----------
    indices : pandas.DataFrame
        Columns as for :func:`plot_sobol_indices`; rows with ``index`` ``mu_star``
        (``conf``: half-width of its interval) and ``sigma``, in the unit of ``output``.
    output : str
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(indices, ["output", "parameter", "index", "value", "conf"], "indices")
    rows = _select(indices, output, ["mu_star", "sigma"])
    table = (rows.groupby(["parameter", "index"], sort=False)[["value", "conf"]].first()
             .unstack("index"))
    for kind in ("mu_star", "sigma"):
        if ("value", kind) not in table.columns:
            raise ValueError(f"indices has no {kind!r} rows for output {output!r}")
    table = table.dropna(subset=[("value", "mu_star"), ("value", "sigma")])
    mu, sigma = table[("value", "mu_star")], table[("value", "sigma")]
    ax = _new_ax(ax)
    sns.scatterplot(x=mu.to_numpy(), y=sigma.to_numpy(), s=40, ax=ax)
    ax.errorbar(mu, sigma, xerr=table[("conf", "mu_star")].to_numpy(), fmt="none",
                ecolor="gray", capsize=3, linewidth=1)
    crowded = []
    for names, xv, yv in _label_groups(table.index, mu.to_numpy(), sigma.to_numpy()):
        if len(names) == 1:
            ax.annotate(names[0], (xv, yv), xytext=(4, 4), textcoords="offset points")
        else:
            crowded.append(", ".join(names))
    if crowded:  # labels there would overlap: named in a box instead
        ax.text(1.02, 1.0, "too close to label\n(see the table):\n\n" + "\n".join(crowded),
                transform=ax.transAxes, va="top", ha="left", fontsize="small")
    unit = UNITS.get(output, "-")
    ax.set_xlabel(f"μ* of {output} [{unit}]")
    ax.set_ylabel(f"σ of {output} [{unit}]")
    ax.set_title(f"Morris screening of {output}")
    return ax


def _label_groups(names, x, y, radius=0.06):
    """Points closer than ``radius`` (in units of each axis' span) share one label.

    Returns (names, x, y) per group, largest x first, at the group's highest
    point; each point joins the group of the first larger point near it.
    """
    span = [max(float(np.ptp(v)), 1e-300) for v in (x, y)]
    order = np.argsort(-x, kind="stable")
    groups = []
    for i in order:
        for g in groups:
            j = g[0]
            if np.hypot((x[i] - x[j]) / span[0], (y[i] - y[j]) / span[1]) < radius:
                g.append(i)
                break
        else:
            groups.append([i])
    return [([str(names[k]) for k in g], x[g[int(np.argmax(y[g]))]], float(np.max(y[g])))
            for g in groups]


def plot_convergence(convergence, output, ax=None):
    """Sobol' indices against the base sample size N, with shaded +-conf bands.

    Parameters
    ----------
    convergence : pandas.DataFrame
        Columns ``output``, ``parameter``, ``index`` (``S1``/``ST``), ``N`` [-]
        (base sample size), ``value`` [-] and ``conf`` [-]. Repeated (N,
        parameter, index) rows are averaged.
    output : str
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
        x axis on a log2 scale; hue = parameter, line style = index.
    """
    _require(convergence, ["output", "parameter", "index", "N", "value", "conf"],
             "convergence")
    rows = _select(convergence, output, ["S1", "ST"], name="convergence")
    rows = (rows.groupby(["parameter", "index", "N"], sort=False)[["value", "conf"]]
            .mean().reset_index().sort_values("N"))
    params = list(pd.unique(rows["parameter"]))
    palette = dict(zip(params, sns.color_palette(n_colors=len(params))))
    ax = _new_ax(ax)
    sns.lineplot(data=rows, x="N", y="value", hue="parameter", style="index",
                 hue_order=params, palette=palette, markers=True, errorbar=None, ax=ax)
    for (param, _), group in rows.groupby(["parameter", "index"], sort=False):
        lo, hi = group["value"] - group["conf"], group["value"] + group["conf"]
        ax.fill_between(group["N"], lo, hi, color=palette[param], alpha=0.15, linewidth=0)
    ax.set_xscale("log", base=2)
    sns.move_legend(ax, "upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                    fontsize="small")      # outside: the curves fill the plot
    ax.set_xlabel("base sample size N [-]")
    ax.set_ylabel("Sobol' index [-]")
    ax.set_title(f"convergence of the Sobol' indices of {output}")
    return ax


# ---------------------------------------------------------------- bands and Table 1

def plot_band(band, paper=None, output="L_tot", ax=None, *, color=None):
    """5-95 % band and median of one output over the propellant mass M_ch (Fig. 2).

    Where every q05 equals its q95 (a deterministic run, e.g. the Table 1
    study), the line is drawn alone and labelled ``model``: there is no band.

    Parameters
    ----------
    band : pandas.DataFrame
        Columns ``M_ch`` [kg], ``output`` (name), ``q05``, ``q50``, ``q95``
        (quantiles in the unit of ``output``), one row per M_ch and output.
    paper : pandas.DataFrame, optional
        The paper's Table 1 points, columns ``M_ch`` [kg] and ``value``; when it
        also has an ``output`` column, only that output's rows are drawn.
    output : str
        Which output to draw, e.g. ``L_tot`` [m].
    ax : matplotlib.axes.Axes, optional
    color : matplotlib color, optional, keyword-only
        Colour of the band and median (default ``C0``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(band, ["M_ch", "output", "q05", "q50", "q95"], "band")
    rows = band[band["output"] == output].sort_values("M_ch")
    if rows.empty:
        raise ValueError(f"band has no rows for output {output!r}; outputs present: "
                         f"{sorted(map(str, band['output'].unique()))}")
    ax = _new_ax(ax)
    color = "C0" if color is None else color
    spread = not np.array_equal(rows["q05"].to_numpy(), rows["q95"].to_numpy())
    if spread:
        ax.fill_between(rows["M_ch"], rows["q05"], rows["q95"], color=color, alpha=0.25,
                        linewidth=0, label=f"{output}, 5–95 %")
    sns.lineplot(x=rows["M_ch"].to_numpy(), y=rows["q50"].to_numpy(), color=color,
                 marker="o", label=f"{output}, {'median' if spread else 'model'}", ax=ax)
    if paper is not None:
        _draw_paper(paper, output, color, ax)
    ax.set_xlabel("propellant mass M_ch [kg]")
    ax.set_ylabel(_label(output))
    return ax


def _draw_paper(paper, output, color, ax):
    """The paper's points for ``output`` as black-edged markers on ``ax``."""
    _require(paper, ["M_ch", "value"], "paper")
    if "output" in paper.columns:
        paper = paper[paper["output"] == output]
    sns.scatterplot(x=paper["M_ch"].to_numpy(), y=paper["value"].to_numpy(), marker="X",
                    s=70, color=color, edgecolor="k", zorder=3,
                    label=f"{output}, paper (Table 1)", ax=ax)


def plot_fig1(band, paper=None, ax=None):
    """Fig. 1: V_ent on the left axis and L_in on a right twin axis, over M_ch.

    Parameters
    ----------
    band : pandas.DataFrame
        As for :func:`plot_band`, with rows for outputs ``V_ent`` [m/s] and ``L_in`` [m].
    paper : pandas.DataFrame, optional
        Columns ``M_ch`` [kg], ``output`` (``V_ent`` or ``L_in``) and ``value``.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
        The left (V_ent) axes; the twin is ``ax.figure.axes`` after it. One legend
        on ``ax`` lists both.
    """
    if paper is not None:
        _require(paper, ["M_ch", "output", "value"], "paper")
    left_color, right_color = sns.color_palette(n_colors=2)
    ax = plot_band(band, paper, output="V_ent", ax=ax, color=left_color)
    twin = ax.twinx()
    plot_band(band, paper, output="L_in", ax=twin, color=right_color)
    ax.set_ylabel(_label("V_ent"), color=left_color)
    twin.set_ylabel(_label("L_in"), color=right_color)
    handles, labels = ax.get_legend_handles_labels()
    more_handles, more_labels = twin.get_legend_handles_labels()
    twin.get_legend().remove()
    # below the axes: "best" on ax cannot see the twin's lines and markers
    ax.legend(handles + more_handles, labels + more_labels, loc="upper center",
              bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize="small", frameon=False)
    return ax


def plot_table1(table, ax=None, *, tolerance=0.07, clip=0.5):
    """Relative deviation of the model from the paper's Table 1, per quantity and row.

    Parameters
    ----------
    table : pandas.DataFrame
        Columns ``row`` (1..6), ``quantity`` (``L_in``, ``L_vopt``, ``L_ps``,
        ``L_v0``, ``L_tot``, ``T_ps``), ``paper``, ``model`` and ``rel_dev`` [-]
        (model / paper - 1, a fraction; drawn in percent). NaN rel_dev is dropped.
    ax : matplotlib.axes.Axes, optional
    tolerance : float, keyword-only
        Half-width of the shaded acceptance band [-] (default 7 %).
    clip : float, keyword-only
        Bars beyond +-clip [-] are cut at the edge and labelled with their value,
        so one outlier (row 4's L_in, about +900 %) does not flatten the rest.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(table, ["row", "quantity", "paper", "model", "rel_dev"], "table")
    if not (np.isfinite(tolerance) and np.isfinite(clip) and 0 < tolerance < clip):
        raise ValueError(f"need 0 < tolerance < clip, got tolerance={tolerance!r}, clip={clip!r}")
    data = table.assign(rel_dev=pd.to_numeric(table["rel_dev"], errors="coerce"))
    data = data[np.isfinite(data["rel_dev"])]
    if data.empty:
        raise ValueError("table has no finite rel_dev")
    data = data.assign(row=[f"row {r}" for r in data["row"]],
                       shown=100 * data["rel_dev"].clip(-clip, clip))
    present = list(pd.unique(data["quantity"]))
    order = [q for q in TABLE1_QUANTITIES if q in present] + \
            [q for q in present if q not in TABLE1_QUANTITIES]
    hue_order = list(pd.unique(data.sort_values("row")["row"]))
    ax = _new_ax(ax)
    ax.axhspan(-100 * tolerance, 100 * tolerance, color="tab:green", alpha=0.15,
               label=f"±{100 * tolerance:g} % tolerance")
    sns.barplot(data=data, x="quantity", y="shown", hue="row", order=order,
                hue_order=hue_order, errorbar=None, ax=ax)
    _label_clipped(ax, data, order, hue_order, clip)
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_ylim(-105 * clip, 105 * clip)
    ax.set_xlabel("Table 1 quantity")
    ax.set_ylabel("relative deviation, model vs paper [%]")
    ax.legend(loc="best", fontsize="small", ncol=2)
    return ax


def _label_clipped(ax, data, order, hue_order, clip):
    """Write the true value on each Table 1 bar cut at +-clip."""
    true = data.set_index(["quantity", "row"])["rel_dev"]
    true = true[~true.index.duplicated()]
    for patch, quantity, row in _bars(ax, order, hue_order):
        value = true.get((quantity, row), np.nan)
        if abs(value) > clip:
            ax.annotate(f"{100 * value:+.0f} %", (patch.get_x() + patch.get_width() / 2,
                        patch.get_height()), ha="center", va="bottom" if value > 0 else "top",
                        fontsize="x-small", rotation=90)


# ---------------------------------------------------------------- file output

def save_figure(ax, path):
    """Write the figure holding ``ax`` to ``path`` as a PNG at 120 dpi, tight layout.

    The only function of this module that touches files; the report layer calls it.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    path : str or os.PathLike
        Target file; its parent folder is created if needed.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    figure = getattr(ax, "figure", None)
    if figure is None:
        raise TypeError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(path, dpi=120, format="png")
    return path
