"""Figures of the Monte Carlo spread: depth distributions and the spin gain G."""

from __future__ import annotations

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from ._common import _finite, _label, _new_ax, _require

_HEXBIN_ROWS = 20_000  # above this many points plot_gain_vs_inputs bins them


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
        Rows with a NaN in any of the three are dropped.  Points that repeat
        (the same inputs under several scenarios, or a Morris grid) are drawn
        once, coloured by their mean G: drawn one over another, only the last
        would show.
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
    if "G" in (x, y):
        raise ValueError("x and y must name input columns; G is the colour")
    data = samples[[x, y, "G"]].apply(pd.to_numeric, errors="coerce")
    data = data[np.isfinite(data).all(axis=1)]
    if data.empty:
        raise ValueError(f"samples has no row with finite {x!r}, {y!r} and 'G'")
    if data.duplicated([x, y]).any():
        data = data.groupby([x, y], as_index=False, sort=False)["G"].mean()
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

