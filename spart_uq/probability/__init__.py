"""Uncertainty layer: distributions, samplers, SALib wrappers, spin gain.

One module per method, SALib-style: ``sobol_analysis.analyze(problem, Y)``.
"""

from . import sobol_analysis
from .sobol_analysis import SobolResult, to_salib_dict

__all__ = ["SobolResult", "sobol_analysis", "to_salib_dict"]
