"""spart_uq.probability.analysis at the edges its study tests never reach.

Written from mutation testing (docs/mutation.md, target ``probability``): each
statistic against its definition where the code branches (a sample of exactly
BOOTSTRAP_MAX values, two groups, empty labels, a proportion of 0 or 1, ties at a
quantile, replicated convergence tables), and the analysers' messages whole.
``tests/test_probability_pins.py`` holds the definitions on the ordinary paths.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats

from spart_uq.probability import analysis, sampling
from spart_uq.probability.analysis import BOOTSTRAP_MAX

Z95 = stats.norm.ppf(0.975)


def row(summary, name):
    return summary.set_index("statistic").loc[name, ["value", "low", "high"]].to_numpy(float)


def cluster_se(x, labels):
    """Between-cluster (ratio estimator) standard error of mean(x), written out."""
    groups = np.unique(labels)
    sums = np.array([x[labels == g].sum() for g in groups])
    counts = np.array([(labels == g).sum() for g in groups])
    m, G = sums.sum() / counts.sum(), sums.size
    return math.sqrt(G / (G - 1) * ((sums - m * counts) ** 2).sum()) / counts.sum()


# --- summarize -----------------------------------------------------------------------------


def test_bootstrap_at_the_threshold_with_more_resamples_than_a_block():
    # BOOTSTRAP_MAX values are still bootstrapped; 250 resamples take two blocks of
    # 4e6 // 20000 = 200 and 50, the stream drawn as one call would draw it
    v = sampling.random_rows(1, 0, BOOTSTRAP_MAX, seed=11)[:, 0]
    s = analysis.summarize(v, output="L_tot", num_resamples=250, seed=6)
    rng = np.random.default_rng(np.random.SeedSequence(6, spawn_key=(4, 3, BOOTSTRAP_MAX)))
    means = np.array([v[rng.integers(0, v.size, size=(50, v.size))].mean(axis=1)
                      for _ in range(5)]).ravel()
    np.testing.assert_allclose(row(s, "mean")[1:], np.quantile(means, [0.025, 0.975]),
                               rtol=1e-12)


def test_default_resamples_and_seed_are_200_and_0():
    v = sampling.random_rows(1, 0, 100, seed=2)[:, 0]
    rng = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(4, 3, 100)))
    means = v[rng.integers(0, 100, size=(200, 100))].mean(axis=1)
    s = analysis.summarize(v, output="L_tot")
    np.testing.assert_allclose(row(s, "mean")[1:], np.quantile(means, [0.025, 0.975]),
                               rtol=1e-12)


def test_sd_needs_two_values_and_one_value_says_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = analysis.summarize(np.array([3.0]), output="L_tot", intervals=False)
    assert math.isnan(row(one, "sd")[0])
    two = analysis.summarize(np.array([1.0, 4.0]), output="L_tot", intervals=False)
    assert row(two, "sd")[0] == np.std([1.0, 4.0], ddof=1)


def test_gain_band_includes_both_ends():
    g = np.array([0.08, 0.10, 0.09, 0.0799, 0.1001, -0.5, 0.3, 0.2])
    s = analysis.summarize(g, output="G", intervals=False)
    assert row(s, "P(8%<=G<=10%)")[0] == 3 / 8 and row(s, "P(G<0)")[0] == 1 / 8


def test_event_indicator_row_is_its_proportion_with_wilson_interval():
    hit = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = analysis.summarize(hit, output="reach", indicator=True)
    assert s.statistic.tolist()[-1] == "P"
    np.testing.assert_allclose(row(s, "P"), [0.2, *analysis._wilson(0.2, 10, Z95)], rtol=1e-15)
    assert "P" not in analysis.summarize(hit, output="reach").statistic.tolist()


def test_group_of_two_is_clustered():
    v = sampling.random_rows(1, 0, 40, seed=3)[:, 0]
    s = analysis.summarize(v, output="L_tot", group=2)
    se = cluster_se(v, np.arange(40) // 2)
    np.testing.assert_allclose(row(s, "mean")[1:], [v.mean() - Z95 * se, v.mean() + Z95 * se],
                               rtol=1e-12)


def test_clustered_quantile_interval_with_ties_and_at_the_top():
    # ties at the median, 1.0: F(x_q) counts them (<=);
    # few groups: q95 + z se reaches past 1, cut at 1
    v = np.array([0.1, 0.2, 0.35, 0.5, 0.7, 0.9, 0.95, 1.0, 1.0, 1.0, 1.3, 1.6, 2.1, 2.6, 3.2,
                  3.9])
    labels = np.repeat(np.arange(4), 4)
    s = analysis.summarize(v, output="L_tot", group=4)
    for name, q in (("q05", 0.05), ("q50", 0.5), ("q95", 0.95)):
        x = np.quantile(v, q)
        se_f = cluster_se((v <= x).astype(float), labels)
        np.testing.assert_allclose(row(s, name), [x, *np.quantile(
            v, [max(q - Z95 * se_f, 0.0), min(q + Z95 * se_f, 1.0)])], rtol=1e-12)
    assert 0.95 + Z95 * cluster_se((v <= np.quantile(v, 0.95)).astype(float), labels) > 1


def test_no_value_gives_the_two_counts_only():
    s = analysis.summarize(np.array([math.nan]), output="L_tot")
    assert list(s.columns) == ["output", "statistic", "value", "low", "high"]
    assert s.values.tolist()[0][:3] == ["L_tot", "n_runs", 1]


@pytest.mark.parametrize("level", [0, 0.0, 1, 1.0, 1.5, -0.1, "0.9"])
def test_conf_level_outside_0_1_is_refused(level):
    with pytest.raises(ValueError) as info:
        analysis.summarize(np.array([1.0, 2.0]), output="L_tot", conf_level=level)
    assert str(info.value) == f"conf_level: must be in (0, 1), e.g. 0.95; got {level!r}"


@pytest.mark.parametrize("labels", [np.array([0, 1, -1, 2]), np.array([0.0, 1.0, 1.0, 2.0]),
                                    np.array([0, 1, 2])])
def test_cluster_labels_must_be_nonnegative_ints_one_per_value(labels):
    with pytest.raises(ValueError) as info:
        analysis.summarize(np.arange(4.0), output="L_tot", clusters=labels)
    assert str(info.value) == "clusters: must be (4,) non-negative integers, one per value"


# --- the interval helpers, against their definitions -----------------------------------------


def test_group_se_with_two_groups_empty_labels_and_singletons():
    x = np.array([1.0, 2.0, 4.0, 8.0, 3.0])
    for labels in (np.array([0, 0, 1, 1, 1]), np.array([0, 0, 2, 2, 5]),
                   np.array([0, 1, 2, 3, 4]), np.array([3, 3, 3, 7, 9])):
        assert analysis._group_se(x, labels) == pytest.approx(cluster_se(x, labels), rel=1e-14)
    assert math.isnan(analysis._group_se(x, np.zeros(5, int)))
    assert math.isnan(analysis._group_se(x, np.full(5, 4)))


def test_effective_n_at_its_ends():
    labels = np.repeat(np.arange(5), 4)
    assert analysis._effective_n(np.zeros(20, bool), labels) == 5
    assert analysis._effective_n(np.ones(20, bool), labels) == 5
    # every group with the same share of hits: no spread between them, the number of values
    even = np.tile([True, False, False, False], 5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        n = analysis._effective_n(even, labels)
    assert n == 20 and type(n) is int
    # groups all hit or all missed: as few independent draws as groups
    whole = np.repeat([True, False, True, False, False], 4)
    assert analysis._effective_n(whole, labels) == 5.0
    # one hit in each of two groups of ten, the rest alike: the clip at n
    mixed = np.zeros(20, bool)
    mixed[[0, 10]] = True
    labels2 = np.repeat(np.arange(10), 2)
    p = 0.1
    raw = p * (1 - p) / cluster_se(mixed.astype(float), labels2) ** 2
    assert analysis._effective_n(mixed, labels2) == pytest.approx(min(max(raw, 10), 20))


def test_wilson_ends_are_exact():
    for n in (1, 3, 7, 10, 12_000):
        assert analysis._wilson(1.0, n, Z95)[1] == 1.0
        assert analysis._wilson(0.0, n, Z95)[0] == 0.0
    # where the formula itself leaves rounding below 1 at p = 1
    assert any((lambda n: ((1 + Z95**2 / (2 * n)) + Z95 * math.sqrt(Z95**2 / (4 * n * n)))
                / (1 + Z95**2 / n))(n) != 1.0 for n in (3, 7, 10, 12_000))


def test_order_statistic_interval_on_a_small_sample():
    # _asymptotic is used past BOOTSTRAP_MAX; on 10 values its ranks reach both ends
    v = np.arange(10.0)[::-1].copy()
    point = {"mean": v.mean(), "sd": v.std(ddof=1)}
    qs = {"q05": 0.05, "q50": 0.5, "q95": 0.95}
    out = analysis._asymptotic(v, qs, Z95, point)
    for k, q in qs.items():
        half = Z95 * math.sqrt(10 * q * (1 - q))
        lo, hi = max(math.floor(10 * q - half), 0), min(math.ceil(10 * q + half), 9)
        assert out[k] == (float(lo), float(hi))
    assert out["q05"] == (0.0, 2.0) and out["q95"] == (8.0, 9.0)   # cut at ranks 0 and n - 1


# --- Sobol' and Morris ------------------------------------------------------------------------


def test_messages_name_the_output():
    Y = np.array([1.0, np.nan, np.inf, 2.0])
    text = ("output 'L_tot' has 2 runs without a value (their status is not 'ok'); sensitivity "
            "indices need every run: narrow the input ranges (see samples.parquet, column status)")
    for call in (lambda: analysis.sobol_indices(("a",), Y, output="L_tot", second_order=False,
                                                num_resamples=1, conf_level=0.9, seed=1),
                 lambda: analysis.morris_indices(("a",), np.zeros((4, 1)), Y, output="L_tot",
                                                 levels=4, num_resamples=1, conf_level=0.9,
                                                 seed=1)):
        with pytest.raises(ValueError) as info:
            call()
        assert str(info.value) == text
    with pytest.raises(ValueError) as info:
        analysis.morris_indices(("a",), np.zeros((6, 1)), np.ones(4), output="L_tot", levels=4,
                                num_resamples=1, conf_level=0.9, seed=1)
    assert str(info.value) == ("output 'L_tot': Y must hold one value per row of the design "
                               "(6); got shape (4,)")
    with pytest.raises(ValueError) as info:
        analysis._replicate_blocks(np.ones(7), 2)
    assert str(info.value) == "replicates: 7 runs do not split into 2 equal designs"


@pytest.mark.parametrize("replicates", [0, -1, True, 1.0, "2"])
def test_replicates_must_be_a_positive_int(replicates):
    with pytest.raises(ValueError) as info:
        analysis.sobol_indices(("a", "b"), np.ones(64), output="Y", second_order=False,
                               num_resamples=1, conf_level=0.9, seed=1, replicates=replicates)
    assert str(info.value) == f"replicates: must be an int >= 1; got {replicates!r}"


def design(R=2, N=32, second_order=True):
    names = ("a", "b")
    X = sampling.sobol_design(names, N, second_order=second_order, seed=2, replicates=R)
    return names, X[:, 0] + 2.0 * X[:, 1] ** 2 + X[:, 0] * X[:, 1]


def test_indices_are_sobol_analysis_with_the_given_level_method_and_output():
    from spart_uq.probability import sobol_analysis
    names, Y = design(R=1)
    for method in ("bootstrap", "asymptotic"):
        df = analysis.sobol_indices(names, Y, output="L_x", second_order=True, num_resamples=20,
                                    conf_level=0.8, seed=4, conf_method=method)
        ref = sobol_analysis.analyze(sampling.unit_problem(names), Y, calc_second_order=True,
                                     num_resamples=20, conf_level=0.8,
                                     seed=sampling.bootstrap_rng(4, 1),
                                     conf_method=method).to_df()
        assert list(df.columns) == analysis.INDEX_COLUMNS and set(df.output) == {"L_x"}
        np.testing.assert_array_equal(df["conf"].to_numpy(), ref["conf"].to_numpy())
        np.testing.assert_array_equal(df["value"].to_numpy(), ref["value"].to_numpy())


def test_two_replicates_are_combined_and_keep_the_output():
    names, Y = design(R=2)
    kw = dict(output="L_x", second_order=True, conf_level=0.9, seed=2)
    rep = analysis.sobol_indices(names, Y, num_resamples=10, replicates=2, **kw)
    each = np.stack([analysis.sobol_indices(names, Yr, num_resamples=1, **kw)["value"]
                     for Yr in np.split(Y, 2)])
    np.testing.assert_allclose(rep["value"], each.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(rep["conf"], stats.t.ppf(0.95, 1) * each.std(axis=0, ddof=1)
                               / math.sqrt(2), rtol=1e-12)
    assert set(rep.output) == {"L_x"}


def convergence_reference(names, Y, *, n_base, steps, num_resamples, conf_method="bootstrap",
                          second_order=True, conf_level=0.9, seed=2, output="L_x"):
    """sobol_convergence written out with sobol_indices on each prefix."""
    per = 2 * len(names) + 2 if second_order else len(names) + 2
    rows = []
    for k in range(steps - 1, -1, -1):
        n = n_base >> k
        if n < 16:
            continue
        df = analysis.sobol_indices(names, Y[:n * per], output=output, conf_level=conf_level,
                                    second_order=second_order, num_resamples=num_resamples,
                                    seed=seed, conf_method=conf_method)
        rows += [(r.output, r.parameter, r.index, n, r.value, r.conf)
                 for r in df.itertuples() if r.index in ("S1", "ST")]
    return rows


def test_convergence_defaults_second_order_and_method():
    names, Y = design(R=1, N=256)
    kw = dict(output="L_x", second_order=True, conf_level=0.9, seed=2)
    conv = analysis.sobol_convergence(names, Y, n_base=256, **kw)     # steps 4, 200 resamples
    assert list(conv.itertuples(index=False, name=None)) == convergence_reference(
        names, Y, n_base=256, steps=4, num_resamples=200)
    assert conv.index.tolist() == list(range(len(conv)))
    conv = analysis.sobol_convergence(names, Y, n_base=256, steps=2, num_resamples=5,
                                      conf_method="asymptotic", **kw)
    assert list(conv.itertuples(index=False, name=None)) == convergence_reference(
        names, Y, n_base=256, steps=2, num_resamples=5, conf_method="asymptotic")


def test_replicated_convergence_is_the_mean_and_t_interval_of_each_design():
    # 128 base points, 3 steps: N = 32, 64, 128 (a fourth step would add N = 16)
    names, Y = design(R=2, N=128)
    kw = dict(output="L_x", second_order=True, conf_level=0.9, seed=2)
    conv = analysis.sobol_convergence(names, Y, n_base=128, steps=3, replicates=2, **kw)
    each = [convergence_reference(names, Yr, n_base=128, steps=3, num_resamples=1)
            for Yr in np.split(Y, 2)]
    values = np.array([[r[4] for r in e] for e in each])
    assert [r[:4] for r in conv.itertuples(index=False, name=None)] == [r[:4] for r in each[0]]
    np.testing.assert_allclose(conv["value"], values.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(conv["conf"], stats.t.ppf(0.95, 1) * values.std(axis=0, ddof=1)
                               / math.sqrt(2), rtol=1e-12)
    assert conv.index.tolist() == list(range(len(conv)))


def test_morris_indices_are_salibs_with_the_seed_level_and_levels():
    from SALib.analyze import morris as salib_morris
    names = ("a", "b", "c")
    X = sampling.morris_design(names, 8, levels=6, seed=6)
    Y = X[:, 0] + 3.0 * X[:, 1] ** 2 + X[:, 0] * X[:, 2]
    df = analysis.morris_indices(names, X, Y, output="L_x", levels=6, num_resamples=50,
                                 conf_level=0.8, seed=6)
    # seed 6: integers(1, 2**31 - 1) and integers(2, 2**31 - 1) differ there (not for every seed)
    seed = int(sampling.bootstrap_rng(6, 2).integers(1, 2**31 - 1))
    ref = salib_morris.analyze(sampling.unit_problem(names), X, Y, num_resamples=50,
                               conf_level=0.8, num_levels=6, seed=seed)
    table = df.set_index(["parameter", "index"])
    for j, name in enumerate(names):
        assert table.loc[(name, "mu_star"), "value"] == float(ref["mu_star"][j])
        assert table.loc[(name, "mu_star"), "conf"] == float(ref["mu_star_conf"][j])
        assert table.loc[(name, "mu"), "value"] == float(ref["mu"][j])
    assert set(df.output) == {"L_x"}
