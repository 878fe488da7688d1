"""Layer 5 -- studies: TOML study files, the run pipeline, tables, figures and reports.

Names load on first use (a worker that evaluates chunks imports only
:mod:`spart_uq.studies.evaluate`).
"""
import importlib

_NAMES = {"Study": "config", "StudyError": "config", "load_study": "config",
          "parse_study": "config", "StudyResult": "run", "run_study": "run",
          "check_study": "run"}
__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
