"""spart_uq.probability pinned where the other tests see it only through a study:
each distribution's quantile function at fixed points against its formula, its
SALib form and description, and the design helpers' shapes and constants.

Written from mutation testing (docs/mutation.md); the streams themselves are
pinned in test_golden.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from spart_uq.probability import analysis, sampling
from spart_uq.probability.distributions import PARAMETERS, SALIB_NAME, make_distribution

U = np.array([0.0, 1e-13, 0.1, 0.5, 0.9, 1.0])
U_CLIPPED = np.clip(U, 1e-12, 1 - 1e-12)

CASES = {
    "uniform": ({"low": 2.0, "high": 6.0}, lambda u: 2.0 + 4.0 * u),
    "triangular": ({"low": 1.0, "mode": 2.0, "high": 5.0},
                   lambda u: stats.triang.ppf(u, 0.25, 1.0, 4.0)),
    "normal": ({"mean": 3.0, "sd": 2.0}, lambda u: 3.0 + 2.0 * stats.norm.ppf(u)),
    "truncnorm": ({"mean": 3.0, "sd": 2.0, "low": 1.0, "high": 4.0},
                  lambda u: stats.truncnorm.ppf(u, -1.0, 0.5, loc=3.0, scale=2.0)),
    "lognormal": ({"mu": 1.0, "sigma": 0.5}, lambda u: np.exp(1.0 + 0.5 * stats.norm.ppf(u))),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_quantile_function_is_the_law_s(name):
    params, ppf = CASES[name]
    d = make_distribution("inputs.x", {"dist": name, **params, "why": "a test"})
    np.testing.assert_allclose(d.ppf(U), ppf(U_CLIPPED), rtol=1e-14, atol=0)
    assert d.bounded is (name in ("uniform", "triangular", "truncnorm"))
    assert np.all(np.isfinite(d.ppf([0.0, 1.0])))


def test_laws_and_their_parameters():
    assert PARAMETERS == {"uniform": ("low", "high"), "triangular": ("low", "mode", "high"),
                          "normal": ("mean", "sd"), "truncnorm": ("mean", "sd", "low", "high"),
                          "lognormal": ("mu", "sigma")}
    assert SALIB_NAME == {"uniform": "unif", "triangular": "triang", "normal": "norm",
                          "truncnorm": "truncnorm", "lognormal": "lognorm"}


def test_salib_form_and_description():
    def make(name):
        return make_distribution("inputs.x", {"dist": name, **CASES[name][0]})
    assert make("uniform").salib() == ("unif", [2.0, 6.0])
    assert make("triangular").salib() == ("triang", [1.0, 5.0, 0.25])
    assert make("normal").salib() == ("norm", [3.0, 2.0])
    assert make("truncnorm").salib() == ("truncnorm", [1.0, 4.0, 3.0, 2.0])
    assert make("lognormal").salib() == ("lognorm", [1.0, 0.5])
    assert make("truncnorm").describe() == "truncnorm(mean=3, sd=2, low=1, high=4)"
    assert make("triangular").describe() == "triangular(low=1, mode=2, high=5)"


def test_triangular_mode_may_sit_at_either_end():
    for mode in (1.0, 5.0):
        d = make_distribution("inputs.x", {"dist": "triangular", "low": 1.0, "mode": mode,
                                           "high": 5.0})
        assert d.ppf([0.5])[0] == pytest.approx(stats.triang.ppf(0.5, (mode - 1) / 4, 1.0, 4.0))


def test_design_helpers():
    assert sampling.MC_BLOCK == 4096
    assert sampling.unit_problem(["a", "b"]) == {"num_vars": 2, "names": ["a", "b"],
                                                 "bounds": [[0.0, 1.0], [0.0, 1.0]]}
    assert sampling.sobol_design(("a", "b"), 16, second_order=True, seed=1).shape == (96, 2)
    assert sampling.sobol_design(("a", "b"), 16, second_order=False, seed=1).shape == (64, 2)
    assert sampling.sobol_design(("a", "b"), 16, second_order=True, seed=1,
                                 replicates=3).shape == (288, 2)
    assert sampling.morris_design(("a", "b", "c"), 5, levels=4, seed=1).shape == (20, 3)
    assert analysis.sobol_rows_per_base(3, True) == 8
    assert analysis.sobol_rows_per_base(3, False) == 5
    assert analysis.GAIN_BAND == (0.08, 0.10)
    assert analysis.BOOTSTRAP_MAX == 20_000


@pytest.mark.parametrize("start, stop", [(0, 0), (0, 1), (4095, 4097), (5000, 13000)])
def test_random_rows_are_their_blocks(start, stop):
    """Row i is row i % MC_BLOCK of block i // MC_BLOCK's own stream."""
    rows = sampling.random_rows(2, start, stop, seed=9)
    assert rows.shape == (stop - start, 2)
    for i in {start, stop - 1} if stop > start else ():
        block = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(3, i // 4096)))
        np.testing.assert_array_equal(rows[i - start], block.random((4096, 2))[i % 4096])


def test_int_seed_is_odd_and_from_its_own_stream():
    s = sampling._int_seed(5, 0)
    state = int(np.random.SeedSequence(5, spawn_key=(0,)).generate_state(1, np.uint32)[0])
    assert s == state | 1 and s % 2 == 1


def test_summary_of_no_value_and_of_one():
    none = analysis.summarize(np.array([math.nan, math.inf]), output="L_tot")
    assert none.statistic.tolist() == ["n_runs", "n_ok"] and none.value.tolist() == [2, 0]
    one = analysis.summarize(np.array([3.0]), output="L_tot").set_index("statistic")
    assert one.loc["mean", "value"] == 3.0 and math.isnan(one.loc["sd", "value"])


# -- the analysers against their definitions, on small synthetic samples ------------

Z95 = stats.norm.ppf(0.975)


def cluster_se(x, labels):
    """Between-cluster (ratio estimator) standard error of mean(x), written out."""
    sums = np.array([x[labels == g].sum() for g in np.unique(labels)])
    counts = np.array([(labels == g).sum() for g in np.unique(labels)])
    m, G = sums.sum() / counts.sum(), sums.size
    return math.sqrt(G / (G - 1) * ((sums - m * counts) ** 2).sum()) / counts.sum()


def wilson(p, n):
    denom, centre = 1 + Z95**2 / n, p + Z95**2 / (2 * n)
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n**2))
    return (centre - half) / denom, (centre + half) / denom


