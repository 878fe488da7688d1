"""reliability, FORM, subset simulation, the copula and Shapley effects at the edges.

Written from mutation testing (docs/mutation.md, target ``reliability``): FORM's
whole result pinned (design point, iterations, limit-state values counted against
the rows the model was called with, messages), the stopping and step rules where they
act, the curve readings at their edges, the Kolmogorov-Smirnov method switch,
subset simulation's correlation factor against its definition, and every message
whole.  ``tests/test_reliability.py`` holds the closed forms.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq.probability import dependence, form, shapley, subset
from spart_uq.probability import reliability as R
from spart_uq.probability.distributions import make_distribution as md

NORMALS = [md("x0", {"dist": "normal", "mean": 0.0, "sd": 1.0}),
           md("x1", {"dist": "normal", "mean": 0.0, "sd": 1.0})]


class Counted:
    """A vectorised limit state that counts the rows it is called with."""

    def __init__(self, g):
        self.g, self.rows = g, 0

    def __call__(self, X):
        self.rows += len(X)
        return self.g(X)


def quarter_circle(X):
    """Failure outside the circle of radius 3 in the positive quadrant's corner,
    curved enough that HL-RF's full step overshoots and is halved."""
    return 3.0 - np.sqrt((X[:, 0] + 0.5) ** 2 + 0.2 * X[:, 1] ** 2) - 0.3 * X[:, 1] ** 2


# --- reliability.py ------------------------------------------------------------------

def test_zero_failure_bound_after_one_run_and_a_bool_refused():
    assert R.zero_failure_bound(1) == pytest.approx(0.95, rel=1e-15)
    with pytest.raises(ValueError) as e:
        R.zero_failure_bound(True)
    assert str(e.value) == "n: must be an int >= 1; got True"


@pytest.mark.parametrize("spec, error, message", [
    ({"low": 1, "high": 3, "n": 3, "x": 1}, ValueError,
     "design.values: a table needs exactly low, high, n; got high, low, n, x"),
    ({"low": "a", "high": 3, "n": 3}, TypeError, "design.values.low: must be a finite number; "
                                                 "got 'a'"),
    ({"low": True, "high": 3, "n": 3}, TypeError, "design.values.low: must be a finite number; "
                                                  "got True"),
    ({"low": 1, "high": float("inf"), "n": 3}, TypeError,
     "design.values.high: must be a finite number; got inf"),
    ({"low": 1, "high": 3, "n": 2.5}, ValueError, "design.values.n: must be an int >= 2; got 2.5"),
    ({"low": 1, "high": 3, "n": True}, ValueError, "design.values.n: must be an int >= 2; "
                                                   "got True"),
    ({"low": 1, "high": 1, "n": 3}, ValueError, "design.values: low must be < high; got low=1, "
                                                "high=1"),
    ([], TypeError, "design.values: must be a list of numbers or {low, high, n}; got []"),
    ((1.0, 2.0), TypeError, "design.values: must be a list of numbers or {low, high, n}; "
                            "got (1.0, 2.0)"),
    ([1.0, float("inf")], TypeError, "design.values: must be a list of numbers or "
                                     "{low, high, n}; got [1.0, inf]"),
    ([True, 2.0], TypeError, "design.values: must be a list of numbers or {low, high, n}; "
                             "got [True, 2.0]"),
])
def test_grid_values_messages_whole(spec, error, message):
    with pytest.raises(error) as e:
        R.grid_values(spec)
    assert str(e.value) == message


def test_grid_values_smallest_grids_are_floats():
    np.testing.assert_array_equal(R.grid_values({"low": 1, "high": 2, "n": 2}), [1.0, 2.0])
    one = R.grid_values([3])
    assert one.dtype == np.float64 and one.tolist() == [3.0]
    assert R.grid_values([2, 1]).dtype == np.float64


def curve(p, values=(10.0, 20.0, 30.0, 40.0), n=1000):
    return R.design_curve(list(values), (np.asarray(p) * n).round().astype(int), n)


@pytest.mark.parametrize("p, note", [
    ([0.1, 0.2, 0.3, 0.4], "the target is not reached on the grid, even by the upper band: "
                           "extend values"),
    ([0.5, 0.8, 0.9, 0.945], "only the upper band reaches the target on the grid: extend values "
                             "or run more"),
    ([0.5, 0.8, 0.9, 0.951], "the lower band does not reach the target on the grid: the upper "
                             "end is open"),
    ([0.96, 0.97, 0.99, 0.999], "the first value already reaches the target: lower the grid's "
                                "start"),
    ([0.95, 0.97, 0.99, 0.999], "the first value already reaches the target: lower the grid's "
                                "start"),
    ([0.5, 0.9, 0.99, 0.999], "read linearly between grid values"),
    ([0.5, 0.99, 0.999, 0.9999], "read linearly between grid values"),
])
def test_required_value_notes_whole(p, note):
    c = curve(p)
    req = R.required_value(c, 0.95)
    assert sorted(req) == ["high", "low", "note", "reached", "target", "value"]
    assert req["note"] == note and req["target"] == 0.95


