"""runner.count_values: each value's count over the chunks, from the Arrow arrays, and
the status table built on it (methods._common.status_counts)."""
from __future__ import annotations

import pandas as pd
import pytest

from spart_uq.runner import ExecutionError, count_values, iter_chunks, store
from spart_uq.studies.methods._common import status_counts

STATUSES = ["ok", "no stop", "non-finite"]


def stored(tmp_path, chunks):
    """Chunks 0.. of ``chunks`` stored in ``tmp_path``: a list of labels as a category
    column of STATUSES, a tuple as plain strings, a Categorical as it is."""
    store.chunks_dir(tmp_path).mkdir()
    for i, labels in enumerate(chunks):
        col = (labels if isinstance(labels, pd.Categorical) else
               pd.Series(list(labels), dtype=object) if isinstance(labels, tuple) else
               pd.Categorical(labels, categories=STATUSES))
        store.store_chunk(tmp_path, i, pd.DataFrame({"status": col, "x": range(len(labels))}))
    return tmp_path


def test_the_counts_of_categories_strings_and_a_chunk_of_other_categories(tmp_path):
    chunks = [["ok", "ok", "no stop", "ok"],
              ["non-finite", "ok"],
              ("no stop", "no stop", "ok"),            # plain strings, no dictionary
              pd.Categorical(["no stop", "ok", "ok"], categories=["no stop", "ok"])]
    folder = stored(tmp_path, chunks)
    counts = count_values(folder, 4, "status", verify=True)
    assert counts == {"ok": 7, "no stop": 4, "non-finite": 1}
    # the same as pandas over the whole column
    whole = pd.concat([df["status"].astype(str)
                       for df in iter_chunks(folder, 4, columns=["status"])]).value_counts()
    assert counts == whole.to_dict()
    # a category that never occurs is left out; the values come in the dictionary's order
    assert list(count_values(folder, 1, "status")) == ["ok", "no stop"]
    assert count_values(folder, 4, "x") == {0: 4, 1: 4, 2: 3, 3: 1}


def test_status_counts_most_frequent_first_ties_in_category_order(tmp_path):
    folder = stored(tmp_path, [["non-finite", "ok", "no stop", "no stop"], ["ok"]])
    table = status_counts(folder, 2)
    assert table.to_dict("list") == {"status": ["ok", "no stop", "non-finite"],
                                     "count": [2, 2, 1]}


def test_a_missing_chunk_or_column_is_named(tmp_path):
    folder = stored(tmp_path, [["ok"]])
    with pytest.raises(ExecutionError, match="1 of 2 chunks missing"):
        count_values(folder, 2, "status")
    with pytest.raises(ValueError, match=r"columns \['nope'\] not in"):
        count_values(folder, 1, "nope")
