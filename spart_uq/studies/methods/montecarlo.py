"""Method 'montecarlo': independent draws (random, streamed) or a Latin hypercube."""
from __future__ import annotations

from . import Method


def design(study):
    """The LHS unit design, or None: random rows are drawn on demand by the workers.

    With ``[dependence]`` the LHS points are correlated here (random rows by
    the workers, :class:`~spart_uq.studies.evaluate.Evaluator`).
    """
    if study.settings["sampling"] == "lhs":
        from ...probability.sampling import lhs_design
        u = lhs_design(len(study.names), study.settings["N"], seed=study.seed)
        return u if study.dependence is None else study.dependence.correlate(u)
    return None


def run(study, result, opts):
    from . import _common
    _common.run_chunked(study, result, opts, _common.timed_design(result, design, study),
                        analyse)


def analyse(study, folder, ev):
    import numpy as np

    from . import _common
    # several scenarios reuse one design (run j takes row j % n_design): a row's
    # runs across the scenarios are one independent unit
    clusters = np.arange(ev.n_runs) % ev.n_design if len(study.scenarios) > 1 else None
    from ..given_data import input_names
    extra = study.settings["analysis"] or study.dependence is not None
    tables = _common.analyse_variant(study, folder, ev, clusters=clusters,
                                     indices=_dependent_tables if extra else None,
                                     columns=input_names(study) if extra else ())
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


def _dependent_tables(study, data):
    """The given-data indices (``analysis``) and the realised rank correlations."""
    from .. import given_data
    return given_data.tables(study, data)


def parse(raw, study):
    """``[posterior]`` (:func:`._posterior.parse`); given-data indices take one scenario."""
    from . import _posterior
    s = _posterior.parse(raw, study)
    if s["analysis"] and len(study.scenarios) > 1:
        raise ValueError("montecarlo.analysis: given-data indices take one scenario (the "
                         "scenarios share the inputs' draws); use [scenario] row")
    return s


METHOD = Method(
    name="montecarlo",
    defaults={"N": 10000, "sampling": "random", "conf_level": 0.95, "analysis": [],
              "given_data_rows": 4096, "num_resamples": 20},
    design_keys=("N", "sampling", "posterior"),
    sections=("posterior",),
    choices={"sampling": ("random", "lhs"), "analysis": ("delta", "pawn", "rbd_fast")},
    ranges={"num_resamples": (2, None), "given_data_rows": (50, None)},
    run=run, report=report, findings=findings, parse=parse)