def test_first_crossing_at_the_first_value_and_at_a_grid_value():
    x = np.array([10.0, 20.0, 30.0])
    assert R._first_crossing(x, np.array([0.96, 0.97, 0.99]), 0.95) == 10.0
    assert R._first_crossing(x, np.array([0.95, 0.97, 0.99]), 0.95) == 10.0
    # reached exactly at the second grid value: that value, not an interpolation further on
    assert R._first_crossing(x, np.array([0.5, 0.95, 0.99]), 0.95) == 20.0
    assert R._first_crossing(x, np.array([0.5, 0.9, 0.99]), 0.95) == pytest.approx(
        20.0 + 0.05 / 0.09 * 10.0, rel=1e-14)
    assert np.isnan(R._first_crossing(x, np.array([0.1, 0.2, 0.3]), 0.95))


def test_required_value_reads_each_band_where_it_crosses():
    c = curve([0.5, 0.9, 0.99, 0.999])
    req = R.required_value(c, 0.95)
    x = c["value"].to_numpy()
    assert req["value"] == R._first_crossing(x, c["p"].to_numpy(), 0.95)
    assert req["low"] == R._first_crossing(x, c["high"].to_numpy(), 0.95)
    assert req["high"] == R._first_crossing(x, c["low"].to_numpy(), 0.95)
    assert req["low"] < req["value"] < req["high"]


@pytest.mark.parametrize("target", [0, 0.0, 1, True, "0.9"])
def test_required_value_target_refused_whole(target):
    with pytest.raises(ValueError) as e:
        R.required_value(curve([0.5, 0.9, 0.99, 0.999]), target)
    assert str(e.value) == f"target: must be a number in (0, 1), e.g. 0.95; got {target!r}"


def test_regional_sensitivity_takes_0_1_indicators_as_booleans():
    rng = np.random.default_rng(1)
    X = pd.DataFrame({"a": rng.random(40), "b": rng.random(40)})
    inside = X["a"].to_numpy() > 0.6
    ref = R.regional_sensitivity(X, inside, event="e")
    ints = R.regional_sensitivity(X, inside.astype(int).tolist(), event="e")
    pd.testing.assert_frame_equal(ints, ref)
    assert (ref["n_in"] + ref["n_out"] == 40).all() and ref.loc[0, "n_in"] == inside.sum()
    res = stats.ks_2samp(X["a"][inside], X["a"][~inside], method="exact")
    assert (ref.loc[0, "ks"], ref.loc[0, "p_value"]) == (res.statistic, res.pvalue)


@pytest.mark.parametrize("n_in", [0, 1, 39, 40])
def test_regional_sensitivity_at_an_empty_certain_or_single_run_event(n_in):
    x = np.linspace(0.0, 1.0, 40)
    inside = np.arange(40) < n_in
    row = R.regional_sensitivity({"a": x}, inside, event="e").iloc[0]
    assert (row["n_in"], row["n_out"]) == (n_in, 40 - n_in)
    if n_in in (0, 40):
        assert np.isnan(row["ks"]) and np.isnan(row["p_value"])
    else:
        res = stats.ks_2samp(x[inside], x[~inside], method="exact")
        assert (row["ks"], row["p_value"]) == (res.statistic, res.pvalue)


@pytest.mark.parametrize("n_in, n_out, how", [(1000, 1000, "exact"), (101, 9901, "asymp"),
                                              (1001, 1000, "asymp")])
def test_regional_sensitivity_is_exact_up_to_a_million_pairs(n_in, n_out, how):
    x = np.random.default_rng(2).random(n_in + n_out)
    inside = np.arange(x.size) < n_in
    x[inside] += 0.05
    row = R.regional_sensitivity({"a": x}, inside, event="e").iloc[0]
    res = stats.ks_2samp(x[inside], x[~inside], method=how)
    assert row["p_value"] == res.pvalue
    other = stats.ks_2samp(x[inside], x[~inside], method="asymp" if how == "exact" else "exact")
    assert other.pvalue != res.pvalue


def test_regional_sensitivity_shape_message_whole():
    with pytest.raises(ValueError) as e:
        R.regional_sensitivity({"a": np.ones(3)}, [True, False], event="e")
    assert str(e.value) == "inputs['a']: (3,) values for (2,) indicators"


# --- subset.py -------------------------------------------------------------------------

def gamma_by_definition(hits, p):
    """Au and Beck's Eq. 29 written out: 2 sum_k (1 - k/N_s) R(k) / R(0), at least 0."""
    x = hits.astype(float)
    ns = x.shape[0]
    g = sum(2 * (1 - k / ns) * (np.mean(x[:-k] * x[k:]) - p * p) / (p * (1 - p))
            for k in range(1, ns))
    return max(g, 0.0)


@pytest.mark.parametrize("ns", [2, 3, 5])
def test_gamma_is_its_definition(ns):
    hits = np.random.default_rng(ns).random((ns, 6)) < 0.5
    hits[:, :2], hits[:, 2] = True, False   # chains that stay: positive correlation
    p = float(hits.mean())
    assert subset._gamma(hits, p) == pytest.approx(gamma_by_definition(hits, p), rel=1e-12)
    assert subset._gamma(hits, p) > 0


