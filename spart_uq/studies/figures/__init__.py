"""Figures of the uncertainty studies: depth spread, spin gain, sensitivity, bands.

By subject: :mod:`.spread` (depth distributions, spin gain), :mod:`.sensitivity`
(Sobol', Morris, convergence), :mod:`.paper` (bands over M_ch, Table 1); what
they share (units, checks, :func:`save_figure`) is in :mod:`._common`.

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

from ._common import TABLE1_QUANTITIES, UNITS, save_figure
from .paper import plot_band, plot_fig1, plot_table1
from .sensitivity import plot_convergence, plot_morris, plot_s2_heatmap, plot_sobol_indices
from .shapley import plot_shapley
from .spread import plot_depth_distributions, plot_gain_ecdf, plot_gain_vs_inputs

__all__ = [
    "UNITS", "TABLE1_QUANTITIES", "plot_depth_distributions", "plot_gain_ecdf", "plot_sobol_indices",
    "plot_s2_heatmap", "plot_morris", "plot_convergence", "plot_gain_vs_inputs",
    "plot_band", "plot_fig1", "plot_table1", "save_figure", "plot_shapley",
]
