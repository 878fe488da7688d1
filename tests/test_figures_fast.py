"""The thinned curves of the spread figures draw what the full ones would (issue 18)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from scipy.stats import gaussian_kde  # noqa: E402

from spart_uq.studies.figures import spread  # noqa: E402


def _full_ecdf(values, x):
    return np.searchsorted(np.sort(values), x, side="right") / values.size


def test_ecdf_corners_lie_on_the_ecdf_and_miss_no_cell():
    values = np.random.default_rng(3).gamma(2.0, 1.0, 100_000)
    x, y = spread._ecdf_corners(values)
    assert 1000 < x.size < 8000                      # thinned, by a factor of 10 or more
    assert (x[0], y[0], y[-1]) == (values.min(), 0.0, 1.0)
    assert np.array_equal(y[1:], _full_ecdf(values, x[1:]))   # exact at every corner
    assert np.all(np.diff(x) >= 0) and np.all(np.diff(y) > 0)
    # between two corners the full ECDF moves by at most one cell of either axis
    span = np.ptp(values)
    gaps_x, gaps_y = np.diff(x[1:]), np.diff(y[1:])
    assert np.all((gaps_x <= 2 * span / 2000) | (gaps_y <= 2 / 2000))


def test_small_samples_keep_every_step():
    values = np.array([3.0, 1.0, 2.0, 2.0])
    x, y = spread._ecdf_corners(values)
    assert x.tolist() == [1.0, 1.0, 2.0, 2.0, 3.0]
    assert y.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_binned_kde_is_the_kde_of_the_values():
    values = np.random.default_rng(4).normal(140.0, 12.0, 100_000)
    ax = Figure().add_subplot()
    spread._binned_kde(values, ax, "C0")
    (line,) = ax.lines
    grid, density = line.get_data()
    assert grid.min() >= values.min() and grid.max() <= values.max()   # cut = 0
    exact = gaussian_kde(values)(grid[::20])          # Scott's rule on every value
    assert np.max(np.abs(density[::20] - exact)) < 2e-3 * exact.max()


def _two_figures(out, processes):
    import pandas as pd

    from spart_uq.studies import sections
    frame = pd.DataFrame({"G": np.linspace(-0.01, 0.12, 500),
                          "L_spin": np.linspace(100, 150, 500), "L_twin": np.linspace(98, 140, 500)})
    with sections.drawn_together(processes):
        pairs = [sections.figure(out, "ecdf.png", "c1", spread.plot_gain_ecdf, frame),
                 sections.figure(out, "depth.png", "c2", spread.plot_depth_distributions, frame)]
        assert not (out / "ecdf.png").exists()        # noted, not drawn, inside the block
    return pairs


def test_figures_drawn_together_in_forked_children_are_the_serial_ones(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    assert _two_figures(tmp_path / "a", 2) == [("ecdf.png", "c1"), ("depth.png", "c2")]
    _two_figures(tmp_path / "b", 1)
    for name in ("ecdf.png", "depth.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_an_error_in_a_forked_figure_reaches_the_caller(tmp_path):
    import pandas as pd
    import pytest

    from spart_uq.studies import sections
    with pytest.raises(ValueError, match="missing column"):
        with sections.drawn_together(2):
            sections.figure(tmp_path, "ok.png", "", spread.plot_gain_ecdf,
                            pd.DataFrame({"G": [0.1, 0.2]}))
            sections.figure(tmp_path, "bad.png", "", spread.plot_gain_ecdf,
                            pd.DataFrame({"x": [1.0]}))
    assert (tmp_path / "ok.png").exists() and not (tmp_path / "bad.png").exists()


def test_no_process_count_means_every_usable_core(tmp_path, monkeypatch):
    import multiprocessing

    from spart_uq.studies import sections
    asked = []
    fork = multiprocessing.get_context("fork")

    class Context:
        def Pool(self, processes, **kw):
            asked.append(processes)
            return fork.Pool(processes, **kw)

        def Value(self, *args):
            return fork.Value(*args)
    monkeypatch.setattr(sections.mp, "get_context", lambda method: Context())
    monkeypatch.setattr(sections, "_draw", lambda job: None)
    monkeypatch.setattr(sections, "usable_cores", lambda: 2)
    with sections.drawn_together(None):
        for name in ("a.png", "b.png", "c.png"):
            sections.figure(tmp_path, name, "", spread.plot_gain_ecdf, None)
    assert asked == [1]   # this process and one child: the two cores
    monkeypatch.setattr(sections, "usable_cores", lambda: 1)   # e.g. under taskset -c 0
    with sections.drawn_together(None):
        for name in ("a.png", "b.png", "c.png"):
            sections.figure(tmp_path, name, "", spread.plot_gain_ecdf, None)
    assert asked == [1]   # drawn here, no child


def test_rank_correlations_are_pandas_spearman_with_ties_and_missing_values():
    import warnings
    from spart_uq.studies.findings import rank_correlations
    rng = np.random.default_rng(3)
    n = 2000
    frame = pd.DataFrame({"x": rng.random(n), "t": rng.integers(0, 5, n).astype(float),
                          "c": np.ones(n)})
    frame["y"] = frame.x + 0.3 * frame.t + rng.normal(0, 0.2, n)
    frame.loc[::7, "y"] = np.nan                       # missing outputs are left out
    got = rank_correlations(frame, ["x", "t", "c"], "y")
    with warnings.catch_warnings():   # scipy's, for the constant column pandas passes it
        warnings.simplefilter("ignore")
        want = frame[["x", "t", "c"]].corrwith(frame["y"], method="spearman")
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=1e-12, atol=0)
    assert np.isnan(got["c"]) and got["x"] > 0.3 and got["t"] > 0.3
    frame.loc[::5, "x"] = np.nan                       # a missing input: pandas' own rule
    np.testing.assert_allclose(
        rank_correlations(frame, ["x", "t"], "y").to_numpy(),
        frame[["x", "t"]].corrwith(frame["y"], method="spearman").to_numpy(), rtol=1e-12)


def test_rank_correlations_reuse_the_inputs_ranks_only_for_the_same_sample():
    """The inputs' ranks are kept for the next output of the same sample; another
    frame, or other inputs, are ranked afresh (pandas' spearman is the check)."""
    from spart_uq.studies import findings
    rng = np.random.default_rng(5)
    n = 3000

    def frame():
        f = pd.DataFrame({"x": rng.random(n), "z": rng.random(n)})
        f["y"] = f.x - f.z + rng.normal(0, 0.3, n)
        f["w"] = f.z ** 3 + rng.normal(0, 0.1, n)
        return f

    first, second = frame(), frame()
    calls = [(first, ["x", "z"], "y"), (first, ["x", "z"], "w"), (second, ["x", "z"], "y"),
             (second, ["z"], "w"), (first, ["x", "z"], "w")]
    for sample, inputs, output in calls:
        got = findings.rank_correlations(sample, inputs, output)
        want = sample[inputs].corrwith(sample[output], method="spearman")
        np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=1e-12, atol=0)
        assert list(got.index) == inputs
    assert findings._ranked[0] is first   # the last call's sample is the one kept


