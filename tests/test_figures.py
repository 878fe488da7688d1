"""Tests of spart_uq.studies.figures on small synthetic tables (Agg backend, no display)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from PIL import Image  # noqa: E402

from spart_uq.studies import figures  # noqa: E402

PARAMS = ["F0", "B", "mu0"]


def drawn(ax):
    """Number of lines, patches and collections on ax (what the plot put there)."""
    return len(ax.lines) + len(ax.patches) + len(ax.collections)


@pytest.fixture
def samples():
    rng = np.random.default_rng(1)
    n = 300
    L_twin = rng.normal(100.0, 5.0, n)
    G = rng.normal(0.05, 0.04, n)
    frame = pd.DataFrame({"L_twin": L_twin, "L_spin": L_twin * (1 + G), "G": G,
                          "F0": rng.uniform(2e4, 3e4, n), "B": rng.uniform(9, 13, n)})
    frame.loc[[3, 7], "L_spin"] = np.nan
    frame.loc[5, "G"] = np.nan
    return frame


@pytest.fixture
def indices():
    rows = []
    for i, p in enumerate(PARAMS):
        rows += [("L_tot", p, None, "S1", 0.1 * (i + 1), 0.02),
                 ("L_tot", p, None, "ST", 0.15 * (i + 1), 0.03),
                 ("L_tot", p, None, "mu_star", 2.0 * (i + 1), 0.4),
                 ("L_tot", p, None, "sigma", 1.0 + i, np.nan)]
    rows += [("L_tot", "F0", "B", "S2", 0.05, 0.01), ("L_tot", "F0", "mu0", "S2", -0.01, 0.01),
             ("L_tot", "B", "mu0", "S2", 0.02, 0.01), ("G", "F0", None, "S1", 0.5, 0.1)]
    return pd.DataFrame(rows, columns=["output", "parameter", "parameter_2", "index",
                                       "value", "conf"])


@pytest.fixture
def convergence():
    rows = [("L_tot", p, k, N, 0.2 + 0.1 * i + (0.05 if k == "ST" else 0) + 1 / N, 2 / np.sqrt(N))
            for i, p in enumerate(PARAMS) for k in ("S1", "ST") for N in (64, 128, 256, 512)]
    return pd.DataFrame(rows, columns=["output", "parameter", "index", "N", "value", "conf"])


@pytest.fixture
def band():
    M_ch = np.array([150.0, 200.0, 250.0])
    rows = []
    for out, base in (("L_tot", 300.0), ("V_ent", 400.0), ("L_in", 80.0)):
        med = base - 0.1 * M_ch
        rows += [{"M_ch": m, "output": out, "q05": v * 0.9, "q50": v, "q95": v * 1.1}
                 for m, v in zip(M_ch, med)]
    return pd.DataFrame(rows)


@pytest.fixture
def paper():
    return pd.DataFrame({"M_ch": [150.0, 200.0, 150.0, 200.0],
                         "output": ["V_ent", "V_ent", "L_in", "L_in"],
                         "value": [386.0, 381.0, 66.0, 61.0]})


@pytest.fixture
def table1():
    rows = [{"row": r, "quantity": q, "paper": 10.0, "model": 10.0 * (1 + d), "rel_dev": d}
            for r in (1, 4) for q, d in zip(figures.TABLE1_QUANTITIES,
                                            (0.02, -0.05, 0.01, 0.2, 0.03, np.nan))]
    rows[0]["rel_dev"] = 9.0  # row 1's L_in far off: clipped and labelled
    return pd.DataFrame(rows)


CASES = {
    "depth": lambda d, ax: figures.plot_depth_distributions(d["samples"], ax=ax),
    "ecdf": lambda d, ax: figures.plot_gain_ecdf(d["samples"], ax=ax),
    "sobol": lambda d, ax: figures.plot_sobol_indices(d["indices"], "L_tot", ax=ax),
    "s2": lambda d, ax: figures.plot_s2_heatmap(d["indices"], "L_tot", ax=ax),
    "morris": lambda d, ax: figures.plot_morris(d["indices"], "L_tot", ax=ax),
    "convergence": lambda d, ax: figures.plot_convergence(d["convergence"], "L_tot", ax=ax),
    "gain_vs_inputs": lambda d, ax: figures.plot_gain_vs_inputs(d["samples"], "F0", "B", ax=ax),
    "band": lambda d, ax: figures.plot_band(d["band"], d["paper"].assign(output="L_tot"),
                                            ax=ax),
    "fig1": lambda d, ax: figures.plot_fig1(d["band"], d["paper"], ax=ax),
    "table1": lambda d, ax: figures.plot_table1(d["table1"], ax=ax),
}


@pytest.fixture
def data(samples, indices, convergence, band, paper, table1):
    return {"samples": samples, "indices": indices, "convergence": convergence,
            "band": band, "paper": paper, "table1": table1}


@pytest.mark.parametrize("case", sorted(CASES))
def test_returns_axes_with_something_drawn(case, data):
    ax = CASES[case](data, None)
    assert isinstance(ax, Axes)
    assert drawn(ax) > 0
    assert ax.get_xlabel() and ax.get_ylabel()


@pytest.mark.parametrize("case", sorted(CASES))
def test_draws_on_the_given_ax(case, data):
    ax = Figure().add_subplot()
    assert CASES[case](data, ax) is ax
    assert drawn(ax) > 0


def test_labels_carry_units(data):
    assert figures.plot_gain_ecdf(data["samples"]).get_xlabel() == "spin gain G [%]"
    assert figures.plot_band(data["band"]).get_ylabel() == "L_tot [m]"
    assert figures.plot_band(data["band"]).get_xlabel() == "propellant mass M_ch [kg]"
    ax = figures.plot_gain_vs_inputs(data["samples"], "F0", "B")
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("F0 [N]", "B [N s²/m²]")


def test_gain_ecdf_legend_reports_probabilities(samples):
    ax = figures.plot_gain_ecdf(samples, band=(0.08, 0.10))
    G = samples["G"].dropna()
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"P(8–10 %) = {((G >= 0.08) & (G <= 0.10)).mean():.3f}" in texts
    assert f"P(G < 0) = {(G < 0).mean():.3f}" in texts
    assert ax.get_xlim()[0] < 0 < ax.get_xlim()[1]


def test_sobol_bars_have_error_bars(indices):
    ax = figures.plot_sobol_indices(indices, "L_tot")
    heights = sorted(p.get_height() for c in ax.containers[:2] for p in c)
    assert np.allclose(heights, sorted([0.1, 0.2, 0.3, 0.15, 0.3, 0.45]))
    assert len(ax.containers) == 2 + 6  # two bar groups, six error bars


def test_s2_heatmap_is_symmetric(indices):
    ax = figures.plot_s2_heatmap(indices, "L_tot")
    texts = sorted(t.get_text() for t in ax.texts)
    assert texts == sorted(["0.05", "0.05", "-0.01", "-0.01", "0.02", "0.02"])


def test_morris_labels_every_parameter(indices):
    ax = figures.plot_morris(indices, "L_tot")
    assert sorted(t.get_text() for t in ax.texts) == sorted(PARAMS)
    assert ax.get_xlabel() == "μ* of L_tot [m]"


def test_morris_names_crowded_points_beside_the_plot(indices):
    crowd = indices.copy()
    near = (crowd.parameter == "mu0") & crowd["index"].isin(["mu_star", "sigma"])
    crowd.loc[near & (crowd["index"] == "mu_star"), "value"] = 2.05   # next to F0 (2.0, 1.0)
    crowd.loc[near & (crowd["index"] == "sigma"), "value"] = 1.02
    ax = figures.plot_morris(crowd, "L_tot")
    texts = [t.get_text() for t in ax.texts]
    assert "B" in texts and "F0" not in texts and "mu0" not in texts
    box = [t for t in texts if t.startswith("too close to label")]
    assert len(box) == 1 and "mu0, F0" in box[0]


def test_band_of_a_deterministic_run_is_a_model_line(band):
    flat = band.assign(q05=band.q50, q95=band.q50)
    ax = figures.plot_band(flat, output="L_tot")
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["L_tot, model"]
    spread = figures.plot_band(band, output="L_tot")
    assert [t.get_text() for t in spread.get_legend().get_texts()] == ["L_tot, 5–95 %",
                                                                        "L_tot, median"]
    assert len(ax.collections) == len(spread.collections) - 1   # no empty 5-95 % band


def test_convergence_log2_axis(convergence):
    ax = figures.plot_convergence(convergence, "L_tot")
    assert ax.get_xscale() == "log"
    assert len(ax.collections) >= 2 * len(PARAMS)  # one shaded band per line


def test_convergence_ticks_are_plain_text_powers_of_two(convergence):
    # Unicode superscripts, not mathtext ($\\mathdefault{2^{10}}$), whose parser is slow
    ax = figures.plot_convergence(convergence, "L_tot")
    ax.figure.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert labels and all("$" not in t for t in labels)
    assert all(t.startswith("2") for t in labels)
    fmt = ax.xaxis.get_major_formatter()
    assert [fmt(v) for v in (1024.0, 8192.0, 0.5, 3.0)] == ["2¹⁰", "2¹³", "2⁻¹", "3"]


def test_gain_vs_inputs_hexbin_for_many_rows():
    rng = np.random.default_rng(0)
    n = figures.spread._HEXBIN_ROWS + 1
    frame = pd.DataFrame({"a": rng.random(n), "b": rng.random(n), "G": rng.random(n)})
    ax = figures.plot_gain_vs_inputs(frame, "a", "b")
    assert type(ax.collections[0]).__name__ == "PolyCollection"
    assert len(ax.figure.axes) == 2  # plot and colorbar


def test_fig1_has_twin_axis_and_one_legend(band, paper):
    ax = figures.plot_fig1(band, paper)
    twin = [a for a in ax.figure.axes if a is not ax][0]
    assert ax.get_ylabel() == "V_ent [m/s]" and twin.get_ylabel() == "L_in [m]"
    assert twin.get_legend() is None
    assert len(ax.get_legend().get_texts()) == 6


def test_table1_clips_and_labels_outlier(table1):
    ax = figures.plot_table1(table1)
    assert ax.get_ylim()[1] < 100
    assert [t.get_text() for t in ax.texts] == ["+900 %"]


@pytest.mark.parametrize("call, frame_key, column", [
    (lambda f: figures.plot_depth_distributions(f), "samples", "L_twin"),
    (lambda f: figures.plot_gain_ecdf(f), "samples", "G"),
    (lambda f: figures.plot_gain_vs_inputs(f, "F0", "B"), "samples", "B"),
    (lambda f: figures.plot_sobol_indices(f, "L_tot"), "indices", "conf"),
    (lambda f: figures.plot_s2_heatmap(f, "L_tot"), "indices", "parameter_2"),
    (lambda f: figures.plot_morris(f, "L_tot"), "indices", "value"),
    (lambda f: figures.plot_convergence(f, "L_tot"), "convergence", "N"),
    (lambda f: figures.plot_band(f), "band", "q95"),
    (lambda f: figures.plot_fig1(f), "band", "M_ch"),
    (lambda f: figures.plot_table1(f), "table1", "rel_dev"),
])
def test_missing_column_is_named(call, frame_key, column, data):
    with pytest.raises(ValueError, match=repr(column)):
        call(data[frame_key].drop(columns=column))


def test_missing_paper_column_is_named(band, paper):
    with pytest.raises(ValueError, match="'value'"):
        figures.plot_band(band, paper.drop(columns="value"))
    with pytest.raises(ValueError, match="'output'"):
        figures.plot_fig1(band, paper.drop(columns="output"))


def test_bad_input_raises(data):
    with pytest.raises(ValueError, match="'nope'"):
        figures.plot_sobol_indices(data["indices"], "nope")
    with pytest.raises(ValueError, match="band"):
        figures.plot_gain_ecdf(data["samples"], band=(0.1, 0.08))
    with pytest.raises(ValueError, match="no finite"):
        figures.plot_gain_ecdf(pd.DataFrame({"G": [np.nan, np.nan]}))
    with pytest.raises(TypeError, match="DataFrame"):
        figures.plot_gain_ecdf({"G": [0.1]})


def test_save_figure_writes_png(tmp_path, data):
    ax = figures.plot_band(data["band"])
    path = figures.save_figure(ax, tmp_path / "sub" / "fig2.png")
    assert path == tmp_path / "sub" / "fig2.png"
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] > 0 and image.size[1] > 0


def test_gain_vs_inputs_draws_repeated_points_once_with_their_mean_gain():
    # Three scenarios on the same input points (helper-12): drawn one over
    # another only the last scenario's G showed, under a colour bar spanning all.
    rng = np.random.default_rng(1)
    pts = pd.DataFrame({"a": rng.random(50), "b": rng.random(50)})
    frame = pd.concat([pts.assign(G=g + 0.01 * pts.a) for g in (0.0, 0.03, 0.09)],
                      ignore_index=True)
    ax = figures.plot_gain_vs_inputs(frame, "a", "b")
    assert len(ax.collections[0].get_offsets()) == 50
    mean = 100 * (0.04 + 0.01 * pts.a)
    assert ax.figure.axes[1].get_ylim() == pytest.approx((mean.min(), mean.max()))


def test_nothing_to_draw_or_bad_arguments_are_named_errors(band):
    # helper-13: all-NaN values drew empty axes (or failed inside numpy), G as an
    # axis failed inside pandas, a string tolerance inside a ufunc.
    nan = pd.DataFrame({"output": "G", "parameter": ["a", "b"], "parameter_2": [None, None],
                        "index": ["S1", "ST"], "value": [np.nan, np.nan],
                        "conf": [np.nan, np.nan]})
    with pytest.raises(ValueError, match="no finite value"):
        figures.plot_sobol_indices(nan, "G")
    morris = nan.assign(index=["mu_star", "sigma"])
    with pytest.raises(ValueError, match="no finite value"):
        figures.plot_morris(morris, "G")
    with pytest.raises(ValueError, match="no finite q50"):
        figures.plot_band(band.assign(q50=np.nan), output="L_tot")
    frame = pd.DataFrame({"M0": [1.0, 2.0], "G": [0.1, 0.2]})
    with pytest.raises(ValueError, match="G is the colour"):
        figures.plot_gain_vs_inputs(frame, "G", "M0")
    table = pd.DataFrame({"row": [1], "quantity": ["L_in"], "paper": [1.0], "model": [1.0],
                          "rel_dev": [0.0]})
    with pytest.raises(ValueError, match="tolerance"):
        figures.plot_table1(table, tolerance="x")