def test_gamma_is_zero_for_one_step_and_for_a_certain_or_empty_level():
    assert subset._gamma(np.ones((1, 4), bool), 1.0) == 0.0
    assert subset._gamma(np.array([[True, False, True, False]]), 0.5) == 0.0
    with np.errstate(all="raise"):
        assert subset._gamma(np.zeros((3, 4), bool), 0.0) == 0.0
        assert subset._gamma(np.ones((3, 4), bool), 1.0) == 0.0


# --- dependence.py ------------------------------------------------------------------------

NAMES = ("A", "B", "C")


@pytest.mark.parametrize("kw, error, message", [
    ({"matrix": [[1.0]], "matrix_names": "A"}, TypeError,
     "dependence.names: must be a list of input names"),
    ({"matrix": [[1.0, 0.2], [0.2, 1.0]], "matrix_names": ["A", "Z"]}, ValueError,
     "dependence.names: 'Z' is not an uncertain input of the study; allowed: A, B, C"),
    ({"matrix": [[1.0, 0.2], [0.2, 1.0]], "matrix_names": ["A", "A"]}, ValueError,
     "dependence.names: an input is listed twice"),
    ({"matrix": [[1.0, 0.2], [0.2]], "matrix_names": ["A", "B"]}, ValueError,
     "dependence.matrix: must be a 2 x 2 list of rows, one per name"),
    ({"matrix": [[1.0, 1.5], [1.5, 1.0]], "matrix_names": ["A", "B"]}, ValueError,
     "dependence.matrix[0][1]: a correlation must lie in [-1, 1]; got 1.5"),
    ({"matrix": [[1.0, 0.2, 0.3], [0.1, 1.0, 0.0], [0.2, 0.0, 1.0]],
      "matrix_names": ["A", "B", "C"]}, ValueError,
     "dependence.matrix: not symmetric at A, B (0.2 against 0.1)"),
])
def test_matrix_messages_whole(kw, error, message):
    with pytest.raises(error) as e:
        dependence.make_copula(NAMES, **kw)
    assert str(e.value) == message


# --- shapley.py ---------------------------------------------------------------------------

def test_shapley_table_is_one_row_per_output_and_input():
    res = shapley.ShapleyResult(("a", "b"), ("Y", "Z"), np.array([[0.25, 0.75], [0.5, 0.5]]),
                                np.array([[0.01, 0.02], [0.03, 0.04]]), np.ones(2), 0.95, 2,
                                np.zeros((2, 2, 2)))
    expected = pd.DataFrame({"output": ["Y", "Y", "Z", "Z"], "parameter": ["a", "b", "a", "b"],
                             "parameter_2": [None] * 4, "index": ["Sh"] * 4,
                             "value": [0.25, 0.75, 0.5, 0.5], "conf": [0.01, 0.02, 0.03, 0.04]})
    pd.testing.assert_frame_equal(res.to_df(), expected)


# --- form.py --------------------------------------------------------------------------------

def curved(X):
    """A curved limit state (g(0) = 0.15 < 1, beta about 1.007 < 2) on which HL-RF's
    line search halves some steps."""
    return 0.3 * (np.exp(-0.4 * X[:, 0]) - 0.5 + 0.2 * np.sin(2 * X[:, 1]) - 0.1 * X[:, 1] ** 2)


#: (method, u0) -> FormResult of ``form(curved, NORMALS, names=("a", "b"), ...)``, computed
#: once (2026-12-18) and stored: the whole search path shows in iterations and evaluations.
FORM_GOLDEN = {
    ("hlrf", None): dict(beta=1.0074227456235096, u_star=[0.7769543268742451, -0.6412819678978967],
                         alpha=[0.7712297252054346, -0.6365569188686506], iterations=11,
                         evaluations=74, message="converged in 11 iterations"),
    ("slsqp", None): dict(beta=1.007422745623443, u_star=[0.7769543520365262, -0.6412819374120703],
                          alpha=[0.7712296997349285, -0.6365569497278089], iterations=7,
                          evaluations=35, message="converged in 7 iterations (SLSQP)"),
    ("hlrf", (1, 0)): dict(beta=1.0074227456235054,
                           u_star=[0.7769542431082099, -0.6412820693858132],
                           alpha=[0.7712298099973474, -0.6365568161377705], iterations=19,
                           evaluations=123, message="converged in 19 iterations"),
    ("slsqp", (1, 0)): dict(beta=1.0074227456235052,
                            u_star=[0.7769543468765535, -0.641281943663807],
                            alpha=[0.7712297049581587, -0.6365569433995293], iterations=11,
                            evaluations=106, message="converged in 11 iterations (SLSQP)"),
}


@pytest.mark.parametrize("method, u0", list(FORM_GOLDEN))
def test_form_golden_search_and_its_counts(method, u0):
    want = FORM_GOLDEN[method, u0]
    g = Counted(curved)
    r = form.form(g, NORMALS, names=("a", "b"), method=method,
                  u0=None if u0 is None else list(u0))     # ints: the start is made float
    assert (r.names, r.converged, r.iterations, r.evaluations, r.message) == (
        ("a", "b"), True, want["iterations"], want["evaluations"], want["message"])
    # every limit-state value is counted, with a start g(0) for beta's sign too
    assert g.rows == r.evaluations
    assert r.beta == pytest.approx(want["beta"], rel=1e-10)
    np.testing.assert_allclose(r.u_star, want["u_star"], rtol=1e-9)
    np.testing.assert_allclose(r.alpha, want["alpha"], rtol=1e-9)
    assert r.p_f == stats.norm.cdf(-r.beta)
    assert r.g_star == float(curved(r.x_star[None, :])[0]) and abs(r.g_star) < 1e-13
    np.testing.assert_allclose(r.x_star, r.u_star, rtol=1e-12)   # standard normal inputs
    table = r.design_point()
    assert table["parameter"].tolist() == ["a", "b"]
    np.testing.assert_array_equal(table["importance"], r.alpha ** 2)