def row(summary, name):
    return summary.set_index("statistic").loc[name, ["value", "low", "high"]].to_numpy(float)


@pytest.mark.parametrize("how", ["group", "clusters"])
def test_clustered_summary_is_its_definition(how):
    u = sampling.random_rows(1, 0, 600, seed=4)[:, 0]
    g = 0.2 * u - 0.05 + 0.01 * np.repeat(np.arange(60) % 7, 10)   # groups of 10 alike
    labels = np.repeat(np.arange(60), 10)
    kw = dict(group=10) if how == "group" else dict(clusters=labels)
    s = analysis.summarize(g, output="G", **kw)
    se = cluster_se(g, labels)
    np.testing.assert_allclose(row(s, "mean")[1:], [g.mean() - Z95 * se, g.mean() + Z95 * se],
                               rtol=1e-12)
    for name, q in (("q05", 0.05), ("q50", 0.5), ("q95", 0.95)):
        x = np.quantile(g, q)
        se_f = cluster_se((g <= x).astype(float), labels)
        np.testing.assert_allclose(row(s, name), [x, *np.quantile(
            g, [max(q - Z95 * se_f, 0.0), min(q + Z95 * se_f, 1.0)])], rtol=1e-12)
    hit = g < 0
    p = hit.mean()
    n_eff = np.clip(p * (1 - p) / cluster_se(hit.astype(float), labels) ** 2, 60, 600)
    np.testing.assert_allclose(row(s, "P(G<0)"), [p, *wilson(p, n_eff)], rtol=1e-12)
    band = (g >= 0.08) & (g <= 0.10)
    assert row(s, "P(8%<=G<=10%)")[0] == band.mean()


def test_no_intervals_for_a_grid():
    s = analysis.summarize(np.linspace(-1.0, 1.0, 41), output="G", intervals=False)
    assert s.set_index("statistic").loc[["mean", "q50", "P(G<0)"], ["low", "high"]].isna().all().all()
    assert row(s, "P(G<0)")[0] == 20 / 41


