"""Tests of spart_uq.probability.sobol_analysis against SALib and Ishigami."""

import numpy as np
import pandas as pd
import pytest
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sample
from SALib.test_functions import Ishigami

from spart_uq.probability import sobol_analysis
from spart_uq.probability.sobol_analysis import SobolResult, analyze, to_salib_dict

PROBLEM = {"num_vars": 3, "names": ["x1", "x2", "x3"],
           "bounds": [[-np.pi, np.pi]] * 3}
SAMPLE_SEED = 12345


def ishigami_output(N, *, calc_second_order):
    """Ishigami (a=7, b=0.1) on SALib's scrambled Sobol' sample of N points."""
    X = salib_sample.sample(PROBLEM, N, calc_second_order=calc_second_order,
                            scramble=True, seed=SAMPLE_SEED)
    return Ishigami.evaluate(X)


@pytest.fixture(scope="module")
def Y2():
    return ishigami_output(1024, calc_second_order=True)


@pytest.fixture(scope="module")
def Y1():
    return ishigami_output(1024, calc_second_order=False)


def salib(Y, *, calc_second_order, seed, num_resamples=1000):
    return salib_sobol.analyze(PROBLEM, Y, calc_second_order=calc_second_order,
                               num_resamples=num_resamples, seed=seed)


def assert_same_nan_pattern_and_close(a, b, *, atol=0.0, rtol=0.0):
    a, b = np.asarray(a), np.asarray(b)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a[~np.isnan(a)], b[~np.isnan(b)], atol=atol, rtol=rtol)


def conf_arrays(res):
    return np.concatenate([res.S1_conf, res.ST_conf, res.S2_conf.ravel()])


# --- agreement with SALib ------------------------------------------------------

@pytest.mark.parametrize("second", [True, False])
def test_point_estimates_equal_salib(second, Y1, Y2):
    Y = Y2 if second else Y1
    ref = salib(Y, calc_second_order=second, seed=1, num_resamples=10)
    ours = to_salib_dict(analyze(PROBLEM, Y, calc_second_order=second,
                                 num_resamples=10, seed=1))
    keys = ["S1", "ST"] + (["S2"] if second else [])
    assert ("S2" in ours) == second
    for key in keys:
        # Deterministic functions of Y: only summation order differs.
        assert_same_nan_pattern_and_close(ref[key], ours[key], atol=1e-10)


def test_conf_agrees_with_salib_within_resampling_noise(Y2):
    # Different seeds, so different bootstrap rows. Each interval is z times a
    # standard deviation estimated from 1000 replicates, whose relative noise is
    # about 1/sqrt(2 * 1000) = 2.2 % (2.2 % * sqrt(2) = 3.2 % for the difference
    # of two such estimates); 25 % is ~8 of those standard errors.
    ref = salib(Y2, calc_second_order=True, seed=1)
    ours = to_salib_dict(analyze(PROBLEM, Y2, num_resamples=1000, seed=2))
    for key in ("S1_conf", "ST_conf", "S2_conf"):
        assert_same_nan_pattern_and_close(ref[key], ours[key], rtol=0.25)


def test_conf_equals_salib_for_same_integer_seed(Y2):
    # The bootstrap rows are drawn as SALib draws them (one (N, R) integers()
    # call from default_rng(seed)), so the same non-zero seed gives the same
    # rows and intervals equal up to summation order.
    ref = salib(Y2, calc_second_order=True, seed=42, num_resamples=200)
    ours = to_salib_dict(analyze(PROBLEM, Y2, num_resamples=200, seed=42))
    for key in ("S1_conf", "ST_conf", "S2_conf"):
        assert_same_nan_pattern_and_close(ref[key], ours[key], rtol=1e-9)


def test_keep_resamples_match_salib_and_give_conf(Y2):
    ref = salib_sobol.analyze(PROBLEM, Y2, num_resamples=50, seed=3,
                              keep_resamples=True)
    res = analyze(PROBLEM, Y2, num_resamples=50, seed=3, keep_resamples=True)
    assert res.S1_resamples.shape == res.ST_resamples.shape == (50, 3)
    np.testing.assert_allclose(res.S1_resamples, ref["S1_conf_all"], atol=1e-12)
    np.testing.assert_allclose(res.ST_resamples, ref["ST_conf_all"], atol=1e-12)
    z = 1.959963984540054  # norm.ppf(0.975)
    np.testing.assert_allclose(res.S1_conf, z * res.S1_resamples.std(axis=0, ddof=1))
    assert analyze(PROBLEM, Y2, num_resamples=5, seed=3).S1_resamples is None


