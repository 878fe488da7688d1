"""Figures of the Monte Carlo spread: depth distributions and the spin gain G."""

from __future__ import annotations

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from ._common import _finite, _label, _new_ax, _require

_HEXBIN_ROWS = 20_000  # above this many points plot_gain_vs_inputs bins them
_FIGURE_CELLS = 1000   # resolution of a thinned curve, per axis (a figure is ~800 px wide)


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
    depths = {label: _finite(samples[c], c).to_numpy() for c, label in names.items()}
    long = pd.DataFrame({"depth": np.concatenate(list(depths.values())),
                         "design": np.repeat(list(depths), [v.size for v in depths.values()])})
    ax = _new_ax(ax)
    sns.histplot(data=long, x="depth", hue="design", hue_order=list(names.values()),
                 stat="density", common_norm=False, element="step", ax=ax)
    # A KDE needs a spread in every group; without one show the histograms only.
    if all(np.ptp(v) > 0 for v in depths.values()):
        for (label, values), colour in zip(depths.items(), sns.color_palette()):
            _binned_kde(values, ax, colour)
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
    x, y = _ecdf_corners(G.to_numpy())
    ax.plot(100 * x, y, label=f"ECDF of G (n = {G.size})")
    ax.axvspan(100 * lo, 100 * hi, color="tab:green", alpha=0.2,
               label=f"P({100 * lo:g}–{100 * hi:g} %) = {p_band:.3f}")
    ax.axvline(0.0, color="k", linestyle="--", linewidth=1, label=f"P(G < 0) = {p_neg:.3f}")
    ax.set_xlabel("spin gain G [%]")
    ax.set_ylabel("cumulative proportion [-]")
    ax.legend(loc="best")
    return ax


def _ecdf_corners(values, cells=2 * _FIGURE_CELLS):
    """Points (x, F(x)) of the ECDF of ``values`` that redraw it, joined by
    straight lines, to within ``1/cells`` of either axis' span.

    seaborn's ecdfplot draws every step, which is slow at 10^5 values and shows
    nothing more; thinned steps render as a thick, ragged line.  Of each run of sorted values
    in one (x, y) cell only the last is kept, and the smallest value, where the
    curve leaves (min, 0).
    """
    x = np.sort(values)
    y = np.arange(1, x.size + 1) / x.size
    if x.size > 2 * cells:
        span = (x[-1] - x[0]) or 1.0
        cx, cy = np.floor((x - x[0]) / span * cells), np.floor(y * cells)
        keep = np.append((cx[1:] != cx[:-1]) | (cy[1:] != cy[:-1]), True)
        keep[0] = True  # the smallest value: where the curve leaves 0
        x, y = x[keep], y[keep]
    return np.insert(x, 0, x[0]), np.insert(y, 0, 0.0)


def _binned_kde(values, ax, colour, cells=_FIGURE_CELLS):
    """seaborn's KDE of ``values`` (Scott's bandwidth, as ``histplot(kde=True)``)
    drawn from their histogram in ``cells`` bins instead of from every value.

    The bins are far narrower than the bandwidth, so the curve is the same to
    the eye (tests/test_figures_fast.py bounds the difference), without
    evaluating a kernel per value on the grid.
    """
    counts, edges = np.histogram(values, bins=cells)
    centres, keep = (edges[:-1] + edges[1:]) / 2, counts > 0
    # scipy's bandwidth is factor x the weighted sd; Scott's factor for n values
    # (from the weights it would take the effective n of the bins instead)
    sns.kdeplot(x=centres[keep], weights=counts[keep], bw_method=values.size ** -0.2,
                cut=0, color=colour, ax=ax)  # cut=0: within the data, as histplot's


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

