"""Layer 3 -- uncertainty: distributions, samplers, SALib wrappers, spin gain.

One module per method, SALib-style: ``sobol_analysis.analyze(problem, Y)``.
"""

from . import analysis, distributions, sampling, sobol_analysis
from .gain import spin_gain
from .sobol_analysis import SobolResult, to_salib_dict

__all__ = ["SobolResult", "analysis", "distributions", "sampling", "sobol_analysis",
           "spin_gain", "to_salib_dict"]