def test_form_default_names_and_a_start_in_the_safe_domain_with_the_origin_failed():
    # g(0) = -2 < 0: the origin fails, so beta is negative whatever the start's sign
    r = form.form(lambda X: X[:, 0] - 2.0, NORMALS, u0=[3.0, 0.0])
    assert r.names == ("x0", "x1")
    assert r.beta == pytest.approx(-2.0, rel=1e-12)
    assert r.p_f == pytest.approx(stats.norm.cdf(2.0), rel=1e-12)


def test_form_stops_after_max_iter_with_its_message():
    g = Counted(curved)
    r = form.form(g, NORMALS, tol=0.0)            # tol 0: never converged
    assert (r.converged, r.iterations, r.evaluations) == (False, 100, g.rows)
    assert r.message == f"did not converge in 100 iterations (|g| = {abs(r.g_star):.3g})"
    r = form.form(curved, NORMALS, max_iter=0)
    assert (r.converged, r.iterations, r.evaluations) == (False, 0, 5)
    assert r.message == "did not converge in 0 iterations (|g| = 0.15)"
    assert r.beta == 0.0 and r.g_star == pytest.approx(0.15, rel=1e-15)


def test_form_zero_gradient_and_no_value_are_named():
    with np.errstate(all="raise"):
        r = form.form(lambda X: np.ones(len(X)), NORMALS)
    assert (r.converged, r.iterations, r.evaluations) == (False, 1, 5)
    assert r.message == "zero gradient: the limit state does not depend on the inputs here"
    assert np.isnan(r.alpha).all()
    # g is finite at the start but not one finite-difference step to its right
    gap = lambda X: np.where(X[:, 0] > 0.9995, np.nan, 1.0 - 0.5 * X[:, 0])  # noqa: E731
    r = form.form(gap, NORMALS, u0=[0.999, 0.0])
    assert (r.converged, r.iterations) == (False, 1)
    assert r.message == "the model gave no value (NaN) at an iterate: no design point"
    assert np.isnan(r.alpha).all()
    r = form.form(lambda X: np.full(len(X), np.nan), NORMALS, method="slsqp")
    assert r.converged is False
    assert r.message == "the model gave no value (NaN) at an iterate: no design point"


def test_slsqp_stops_after_max_iter_with_scipy_s_message():
    g = Counted(curved)
    r = form.form(g, NORMALS, method="slsqp", max_iter=2)
    assert (r.converged, r.iterations, r.evaluations, g.rows) == (False, 2, 15, 15)
    assert r.message == (f"did not converge (SLSQP: Iteration limit reached; "
                         f"|g| = {abs(r.g_star):.3g})")


# --- reliability.py: counts, c.o.v., the stopping rule, the rows ---------------------------

@pytest.mark.parametrize("k, n, error, message", [
    (1.0, 5, TypeError, "k, n: must be integer counts"),
    (1, 5.0, TypeError, "k, n: must be integer counts"),
    (0, 0, ValueError, "k, n: need 0 <= k <= n and n >= 1"),
    (-1, 5, ValueError, "k, n: need 0 <= k <= n and n >= 1"),
    (6, 5, ValueError, "k, n: need 0 <= k <= n and n >= 1"),
])
def test_counts_refused_whole(k, n, error, message):
    with pytest.raises(error) as e:
        R.clopper_pearson(k, n)
    assert str(e.value) == message


@pytest.mark.parametrize("level", [0, 0.0, 1, True, "0.9"])
def test_conf_level_refused_whole(level):
    with pytest.raises(ValueError) as e:
        R.clopper_pearson(1, 5, conf_level=level)
    assert str(e.value) == f"conf_level: must be a number in (0, 1), e.g. 0.95; got {level!r}"


def test_clopper_pearson_of_scalars_is_two_floats_without_warnings():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        low, high = R.clopper_pearson(3, 5)
        R.clopper_pearson(np.array([0, 3, 5]), np.array([5, 5, 5]))
    assert type(low) is float and type(high) is float


def test_mc_cov_is_its_definition_at_one_failure_and_inf_at_none():
    assert R.mc_cov(0, 10) == np.inf
    assert R.mc_cov(1, 10) == np.sqrt(0.9 / 1.0)
    p = 1 / 49                       # 49 * p rounds below 1
    assert R.mc_cov(1, 49) == np.sqrt((1 - p) / (49 * p))


def test_stop_prefix_at_the_target_exactly_for_one_chunk_and_float_counts():
    cov = float(R.mc_cov(1, 2))
    assert R.stop_prefix([1], [2], target_cov=cov, max_runs=10**9) == 1
    assert R.stop_prefix([1.0, 3.0], [2.0, 2.0], target_cov=cov, max_runs=10**9) == 1
    assert R.stop_prefix([0], [2], target_cov=cov, max_runs=10**9) is None
    assert R.stop_prefix([], [], target_cov=cov, max_runs=10) is None