def test_blocking_does_not_change_results(Y2, monkeypatch):
    # The default block holds all 1000 replicates of N=1024 at once; shrink it
    # to one replicate per block and two pairs per chunk (16 bytes per row).
    ref = analyze(PROBLEM, Y2, num_resamples=40, seed=4)
    monkeypatch.setattr(sobol_analysis, "_BLOCK_BYTES", 16 * 1024)
    small = analyze(PROBLEM, Y2, num_resamples=40, seed=4)
    np.testing.assert_allclose(conf_arrays(small), conf_arrays(ref), rtol=1e-12)
    np.testing.assert_array_equal(small.S1, ref.S1)
    np.testing.assert_allclose(small.S2, ref.S2, rtol=0, atol=1e-15)


def test_constant_output_gives_zeros_like_salib():
    Y = np.full(8 * 16, 2.5)
    with pytest.warns(RuntimeWarning, match="constant"):
        res = analyze(PROBLEM, Y, num_resamples=20, seed=1)
    for key in ("S1", "S1_conf", "ST", "ST_conf"):
        np.testing.assert_array_equal(getattr(res, key), 0.0)
    np.testing.assert_array_equal(res.S2[np.triu_indices(3, 1)], 0.0)
    np.testing.assert_array_equal(res.S2_conf[np.triu_indices(3, 1)], 0.0)


# --- closed form ---------------------------------------------------------------

def test_ishigami_analytical_indices():
    # Analytical values for a=7, b=0.1 (Saltelli et al. 2008, the Primer).
    # At N = 2**13 the 95 % bootstrap half-widths are 0.01-0.03, i.e. one
    # standard error is at most ~0.015 and 0.03 is >= 2 of them. The bootstrap
    # treats the scrambled Sobol' points as i.i.d., so it overstates the error:
    # the observed errors with this sample are ~2e-4.
    res = analyze(PROBLEM, ishigami_output(2**13, calc_second_order=False),
                  calc_second_order=False, num_resamples=100, seed=5)
    np.testing.assert_allclose(res.S1, [0.3139, 0.4424, 0.0], atol=0.03)
    np.testing.assert_allclose(res.ST, [0.5576, 0.4424, 0.2437], atol=0.03)


# --- seeds ---------------------------------------------------------------------

def test_same_seed_same_result_and_seed_zero_honoured(Y2):
    runs = {s: analyze(PROBLEM, Y2, num_resamples=100, seed=s) for s in (0, 1)}
    again = analyze(PROBLEM, Y2, num_resamples=100, seed=0)
    np.testing.assert_array_equal(conf_arrays(runs[0]), conf_arrays(again))
    assert not np.allclose(runs[0].S1_conf, runs[1].S1_conf)
    assert runs[0].seed == 0 and runs[1].seed == 1


def test_seed_forms_give_the_same_stream(Y2):
    ref = conf_arrays(analyze(PROBLEM, Y2, num_resamples=50, seed=7))
    for seed in (np.random.SeedSequence(7), np.random.default_rng(7)):
        res = analyze(PROBLEM, Y2, num_resamples=50, seed=seed)
        np.testing.assert_array_equal(conf_arrays(res), ref)


def test_seed_none_records_entropy_and_global_state_untouched(Y2):
    np.random.seed(99)
    before = np.random.get_state()[1].copy()
    res = analyze(PROBLEM, Y2, num_resamples=30)
    np.testing.assert_array_equal(np.random.get_state()[1], before)
    replay = analyze(PROBLEM, Y2, num_resamples=30, seed=res.seed)
    np.testing.assert_array_equal(conf_arrays(res), conf_arrays(replay))


# --- tables --------------------------------------------------------------------

def test_to_df_is_tidy(Y2, Y1):
    df = analyze(PROBLEM, Y2, num_resamples=10, seed=1).to_df()
    assert list(df.columns) == ["parameter", "parameter_2", "index", "value", "conf"]
    assert df["index"].value_counts().to_dict() == {"S1": 3, "ST": 3, "S2": 3}
    s2 = df[df["index"] == "S2"]
    assert list(zip(s2.parameter, s2.parameter_2)) == [
        ("x1", "x2"), ("x1", "x3"), ("x2", "x3")]
    assert df.loc[df["index"] != "S2", "parameter_2"].isna().all()
    df1 = analyze(PROBLEM, Y1, calc_second_order=False, num_resamples=10,
                  seed=1).to_df()
    assert set(df1["index"]) == {"S1", "ST"} and len(df1) == 6
    assert isinstance(df1, pd.DataFrame)


def test_single_resample_gives_nan_conf(Y1):
    res = analyze(PROBLEM, Y1, calc_second_order=False, num_resamples=1, seed=1)
    assert isinstance(res, SobolResult)
    assert np.isnan(res.S1_conf).all() and np.isfinite(res.S1).all()


