"""Grouped Sobol' indices: SALib's own grouped tests, run against our fast analyser.

The first four tests are SALib's (repository SALib/SALib: tests/test_regression.py
``test_regression_sobol_groups`` and ``test_regression_sobol_groups_dists``,
tests/test_sobol.py ``test_grouped_constant_output``, tests/test_groups.py
``test_sobol_group_analysis``), with ``sobol.analyze`` replaced by
:func:`spart_uq.probability.sobol_analysis.analyze` and the sampler seeded.
Their tolerances are SALib's.  The last ones compare the two analysers on the
same grouped sample.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from SALib import ProblemSpec
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as sobol_sampler
from SALib.test_functions import Ishigami

from spart_uq.probability.sobol_analysis import analyze, to_salib_dict


def _analyze(problem, Y, **kw):
    return to_salib_dict(analyze(problem, Y, num_resamples=kw.pop("num_resamples", 100),
                                 seed=kw.pop("seed", 3), **kw))


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_regression_sobol_groups():
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"],
               "bounds": [[-np.pi, np.pi]] * 3, "groups": ["G1", "G2", "G1"]}
    param_values = sobol_sampler.sample(problem, 10000, calc_second_order=True, seed=101)
    Y = Ishigami.evaluate(param_values)
    Si = _analyze(problem, Y, calc_second_order=True, conf_level=0.95)
    assert_allclose(Si["S1"], [0.55, 0.44], atol=5e-2, rtol=1e-1)
    assert_allclose(Si["ST"], [0.55, 0.44], atol=5e-2, rtol=1e-1)
    assert_allclose(Si["S2"][0][1], [0.00], atol=5e-2, rtol=1e-1)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_regression_sobol_groups_dists():
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"],
               "bounds": [[-np.pi, np.pi], [1.0, 0.2], [0.0, 3, 0.5]],
               "groups": ["G1", "G2", "G1"], "dists": ["unif", "lognorm", "triang"]}
    param_values = sobol_sampler.sample(problem, 10000, calc_second_order=True, seed=102)
    Y = Ishigami.evaluate(param_values)
    Si = _analyze(problem, Y, calc_second_order=True, conf_level=0.95)
    assert_allclose(Si["S1"], [0.427, 0.573], atol=5e-2, rtol=1e-1)
    assert_allclose(Si["ST"], [0.428, 0.573], atol=5e-2, rtol=1e-1)
    assert_allclose(Si["S2"][0][1], [0.001], atol=5e-2, rtol=1e-1)


def test_grouped_constant_output():
    """No variance in the model outputs for grouped factors."""
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "groups": ["A", "B", "A"],
               "bounds": [[0, 1], [0, 1], [0, 1]]}
    param_values = sobol_sampler.sample(problem, 256, calc_second_order=False, seed=103)
    model_results = np.array([0.4] * param_values.shape[0])
    with pytest.warns(RuntimeWarning, match="constant"):
        Si = _analyze(problem, model_results, calc_second_order=False)
    assert np.all(Si["S1"] == 0.0)
    assert np.all(Si["ST"] == 0.0)
    assert np.all(Si["S1_conf"] == 0.0)
    assert np.all(Si["ST_conf"] == 0.0)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_sobol_group_analysis():
    """Valid groupings from the Sobol' analysis (SALib's ProblemSpec sample)."""
    group_spec = ProblemSpec({
        "names": ["P1", "P2", "P3", "P4", "P5", "P6"],
        "bounds": [[0.0, 1.0], [0.0, 1.0, 0.75], [0.0, 0.2], [0.0, 0.2], [-1.0, 1.0],
                   [0.0, 1.0, 0.25]],
        "dists": ["unif", "triang", "norm", "lognorm", "unif", "triang"],
        "groups": ["A", "B"] * 3})
    group_spec.sample_saltelli(128).evaluate(lambda x: np.sum(x, axis=1))
    res = analyze(group_spec, group_spec.results, num_resamples=100, seed=4)
    df = res.to_df()
    ST = df[df["index"] == "ST"]
    assert len(ST) == 2, "Unexpected number of groups"
    assert list(ST["parameter"]) == ["A", "B"]


@pytest.fixture(scope="module")
def grouped():
    problem = {"num_vars": 4, "names": ["F0", "B", "a", "b"],
               "bounds": [[0, 1]] * 4, "groups": ["soil", "soil", "drag", "b"]}
    X = sobol_sampler.sample(problem, 512, calc_second_order=True, seed=5)
    Y = X[:, 0] * X[:, 1] + 2 * X[:, 2] + np.sin(3 * X[:, 3]) * X[:, 0]
    return problem, Y


def test_grouped_indices_equal_salib(grouped):
    problem, Y = grouped
    ref = salib_sobol.analyze(problem, Y, calc_second_order=True, num_resamples=200, seed=42)
    ours = _analyze(problem, Y, calc_second_order=True, num_resamples=200, seed=42)
    for key in ("S1", "ST", "S1_conf", "ST_conf"):
        assert_allclose(ours[key], ref[key], atol=1e-10)
    iu = np.triu_indices(3, 1)
    assert_allclose(ours["S2"][iu], ref["S2"][iu], atol=1e-10)
    assert_allclose(ours["S2_conf"][iu], ref["S2_conf"][iu], atol=1e-10)


def test_grouped_names_are_groups_in_order_of_first_appearance(grouped):
    problem, Y = grouped
    res = analyze(problem, Y, num_resamples=10, seed=1)
    assert res.names == ("soil", "drag", "b")
    assert res.S1.shape == (3,) and res.S2.shape == (3, 3)


def test_ungrouped_length_for_a_grouped_problem_is_refused(grouped):
    problem, Y = grouped
    with pytest.raises(ValueError, match="D=4"):
        analyze(dict(problem, groups=None), Y)
