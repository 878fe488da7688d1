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


@pytest.mark.parametrize("a2,a1,a0,root", [
    # three well-separated roots, the largest near -Delta's scale; the closed form is off
    # in its last few digits, Newton's two steps settle it (a third changes no bit).
    # Stored from this code (the largest of np.roots agrees to 1e-13)
    (936.2388812093001, 290347.1394526674, 29819623.185264315, -268.5556489322334),
    (2172.705149031578, 1568330.8945190988, 376074543.38729966, -650.2118934836952),
    (2004.9169704153694, 1337186.3624890242, 296648919.5866836, -611.9353260084127),
    (1814.1405030052852, 1094798.5900563775, 219776720.17555472, -557.1069145577197),
])
def test_the_polished_largest_root_of_three_separate_ones(a2, a1, a0, root):
    r = closed([a2], [a1], [a0])
    assert abs(r[0] - root) <= 4e-15 * abs(root)
    assert closed([a2], [a1], [a0], polish=3)[0] == r[0]      # settled
    assert max(np.roots([1.0, a2, a1, a0]).real) == pytest.approx(root, rel=1e-13)
