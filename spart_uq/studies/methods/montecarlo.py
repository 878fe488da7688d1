"""Method 'montecarlo': independent draws (random, streamed) or a Latin hypercube."""
from __future__ import annotations

from . import Method


def design(study):
    """The LHS unit design, or None: random rows are drawn on demand by the workers."""
    if study.settings["sampling"] == "lhs":
        from ...probability.sampling import lhs_design
        return lhs_design(len(study.names), study.settings["N"], seed=study.seed)
    return None


def run(study, result, opts):
    from . import _common
    _common.run_chunked(study, result, opts, design(study), analyse)


def analyse(study, folder, ev):
    import numpy as np

    from . import _common
    # several scenarios reuse one design (run j takes row j % n_design): a row's
    # runs across the scenarios are one independent unit
    clusters = np.arange(ev.n_runs) % ev.n_design if len(study.scenarios) > 1 else None
    tables = _common.analyse_variant(study, folder, ev, clusters=clusters)
    from ._rsa import rsa_table
    rsa = rsa_table(study, folder, ev.n_chunks)   # the events' regional sensitivity
    if rsa is not None:
        tables["rsa"] = rsa
    return tables


def report(result):
    """Its sections of report.md and report.html (:func:`..sections.montecarlo_report`)."""
    from ..sections import montecarlo_report
    return montecarlo_report(result)


def findings(result):
    """Its Findings (:func:`..sections.montecarlo_findings`)."""
    from ..sections import montecarlo_findings
    return montecarlo_findings(result)


def parse(raw, study):
    """``[posterior]``: see :func:`._posterior.parse`."""
    from . import _posterior
    return _posterior.parse(raw, study)


METHOD = Method(
    name="montecarlo",
    defaults={"N": 10000, "sampling": "random", "conf_level": 0.95},
    design_keys=("N", "sampling", "posterior"),
    sections=("posterior",),
    choices={"sampling": ("random", "lhs")},
    run=run, report=report, findings=findings, parse=parse)
