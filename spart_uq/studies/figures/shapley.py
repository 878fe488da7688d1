"""Figure of the Shapley effects: one bar per input with its interval."""

from __future__ import annotations

import pandas as pd
import seaborn as sns

from ._common import _error_bars, _new_ax, _require, _select

_INDEX_COLUMNS = ["output", "parameter", "index", "value", "conf"]


def plot_shapley(indices, output, ax=None, *, compare=None):
    """Bars of the Shapley effects (``index == 'Sh'``) of one output, with error bars.

    Parameters
    ----------
    indices : pandas.DataFrame
        Tidy indices with columns ``output``, ``parameter``, ``index``, ``value`` [-]
        and ``conf`` [-] (half-width of the interval; NaN draws no error bar).
    output : str
        Which output's rows to draw.
    ax : matplotlib.axes.Axes, optional
    compare : pandas.DataFrame, optional
        Other Shapley effects of the same inputs (e.g. with independent inputs),
        drawn as a second bar per input, labelled by its ``label`` column.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require(indices, _INDEX_COLUMNS, "indices")
    rows = _select(indices, output, ["Sh"]).assign(label="Shapley effect")
    if compare is not None:
        _require(compare, _INDEX_COLUMNS + ["label"], "compare")
        rows = pd.concat([rows, _select(compare, output, ["Sh"], "compare")],
                         ignore_index=True)
    order = list(pd.unique(rows["parameter"]))
    hue_order = list(pd.unique(rows["label"]))
    ax = _new_ax(ax)
    sns.barplot(data=rows, x="parameter", y="value", hue="label", order=order,
                hue_order=hue_order, errorbar=None, ax=ax)
    conf = rows.set_index(["parameter", "label"])["conf"].astype(float)
    _error_bars(ax, order, hue_order, conf)
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xlabel("input")
    ax.set_ylabel("Shapley effect [-] (share of Var)")
    ax.set_title(f"Shapley effects of {output}")
    if len(hue_order) < 2 and ax.get_legend() is not None:
        ax.get_legend().remove()
    return ax
