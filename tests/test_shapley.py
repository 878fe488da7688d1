"""Tests of spart_uq.probability.shapley against closed forms (Song et al. 2016's estimator)."""

import itertools

import numpy as np
import pandas as pd
import pytest

from spart_uq.probability.dependence import make_copula, pearson_to_spearman
from spart_uq.probability.distributions import Distribution
from spart_uq.probability.shapley import (ShapleyDesign, analyze, shapley_effects,
                                          shapley_weights)

NAMES = ["x1", "x2", "x3"]


def linear_gaussian_closed_form(beta, sd, rho):
    """Iooss & Prieur (2019), Sec. 3.1: Y = beta.X, X ~ N(0, Sigma), corr(X2, X3) = rho."""
    b1, b2, b3 = np.asarray(beta) * np.asarray(sd)
    var = b1**2 + b2**2 + b3**2 + 2 * rho * b2 * b3
    sh = [b1**2,
          b2**2 + rho * b2 * b3 + rho**2 * (b3**2 - b2**2) / 2,
          b3**2 + rho * b2 * b3 + rho**2 * (b2**2 - b3**2) / 2]
    return np.array(sh) / var


def exact_costs(beta, Sigma):
    """c(J) = E[Var(Y | X_-J)] of the linear Gaussian model for every subset mask."""
    d = len(beta)
    c = np.zeros(2 ** d)
    for mask in range(1, 2 ** d):
        J = [i for i in range(d) if mask >> i & 1]
        K = [i for i in range(d) if not mask >> i & 1]
        S = Sigma[np.ix_(J, J)]
        if K:
            S = S - Sigma[np.ix_(J, K)] @ np.linalg.solve(Sigma[np.ix_(K, K)], Sigma[np.ix_(K, J)])
        c[mask] = beta[J] @ S @ beta[J]
    return c


def linear_model(beta, sd, rho):
    dists = [Distribution("normal", (0.0, s)) for s in sd]
    cop = make_copula(NAMES, spearman={"x2,x3": float(pearson_to_spearman(rho))})
    return dists, cop


@pytest.mark.parametrize("rho", [-0.6, 0.0, 0.5, 0.9])
def test_weights_on_exact_costs_give_the_published_closed_form(rho):
    beta, sd = np.array([1.0, 1.0, 1.0]), np.array([1.0, 1.0, 2.0])
    Sigma = np.diag(sd) @ np.array([[1, 0, 0], [0, 1, rho], [0, rho, 1]]) @ np.diag(sd)
    c = exact_costs(beta, Sigma)
    np.testing.assert_allclose(shapley_weights(3) @ c / c[-1],
                               linear_gaussian_closed_form(beta, sd, rho), atol=1e-14)


def test_weights_are_the_shapley_value_of_all_permutations():
    # Brute force over the d! orders of a random cost: Sh_i = mean of marginal costs.
    d, rng = 4, np.random.default_rng(0)
    c = np.r_[0.0, rng.random(2 ** d - 1)]
    brute = np.zeros(d)
    for order in itertools.permutations(range(d)):
        mask = 0
        for i in order:
            brute[i] += c[mask | 1 << i] - c[mask]
            mask |= 1 << i
    np.testing.assert_allclose(shapley_weights(d) @ c, brute / 24, atol=1e-14)


@pytest.fixture(scope="module")
def correlated():
    beta, sd, rho = np.array([1.0, 1.0, 1.0]), np.array([1.0, 1.0, 2.0]), 0.5
    dists, cop = linear_model(beta, sd, rho)
    res = shapley_effects(lambda X: X @ beta, dists, names=NAMES, corr=cop.corr,
                          n_outer=8192, seed=7)
    return res, linear_gaussian_closed_form(beta, sd, rho)


def test_linear_gaussian_correlated_inputs_match_closed_form(correlated):
    res, exact = correlated   # exact = (0.125, 0.296875, 0.578125)
    np.testing.assert_allclose(exact, [0.125, 0.296875, 0.578125], atol=1e-15)
    assert np.all(np.abs(res.Sh[0] - exact) < 2.5 * res.conf[0])
    assert np.all(res.conf[0] < 0.012)


def test_linear_gaussian_golden_numbers(correlated):
    # Pinned values of this seed's estimate (they move if the estimator or its
    # streams change): the design, the inner variances and the weights.
    res, _ = correlated
    np.testing.assert_allclose(res.Sh[0], GOLDEN_SH, atol=1e-10)
    np.testing.assert_allclose(res.conf[0], GOLDEN_CONF, atol=1e-10)


GOLDEN_SH = [0.12789377100599775, 0.29479092579243227, 0.5773153032015699]
GOLDEN_CONF = [0.0076704892333323916, 0.004892736657170605, 0.00631126794618031]


