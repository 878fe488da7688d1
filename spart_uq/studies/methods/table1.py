"""Method 'table1': the paper's Table 1 beside the model (see :mod:`..table1`)."""
from __future__ import annotations

from . import Method


def run(study, result, opts):
    from ..table1 import run_table1
    run_table1(study, result)


METHOD = Method(name="table1", defaults={}, run=run, chunked=False)