def test_ranks_of_a_numeric_column_is_not_ranked_by_pandas(monkeypatch):
    """pandas' ranking holds the interpreter's lock, which the command's dispatch of
    chunks waits on while a thread ranks the figure sample: numeric columns without
    NaN are ranked by numpy."""
    from spart_uq.studies import findings
    frame = pd.DataFrame({"x": np.random.default_rng(2).random(500), "k": np.arange(500),
                          "n": np.r_[np.nan, np.ones(499)]})
    ranked = []
    original = pd.Series.rank
    monkeypatch.setattr(pd.Series, "rank", lambda self, *a, **k: ranked.append(self.name) or
                        original(self, *a, **k))
    monkeypatch.setattr(pd.DataFrame, "rank", lambda self, *a, **k: ranked.extend(self) or
                        self.apply(original))
    findings.ranks_of(frame, ["x", "k", "n"])
    assert ranked == ["n"]


def test_ranks_of_are_pandas_ranks_of_every_kind_of_column():
    """numpy's ranks where a column is numeric without NaN, pandas' elsewhere: the
    values are pandas' rank() either way (ties averaged, NaN kept as NaN)."""
    from spart_uq.studies import findings
    rng = np.random.default_rng(9)
    n = 2000
    frame = pd.DataFrame({
        "smooth": rng.normal(size=n),
        "ties": np.round(rng.random(n), 2),
        "ints": rng.integers(0, 7, n),
        "zeros": np.where(rng.random(n) < 0.5, -0.0, 0.0),
        "infinite": np.where(rng.random(n) < 0.1, np.inf, rng.random(n)),
        "nan": np.where(rng.random(n) < 0.1, np.nan, rng.random(n)),
        "text": rng.choice(["a", "b", "c"], n),
    })
    frame.index = frame.index + 10     # the ranks keep the sample's own index
    got = findings.ranks_of(frame, list(frame))
    pd.testing.assert_frame_equal(got, frame.rank(), check_exact=True)
    kept = findings._ranked[1]["smooth"]
    again = findings.ranks_of(frame, ["ties", "smooth"])   # ranked once, then kept
    assert findings._ranked[0] is frame and findings._ranked[1]["smooth"] is kept
    assert list(again) == ["ties", "smooth"]
    assert findings._average_ranks(np.array([3.0])).tolist() == [1.0]
    assert findings._average_ranks(np.arange(4)[::-1]).tolist() == [4.0, 3.0, 2.0, 1.0]
    assert findings._average_ranks(frame["nan"].to_numpy()) is None
    assert findings._average_ranks(frame["text"].to_numpy()) is None
    assert findings._average_ranks(np.array([], float)) is None
    np.testing.assert_array_equal(findings._average_ranks(np.array([2.0, 1.0, 2.0, 5.0])),
                                  [2.5, 1.0, 2.5, 4.0])
