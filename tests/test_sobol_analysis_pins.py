"""spart_uq.probability.sobol_analysis and sobol_asymptotic at the edges SALib's comparisons miss.

Written from mutation testing (docs/mutation.md, target ``sobol_analysis``): the
options recorded in the result, the resamples handed to SALib's dict, every
message whole (and the warnings' place: the caller's line), the thresholds at
exactly machine epsilon, the scaling of a tiny output, two and one resamples, one
parameter, and the memory-bounded chunks of pairs and replicates against their
definitions.  ``tests/test_sobol_analysis.py`` compares the numbers with SALib.
"""
from __future__ import annotations

import re
import sys
import warnings

import numpy as np
import pytest
from scipy.stats import norm

from spart_uq.probability import sobol_analysis, sobol_asymptotic
from spart_uq.probability.sobol_analysis import analyze, to_salib_dict

EPS = np.finfo(float).eps
PROBLEM = {"num_vars": 3, "names": ["x1", "x2", "x3"]}
ONE = {"num_vars": 1, "names": ["x"]}
#: D = 1 without second order (rows A, AB, B), N = 2: after normalisation the A and
#: B values span exactly machine epsilon (found by a scan of the last value).
AT_EPS = np.array([0.0, 1.0, 0.0, 0.0, -1.0, 1.2819751242557092e-16])
CONSTANT_BOOT = ("Y is constant over the A and B rows (of the sample or of every bootstrap "
                 "replicate); those indices are set to 0, as SALib does.")
CONSTANT_ASY = "Y is constant over the A and B rows; those indices are set to 0, as SALib does."


def output(N=64, D=3, second=True, seed=3):
    """A smooth non-additive output in SALib's row order (any numbers will do)."""
    rows = 2 * D + 2 if second else D + 2
    x = np.random.default_rng(seed).random((N * rows, D))
    return x[:, 0] + 2 * x[:, -1] ** 2 + x[:, 0] * x[:, -1]


def caller_file(w):
    """The file a warning names, or None under mutmut, whose trampolines add frames
    between the caller and the function (the place is then checked by `mutmut apply`)."""
    return None if "mutmut.mutation.trampoline" in sys.modules else w.filename


def only_warning(record):
    assert len(record) == 1, [str(w.message) for w in record]
    return record[0]


# --- what the result records -----------------------------------------------------------

def test_the_options_are_recorded_as_given():
    Y = output()
    res = analyze(PROBLEM, Y, num_resamples=7, conf_level=0.9, seed=2)
    assert (res.conf_level, res.num_resamples, res.seed) == (0.9, 7, 2)
    assert type(res.conf_level) is float and type(res.num_resamples) is int
    assert res.S1_resamples is None and res.ST_resamples is None
    asy = analyze(PROBLEM, Y, conf_level=0.8, conf_method="asymptotic")
    assert (asy.conf_level, asy.num_resamples, asy.conf_method) == (0.8, 0, "asymptotic")
    assert type(asy.conf_level) is float


def test_the_default_is_1000_resamples():
    res = analyze(PROBLEM, output(N=16), seed=1)
    assert res.num_resamples == 1000


def test_first_order_only_has_no_second_order_fields():
    res = analyze(PROBLEM, output(second=False), calc_second_order=False, num_resamples=5, seed=1)
    assert res.S2 is None and res.S2_conf is None
    asy = analyze(PROBLEM, output(second=False), calc_second_order=False,
                  conf_method="asymptotic")
    assert asy.S2 is None and asy.S2_conf is None


def test_salib_dict_holds_the_kept_resamples_under_salib_s_names():
    res = analyze(PROBLEM, output(), num_resamples=6, seed=4, keep_resamples=True)
    d = to_salib_dict(res)
    assert sorted(d) == ["S1", "S1_conf", "S1_conf_all", "S2", "S2_conf", "ST", "ST_conf",
                         "ST_conf_all"]
    np.testing.assert_array_equal(d["S1_conf_all"], res.S1_resamples)
    np.testing.assert_array_equal(d["ST_conf_all"], res.ST_resamples)
    assert d["S1_conf_all"].shape == (6, 3)
    assert d["S1_conf_all"] is not res.S1_resamples   # copies
    assert sorted(to_salib_dict(analyze(PROBLEM, output(), num_resamples=6, seed=4))) == [
        "S1", "S1_conf", "S2", "S2_conf", "ST", "ST_conf"]