def test_bootstrap_summary_is_its_definition():
    v = sampling.random_rows(1, 0, 300, seed=8)[:, 0]
    s = analysis.summarize(v, output="L_tot", conf_level=0.9, num_resamples=30, seed=5)
    rng = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(4, 3, 300)))
    res = v[rng.integers(0, 300, size=(30, 300))]
    np.testing.assert_allclose(row(s, "mean")[1:], np.quantile(res.mean(axis=1), [0.05, 0.95]),
                               rtol=1e-12)
    q05 = np.quantile(res, 0.05, axis=1)
    np.testing.assert_allclose(row(s, "q05")[1:], np.quantile(q05, [0.05, 0.95]), rtol=1e-12)
    assert row(s, "sd")[0] == np.std(v, ddof=1) and math.isnan(row(s, "sd")[1])


def test_replicated_sobol_indices_are_the_mean_and_t_interval_of_the_designs():
    names, R = ("a", "b"), 3
    X = sampling.sobol_design(names, 16, second_order=True, seed=2, replicates=R)
    Y = X[:, 0] + 2.0 * X[:, 1] ** 2 + X[:, 0] * X[:, 1]
    kw = dict(output="Y", second_order=True, conf_level=0.9, seed=2)
    rep = analysis.sobol_indices(names, Y, num_resamples=10, replicates=R, **kw)
    each = np.stack([analysis.sobol_indices(names, Yr, num_resamples=1, **kw)["value"].to_numpy()
                     for Yr in np.split(Y, R)])
    np.testing.assert_allclose(rep["value"], each.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(rep["conf"], stats.t.ppf(0.95, R - 1) * each.std(axis=0, ddof=1)
                               / math.sqrt(R), rtol=1e-12)
    with pytest.raises(ValueError, match="replicates: 95 runs do not split into 3"):
        analysis.sobol_indices(names, Y[:95], num_resamples=10, replicates=R, **kw)


def test_convergence_rows_are_the_indices_of_prefixes():
    names = ("a", "b")
    X = sampling.sobol_design(names, 64, second_order=False, seed=3)
    Y = X[:, 0] + X[:, 1] ** 3
    kw = dict(output="Y", second_order=False, conf_level=0.95, seed=3)
    conv = analysis.sobol_convergence(names, Y, n_base=64, steps=3, **kw)
    assert sorted(set(conv.N)) == [16, 32, 64]
    assert list(conv.columns) == ["output", "parameter", "index", "N", "value", "conf"]
    for n in (16, 32, 64):
        full = analysis.sobol_indices(names, Y[:n * 4], num_resamples=200, **kw)
        full = full[full["index"].isin(["S1", "ST"])]
        np.testing.assert_array_equal(conv[conv.N == n]["value"].to_numpy(),
                                      full["value"].to_numpy())
    assert sorted(set(analysis.sobol_convergence(names, Y, n_base=64, steps=4, **kw).N)) == \
        [16, 32, 64]   # N/8 = 8 base points is too few, and left out


# -- spin_gain: the twin is the same SPART, with the options it shares ------------------

def test_the_twin_takes_the_row_s_inputs_and_the_shared_options():
    from spart_uq import simulate
    from spart_uq.probability.gain import spin_gain
    row = {"F0": 30000.0, "B": 9.5, "M0": 500.0, "M_ch": 20.0, "V_ent": 300.0, "I_sp": 2500.0}
    g = spin_gain(row, spinup_speed_loss=0.1, gravity=False)
    twin = simulate({**row, "omega0": 0.0, "k_rot": 0.0, "V_ent": 300.0 / 0.9}, spin="none",
                    gravity=False)
    assert g["L_twin"].iloc[0] == twin["L_tot"].iloc[0]
    assert g["L_spin"].iloc[0] == simulate(row, gravity=False)["L_tot"].iloc[0]
    lossy = spin_gain({**row, "nu": 0.6}, thrust_loss=True)
    ratio = (1.0 + 1.25 / 0.25 * 0.125**2) ** (1.0 / 0.4)
    assert lossy["L_spin"].iloc[0] == simulate({**row, "I_sp": 2500.0 / ratio})["L_tot"].iloc[0]


def test_spin_gain_options_and_inputs_are_named():
    from spart_uq.probability.gain import spin_gain
    with pytest.raises(ValueError, match="option 'spinup_speed_loss' must be a number in"):
        spin_gain({}, spinup_speed_loss=True)
    with pytest.raises(TypeError, match="'inputs' must be a mapping or a pandas.DataFrame; got list"):
        spin_gain([280.0])
    with pytest.raises(TypeError, match="'nu'"):
        spin_gain({"nu": "0.6"}, thrust_loss=True)
