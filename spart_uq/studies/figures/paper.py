"""Figures against the paper: bands over M_ch (Figs. 1 and 2) and Table 1's deviations."""

from __future__ import annotations

import numbers

import numpy as np
import pandas as pd
import seaborn as sns

from ._common import TABLE1_QUANTITIES, _bars, _label, _new_ax, _require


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
    if not np.isfinite(pd.to_numeric(rows["q50"], errors="coerce")).any():
        raise ValueError(f"band has no finite q50 for output {output!r}: nothing to draw")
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
    if not all(isinstance(v, numbers.Real) and not isinstance(v, bool)
               for v in (tolerance, clip)) \
            or not (np.isfinite(tolerance) and np.isfinite(clip) and 0 < tolerance < clip):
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

