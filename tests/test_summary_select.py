"""One selection for a large summary's quantiles and their order-statistic
intervals (analysis._select, issue 18): numpy's quantiles bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

from spart_uq.probability import analysis
from spart_uq.probability.analysis import BOOTSTRAP_MAX, summarize

QS = {"q05": 0.05, "q50": 0.5, "q95": 0.95}
Z95 = 1.959963984540054


@pytest.mark.parametrize("n", [2, 3, 7, 20, 21, 101, 1000, 4097])
@pytest.mark.parametrize("ties", [False, True])
def test_the_selected_quantiles_are_numpys_and_the_ranks_are_order_statistics(n, ties):
    rng = np.random.default_rng(n)
    v = rng.integers(0, 5, n).astype(float) if ties else rng.lognormal(0, 2, n)
    ranks = analysis._order_ranks(n, QS, Z95)
    got, s = analysis._select(v, list(QS.values()), ranks)
    want = np.quantile(v, list(QS.values()))
    assert got.tobytes() == want.tobytes()
    order = np.sort(v)
    for lo, hi in ranks.values():
        assert (s[lo], s[hi]) == (order[lo], order[hi])


def test_quantiles_at_other_levels_too():
    v = np.random.default_rng(9).normal(size=999)
    qs = [0.0, 0.01, 0.25, 1 / 3, 0.5, 0.75, 0.999]
    got, _ = analysis._select(v, qs, {})
    assert got.tobytes() == np.quantile(v, qs).tobytes()


def test_a_large_summary_is_numpys_quantiles_and_the_order_statistics():
    v = np.random.default_rng(3).gamma(2.0, 30.0, BOOTSTRAP_MAX + 2001)
    s = summarize(v, output="L_tot").set_index("statistic")
    np.testing.assert_array_equal(s.loc[list(QS), "value"].to_numpy(float),
                                  np.quantile(v, list(QS.values())))
    order = np.sort(v)
    for k, (lo, hi) in analysis._order_ranks(v.size, QS, Z95).items():
        assert (s.loc[k, "low"], s.loc[k, "high"]) == (order[lo], order[hi])
    # the interval helper on its own still selects for itself
    point = {"mean": v.mean(), "sd": v.std(ddof=1), **dict(zip(QS, np.quantile(v, [.05, .5, .95])))}
    alone = analysis._asymptotic(v, QS, Z95, point)
    assert all(alone[k] == (s.loc[k, "low"], s.loc[k, "high"]) for k in QS)


def test_dense_levels_take_numpys_branch_above_a_half():
    # numpy's lerp is b - diff (1 - t) from t = 0.5 on, a + diff t below; the two
    # differ in the last bit at a few of these levels, so the branch is seen
    v = np.random.default_rng(12).lognormal(0, 2, 1001)
    qs = list(np.linspace(0.0, 0.9999, 4001))
    got, _ = analysis._select(v, qs, {})
    assert got.tobytes() == np.quantile(v, qs).tobytes()
    n, q = v.size, np.asarray(qs)
    below = np.floor((n - 1) * q)
    a, b = np.sort(v)[below.astype(int)], np.sort(v)[below.astype(int) + 1]
    assert ((a + (b - a) * ((n - 1) * q - below)) != got).sum() >= 1   # the test can tell
