"""Figures of the global sensitivity analyses: Sobol' S1/ST, S2, convergence, Morris."""

from __future__ import annotations

import numpy as np
import pandas as pd
import seaborn as sns

from ._common import UNITS, _error_bars, _new_ax, _require, _select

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
    _error_bars(ax, order, hue_order, conf)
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


_SUPERSCRIPT = str.maketrans("-0123456789",
                             "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _power_of_two(value, _position=None):
    """A log2 axis's tick label, 2 with its exponent in Unicode superscripts: matplotlib's
    own labels are mathtext, whose parser costs more than drawing the rest of the axis."""
    exponent = np.log2(value) if value > 0 else np.nan
    if np.isfinite(exponent) and exponent == round(exponent):
        return "2" + str(int(round(exponent))).translate(_SUPERSCRIPT)
    return f"{value:g}"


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
    ax.xaxis.set_major_formatter(_power_of_two)
    sns.move_legend(ax, "upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                    fontsize="small")      # outside: the curves fill the plot
    ax.set_xlabel("base sample size N [-]")
    ax.set_ylabel("Sobol' index [-]")
    ax.set_title(f"convergence of the Sobol' indices of {output}")
    return ax