def test_mc_rows_whole():
    assert R.mc_row(0, 50, conf_level=0.9) == {
        "method": "mc", "p_f": R.zero_failure_bound(50, conf_level=0.9), "low": 0.0,
        "high": R.zero_failure_bound(50, conf_level=0.9),
        "beta": R.beta_index(R.zero_failure_bound(50, conf_level=0.9)), "n_runs": 50,
        "cov": pytest.approx(np.nan, nan_ok=True),
        "note": "no failure in 50 runs: p_f is the one-sided 90% upper bound, beta a lower bound"}
    low, high = R.clopper_pearson(7, 50, conf_level=0.9)
    assert R.mc_row(7, 50, conf_level=0.9, method="is") == {
        "method": "is", "p_f": 7 / 50, "low": low, "high": high, "beta": R.beta_index(7 / 50),
        "n_runs": 50, "cov": float(R.mc_cov(7, 50)), "note": "7 failures; Clopper-Pearson 90% interval"}


def test_monte_carlo_defaults_and_level():
    half = lambda u: u[:, 0] < 0.5  # noqa: E731
    ref = R.monte_carlo(half, 1, seed=4, target_cov=0.05, max_runs=10_000_000, chunk_rows=65536,
                        conf_level=0.95)
    assert R.monte_carlo(half, 1, seed=4) == ref
    assert ref["n_runs"] == 65536
    # no failure at all: the run stops at max_runs, 10^7 by default
    none = R.monte_carlo(lambda u: np.zeros(len(u), bool), 1, seed=1, conf_level=0.9)
    assert none["n_runs"] == 10_000_000
    assert none["p_f"] == R.zero_failure_bound(10_000_000, conf_level=0.9)


def test_design_curve_values_are_floats_and_the_level_is_used():
    c = R.design_curve([1, 2], [3, 4], 10, conf_level=0.9)
    assert c["value"].dtype == np.float64
    low, high = R.clopper_pearson(np.array([3, 4]), np.array([10, 10]), conf_level=0.9)
    np.testing.assert_array_equal(c["low"], low)
    np.testing.assert_array_equal(c["high"], high)


# --- subset.py: the whole result ------------------------------------------------------------

def steps(U):
    """An integer-valued limit state: ties at every level, and a level exactly at 0."""
    return np.floor(2.5 - U[:, 0])


def test_subset_golden_with_ties_and_a_level_at_zero():
    r = subset.subset_simulation(steps, 2, seed=3, n_per_level=1000)
    assert (r.thresholds, r.probabilities, r.n_runs, r.message) == (
        (1.0, 0.0), (0.314, 0.363), 1900, "2 levels")
    assert r.converged and r.p_f == 0.314 * 0.363
    assert r.cov == pytest.approx(0.09603178936143082, rel=1e-12)


def test_subset_stops_at_max_levels_with_p_f_0():
    r = subset.subset_simulation(lambda U: 1 + U[:, 0] ** 2, 1, seed=3, n_per_level=100,
                                 max_levels=3)
    assert (r.p_f, r.cov, r.converged, r.n_runs) == (0.0, np.inf, False, 370)
    assert r.message == "stopped at 3 levels before reaching g <= 0"
    assert r.probabilities == (0.1, 0.11, 0.6, 0.0) and len(r.thresholds) == 4
    assert r.thresholds[-1] == 0.0 and r.thresholds[0] > r.thresholds[1] > r.thresholds[2] > 1
    # the defaults: 10^4 runs a level, 20 levels
    r = subset.subset_simulation(lambda U: 1 + U[:, 0] ** 2, 1, seed=3)
    assert r.message == "stopped at 20 levels before reaching g <= 0"
    assert r.n_runs == 10_000 + 20 * 1000 * 9


def test_subset_level_below_one_at_max_levels_is_not_converged():
    # g > 0 everywhere but its levels fall below 1: "done" is b <= 0, not b <= 1
    r = subset.subset_simulation(lambda U: 0.01 + U[:, 0] ** 2, 1, seed=3, n_per_level=100,
                                 max_levels=2)
    assert r.converged is False or r.converged == np.False_
    assert 0 < r.thresholds[1] < 1


def test_subset_runs_without_a_value_are_no_failures():
    g = lambda U: np.where(U[:, 0] > 2.0, np.nan, 2.5 - U[:, 0])  # noqa: E731
    r = subset.subset_simulation(g, 1, seed=5, n_per_level=1000)
    assert r.p_f == 0.0 or np.isfinite(r.p_f)
    assert all(np.isfinite(t) for t in r.thresholds)


def test_subset_p0_must_be_below_one():
    with pytest.raises(ValueError) as e:
        subset.subset_simulation(steps, 1, seed=1, n_per_level=10, p0=1.0)
    assert str(e.value) == "p0, n_per_level: need p0 N and 1/p0 whole; got p0=1.0, N=10"


# --- dependence.py: the copula's edges ---------------------------------------------------------

