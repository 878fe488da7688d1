"""simulate's pairing of pandas Series inputs, pinned where the mutation run left survivors.

Written from mutation testing (docs/mutation.md, fourth session, target
``numerics --only simulate.py integrate.py thrust.py``): the numerics tests pass
arrays and DataFrames, so simulate's Series path (the index it keeps, the message
where two indexes differ) was seen by no test.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate


def test_series_of_one_index_give_that_index():
    idx = pd.Index([10, 20, 30], name="test")
    out = simulate({"M0": pd.Series([300.0, 450.0, 533.0], index=idx),
                    "V_ent": pd.Series([300.0, 320.0, 280.2], index=idx),
                    "F0": pd.Series([26000.0], index=[7]),         # length 1: broadcast
                    "B": 11.5})
    pd.testing.assert_index_equal(out.index, idx)
    ref = simulate({"M0": np.array([300.0, 450.0, 533.0]), "V_ent": np.array([300.0, 320.0, 280.2]),
                    "F0": 26000.0, "B": 11.5})
    np.testing.assert_array_equal(out["L_tot"].to_numpy(), ref["L_tot"].to_numpy())
    assert simulate({"M0": np.array([300.0, 450.0])}).index.equals(pd.RangeIndex(2))
    one = simulate({"M0": pd.Series([300.0, 450.0], index=["a", "b"]), "V_ent": [300.0, 320.0]})
    pd.testing.assert_index_equal(one.index, pd.Index(["a", "b"]))       # one Series alone


@pytest.mark.parametrize("third", [False, True])
def test_series_of_other_indexes_are_refused_whole(third):
    a = pd.Series([300.0, 450.0], index=[0, 1])
    b = pd.Series([300.0, 320.0], index=[0, 1] if third else [1, 0])
    inputs = {"M0": a, "V_ent": b}
    if third:       # the first two agree: the third is named beside the first
        inputs["F0"] = pd.Series([26000.0, 27000.0], index=[5, 6])
    with pytest.raises(ValueError) as e:
        simulate(inputs)
    other = "F0" if third else "V_ent"
    assert str(e.value) == (f"inputs 'M0' and {other!r} are pandas Series with different indexes; "
                            "values are paired by position, so align them first (or pass one "
                            "DataFrame)")


@pytest.mark.parametrize("s", [1, 2, 3, 5, 8])
def test_legendre_gauss_is_numpy_s_leggauss_in_order(s):
    from spart_uq.numerics.integrate import legendre_gauss
    x, w = legendre_gauss(s)
    ref_x, ref_w = np.polynomial.legendre.leggauss(s)
    assert x.dtype == w.dtype == np.float64 and x.shape == w.shape == (s,)
    assert (np.diff(x) > 0).all()                     # ascending, as numpy's
    np.testing.assert_allclose(x, ref_x, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(w, ref_w, rtol=1e-13)


def test_log1p_ratio_at_0_and_minus_1_without_a_warning():
    import warnings

    from spart_uq.numerics.integrate import log1p_ratio
    z = np.array([0.0, -1.0, 1e-300, -0.5, 3.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = log1p_ratio(z)                   # 0/0 at 0 (the limit, 1); log(0) at -1
    np.testing.assert_allclose(out, [1.0, np.inf, 1.0, -2 * np.log(0.5), np.log(4.0) / 3],
                               rtol=1e-15)
    assert log1p_ratio(np.array([0, 3])).dtype == np.float64          # integers
    np.testing.assert_allclose(log1p_ratio([0, 3]), [1.0, np.log(4.0) / 3], rtol=1e-15)
