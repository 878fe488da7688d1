"""Summary statistics of an output: intervals that cover, seeded and bounded in memory."""
import numpy as np
import pytest

from spart_uq.probability.analysis import BOOTSTRAP_MAX, summarize


def table(df):
    return df.set_index("statistic")


@pytest.mark.parametrize("n", [BOOTSTRAP_MAX, 10 * BOOTSTRAP_MAX])
def test_intervals_have_the_theoretical_width(n):
    # For n normal values the 95 % half-widths are 1.96 sd/sqrt(n) for the mean and
    # 1.96 sqrt(p (1 - p) / n) / pdf(x_p) for the p-quantile; 200 bootstrap replicates
    # estimate a width to about 1/sqrt(2 * 200) = 5 %, so 20 % is a safe margin.
    # Up to BOOTSTRAP_MAX values the intervals are bootstrapped, beyond they are
    # the normal and order-statistic ones: both must have these widths.
    v = np.random.default_rng(1).normal(size=n)
    s = table(summarize(v, output="G", seed=3))
    pdf = lambda x: np.exp(-x * x / 2) / np.sqrt(2 * np.pi)  # noqa: E731
    theory = {"mean": 1.96 / np.sqrt(n)}
    for stat, p, x in (("q05", 0.05, -1.6449), ("q50", 0.5, 0.0), ("q95", 0.95, 1.6449)):
        theory[stat] = 1.96 * np.sqrt(p * (1 - p) / n) / pdf(x)
    for stat, half in theory.items():
        got = (s.loc[stat, "high"] - s.loc[stat, "low"]) / 2
        assert got == pytest.approx(half, rel=0.2), stat
        assert s.loc[stat, "low"] <= s.loc[stat, "value"] <= s.loc[stat, "high"]
    # P(8% <= G <= 10%) of a standard normal is ~0.0080 (Wilson interval).
    assert s.loc["P(8%<=G<=10%)", "low"] < 0.00797 < s.loc["P(8%<=G<=10%)", "high"]
    assert s.loc["P(G<0)", "low"] < 0.5 < s.loc["P(G<0)", "high"]


def test_same_seed_same_intervals_and_seed_zero_honoured():
    v = np.random.default_rng(2).random(5000)
    a, b = summarize(v, output="L_tot", seed=0), summarize(v, output="L_tot", seed=0)
    assert a.equals(b)
    assert not a.equals(summarize(v, output="L_tot", seed=1))


def test_failed_runs_counted_not_summarised():
    v = np.array([1.0, np.nan, 3.0, np.nan, 2.0])
    s = table(summarize(v, output="L_tot"))
    assert s.loc["n_runs", "value"] == 5 and s.loc["n_ok", "value"] == 3
    assert s.loc["mean", "value"] == pytest.approx(2.0)


def test_large_samples_use_order_statistic_intervals():
    v = np.random.default_rng(4).normal(size=BOOTSTRAP_MAX + 1)
    s = table(summarize(v, output="G"))
    sv = np.sort(v)
    assert s.loc["q50", "low"] in sv and s.loc["q50", "high"] in sv  # order statistics
    assert s.loc["q50", "low"] < 0.0 < s.loc["q50", "high"]


def grouped_draws(rng, groups, per):
    """Values in consecutive groups of ``per`` that are independent only between groups:
    each group repeats one draw U - 0.1 (U uniform on [0, 1]) with a little noise of its own,
    as the runs of a Saltelli base point repeat its coordinates."""
    base = rng.random(groups) - 0.1
    return (base[:, None] + 0.002 * rng.standard_normal((groups, per))).ravel()


def test_grouped_intervals_cover_where_the_runs_of_a_group_are_alike():
    # Y = U - 0.1: mean 0.4, q_p = p - 0.1, P(0.08 <= Y <= 0.10) = 0.02, P(Y < 0) = 0.1
    # (the noise shifts none of these by more than 1e-4).  Over 200 samples of 300
    # groups of 8, the 95 % intervals that treat groups as the units must cover
    # about 95 % of the time (binomial sd 1.5 %); those that treat the 2400 values
    # as independent are sqrt(8) too narrow and cover about half the time.
    truth = {"mean": 0.4, "q05": -0.05, "q50": 0.4, "q95": 0.85,
             "P(8%<=G<=10%)": 0.02, "P(G<0)": 0.1}
    rng = np.random.default_rng(11)
    hits = {"grouped": dict.fromkeys(truth, 0), "naive": dict.fromkeys(truth, 0)}
    reps = 200
    for _ in range(reps):
        v = grouped_draws(rng, 300, 8)
        for kind, group in (("grouped", 8), ("naive", 1)):
            s = table(summarize(v, output="G", group=group, num_resamples=100))
            for k, t in truth.items():
                hits[kind][k] += s.loc[k, "low"] <= t <= s.loc[k, "high"]
    for k in truth:
        assert 0.89 <= hits["grouped"][k] / reps <= 0.99, (k, hits["grouped"][k])
        assert hits["naive"][k] / reps < 0.8, (k, hits["naive"][k])