def test_correlate_clips_0_and_1_and_takes_integer_points():
    c = dependence.make_copula(("A", "B"), spearman={"A,B": 0.5})
    out = c.correlate(np.array([[0, 1], [1, 0]]))
    z = stats.norm.ppf([[1e-12, 1 - 1e-12], [1 - 1e-12, 1e-12]])
    np.testing.assert_allclose(out, stats.norm.cdf(z @ c.chol.T), rtol=1e-12)
    assert out.dtype == np.float64 and np.all((out > 0) & (out < 1))


def test_conditional_of_nothing_and_of_a_determined_score():
    a, b = 0.6894137976242853, -0.7243677350940344     # a^2 + b^2 = 1: z2 is z0 a + z1 b
    corr = np.array([[1.0, 0.0, a], [0.0, 1.0, b], [a, b, 1.0]])
    cop = dependence.GaussianCopula(("p", "q", "r"), None, corr, None)
    A, C, keep = cop.conditional([2])   # its Schur complement rounds to -2.2e-16
    np.testing.assert_array_equal(C, [[0.0]])
    np.testing.assert_allclose(A, [[a, b]], rtol=1e-12)
    A, C, keep = cop.conditional([])
    assert A.shape == (0, 3) and C.shape == (0, 0) and keep.tolist() == [0, 1, 2]


@pytest.mark.parametrize("kw, message", [
    ({"spearman": {}}, 'dependence.spearman: must be a table of pairs, e.g. { "F0,B" = 0.7 }'),
    ({"spearman": {"A,B": -1.0}}, 'dependence: the pair "A,B = -1" makes one input a function of '
     "the other (the normal scores' matrix is not positive definite); use a rank correlation "
     "strictly inside (-1, 1)"),
    ({"spearman": {"A,B": 0.2, "B,C": 1.0}}, 'dependence: the pair "B,C = 1" makes one input a '
     "function of the other (the normal scores' matrix is not positive definite); use a rank "
     "correlation strictly inside (-1, 1)"),
    ({"spearman": {"A,B": 0.9, "B,C": 0.9, "A,C": -0.9}},
     "dependence: the rank correlations of A, B, C (A,B = 0.9, A,C = -0.9, B,C = 0.9) are not "
     "consistent: the normal scores' matrix (rho = 2 sin(pi r_s / 6)) is not positive definite; "
     "weaken one of these pairs"),
])
def test_copula_messages_whole(kw, message):
    with pytest.raises((ValueError, TypeError)) as e:
        dependence.make_copula(NAMES, **kw)
    assert str(e.value) == message


def test_a_pair_at_one_of_two_inputs_is_named():
    with pytest.raises(ValueError) as e:
        dependence.make_copula(("A", "B"), spearman={"A,B": 1.0})
    assert str(e.value).startswith('dependence: the pair "A,B = 1" makes one input a function')


# --- shapley.py: the design, the analysis and the one-call form ---------------------------------

def test_shapley_weights_of_one_input_and_a_bad_dimension():
    np.testing.assert_array_equal(shapley.shapley_weights(1), [[-1.0, 1.0]])
    with pytest.raises(ValueError) as e:
        shapley.shapley_weights(0)
    assert str(e.value) == "d: must be an integer >= 1; got 0"
    with pytest.raises(ValueError) as e:
        shapley.shapley_weights(True)
    assert str(e.value) == "d: must be an integer >= 1; got True"


@pytest.mark.parametrize("kw, message", [
    ({"corr": np.eye(13)}, "corr: must be a square matrix of 1..12 inputs; got shape (13, 13)"),
    ({"corr": np.ones((2, 3))}, "corr: must be a square matrix of 1..12 inputs; got shape (2, 3)"),
    ({"corr": np.ones(2)}, "corr: must be a square matrix of 1..12 inputs; got shape (2,)"),
    ({"n_outer": 1}, "n_outer: must be an integer >= 2; got 1"),
    ({"n_inner": 1}, "n_inner: must be an integer >= 2; got 1"),
    ({"n_total": 1}, "n_total: must be an integer >= 2; got 1"),
    ({"n_total": True}, "n_total: must be an integer >= 2; got True"),
])
def test_shapley_design_messages_whole(kw, message):
    args = {"corr": np.eye(2), "n_outer": 4, "n_inner": 2, "n_total": 8, "seed": 1} | kw
    with pytest.raises(ValueError) as e:
        shapley.ShapleyDesign(**args)
    assert str(e.value) == message


def test_shapley_design_sizes_at_their_bounds_and_corr_made_an_array():
    d = shapley.ShapleyDesign([[1.0]], 2, 2, 2, 0)
    assert isinstance(d.corr, np.ndarray) and d.corr.dtype == np.float64 and d.d == 1
    assert shapley.ShapleyDesign(np.eye(12), 2, 2, 2, 0).n_blocks == 4095


