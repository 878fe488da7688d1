"""Evaluator.for_chunk: a worker gets only the design rows its chunk reads (issue 18)."""
from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq.studies.config import load_study
from spart_uq.studies.methods._common import evaluator

STUDY = Path(__file__).resolve().parent / "studies" / "ishigami_sobol.toml"


@pytest.fixture(scope="module")
def task():
    """37 design rows over two scenarios in chunks of 10: chunk 3 (runs 30-39) spans
    the end of the first scenario and the start of the second."""
    study = load_study(STUDY)
    _, mdl, gain = study.variants[0]
    design = np.random.default_rng(5).random((37, 3))
    return evaluator(study, mdl, gain, study.scenarios * 2, design, 37, 10)


def test_each_chunk_of_the_sliced_task_is_the_whole_tasks(task):
    for i in range(task.n_chunks):
        pd.testing.assert_frame_equal(task.for_chunk(i)(i), task(i))


def test_the_slice_holds_the_rows_the_chunk_reads(task):
    part = task.for_chunk(1)
    assert (part.design_start, part.design.shape) == (10, (10, 3))
    np.testing.assert_array_equal(part.design, task.design[10:20])
    last = task.for_chunk(7)                 # runs 70-73: rows 33-36 of the second scenario
    assert (last.design_start, last.design.shape) == (33, (4, 3))
    across = task.for_chunk(3)               # rows 30-36, then 0-2: all of them
    assert (across.design_start, across.design.shape) == (0, (37, 3))
    assert len(pickle.dumps(part)) < len(pickle.dumps(task)) - 200


def test_a_task_without_a_design_is_sent_whole(task):
    from dataclasses import replace
    plain = replace(task, design=None)
    assert plain.for_chunk(2) is plain


@pytest.mark.parametrize("i", [-1, 8, 80])
def test_a_chunk_past_the_last_is_refused_by_name(task, i):
    # 74 runs in chunks of 10: chunks 0 to 7
    for call in (task, task.for_chunk, task.table):
        with pytest.raises(IndexError, match=rf"chunk {i}: this task's chunks are 0 to 7"):
            call(i)