def test_effects_and_every_replicate_sum_to_one(correlated):
    res, _ = correlated
    np.testing.assert_allclose(res.Sh.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(res.resamples.sum(axis=2), 1.0, atol=1e-12)


def ishigami(X, a=7.0, b=0.1):
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def test_independent_inputs_lie_between_first_and_total_order():
    # Ishigami (a = 7, b = 0.1) on U(-pi, pi)^3: S1 = (0.3139, 0.4424, 0),
    # ST = (0.5576, 0.4424, 0.2437); its only interaction (x1, x3) is split in
    # half, so Sh = (0.4358, 0.4424, 0.1218).
    S1, ST = np.array([0.3139, 0.4424, 0.0]), np.array([0.5576, 0.4424, 0.2437])
    exact = S1 + np.array([0.2437, 0.0, 0.2437]) / 2
    dists = [Distribution("uniform", (-np.pi, np.pi))] * 3
    res = shapley_effects(ishigami, dists, names=NAMES, n_outer=8192, seed=11)
    sh, conf = res.Sh[0], res.conf[0]
    assert np.all(np.abs(sh - exact) < 2.5 * conf)
    # x2 has no interaction, so S1 = Sh = ST there: the bracket holds up to the noise.
    assert np.all(S1 - 2.5 * conf <= sh) and np.all(sh <= ST + 2.5 * conf)
    assert sh[0] > S1[0] + 0.05 and sh[2] < ST[2] - 0.05   # strictly inside where x1, x3 interact


def test_design_rows_are_chunk_independent():
    des = ShapleyDesign(make_copula(NAMES, spearman={"x1,x3": 0.6}).corr, 50, 3, 70, 3)
    full = des.rows(0, des.n_rows)
    assert full.shape == (70 + 6 * 150, 3)
    for a, b in [(0, 1), (69, 71), (65, 400), (219, 220), (900, des.n_rows)]:
        np.testing.assert_array_equal(des.rows(a, b), full[a:b])


def test_inner_draws_share_the_fixed_coordinates():
    des = ShapleyDesign(np.eye(3), 10, 3, 10, 0)
    block = des.block(0b101).reshape(10, 3, 3)    # x1 and x3 vary, x2 is held
    assert np.all(block[:, :, 1] == block[:, :1, 1])
    assert np.all(np.ptp(block[:, :, 0], axis=1) > 0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(Y=np.zeros(5)), "Y: must have"),
    (dict(Y=np.full(970, np.nan)), "970 values are NaN"),
    (dict(num_resamples=1), "num_resamples: must be an integer >= 2"),
    (dict(conf_level=1.0), "conf_level: must be a number in (0, 1)"),
    (dict(names=["a"]), "names: 1 names for a design of 3"),
    (dict(outputs=["a", "b"]), "outputs: 2 names for 1"),
])
def test_analyze_bad_input(kwargs, message):
    des = ShapleyDesign(np.eye(3), 50, 3, 70, 3)
    args = dict(names=NAMES, Y=np.arange(des.n_rows, dtype=float))
    args.update(kwargs)
    with pytest.raises(ValueError) as e:
        analyze(des, args.pop("names"), args.pop("Y"), **args)
    assert message in str(e.value)


def test_design_bad_input():
    with pytest.raises(ValueError, match="n_inner: must be an integer >= 2"):
        ShapleyDesign(np.eye(2), 10, 1, 10, 0)


def _table(values, conf, label=None):
    df = pd.DataFrame({"output": "Y", "parameter": NAMES, "parameter_2": None, "index": "Sh",
                       "value": values, "conf": conf})
    return df if label is None else df.assign(label=label)


def test_plot_shapley_bars_and_error_bars():
    from spart_uq.studies.figures import plot_shapley
    ax = plot_shapley(_table([0.2, 0.3, 0.5], [0.01, np.nan, 0.02]), "Y")
    heights = sorted(p.get_height() for p in ax.containers[0])
    np.testing.assert_allclose(heights, [0.2, 0.3, 0.5])
    assert len(ax.lines) >= 2   # two error bars (NaN draws none) and the zero line
    assert ax.get_title() == "Shapley effects of Y"
    ax = plot_shapley(_table([0.2, 0.3, 0.5], [0.01] * 3), "Y",
                      compare=_table([0.25, 0.25, 0.5], [0.01] * 3, label="independent"))
    from matplotlib.container import BarContainer, ErrorbarContainer
    kinds = [type(c) for c in ax.containers]
    assert kinds.count(BarContainer) == 2 and kinds.count(ErrorbarContainer) == 6
    assert ax.get_legend() is not None


def test_plot_shapley_bad_input():
    from spart_uq.studies.figures import plot_shapley
    with pytest.raises(ValueError, match="no Sh rows for output 'Z'"):
        plot_shapley(_table([0.2, 0.3, 0.5], [0.01] * 3), "Z")
    with pytest.raises(TypeError, match="must be a pandas.DataFrame"):
        plot_shapley([1, 2], "Y")