def test_grouped_intervals_leave_out_runs_without_a_value():
    rng = np.random.default_rng(5)
    v = grouped_draws(rng, 400, 6)
    holed = v.copy()
    holed[rng.choice(v.size, 300, replace=False)] = np.nan
    s = table(summarize(holed, output="G", group=6))
    assert s.loc["n_runs", "value"] == v.size and s.loc["n_ok", "value"] == v.size - 300
    for k in ("mean", "q05", "q50", "q95", "P(G<0)"):
        assert s.loc[k, "low"] <= s.loc[k, "value"] <= s.loc[k, "high"], k
    # independent values, grouped anyway: the groups add no correlation, so the
    # grouped intervals have about the widths of the ungrouped ones (n > BOOTSTRAP_MAX:
    # normal and order-statistic intervals; 2e5 values in 25,000 groups of 8)
    w = rng.normal(size=200_000)
    grouped, plain = table(summarize(w, output="G", group=8)), table(summarize(w, output="G"))
    for k in ("mean", "q05", "q50", "q95", "P(G<0)"):
        width = grouped.loc[k, "high"] - grouped.loc[k, "low"]
        assert width == pytest.approx(plain.loc[k, "high"] - plain.loc[k, "low"], rel=0.1), k


def test_probability_intervals_end_exactly_at_0_and_1():
    # No G in 8-10 % and none below 0: the Wilson interval starts at 0 exactly
    # (centre - half left 1.4e-20 for 12,000 runs); all below 0: it ends at 1.
    v = np.random.default_rng(4).uniform(0.2, 0.3, 12_000)
    s = table(summarize(v, output="G"))
    for stat in ("P(8%<=G<=10%)", "P(G<0)"):
        assert s.loc[stat, "value"] == 0.0 and s.loc[stat, "low"] == 0.0
        assert 0.0 < s.loc[stat, "high"] < 5e-4     # about 3.84 / n
    s = table(summarize(-v, output="G"))
    assert s.loc["P(G<0)", "high"] == 1.0 and 1 - 5e-4 < s.loc["P(G<0)", "low"] < 1.0
    # away from the ends: Wilson's interval of 50 hits in 100 is 0.4038-0.5962
    s = table(summarize(np.r_[np.full(50, -1.0), np.full(50, 1.0)], output="G"))
    assert (s.loc["P(G<0)", "low"], s.loc["P(G<0)", "high"]) == pytest.approx((0.4038, 0.5962),
                                                                               abs=1e-4)


def test_clusters_make_a_design_row_the_unit():
    # Five scenarios on one design of 400 rows (run j takes row j % 400): the runs
    # of a row differ by a fixed offset, so only the rows are independent.  The
    # mean's interval is then z sd(row means) / sqrt(rows) (helper-14 found the
    # pooled intervals treating 2,000 runs as independent: half the real spread
    # for G, twice it for depths).
    rng = np.random.default_rng(7)
    row = rng.normal(size=400)
    v = np.concatenate([row + k for k in range(5)])
    labels = np.arange(v.size) % 400
    s = table(summarize(v, output="L_tot", clusters=labels))
    half = (s.loc["mean", "high"] - s.loc["mean", "low"]) / 2
    means = v.reshape(5, 400).mean(axis=0)
    assert half == pytest.approx(1.959964 * means.std(ddof=1) / np.sqrt(400), rel=1e-6)
    naive = table(summarize(v, output="L_tot"))
    assert (naive.loc["mean", "high"] - naive.loc["mean", "low"]) / 2 < 0.9 * half  # too narrow
    with pytest.raises(ValueError, match="clusters"):
        summarize(v, output="L_tot", clusters=labels[:-1])


@pytest.mark.parametrize("kw, match", [(dict(conf_level=95), "conf_level"),
                                       (dict(group=0), "group"), (dict(group=1.5), "group")])
def test_summarize_refuses_bad_options_by_name(kw, match):
    # helper-13: conf_level=95 failed inside numpy's quantile, group=0 divided by zero
    with pytest.raises(ValueError, match=match):
        summarize(np.arange(10.0), output="L_tot", **kw)
    with pytest.raises(ValueError, match="1-D"):
        summarize(np.ones((3, 3)), output="L_tot")
