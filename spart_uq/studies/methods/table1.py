"""Method 'table1': the paper's Table 1 beside the model (see :mod:`..table1`)."""
from __future__ import annotations

from . import Method


def run(study, result, opts):
    from ..table1 import run_table1
    run_table1(study, result)


def report(result):
    """Its sections of report.md and report.html (:func:`..sections.table1_report`)."""
    from ..sections import table1_report
    return table1_report(result)


def findings(result):
    """Its Findings (:func:`..sections.table1_findings`)."""
    from ..sections import table1_findings
    return table1_findings(result)


METHOD = Method(name="table1", defaults={}, run=run, chunked=False, report=report,
                findings=findings)
