"""Figures of events, reliability and design: inside/outside CDFs, design curves, FORM.

Each function takes tidy data and an optional ``ax`` and returns the ``ax``
(see :mod:`spart_uq.studies.figures`); none writes files.
"""
from __future__ import annotations

import numpy as np

from ._common import _label, _new_ax, _require


def plot_event_cdfs(data, parameter, event, ax=None):
    """Empirical CDFs of an input over the runs inside and outside an event.

    Parameters
    ----------
    data : DataFrame -- one row per run, with columns ``parameter`` (input values)
        and ``event`` (its 0/1 indicator; NaN rows are left out).
    parameter, event : str -- the column names.
    ax : matplotlib Axes, optional.

    A wide gap between the two curves marks an input that decides the event
    (Monte Carlo filtering; the KS distance is the largest vertical gap).
    """
    _require(data, [parameter, event], "data")
    ax = _new_ax(ax)
    flag = data[event].to_numpy(float)
    x = data[parameter].to_numpy(float)
    for inside, label, style in ((1.0, "inside", "-"), (0.0, "outside", "--")):
        v = np.sort(x[flag == inside])
        if v.size:
            ax.step(v, np.arange(1, v.size + 1) / v.size, style, where="post",
                    label=f"{label} {event} (n = {v.size})")
    ax.set_xlabel(_label(parameter))
    ax.set_ylabel("CDF [-]")
    ax.set_ylim(0, 1)
    ax.legend(fontsize="small")
    return ax


def plot_design_curve(curve, target, *, required=None, variable="value", ax=None):
    """P(success) against the design variable, with its interval band and the target.

    Parameters
    ----------
    curve : DataFrame -- columns value, p, low, high, and optionally variant (one
        curve each).
    target : float -- the required probability, drawn as a horizontal line.
    required : DataFrame, optional -- columns value (and variant): marked on the curve.
    variable : str -- the design variable's name, for the axis label.
    ax : matplotlib Axes, optional.
    """
    _require(curve, ["value", "p", "low", "high"], "curve")
    ax = _new_ax(ax)
    groups = (curve.groupby("variant", sort=False) if "variant" in curve
              else [("", curve)])
    for name, c in groups:
        line, = ax.plot(c["value"], c["p"], marker=".", label=name or None)
        ax.fill_between(c["value"], c["low"], c["high"], color=line.get_color(), alpha=0.25,
                        linewidth=0)
        if required is not None:
            r = required[required["variant"] == name] if "variant" in required else required
            for v in r["value"]:
                if np.isfinite(v):
                    ax.axvline(v, color=line.get_color(), linestyle=":", linewidth=1)
    ax.axhline(target, color="k", linestyle="--", linewidth=1, label=f"target {target:g}")
    ax.set_xlabel(_label(variable))
    ax.set_ylabel("P(success) [-]")
    ax.legend(fontsize="small")
    return ax


def plot_importance(design_point, ax=None):
    """FORM's importance factors alpha^2 of each input, as horizontal bars."""
    _require(design_point, ["parameter", "importance"], "design_point")
    ax = _new_ax(ax)
    d = design_point.sort_values("importance")
    ax.barh(d["parameter"], d["importance"])
    ax.set_xlabel("importance alpha² [-]")
    ax.set_xlim(0, 1)
    return ax
