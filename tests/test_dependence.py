"""Tests of spart_uq.probability.dependence: the Gaussian copula of correlated inputs."""

import numpy as np
import pytest
from scipy import stats

from spart_uq.probability.dependence import (make_copula, pearson_to_spearman,
                                             rank_correlation, spearman_to_pearson)

NAMES = ["F0", "B", "mu0"]


def test_spearman_to_pearson_closed_form_and_inverse():
    # rho = 2 sin(pi r_s / 6): 0.5 -> 2 sin(pi/12) = 0.5176380902050415; 1 -> 1; 0.7 pinned.
    np.testing.assert_allclose(spearman_to_pearson([0.0, 0.5, 1.0, -1.0]),
                               [0.0, 0.5176380902050415, 1.0, -1.0], rtol=0, atol=1e-15)
    assert spearman_to_pearson(0.7) == pytest.approx(0.7167358990906005, abs=1e-15)
    r = np.linspace(-0.99, 0.99, 23)
    np.testing.assert_allclose(pearson_to_spearman(spearman_to_pearson(r)), r, atol=1e-14)


def test_normal_scores_rank_correlation_matches_conversion():
    # For bivariate normal scores with Pearson rho, the population Spearman
    # correlation is (6/pi) arcsin(rho/2); at n = 2e5 its standard error is
    # about (1 - r^2) / sqrt(n) = 0.0011, so 0.006 is > 5 of them.
    cop = make_copula(NAMES, spearman={"F0,B": 0.7, "B,mu0": -0.3})
    u = np.random.default_rng(1).random((200_000, 3))
    realised = rank_correlation(cop.correlate(u))
    np.testing.assert_allclose(realised, cop.spearman, atol=0.006)


def test_correlate_keeps_uniform_marginals_and_independent_columns():
    cop = make_copula(NAMES, spearman={"F0,B": 0.7})
    u = np.random.default_rng(2).random((50_000, 3))
    v = cop.correlate(u)
    for j in range(3):
        assert stats.kstest(v[:, j], "uniform").pvalue > 1e-3
    np.testing.assert_array_equal(v[:, 2], u[:, 2])  # mu0 is in no pair: bit for bit
    np.testing.assert_allclose(v[:, 0], u[:, 0], atol=1e-12)  # first of the Cholesky block


def test_correlate_golden_values():
    # Pinned: Phi(L Phi^-1(u)) for three fixed points (numbers move if the copula does).
    cop = make_copula(NAMES, spearman={"F0,B": 0.7})
    u = np.random.default_rng(5).random((3, 3))
    expected = [[0.80500292, 0.88934429, 0.51532556],
                [0.28580138, 0.06341794, 0.38336888],
                [0.40847321, 0.089125, 0.04875771]]
    np.testing.assert_allclose(cop.correlate(u), expected, atol=5e-9)


def test_matrix_form_equals_pairs_form():
    a = make_copula(NAMES, spearman={"B,F0": 0.6, "mu0,F0": 0.2})
    b = make_copula(NAMES, matrix=[[1, 0.2, 0.6], [0.2, 1, 0], [0.6, 0, 1]],
                    matrix_names=["F0", "mu0", "B"])
    np.testing.assert_array_equal(a.spearman, b.spearman)
    np.testing.assert_array_equal(a.chol, b.chol)
    assert a.pairs == [("F0", "B", 0.6), ("F0", "mu0", 0.2)]
    assert a.dependent == ("F0", "B", "mu0")


def test_conditional_law_matches_regression_formula():
    cop = make_copula(["a", "b", "c", "d"], spearman={"a,b": 0.5, "b,c": 0.4, "a,d": -0.3})
    R = cop.corr
    A, C, keep = cop.conditional([1, 3])
    np.testing.assert_array_equal(keep, [0, 2])
    Rkk, Rkv, Rvv = R[np.ix_(keep, keep)], R[np.ix_(keep, [1, 3])], R[np.ix_([1, 3], [1, 3])]
    np.testing.assert_allclose(A, (np.linalg.inv(Rkk) @ Rkv).T, atol=1e-14)
    np.testing.assert_allclose(C @ C.T, Rvv - Rkv.T @ np.linalg.inv(Rkk) @ Rkv, atol=1e-14)
    A0, C0, keep0 = cop.conditional([0, 1, 2, 3])   # nothing given: the marginal law
    assert A0.shape == (4, 0) and keep0.size == 0
    np.testing.assert_allclose(C0 @ C0.T, R, atol=1e-14)


@pytest.mark.parametrize("kwargs, message", [
    ({"spearman": {"F0,G": 0.5}}, "'G' is not an uncertain input"),
    ({"spearman": {"F0,B": 1.2}}, "must lie in [-1, 1]; got 1.2"),
    ({"spearman": {"F0,B": -1.01}}, "must lie in [-1, 1]"),
    ({"spearman": {"F0,B": 1.0}}, 'the pair "F0,B = 1" makes one input a function'),
    ({"spearman": {"F0,B": 0.9, "F0,mu0": 0.9, "B,mu0": -0.9}},
     "rank correlations of F0, B, mu0 (F0,B = 0.9, F0,mu0 = 0.9, B,mu0 = -0.9) are not "
     "consistent"),
    ({"spearman": {"F0,B": 0.5, "B,F0": 0.5}}, "given twice"),
    ({"spearman": {"F0,F0": 0.5}}, "with itself"),
    ({"spearman": {"F0": 0.5}}, "two input names with a comma"),
    ({"spearman": {"F0,B": "high"}}, "must be a finite number"),
    ({"spearman": {}}, "must be a table of pairs"),
    ({"matrix": [[1, 0.5], [0.4, 1]], "matrix_names": ["F0", "B"]}, "not symmetric at F0, B"),
    ({"matrix": [[1, 0.5], [0.5, 0.9]], "matrix_names": ["F0", "B"]}, "diagonal must be 1"),
    ({"matrix": [[1, 0.5], [0.5, 1]]}, "names: missing"),
    ({"matrix": [[1, 0.5]], "matrix_names": ["F0", "B"]}, "2 x 2 list of rows"),
    ({}, "give either 'spearman'"),
])
def test_bad_dependence_is_named(kwargs, message):
    with pytest.raises((ValueError, TypeError)) as e:
        make_copula(NAMES, **kwargs)
    assert message in str(e.value)
    assert str(e.value).startswith("dependence")


def test_correlate_checks_shape():
    cop = make_copula(NAMES, spearman={"F0,B": 0.7})
    with pytest.raises(ValueError, match=r"u: must have shape \(n, 3\)"):
        cop.correlate(np.zeros((4, 2)))
