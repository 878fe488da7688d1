"""What the figure modules share: units for labels, input checks, new axes, file output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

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

_FIGSIZE = (6.4, 4.8)  # size of a figure made when ax is None [in]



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
    if not np.isfinite(pd.to_numeric(rows["value"], errors="coerce")).any():
        raise ValueError(f"{name} has no finite value among the {'/'.join(kinds)} rows of "
                         f"output {output!r}: nothing to draw")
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


def _error_bars(ax, order, hue_order, conf):
    """Draw ``conf[(category, hue level)]`` (a half-width) on each bar of a seaborn
    barplot on ``ax``; missing or non-finite half-widths draw nothing."""
    for patch, category, level in _bars(ax, order, hue_order):
        half = conf.get((category, level), np.nan)
        if np.isfinite(half):
            ax.errorbar(patch.get_x() + patch.get_width() / 2, patch.get_height(),
                        yerr=half, color="k", capsize=3, linewidth=1)


def _finite(series, name):
    """Finite values of ``series`` as floats; ValueError when none is left."""
    values = pd.to_numeric(series, errors="coerce").astype(float)
    values = values[np.isfinite(values)]
    if values.empty:
        raise ValueError(f"column {name!r} has no finite values")
    return values


def save_figure(ax, path):
    """Write the figure holding ``ax`` to ``path`` as a PNG at 120 dpi, tight layout.

    The only function of this package that touches files; the report layer calls it.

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
