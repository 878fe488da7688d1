"""The Gauss-Legendre tables of the collocation are the same bits on every machine."""
import numpy as np
import pytest

from spart_uq.numerics.integrate import gauss_collocation, legendre_gauss

# Stored bits of the tiers' tables (spin_down.SPIN_TIERS use 5 and 6 nodes): a
# node that moves by one ulp changes every collocated spin-down and the kernels'
# generated constants, so it must fail here first.
GOLDEN = {
    5: (['-0x1.cff6ce0533a69p-1', '-0x1.13b23fd99b705p-1', '0x0.0p+0',
         '0x1.13b23fd99b705p-1', '0x1.cff6ce0533a69p-1'],
        ['0x1.e539ec36e0389p-3', '0x1.ea1da25ae415bp-2', '0x1.23456789abcdfp-1',
         '0x1.ea1da25ae415bp-2', '0x1.e539ec36e0389p-3']),
    6: (['-0x1.dd6ca4e80a01ep-1', '-0x1.528a09655c95fp-1', '-0x1.e8b12d03675c6p-3',
         '0x1.e8b12d03675c6p-3', '0x1.528a09655c95fp-1', '0x1.dd6ca4e80a01ep-1'],
        ['0x1.5edf601e2dbfdp-3', '0x1.716b7b5794c1cp-2', '0x1.df24d499545e8p-2',
         '0x1.df24d499545e8p-2', '0x1.716b7b5794c1cp-2', '0x1.5edf601e2dbfdp-3']),
}


@pytest.mark.parametrize("s", sorted(GOLDEN))
def test_tables_are_the_stored_bits(s):
    x, w = legendre_gauss(s)
    assert [v.hex() for v in x] == GOLDEN[s][0]
    assert [v.hex() for v in w] == GOLDEN[s][1]


@pytest.mark.parametrize("s", range(1, 13))
def test_nodes_and_weights_are_gauss_legendre(s):
    x, w = legendre_gauss(s)
    X, W = np.polynomial.legendre.leggauss(s)
    np.testing.assert_allclose(x, X, rtol=0, atol=4e-16)
    np.testing.assert_allclose(w, W, rtol=0, atol=1e-15)
    # exact for polynomials of degree 2s - 1
    for deg in range(2 * s):
        exact = 0.0 if deg % 2 else 2.0 / (deg + 1)
        assert abs(np.sum(w * x**deg) - exact) < 1e-14


def test_collocation_integrates_the_basis_exactly():
    c, A, b = gauss_collocation(5)
    for deg in range(5):   # A integrates polynomials of degree < s exactly
        np.testing.assert_allclose(A @ c**deg, c ** (deg + 1) / (deg + 1), atol=1e-15)
    np.testing.assert_allclose(b.sum(), 1.0, atol=1e-15)
