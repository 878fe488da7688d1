"""Layer 3 -- uncertainty: distributions, samplers, SALib wrappers, spin gain.

One module per method, SALib-style: ``sobol_analysis.analyze(problem, Y)``.
Submodules load on first use, so that a worker process that only evaluates
the model does not pay for importing SALib and scipy.stats.
"""
import importlib

_SUBMODULES = ("analysis", "distributions", "gain", "sampling", "sobol_analysis")
_NAMES = {"spin_gain": "gain", "SobolResult": "sobol_analysis", "to_salib_dict": "sobol_analysis"}
__all__ = [*_SUBMODULES, *_NAMES]


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