# --- intervals against their definition ---------------------------------------------------

def test_two_resamples_give_z_times_their_sd():
    res = analyze(PROBLEM, output(), num_resamples=2, seed=5, keep_resamples=True)
    z = norm.ppf(0.975)
    np.testing.assert_allclose(res.S1_conf, z * res.S1_resamples.std(axis=0, ddof=1),
                               rtol=1e-14)
    np.testing.assert_allclose(res.ST_conf, z * res.ST_resamples.std(axis=0, ddof=1),
                               rtol=1e-14)
    assert np.isfinite(res.S2_conf[np.triu_indices(3, 1)]).all()


def test_one_resample_gives_nan_intervals_without_a_numpy_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = analyze(PROBLEM, output(), num_resamples=1, seed=5)
    assert np.isnan(res.S1_conf).all() and np.isnan(res.ST_conf).all()
    assert np.isnan(res.S2_conf).all()


def test_one_parameter():
    res = analyze(ONE, output(D=1, second=False), calc_second_order=False, num_resamples=5,
                  seed=1, keep_resamples=True)
    assert res.names == ("x",) and res.S1.shape == (1,)
    np.testing.assert_allclose(res.S1_conf, norm.ppf(0.975) * res.S1_resamples.std(ddof=1),
                               rtol=1e-14)


def test_a_constant_output_with_one_resample_has_zero_intervals():
    with pytest.warns(RuntimeWarning):
        res = analyze(PROBLEM, np.full(8 * 4, 1.5), num_resamples=1, seed=1)
    np.testing.assert_array_equal(res.S1_conf, 0.0)
    np.testing.assert_array_equal(res.ST_conf, 0.0)


