"""store.chunk_table: which of a task's two ways of making chunk i the pools use."""
from __future__ import annotations

import pandas as pd
import pyarrow as pa

from spart_uq.runner import store


class Both:
    """A task that makes chunk i as a DataFrame (call) or as Arrow (``table``)."""

    def __call__(self, i):
        return pd.DataFrame({"run": [i], "way": ["call"]})

    def table(self, i):
        return pa.table({"run": [i], "way": ["table"]})


def test_a_task_with_a_table_method_gives_its_table_of_that_chunk():
    got = store.chunk_table(Both(), 7)
    assert isinstance(got, pa.Table)
    assert got.to_pydict() == {"run": [7], "way": ["table"]}


def test_a_plain_task_is_called_with_the_chunk():
    got = store.chunk_table(lambda i: pd.DataFrame({"run": [i]}), 3)
    pd.testing.assert_frame_equal(got, pd.DataFrame({"run": [3]}))


def test_a_table_that_is_not_callable_is_not_the_way():
    class Flagged:
        table = "not a method"

        def __call__(self, i):
            return pd.DataFrame({"run": [i]})

    pd.testing.assert_frame_equal(store.chunk_table(Flagged(), 2), pd.DataFrame({"run": [2]}))
