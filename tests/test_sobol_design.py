"""sampling.sobol_design is SALib's Saltelli design (scrambled, unit bounds), bit for
bit, for every case SALib distinguishes: second order or not, groups (several, one,
one per input), replicates, and a base count that is not a power of 2."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from SALib.sample import sobol as salib_sobol

from spart_uq.probability import sampling

NAMES = ["F0", "B", "mu0", "Delta", "a"]


def salib(names, N, second_order, seed, key, groups=None):
    problem = sampling.unit_problem(names)
    if groups is not None:
        problem["groups"] = list(groups)
    return salib_sobol.sample(problem, N, calc_second_order=second_order, scramble=True,
                              seed=sampling._int_seed(seed, *key))


@pytest.mark.parametrize("second_order", [True, False])
@pytest.mark.parametrize("groups", [None, ["soil", "soil", "mu", "drag", "drag"],
                                    ["all"] * 5, NAMES, ["x", "y", "x", "y", "x"]])
def test_the_design_is_salibs(second_order, groups):
    ours = sampling.sobol_design(NAMES, 64, second_order=second_order, seed=11, groups=groups)
    theirs = salib(NAMES, 64, second_order, 11, (sampling._SOBOL,), groups)
    assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
    np.testing.assert_array_equal(ours, theirs)


def test_each_replicate_is_salibs_with_its_own_stream():
    ours = sampling.sobol_design(NAMES[:3], 32, second_order=True, seed=5, replicates=3)
    rows = 32 * 8
    for r in range(3):
        key = (sampling._SOBOL,) if r == 0 else (sampling._SOBOL, r)
        np.testing.assert_array_equal(ours[r * rows:(r + 1) * rows],
                                      salib(NAMES[:3], 32, True, 5, key))


def test_a_base_count_not_a_power_of_2_is_salibs_with_scipys_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ours = sampling.sobol_design(NAMES, 48, second_order=False, seed=3)
    assert any("power of 2" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = salib(NAMES, 48, False, 3, (sampling._SOBOL,))
    np.testing.assert_array_equal(ours, theirs)


def test_the_rows_pinned():
    # the first base point's rows (A, A_B per input, B), stored: a change of the
    # stream or of the crossing moves them
    u = sampling.sobol_design(NAMES[:2], 8, second_order=False, seed=2026)
    np.testing.assert_array_equal(u[:4], PINNED)
    a, b = u[0], u[3]
    np.testing.assert_array_equal(u[1], [b[0], a[1]])
    np.testing.assert_array_equal(u[2], [a[0], b[1]])


PINNED = [[0.9481261223554611, 0.34370984323322773], [0.5459574805572629, 0.34370984323322773],
          [0.9481261223554611, 0.2905430607497692], [0.5459574805572629, 0.2905430607497692]]