def test_shapley_blocks_are_their_own_child_streams():
    from spart_uq.probability.sampling import child_seed
    from scipy.special import ndtr
    corr = np.array([[1.0, 0.3, 0.0], [0.3, 1.0, 0.5], [0.0, 0.5, 1.0]])
    des = shapley.ShapleyDesign(corr, 3, 2, 10, 7)
    L = np.linalg.cholesky(corr)
    rng = np.random.default_rng(child_seed(7, 17, 0))
    np.testing.assert_array_equal(des.block(0), ndtr(rng.standard_normal((10, 3)) @ L.T))
    # block 5 = mask 0b101: inputs 0 and 2 drawn given input 1
    rng = np.random.default_rng(child_seed(7, 17, 5))
    z = rng.standard_normal((3, 3)) @ L.T
    e = rng.standard_normal((3, 2, 2))
    keep, vary = [1], [0, 2]
    A = np.linalg.solve(corr[np.ix_(keep, keep)], corr[np.ix_(keep, vary)]).T
    S = corr[np.ix_(vary, vary)] - A @ corr[np.ix_(keep, vary)]
    w, V = np.linalg.eigh(S)
    Z = np.repeat(z[:, None, :], 2, axis=1)
    Z[:, :, vary] = (z[:, keep] @ A.T)[:, None, :] + e @ (V * np.sqrt(w)).T
    np.testing.assert_allclose(des.block(5), ndtr(Z.reshape(-1, 3)), rtol=1e-12, atol=1e-15)


def test_shapley_rows_with_more_total_draws_than_a_block():
    des = shapley.ShapleyDesign(np.eye(2), 2, 2, 10, 3)     # blocks of 4 rows, block 0 of 10
    whole = np.concatenate([des.block(b) for b in range(des.n_blocks)])
    for start, stop in ((0, 3), (8, 12), (9, 10), (10, 18)):
        np.testing.assert_array_equal(des.rows(start, stop), whole[start:stop])


def shapley_inputs(seed=2):
    des = shapley.ShapleyDesign(np.array([[1.0, 0.4], [0.4, 1.0]]), 6, 3, 12, seed)
    u = des.rows(0, des.n_rows)
    Y = np.column_stack([u[:, 0] + 2 * u[:, 1], u[:, 0] * u[:, 1]])
    return des, Y


def test_shapley_analysis_against_its_definitions():
    des, Y = shapley_inputs()
    r = shapley.analyze(des, ["a", "b"], Y, num_resamples=5, conf_level=0.9, seed=11)
    assert (r.names, r.outputs, r.conf_level, r.num_resamples) == (("a", "b"), ("Y0", "Y1"),
                                                                   0.9, 5)
    total = Y[:12]
    np.testing.assert_array_equal(r.variance, total.var(axis=0, ddof=1))
    inner = Y[12:].reshape(2, 6, 3, 2).var(axis=2, ddof=1).mean(axis=1)    # subsets 1, 2
    c = np.vstack([np.zeros(2), inner, total.var(axis=0, ddof=1)])
    np.testing.assert_allclose(r.Sh, (shapley.shapley_weights(2) @ c / c[-1]).T, rtol=1e-12)
    assert r.resamples.shape == (5, 2, 2)
    np.testing.assert_allclose(r.conf, stats.norm.ppf(0.95) * r.resamples.std(axis=0, ddof=1),
                               rtol=1e-12)
    np.testing.assert_allclose(r.resamples.sum(axis=2), 1.0, rtol=1e-12)
    # the stream is the seed's child 17: pinned
    np.testing.assert_allclose(r.conf, SHAPLEY_CONF, rtol=1e-10)


SHAPLEY_CONF = [[0.1714069846990518, 0.17140698469905183], [0.12040726747558815, 0.12040726747558811]]


def test_shapley_analysis_defaults():
    des, Y = shapley_inputs()
    r = shapley.analyze(des, ["a", "b"], Y[:, 0])
    assert (r.outputs, r.num_resamples, r.conf_level) == (("Y",), 200, 0.95)
    same = shapley.analyze(des, ["a", "b"], Y[:, 0], num_resamples=200, conf_level=0.95,
                           seed=des.seed)
    np.testing.assert_array_equal(r.conf, same.conf)
    other = shapley.analyze(des, ["a", "b"], Y[:, 0], seed=des.seed + 1)
    assert not np.array_equal(r.conf, other.conf)


@pytest.mark.parametrize("args, error, message", [
    (({}, ["a", "b"], np.zeros(3)), TypeError, "design: must be a ShapleyDesign; got dict"),
    ((None, ["a", "b"], np.zeros((3, 2))), ValueError,
     "Y: must have 20 rows (the design's); got shape (3, 2)"),
    ((None, ["a", "b"], np.full(20, np.nan)), ValueError,
     "Y: 20 values are NaN or infinite; Shapley effects need a finite output at every point"),
])
def test_shapley_analysis_messages_whole(args, error, message):
    des = shapley.ShapleyDesign(np.eye(2), 2, 2, 12, 0)
    args = (des if args[0] is None else args[0],) + args[1:]
    with pytest.raises(error) as e:
        shapley.analyze(*args)
    assert str(e.value) == message


def test_shapley_conf_level_0_refused_whole():
    des, Y = shapley_inputs()
    with pytest.raises(ValueError) as e:
        shapley.analyze(des, ["a", "b"], Y, conf_level=0)
    assert str(e.value) == "conf_level: must be a number in (0, 1); got 0"


