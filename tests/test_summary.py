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