def test_a_tiny_output_is_scaled_before_the_thresholds():
    # the estimators' zero-variance rule compares with eps; Y * 1e-9 has a
    # variance of 1e-18 < eps unless normalised first, as SALib does
    Y = output()
    ref = analyze(PROBLEM, Y, num_resamples=20, seed=6)
    small = analyze(PROBLEM, Y * 1e-9, num_resamples=20, seed=6)
    np.testing.assert_allclose(small.S1, ref.S1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(small.ST_conf, ref.ST_conf, rtol=1e-9)
    assert np.abs(ref.S1).min() > 1e-3


def test_float32_output_is_analysed_in_double_precision():
    Y = output().astype(np.float32)
    a = analyze(PROBLEM, Y, num_resamples=10, seed=7)
    b = analyze(PROBLEM, Y.astype(np.float64), num_resamples=10, seed=7)
    np.testing.assert_array_equal(a.S1, b.S1)
    np.testing.assert_array_equal(a.ST_conf, b.ST_conf)


def test_constant_a_and_b_rows_give_zero_resamples_whatever_ab_does():
    # A and B the same constant, AB and BA varying: every replicate's pooled
    # variance is 0, which a sum of counts would leave at rounding level
    N, D = 32, 3
    rng = np.random.default_rng(8)
    rows = np.empty((N, 2 * D + 2))
    rows[:, 0] = rows[:, -1] = 0.7
    rows[:, 1:-1] = rng.random((N, 2 * D))
    with pytest.warns(RuntimeWarning):
        res = analyze(PROBLEM, rows.ravel(), num_resamples=8, seed=2, keep_resamples=True)
    np.testing.assert_array_equal(res.S1_resamples, 0.0)
    np.testing.assert_array_equal(res.ST_resamples, 0.0)
    np.testing.assert_array_equal(res.S2_conf[np.triu_indices(D, 1)], 0.0)


# --- warnings and messages whole -----------------------------------------------------------

def test_the_constant_output_warnings_whole_at_the_caller_s_line():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        analyze(PROBLEM, np.full(8 * 4, 2.0), num_resamples=3, seed=1)
    w = only_warning(rec)
    assert (str(w.message), w.category) == (CONSTANT_BOOT, RuntimeWarning)
    assert caller_file(w) in (__file__, None)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        analyze(PROBLEM, np.full(8 * 4, 2.0), conf_method="asymptotic")
    w = only_warning(rec)
    assert (str(w.message), w.category) == (CONSTANT_ASY, RuntimeWarning)
    assert caller_file(w) in (__file__, None)


@pytest.mark.parametrize("conf_method", ["bootstrap", "asymptotic"])
def test_constant_output_quiet_silences_this_thread_alone(conf_method):
    """Both warnings are silenced in the block, in its thread: another thread, and
    this one after the block, warn as before; the indices are 0 either way."""
    import threading
    constant = np.full(8 * 4, 2.0)

    def run(where):
        res = analyze(PROBLEM, constant, num_resamples=3, seed=1, conf_method=conf_method)
        where.append(float(np.abs(res.S1).sum() + np.abs(res.ST).sum()))
    quiet, other, after = [], [], []
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        with sobol_analysis.constant_output_quiet():
            run(quiet)
            with sobol_analysis.constant_output_quiet():   # nested: still quiet after it
                pass
            run(quiet)
            thread = threading.Thread(target=run, args=(other,))
            thread.start()
            thread.join()
        run(after)
    assert len(rec) == 2 and {str(w.message) for w in rec} <= {CONSTANT_BOOT, CONSTANT_ASY}
    assert quiet == [0.0, 0.0] and other == [0.0] and after == [0.0]


@pytest.mark.parametrize("conf_method, message", [("bootstrap", CONSTANT_BOOT),
                                                  ("asymptotic", CONSTANT_ASY)])
def test_a_spread_of_exactly_eps_counts_as_constant(conf_method, message):
    A, B, _, _ = sobol_analysis._separate_output_values(sobol_analysis._normalise(AT_EPS), 1,
                                                        False)
    assert np.ptp(np.r_[A, B]) == EPS
    with pytest.warns(RuntimeWarning, match=re.escape(message)):
        analyze(ONE, AT_EPS, calc_second_order=False, num_resamples=30, seed=1,
                conf_method=conf_method)


@pytest.mark.parametrize("Y, second, message", [
    ([], True, "Y has length 0; with D=3 and calc_second_order=True it must be a positive "
               "multiple of 2*D+2 = 8"),
    (np.ones(5), True, "Y has length 5; with D=3 and calc_second_order=True it must be a "
                       "positive multiple of 2*D+2 = 8; it is a multiple of 5: does "
                       "calc_second_order=True match the sampler?"),
    (np.ones(16), False, "Y has length 16; with D=3 and calc_second_order=False it must be a "
                         "positive multiple of D+2 = 5; it is a multiple of 8: does "
                         "calc_second_order=False match the sampler?"),
    (np.ones(7), True, "Y has length 7; with D=3 and calc_second_order=True it must be a "
                       "positive multiple of 2*D+2 = 8"),
    (np.ones(7), False, "Y has length 7; with D=3 and calc_second_order=False it must be a "
                        "positive multiple of D+2 = 5"),
])
def test_a_wrong_length_is_named_whole(Y, second, message):
    with pytest.raises(ValueError) as e:
        analyze(PROBLEM, Y, calc_second_order=second)
    assert str(e.value) == message


@pytest.mark.parametrize("problem, error, message", [
    ([3], TypeError, "problem must be a dict, got list"),
    ({"num_vars": 0, "names": []}, ValueError, "problem['num_vars'] must be an int >= 1, got 0"),
    ({"num_vars": True, "names": ["x"]}, ValueError,
     "problem['num_vars'] must be an int >= 1, got True"),
    ({"num_vars": 3.0, "names": ["a", "b", "c"]}, ValueError,
     "problem['num_vars'] must be an int >= 1, got 3.0"),
    ({"num_vars": 3, "names": ["a", "b", "c"], "groups": ["g", "", "g"]}, ValueError,
     "problem['groups'] must list one group name (str) per parameter (3), got ['g', '', 'g']"),
    ({"num_vars": 3, "names": ["a", "b", "c"], "groups": [1, 2, 3]}, ValueError,
     "problem['groups'] must list one group name (str) per parameter (3), got [1, 2, 3]"),
])
def test_a_bad_problem_is_named_whole(problem, error, message):
    with pytest.raises(error) as e:
        analyze(problem, np.ones(8 * 4))
    assert str(e.value) == message


def test_a_bad_seed_type_is_named_whole():
    with pytest.raises(TypeError) as e:
        analyze(PROBLEM, output(), seed="1")
    assert str(e.value) == ("seed must be None, an int, a numpy.random.SeedSequence or a "
                            "numpy.random.Generator, got str")


# --- the helpers against their definitions ---------------------------------------------------

def test_ratio_is_zero_at_a_variance_of_exactly_eps():
    np.testing.assert_array_equal(sobol_analysis._ratio([1.0, 1.0], [EPS, 2 * EPS]),
                                  [0.0, 1.0 / (2 * EPS)])


def test_the_blocks_of_the_output_are_the_sampler_s_columns():
    N, D = 3, 2
    Y = np.arange(N * (2 * D + 2), dtype=float)
    A, B, AB, BA = sobol_analysis._separate_output_values(Y, D, True)
    rows = Y.reshape(N, 2 * D + 2)
    np.testing.assert_array_equal(A, rows[:, 0])
    np.testing.assert_array_equal(AB, rows[:, 1:3])
    np.testing.assert_array_equal(BA, rows[:, 3:5])
    np.testing.assert_array_equal(B, rows[:, 5])
    A, B, AB, BA = sobol_analysis._separate_output_values(Y[:N * (D + 2)], D, False)
    np.testing.assert_array_equal(B, Y[:N * (D + 2)].reshape(N, D + 2)[:, 3])
    assert AB.shape == (N, D) and BA is None


def test_index_dtype_is_int32_up_to_its_largest_value():
    big = np.iinfo(np.int32).max
    assert sobol_analysis._index_dtype(big) is np.int32
    assert sobol_analysis._index_dtype(big + 1) is np.int64
    assert sobol_analysis._index_dtype(1) is np.int32


@pytest.mark.parametrize("block_bytes, sizes", [(1, [1] * 10), (8 * 4 * 2, [2, 2, 2, 2, 2]),
                                                (8 * 4 * 3, [3, 3, 3, 1]),
                                                (8 * 4 * 20, [10])])
def test_pair_chunks_cover_the_pairs_once_in_salib_s_order(monkeypatch, block_bytes, sizes):
    monkeypatch.setattr(sobol_analysis, "_BLOCK_BYTES", block_bytes)
    chunks = list(sobol_analysis._pair_chunks(5, 4))
    assert [p.stop - p.start for p, _, _ in chunks] == sizes
    j, k = np.triu_indices(5, 1)
    np.testing.assert_array_equal(np.concatenate([c[1] for c in chunks]), j)
    np.testing.assert_array_equal(np.concatenate([c[2] for c in chunks]), k)
    assert [p.start for p, _, _ in chunks] == list(np.cumsum([0] + sizes[:-1]))


def test_replicates_in_blocks_of_one_equal_one_block(monkeypatch):
    Y = output(N=16)
    ref = analyze(PROBLEM, Y, num_resamples=5, seed=9, keep_resamples=True)
    monkeypatch.setattr(sobol_analysis, "_BLOCK_BYTES", 1)
    small = analyze(PROBLEM, Y, num_resamples=5, seed=9, keep_resamples=True)
    np.testing.assert_allclose(small.S1_resamples, ref.S1_resamples, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(small.ST_resamples, ref.ST_resamples, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(small.S2_conf, ref.S2_conf, rtol=1e-12)


# --- sobol_asymptotic.half_widths at its edges ---------------------------------------------------

def pair_chunks(D, N):
    j, k = np.triu_indices(D, 1)
    yield slice(0, j.size), j, k


def test_half_widths_are_zero_at_a_pooled_variance_of_exactly_eps():
    a = 2.0 ** -26                        # variance a^2 = 2^-52 = eps
    A = B = np.array([a, -a])
    AB = BA = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, -1.0]])
    s1, st, s2 = sobol_asymptotic.half_widths(A, B, AB, BA, 1.96, pair_chunks)
    for x, n in ((s1, 3), (st, 3), (s2, 3)):
        np.testing.assert_array_equal(x, np.zeros(n))
    s1, st, s2 = sobol_asymptotic.half_widths(A, B, AB, None, 1.96, pair_chunks)
    np.testing.assert_array_equal(s1, np.zeros(3))
    assert s2 is None
    _, _, s2 = sobol_asymptotic.half_widths(A, B, np.ones((2, 4)), np.ones((2, 4)), 1.96,
                                            pair_chunks)
    assert s2.shape == (6,)


def test_sd_of_two_centred_rows_divides_by_one():
    np.testing.assert_array_equal(sobol_asymptotic._sd(np.array([[1.0, 3.0], [-1.0, -3.0]])),
                                  [np.sqrt(2.0), np.sqrt(18.0)])
    np.testing.assert_array_equal(sobol_asymptotic._sd(np.array([[2.0]])), [2.0])