# --- validation ----------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    ({"conf_level": 0.0}, "conf_level"),
    ({"conf_level": 1.0}, "conf_level"),
    ({"conf_level": 1.5}, "conf_level"),
    ({"num_resamples": 0}, "num_resamples"),
    ({"num_resamples": 10.0}, "num_resamples"),
    ({"num_resamples": True}, "num_resamples"),
])
def test_bad_options_raise(kwargs, match, Y2):
    with pytest.raises(ValueError, match=match):
        analyze(PROBLEM, Y2, **kwargs)


def test_bad_Y_raises(Y2):
    with pytest.raises(ValueError, match=r"Y has length 8191.*multiple of 2\*D\+2 = 8"):
        analyze(PROBLEM, Y2[:-1])
    with pytest.raises(ValueError, match=r"multiple of D\+2 = 5.*calc_second_order"):
        analyze(PROBLEM, np.ones(8 * 4), calc_second_order=False)
    bad = Y2.copy()
    bad[[3, 10]] = np.nan
    with pytest.raises(ValueError, match="2 NaN"):
        analyze(PROBLEM, bad)
    with pytest.raises(ValueError, match="Y must be 1-D"):
        analyze(PROBLEM, Y2[:, None])


@pytest.mark.parametrize("problem, match", [
    (dict(PROBLEM, groups=["g1", "g1"]), "groups"),   # one group name per parameter
    (dict(PROBLEM, num_vars=2), "num_vars"),
    (dict(PROBLEM, names=["x1", "x1", "x3"]), "distinct"),
    ({"names": ["x1"]}, "num_vars"),
])
def test_bad_problem_raises(problem, match, Y2):
    with pytest.raises(ValueError, match=match):
        analyze(problem, Y2)


def test_bad_seed_type_raises(Y2):
    with pytest.raises(TypeError, match="seed"):
        analyze(PROBLEM, Y2, seed="0")


@pytest.mark.parametrize("second_order", [True, False])
def test_a_base_point_s_runs_are_consecutive_rows_of_salib_s_design(second_order):
    # the grouping that the summary's intervals rely on: per base point the rows
    # A, AB_1..AB_d, (BA_1..BA_d,) B, where AB_j is A with column j from B (and
    # BA_j is B with column j from A)
    from spart_uq.probability.analysis import sobol_rows_per_base
    from spart_uq.probability.sampling import sobol_design
    names, N = ["p", "q", "r"], 32
    X = sobol_design(names, N, second_order=second_order, seed=4)
    d, per = len(names), sobol_rows_per_base(3, second_order)
    assert X.shape == (N * per, d)
    A, B = X[0::per], X[per - 1::per]
    for j in range(d):
        AB = X[1 + j::per]
        np.testing.assert_array_equal(np.delete(AB, j, axis=1), np.delete(A, j, axis=1))
        np.testing.assert_array_equal(AB[:, j], B[:, j])
        if second_order:
            BA = X[1 + d + j::per]
            np.testing.assert_array_equal(np.delete(BA, j, axis=1), np.delete(B, j, axis=1))
            np.testing.assert_array_equal(BA[:, j], A[:, j])
    # A and B are draws of their own: no row of one is a row of the other
    assert not (A[:, None, :] == B[None, :, :]).all(axis=2).any()


def test_replicated_intervals_cover_ishigami_s_indices():
    # R = 8 independent scrambles of N = 256: the Student-t intervals over them
    # cover the analytical S1 and ST at about their 95 % level (the bootstrap
    # of one design covers too, but its half-widths are many times that
    # design's real error for smooth outputs: README)
    from spart_uq.probability.analysis import sobol_indices
    from spart_uq.probability.sampling import sobol_design
    names = ["x1", "x2", "x3"]
    a, b = 7.0, 0.1
    V = a**2 / 8 + b * np.pi**4 / 5 + b**2 * np.pi**8 / 18 + 0.5
    V1, V2, V13 = 0.5 * (1 + b * np.pi**4 / 5) ** 2, a**2 / 8, b**2 * np.pi**8 * 8 / 225
    exact = {("x1", "S1"): V1 / V, ("x2", "S1"): V2 / V, ("x3", "S1"): 0.0,
             ("x1", "ST"): (V1 + V13) / V, ("x2", "ST"): V2 / V, ("x3", "ST"): V13 / V}
    covered, values, confs = 0, [], []
    for seed in range(12):
        X = sobol_design(names, 256, second_order=False, seed=seed, replicates=8)
        assert X.shape == (8 * 256 * 5, 3)
        Y = Ishigami.evaluate(-np.pi + 2 * np.pi * X)
        df = sobol_indices(names, Y, output="Y", second_order=False, num_resamples=1,
                           conf_level=0.95, seed=seed, replicates=8).set_index(
                               ["parameter", "index"])
        values.append([df.loc[key, "value"] for key in exact])
        confs.append([df.loc[key, "conf"] for key in exact])
        covered += sum(abs(df.loc[key, "value"] - true) <= df.loc[key, "conf"]
                       for key, true in exact.items())
    # 72 intervals at 95 %: 68.4 expected; below 62 has probability < 0.2 %
    assert covered >= 62, covered
    # and not by being too wide: the mean half-width is t(7) times the spread
    # of the estimates over the 12 seeds (within the noise of 12 seeds; without
    # the 1/sqrt(R) it would be 2.8 times that)
    ratio = np.mean(confs, axis=0) / (2.365 * np.std(values, axis=0, ddof=1))
    assert np.all((0.5 < ratio) & (ratio < 2.0)), ratio


