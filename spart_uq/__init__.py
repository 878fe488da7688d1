"""spart_uq: uncertainty quantification for the penetration depth of a spinning,
rocket-assisted soil penetrator (SPART).

Layers, each importing only those above it in this list:

1. :mod:`spart_uq.model` -- the paper's physics, pure NumPy.
2. :mod:`spart_uq.numerics` -- the vectorised mission solver, :func:`simulate`.
3. :mod:`spart_uq.probability` -- distributions, samplers, SALib wrappers, spin gain.
4. :mod:`spart_uq.runner` -- chunked, resumable, parallel batch execution.
5. :mod:`spart_uq.studies` -- study files, tables, figures and reports.
6. :mod:`spart_uq.terminal` -- the ``spart-uq`` command line.
"""
__version__ = "0.1.0"
__all__ = ["simulate", "spin_gain", "run_study", "check_study", "load_study", "parse_study",
           "StudyResult", "StudyError", "ExecutionError", "StaleRunError"]

#: The exceptions a caller may catch, each with a one-line message for the user
#: (the command line prints it and exits 2):
#: StudyError (a ValueError) -- a study file that cannot be run, "FILE: section.key: ...";
#: ExecutionError (a RuntimeError) -- a run that cannot be carried out (a folder that
#: cannot be written, a worker that died twice on a chunk, an unreachable scheduler);
#: StaleRunError (an ExecutionError) -- an output folder that holds another study's runs.
_ERRORS = {"StudyError": "studies.config", "ExecutionError": "runner.errors",
           "StaleRunError": "runner.errors"}


def __getattr__(name):
    # Everything loads on first use, so `import spart_uq` (and the command line's
    # start, `--help`, and a Ctrl-C then) stays light.
    if name == "simulate":
        from .numerics import simulate
        return simulate
    if name == "spin_gain":
        from .probability import spin_gain
        return spin_gain
    if name in ("run_study", "check_study", "load_study", "parse_study", "StudyResult"):
        from . import studies
        return getattr(studies, name)
    if name in _ERRORS:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_ERRORS[name]}"), name)
    raise AttributeError(f"module 'spart_uq' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
