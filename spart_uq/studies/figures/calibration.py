"""Figures of a calibration: corner plot, traces, posterior predictive check, marginals.

Each takes tidy data and an ``ax`` (or, for the many-panel figures, ``axes`` or
a ``fig``), draws, and returns it; nothing here writes files (the report layer
calls :func:`~._common.save_figure`).
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ._common import UNITS, _new_ax, _require

PRIOR_COLOR, POST_COLOR = "0.6", "C0"


def _label(name):
    unit = UNITS.get(name, UNITS.get(name.removeprefix("sigma_"), ""))
    return f"{name} [{unit}]" if unit else name


def panel_axes(n, *, ncols=3, size=3.0):
    """A pyplot-free figure with n panels; returns the list of its Axes."""
    nrows = -(-n // ncols)
    cols = min(n, ncols)
    fig = Figure(figsize=(size * cols, 0.8 * size * nrows))
    return [fig.add_subplot(nrows, cols, i + 1) for i in range(n)]


def plot_corner(posterior, names, prior=None, *, fig=None):
    """Corner plot of the posterior draws (blue) over prior draws (grey).

    Parameters
    ----------
    posterior : DataFrame -- one row per draw, a column per name.
    names : sequence of str -- the parameters.
    prior : DataFrame, optional -- prior draws, same columns.
    fig : matplotlib Figure, optional.

    Returns
    -------
    matplotlib Figure
    """
    import corner
    _require(posterior, list(names), "posterior")
    d = len(names)
    fig = fig or Figure(figsize=(2.0 * d + 1, 2.0 * d + 1))
    post = posterior[list(names)].to_numpy(float)
    lo, hi = np.quantile(post, 0.001, axis=0), np.quantile(post, 0.999, axis=0)
    if prior is not None:
        pr = prior[list(names)].to_numpy(float)
        lo = np.minimum(lo, np.quantile(pr, 0.005, axis=0))
        hi = np.maximum(hi, np.quantile(pr, 0.995, axis=0))
    span = [(a, b) if b > a else (a - 0.5, b + 0.5) for a, b in zip(lo, hi)]
    kw = dict(labels=[_label(n) for n in names], range=span, plot_datapoints=False,
              fill_contours=False, levels=(0.5, 0.9), smooth=1.0)
    if prior is not None:
        corner.corner(pr, fig=fig, color=PRIOR_COLOR, plot_density=False, **kw)
    corner.corner(post, fig=fig, color=POST_COLOR, **kw)
    return fig


def plot_traces(positions, names, burn, *, axes=None, max_walkers=16):
    """Trace of each parameter: the first ``max_walkers`` walkers over the steps, the
    burn-in shaded.  ``positions`` is (steps, walkers, d)."""
    positions = np.asarray(positions, float)
    if positions.ndim != 3 or positions.shape[2] != len(names):
        raise ValueError(f"positions: must be (steps, walkers, {len(names)}); "
                         f"got {positions.shape}")
    axes = axes or panel_axes(len(names), ncols=2, size=4.0)
    for j, (name, ax) in enumerate(zip(names, axes)):
        ax.plot(positions[:, :max_walkers, j], lw=0.4, alpha=0.6)
        ax.axvspan(0, burn, color="0.85", zorder=0)
        ax.set(xlabel="step", ylabel=_label(name))
    return axes


def plot_predictive(predictive, output, *, ax=None):
    """Observed against posterior predictive mean for each test, with 90 % bands
    (model plus measurement noise), and the 1:1 line.

    ``predictive``: columns output, test, observed, mean, q05, q95 (predictive.csv).
    """
    _require(predictive, ["output", "test", "observed", "mean", "q05", "q95"], "predictive")
    df = predictive[predictive["output"] == output]
    if df.empty:
        raise ValueError(f"output: no predictive rows for {output!r}")
    ax = _new_ax(ax)
    ax.errorbar(df["mean"], df["observed"], xerr=[df["mean"] - df["q05"], df["q95"] - df["mean"]],
                fmt="o", ms=4, capsize=2, color=POST_COLOR, label="test: 90 % predictive band")
    lo = np.nanmin(df[["q05", "observed"]].to_numpy())
    hi = np.nanmax(df[["q95", "observed"]].to_numpy())
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, ls="--", label="observed = predicted")
    for t, x, y in zip(df["test"], df["mean"], df["observed"]):
        ax.annotate(str(t), (x, y), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set(xlabel=f"posterior predictive {_label(output)}", ylabel=f"observed {_label(output)}")
    ax.legend(fontsize=7)
    return ax


def plot_marginals(posterior, prior, names, *, axes=None):
    """Prior (grey) and posterior (blue) density of each parameter, as histograms."""
    _require(posterior, list(names), "posterior")
    _require(prior, list(names), "prior")
    axes = axes or panel_axes(len(names))
    for name, ax in zip(names, axes):
        pr, po = prior[name].to_numpy(float), posterior[name].to_numpy(float)
        lo, hi = np.quantile(np.concatenate([pr, po]), [0.001, 0.999])
        bins = np.linspace(lo, hi, 60) if hi > lo else 10
        ax.hist(pr, bins=bins, density=True, color=PRIOR_COLOR, alpha=0.6, label="prior")
        ax.hist(po, bins=bins, density=True, color=POST_COLOR, alpha=0.7, label="posterior")
        ax.set(xlabel=_label(name), yticks=[])
    axes[0].legend(fontsize=7)
    return axes