def test_each_replicate_is_a_design_of_its_own_scramble():
    # replicate r is SALib's design under its own child seed (spawn key
    # (sobol, r)), not a block of one longer sequence; replicate 0 is the
    # unreplicated design
    from spart_uq.probability.sampling import _SOBOL, _int_seed, sobol_design, unit_problem
    one = sobol_design(["p", "q"], 64, second_order=True, seed=9)
    four = sobol_design(["p", "q"], 64, second_order=True, seed=9, replicates=4)
    assert four.shape == (4 * one.shape[0], 2)
    np.testing.assert_array_equal(four[:one.shape[0]], one)
    for r, block in enumerate(np.split(four, 4)):
        key = (_SOBOL,) if r == 0 else (_SOBOL, r)
        own = salib_sample.sample(unit_problem(["p", "q"]), 64, calc_second_order=True,
                                  scramble=True, seed=_int_seed(9, *key))
        np.testing.assert_array_equal(block, own)
    seeds = {_int_seed(9, _SOBOL)} | {_int_seed(9, _SOBOL, r) for r in range(1, 4)}
    assert len(seeds) == 4


def test_replicates_must_split_the_output():
    from spart_uq.probability.analysis import sobol_indices
    with pytest.raises(ValueError, match="replicates"):
        sobol_indices(["p", "q"], np.zeros(6 * 16 * 3 + 1), output="Y", second_order=True,
                      num_resamples=1, conf_level=0.95, seed=0, replicates=3)


def test_replicated_runs_without_a_value_are_counted_over_all_designs():
    from spart_uq.probability.analysis import sobol_indices
    Y = np.ones(3 * 16 * 6)
    Y[[5, 16 * 6 + 7, 2 * 16 * 6 + 9]] = np.nan      # one in each of the 3 designs
    with pytest.raises(ValueError, match="has 3 runs without a value"):
        sobol_indices(["p", "q"], Y, output="Y", second_order=True, num_resamples=1,
                      conf_level=0.95, seed=0, replicates=3)


def test_bad_seed_replicates_and_design_length_are_named():
    # helper-13: seed=-1 failed in numpy without naming seed, replicates=0 was
    # taken as 1, a Morris Y of the wrong length failed in SALib's reshape.
    from spart_uq.probability import analysis, sobol_analysis
    names = ["a", "b"]
    Y = np.random.default_rng(0).normal(size=64 * 6)
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        sobol_analysis.analyze({"num_vars": 2, "names": names}, Y, seed=-1)
    with pytest.raises(ValueError, match="replicates: must be an int >= 1"):
        analysis.sobol_indices(names, Y, output="G", second_order=True, num_resamples=10,
                               conf_level=0.95, seed=1, replicates=0)
    with pytest.raises(ValueError, match="one value per row of the design"):
        analysis.morris_indices(names, np.zeros((12, 2)), np.zeros(10), output="G", levels=4,
                                num_resamples=10, conf_level=0.95, seed=1)



def test_the_summary_and_the_indices_need_no_scipy_stats():
    """Their normal and t quantiles come from scipy.special (scipy.stats' own
    functions for them, to the bit): scipy.stats takes much longer to import,
    which a library user's first call would wait for."""
    import subprocess
    import sys
    code = """
import sys
import numpy as np
from spart_uq.probability import analysis
rng = np.random.default_rng(1)
analysis.summarize(rng.random(500), output="y", seed=1)
analysis.sobol_indices(["a", "b", "c"], rng.random(64 * 8), output="y", second_order=True,
                       seed=1, conf_method="asymptotic", num_resamples=10, conf_level=0.95)
print("scipy.stats" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False"]
