"""integrate._cubic_root_closed keeps a Newton step only where it lowers |f|: at a
double root f' vanishes with f, and the quotient of two rounding errors threw a
root found to 1e-7 a long way off ((V + 4)^2 (V + 26) gave -3.66)."""
from __future__ import annotations

import numpy as np
import pytest

from spart_uq.numerics import integrate


def closed(a2, a1, a0, polish=2):
    return integrate._cubic_root_closed(*(np.asarray(v, dtype=float) for v in (a2, a1, a0)),
                                        polish=polish)


def residual(r, a2, a1, a0):
    return np.abs(((r + a2) * r + a1) * r + a0)


@pytest.mark.parametrize("double,simple", [(-4.0, -26.0), (-1.5, -300.0), (2.0, -7.0)])
def test_a_double_root_above_the_simple_one_stays_found(double, simple):
    # (V - double)^2 (V - simple): the largest root is the double one
    a2 = -(2 * double + simple)
    a1 = double * double + 2 * double * simple
    a0 = -double * double * simple
    for polish in (0, 1, 2, 5):
        r = closed([a2], [a1], [a0], polish=polish)
        assert abs(r[0] - double) < 1e-6 * max(1.0, abs(double)), (polish, r)


def test_polishing_never_raises_the_residual():
    rng = np.random.default_rng(7)
    roots = rng.uniform(-50, 50, size=(3, 2000))
    roots[1, :500] = roots[0, :500]          # a quarter with a double root
    a2 = -roots.sum(axis=0)
    a1 = roots[0] * roots[1] + roots[0] * roots[2] + roots[1] * roots[2]
    a0 = -roots.prod(axis=0)
    f = [residual(closed(a2, a1, a0, polish=k), a2, a1, a0) for k in range(4)]
    for before, after in zip(f, f[1:]):
        assert np.all(after <= before)


def test_a_simple_root_is_polished_to_rounding():
    # V^3 - 2: the closed form is close; the kept steps reach 2^(1/3) to an ulp
    r = closed([0.0], [0.0], [-2.0])
    assert r[0] == pytest.approx(2.0 ** (1.0 / 3.0), rel=2e-16)