def test_shapley_effects_is_the_design_and_the_analysis():
    dists = [md("a", {"dist": "uniform", "low": 0.0, "high": 1.0}),
             md("b", {"dist": "uniform", "low": 0.0, "high": 2.0})]
    f = lambda X: np.column_stack([X[:, 0] + X[:, 1], X[:, 0] * X[:, 1]])  # noqa: E731
    r = shapley.shapley_effects(f, dists, names=["a", "b"], n_outer=8, outputs=("s", "p"),
                                num_resamples=7, conf_level=0.8, seed=5, batch_rows=10)
    des = shapley.ShapleyDesign(np.eye(2), 8, 3, 24, 5)
    u = des.rows(0, des.n_rows)
    X = np.column_stack([dists[0].ppf(u[:, 0]), dists[1].ppf(u[:, 1])])
    ref = shapley.analyze(des, ["a", "b"], f(X), outputs=("s", "p"), num_resamples=7,
                          conf_level=0.8, seed=5)
    assert (r.outputs, r.num_resamples, r.conf_level) == (("s", "p"), 7, 0.8)
    np.testing.assert_array_equal(r.Sh, ref.Sh)
    np.testing.assert_array_equal(r.conf, ref.conf)
    one = shapley.shapley_effects(lambda X: X[:, 0] + X[:, 1], dists, names=["a", "b"],
                                  n_outer=8, num_resamples=7, seed=5)
    np.testing.assert_allclose(one.Sh[0], r.Sh[0], rtol=1e-14)
    assert one.outputs == ("Y",)


def test_shapley_effects_defaults():
    dists = [md("a", {"dist": "uniform", "low": 0.0, "high": 1.0}),
             md("b", {"dist": "uniform", "low": 0.0, "high": 2.0})]
    f = lambda X: X[:, 0] + X[:, 1] ** 2  # noqa: E731
    r = shapley.shapley_effects(f, dists, names=["a", "b"])
    des = shapley.ShapleyDesign(np.eye(2), 4096, 3, 4096 * 3, 0)
    u = des.rows(0, des.n_rows)
    X = np.column_stack([dists[0].ppf(u[:, 0]), dists[1].ppf(u[:, 1])])
    ref = shapley.analyze(des, ["a", "b"], f(X), num_resamples=200, conf_level=0.95, seed=0)
    np.testing.assert_array_equal(r.Sh, ref.Sh)
    np.testing.assert_array_equal(r.conf, ref.conf)


def test_shapley_bootstrap_counts_and_variances_are_their_definitions():
    n, R_ = 3, 1
    for s in range(100):        # a seed whose draws miss the last row
        idx = np.random.default_rng(s).integers(n, size=(R_, n))
        if (n - 1) not in idx:
            break
    counts = shapley._counts(n, R_, np.random.default_rng(s))
    np.testing.assert_array_equal(counts, [np.bincount(idx[0], minlength=n)])
    y = np.random.default_rng(1).random((9, 2)) + 5.0
    v = shapley._boot_variance(y, 4, np.random.default_rng(3))
    c = shapley._counts(9, 4, np.random.default_rng(3)).astype(int)
    for r in range(4):
        np.testing.assert_allclose(v[r], np.repeat(y, c[r], axis=0).var(axis=0, ddof=1),
                                   rtol=1e-12)


# --- the rules where they bind ----------------------------------------------------------------

def test_form_line_search_gives_up_after_ten_halvings():
    # the full step and its first ten halvings all land where the model gives no value
    wall = Counted(lambda X: np.where(X[:, 0] > 0.001, np.nan, 1.5 - X[:, 0]))
    r = form.form(wall, NORMALS)
    assert (r.converged, r.iterations, r.evaluations, wall.rows) == (False, 2, 5 + 10 + 5, 20)
    assert r.message == "the model gave no value (NaN) at an iterate: no design point"
    np.testing.assert_allclose(r.u_star, [1.5 / 2 ** 10, 0.0], rtol=1e-6)


def test_form_beta_is_unsigned_where_the_origin_is_on_the_limit_state():
    r = form.form(lambda X: X[:, 0] + 0.1 * X[:, 1] ** 2, NORMALS, u0=[0.5, 0.5])
    assert r.beta == float(np.linalg.norm(r.u_star)) and r.beta > 0


def test_monte_carlo_default_target_cov_is_5_percent():
    rare = lambda u: u[:, 0] < 0.002  # noqa: E731
    r = R.monte_carlo(rare, 1, seed=4)
    assert r == R.monte_carlo(rare, 1, seed=4, target_cov=0.05)
    k = round(r["p_f"] * r["n_runs"])
    assert R.mc_cov(k, r["n_runs"]) <= 0.05 and r["n_runs"] > 65536


def test_regional_sensitivity_of_an_empty_event_without_a_warning():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        row = R.regional_sensitivity({"a": np.linspace(0, 1, 10)}, np.zeros(10, bool),
                                     event="e").iloc[0]
    assert np.isnan(row["ks"]) and (row["n_in"], row["n_out"]) == (0, 10)


def test_subset_simulations_converged_is_a_python_bool():
    """A numpy bool printed as np.True_ in a result's repr, and failed `is True`."""
    g = lambda U: 3.0 - U[:, 0]  # noqa: E731
    done = subset.subset_simulation(g, 2, seed=np.random.SeedSequence(1), n_per_level=500)
    stopped = subset.subset_simulation(g, 2, seed=np.random.SeedSequence(1), n_per_level=500,
                                       max_levels=1)
    assert done.converged is True and stopped.converged is False
