"""Tests of the studies layer: study files in, tables, figures and a report out.

Closed-form cases (Ishigami's function through the Sobol' and Morris pipelines),
the paper's Table 1, the study-file parser and every validation error, and the
outputs of a small SPART study: report, figures, indices.csv and samples.parquet,
the indices recomputed from samples.parquet with SALib itself.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from spart_uq.probability.distributions import Distribution
from spart_uq.studies import StudyError, load_study, parse_study, run_study
from spart_uq.studies.config import canonical
from spart_uq.terminal import main

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
STUDIES = TESTS / "studies"
CLI = [sys.executable, "-m", "spart_uq.terminal"]

# -- Ishigami's function, a = 7, b = 0.1, x_i ~ U(-pi, pi) ---------------------
# Sobol' & Levitan (1999); Saltelli et al., "Global Sensitivity Analysis. The
# Primer" (2008), Sec. 4.8: D = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2,
# D1 = (1 + b pi^4/5)^2 / 2, D2 = a^2/8, D13 = b^2 pi^8 (1/18 - 1/50), D3 = 0.
A, B = 7.0, 0.1
_D = A**2 / 8 + B * np.pi**4 / 5 + B**2 * np.pi**8 / 18 + 0.5
_D1, _D2, _D13 = (1 + B * np.pi**4 / 5) ** 2 / 2, A**2 / 8, B**2 * np.pi**8 * (1 / 18 - 1 / 50)
ISHIGAMI = {
    ("S1", "x1"): _D1 / _D, ("S1", "x2"): _D2 / _D, ("S1", "x3"): 0.0,
    ("ST", "x1"): (_D1 + _D13) / _D, ("ST", "x2"): _D2 / _D, ("ST", "x3"): _D13 / _D,
    ("S2", "x1", "x2"): 0.0, ("S2", "x1", "x3"): _D13 / _D, ("S2", "x2", "x3"): 0.0,
}


def test_ishigami_reference_values_match_the_literature():
    """The closed forms above give the rounded values quoted in the issue."""
    quoted = {("S1", "x1"): 0.3139, ("S1", "x2"): 0.4424, ("S1", "x3"): 0.0,
              ("ST", "x1"): 0.5576, ("ST", "x2"): 0.4424, ("ST", "x3"): 0.2437}
    for key, value in quoted.items():
        assert ISHIGAMI[key] == pytest.approx(value, abs=1e-4), key


def within_ci(est, conf, true):
    """|est - true| <= max(3 conf, 0.03): conf is the 95 % bootstrap half-width
    (about 2 standard errors), so 3 conf is 6 s.e.; 0.03 guards a tiny conf."""
    return abs(est - true) <= max(3 * conf, 0.03)


@pytest.fixture(scope="module")
def ishigami_sobol(tmp_path_factory):
    out = tmp_path_factory.mktemp("ishigami_sobol")
    return run_study(STUDIES / "ishigami_sobol.toml", out=out, jobs=1, progress=False)


def test_ishigami_sobol_indices_match_the_analytical_values(ishigami_sobol):
    ind = ishigami_sobol.tables["indices"]
    assert set(ind.output) == {"Y"}
    for key, true in ISHIGAMI.items():
        sel = (ind["index"] == key[0]) & (ind.parameter == key[1])
        sel &= (ind.parameter_2 == key[2]) if len(key) == 3 else ind.parameter_2.isna()
        (est, conf), = ind.loc[sel, ["value", "conf"]].to_numpy()
        assert np.isfinite(conf) and conf > 0, key
        assert within_ci(est, conf, true), f"{key}: {est:.4f} +- {conf:.4f}, true {true:.4f}"
    on_disk = pd.read_csv(ishigami_sobol.out_dir / "indices.csv")
    pd.testing.assert_frame_equal(on_disk, ind.reset_index(drop=True), check_dtype=False)


def test_ishigami_convergence_ends_at_the_reported_indices(ishigami_sobol):
    conv, ind = ishigami_sobol.tables["convergence"], ishigami_sobol.tables["indices"]
    n = ishigami_sobol.study.settings["N"]
    assert conv.N.max() == n
    last = conv[conv.N == n].set_index(["index", "parameter"]).value
    full = ind[ind["index"].isin(["S1", "ST"])].set_index(["index", "parameter"]).value
    np.testing.assert_allclose(last.sort_index(), full.sort_index(), rtol=0, atol=1e-12)


# Morris with 4 levels: the jump is 2/3 of the range and x_i takes the grid values
# -pi, -pi/3, pi/3, pi.  Every step of x2 changes sin^2 x2 by 3/4; every step of x1
# changes sin x1 by sqrt(3)/2, with x3^4 = pi^4 or (pi/3)^4 equally often; every
# step of x3 changes x3^4 by pi^4 (1 - 1/81), with |sin x1| = 0 or sqrt(3)/2
# equally often.  Elementary effects are taken on the unit cube (divided by 2/3).
MORRIS = {
    "x1": 1.5 * np.sqrt(3) / 2 * (1 + B / 2 * np.pi**4 * (1 + 1 / 81)),   # 7.704
    "x2": 1.5 * A * 0.75,                                                  # 7.875
    "x3": 1.5 * B * np.sqrt(3) / 4 * np.pi**4 * (1 - 1 / 81),              # 6.249
}


def test_sobol_summary_intervals_count_base_points_not_runs(ishigami_sobol):
    # Ishigami's Y has mean a/2 = 3.5 and variance a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2
    from spart_uq.probability.analysis import summarize
    res = ishigami_sobol
    n, d = res.study.settings["N"], len(res.study.names)
    summary = res.tables["summary"].set_index("statistic")
    Y = pd.read_parquet(res.out_dir / "samples.parquet", columns=["Y"]).Y.to_numpy()
    assert summary.loc["n_runs", "value"] == Y.size == n * (2 * d + 2)
    var = 7**2 / 8 + 0.1 * np.pi**4 / 5 + 0.1**2 * np.pi**8 / 18 + 0.5
    lo, mean, hi = summary.loc["mean", ["low", "value", "high"]]
    assert lo < 3.5 < hi
    assert summary.loc["sd", "value"] == pytest.approx(np.sqrt(var), rel=0.01)
    # the intervals are wider than if the N (2d + 2) runs were independent draws
    naive = summarize(Y, output="Y", seed=res.study.seed).set_index("statistic")
    for k in ("mean", "q05", "q50", "q95"):
        assert summary.loc[k, "value"] == naive.loc[k, "value"]
        width = summary.loc[k, "high"] - summary.loc[k, "low"]
        assert width > naive.loc[k, "high"] - naive.loc[k, "low"], k
    text = res.report.read_text(encoding="utf-8")
    assert f"the 8 runs of each of its {n:,} base points share coordinates" in text
    assert "resamples the base points as if they were independent draws" in text  # conf


def test_replicated_sobol_study_intervals_from_the_designs_spread(tmp_path):
    # replicates = 4: four scrambles of N = 512, stacked; the indices are the
    # mean of the four designs' estimates, conf their Student-t half-width
    from scipy import stats

    from spart_uq.probability.analysis import sobol_indices
    text = (STUDIES / "ishigami_sobol.toml").read_text()
    assert text.count("N = 8192") == 1
    path = tmp_path / "ishigami_replicated.toml"
    path.write_text(text.replace("N = 8192", "N = 512\nreplicates = 4"))
    res = run_study(path, out=tmp_path / "out", jobs=1, progress=False)
    Y = pd.read_parquet(res.out_dir / "samples.parquet", columns=["Y"]).Y.to_numpy()
    per = 8                                   # runs per base point, d = 3, second order
    assert Y.size == 4 * 512 * per
    ind = res.tables["indices"]
    blocks = [sobol_indices(["x1", "x2", "x3"], Yr, output="Y", second_order=True,
                            num_resamples=1, conf_level=0.95, seed=7)
              for Yr in np.split(Y, 4)]
    values = np.stack([b["value"].to_numpy() for b in blocks])
    np.testing.assert_allclose(ind["value"], values.mean(axis=0), rtol=0, atol=1e-15)
    half = stats.t.ppf(0.975, 3) * values.std(axis=0, ddof=1) / 2.0
    np.testing.assert_allclose(ind["conf"], half, rtol=1e-12)
    assert (ind["conf"] > 0).all()
    for key, true in ISHIGAMI.items():        # within a few half-widths of the truth
        sel = (ind["index"] == key[0]) & (ind.parameter == key[1])
        sel &= (ind.parameter_2 == key[2]) if len(key) == 3 else ind.parameter_2.isna()
        row = ind[sel].iloc[0]
        assert abs(row.value - true) < 4 * row.conf + 0.01, (key, row.value, row.conf)
    conv = res.tables["convergence"]
    assert set(conv.N) == {64, 128, 256, 512}
    # at the full N the convergence table is the replicated S1/ST table
    full = conv[conv.N == 512].reset_index(drop=True)
    first = ind[ind["index"].isin(["S1", "ST"])].reset_index(drop=True)
    np.testing.assert_allclose(full[["value", "conf"]], first[["value", "conf"]], atol=1e-12)
    report = res.report.read_text(encoding="utf-8")
    assert "4 independently scrambled designs of 512 base points" in report
    assert "each of its 2,048 base points share coordinates" in report


def test_ishigami_morris_mu_star_matches_the_closed_form(tmp_path):
    res = run_study(STUDIES / "ishigami_morris.toml", out=tmp_path, jobs=1, progress=False)
    ind = res.tables["indices"]
    mu_star = ind[ind["index"] == "mu_star"].set_index("parameter")
    # x2's elementary effects are all +-7.875: exact up to the 1e-12 clipping of u.
    assert mu_star.loc["x2", "value"] == pytest.approx(MORRIS["x2"], abs=1e-6)
    for name in ("x1", "x3"):
        est, conf = mu_star.loc[name, ["value", "conf"]]
        assert abs(est - MORRIS[name]) <= 3 * conf, (name, est, conf)
    # Ranking (this seed, 200 trajectories): x2 > x1 > x3 > 0, as in the closed form.
    v = mu_star.value
    assert v["x2"] > v["x1"] > v["x3"] > 0
    assert (res.out_dir / "morris_Y.png").stat().st_size > 0
    # the design's points are a grid, not draws: no intervals, and the report says why
    summary = res.tables["summary"].set_index("statistic")
    assert summary.loc["n_runs", "value"] == 200 * 4
    assert summary[["low", "high"]].isna().all().all()
    text = res.report.read_text(encoding="utf-8")
    assert "points of the Morris design. Those lie on a 4-level grid" in text
    assert "bootstrap percentiles" not in text


# -- the paper's Table 1 ----------------------------------------------------------

#: Table 1 of the paper, rows 1-5 (None: a dash; row 1 has no burn).
PAPER = {1: (102.4, None, None, 102.4, 0.0), 2: (94.8, 75.8, 46.5, 139.9, 0.94),
         3: (83.3, 67.9, 93.9, 176.1, 1.89), 4: (6.4, 56.1, 158.3, 224.2, 3.19),
         5: (41.14, 34.9, 319.3, 356.6, 6.38)}
CHECKED = ("L_in", "L_vopt", "L_ps", "L_tot", "T_ps")
TOLERANCE = 0.07  # the issue: the paper prints 3 digits and rounds its inputs; 7 %


@pytest.fixture(scope="module")
def table1_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    return run_study(REPO / "studies" / "table1.toml", out=out, progress=False)


def test_table1_rows_1_to_5_within_7_percent_of_the_paper(table1_run):
    t = pd.read_csv(table1_run.out_dir / "table1.csv")
    assert list(t.columns[:1]) == ["row"]
    assert {"row", "quantity", "paper", "model", "rel_dev", "kind"} <= set(t.columns)
    t = t.set_index(["row", "quantity"])
    checked = 0
    for row, values in PAPER.items():
        for q, paper in zip(CHECKED, values):
            model = t.loc[(row, q), "model"]
            if paper is None:
                assert np.isnan(t.loc[(row, q), "paper"])
                continue
            assert t.loc[(row, q), "paper"] == pytest.approx(paper)
            if paper == 0:   # row 1's burn time: no engine, no burn
                assert model == 0
                continue
            dev = model / paper - 1
            assert t.loc[(row, q), "rel_dev"] == pytest.approx(dev)
            if (row, q) == (4, "L_in"):
                # misprint: 6.4 m breaks the column's trend; the model gives ~64 m
                assert t.loc[(row, q), "kind"] == "misprint" and 55 < model < 75
                continue
            assert t.loc[(row, q), "kind"] == "check"
            assert abs(dev) <= TOLERANCE, f"row {row} {q}: model {model:.4g}, paper {paper}"
            checked += 1
    assert checked == 21  # row 1: L_in, L_tot; rows 2-5: five cells each, less row 4 L_in
    assert t.loc[(1, "T_ps"), "kind"] == "paper is 0"
    assert t.loc[(1, "L_vopt"), "kind"] == "no paper value"
    misprint = t.loc[(4, "L_in"), "model"]
    assert f"the model gives {misprint:.1f} m" in (table1_run.out_dir / "report.md").read_text()


def test_table1_report_embeds_its_figures(table1_run):
    pngs = check_report_figures(table1_run)
    assert {"fig1.png", "fig2.png", "table1_deviation.png"} <= pngs


def test_band_study_over_table1_rows(tmp_path):
    """studies/band_mch.toml with N = 500: per-row bands and pooled statistics that say so."""
    text = (REPO / "studies" / "band_mch.toml").read_text(encoding="utf-8")
    assert text.count("N = 20000") == 1
    path = tmp_path / "band.toml"
    path.write_text(text.replace("N = 20000", "N = 500"), encoding="utf-8")
    res = run_study(path, out=tmp_path / "out", jobs=1, progress=False)
    band = pd.read_csv(res.out_dir / "band.csv")
    assert list(band.columns[:3]) == ["scenario", "row", "M_ch"]
    assert sorted(set(zip(band.scenario, band.row))) == [(j, j + 1) for j in range(5)]
    L_tot = band[band.output == "L_tot"].sort_values("M_ch")
    assert (L_tot.q05 < L_tot.q50).all() and (L_tot.q50 < L_tot.q95).all()
    assert L_tot.q50.is_monotonic_increasing        # Fig. 2: more propellant, deeper
    report = (res.out_dir / "report.md").read_text(encoding="utf-8")
    assert "pooled over the 5 scenarios, Table 1 rows 1, 2, 3, 4, 5" in report
    assert {"fig1_band.png", "fig2_band.png"} <= check_report_figures(res)
    # the 5 scenarios share the design: its 500 rows are the independent units
    assert "The 5 scenarios share one design" in report and "only the 500 rows" in report
    from spart_uq.probability.analysis import summarize
    G = pd.read_parquet(res.out_dir / "samples.parquet", columns=["G"]).G.to_numpy()
    want = summarize(G, output="G", clusters=np.arange(G.size) % 500, seed=res.study.seed)
    pd.testing.assert_frame_equal(res.tables["summary"].query("output == 'G'")
                                  .reset_index(drop=True), want)


# -- report, figures and tables of a small SPART Sobol' study ------------------------

def small_flagship_text():
    """studies/sobol_gain.toml with N = 64 and only its first variant."""
    text = (REPO / "studies" / "sobol_gain.toml").read_text(encoding="utf-8")
    text, n = re.subn(r"(?m)^N = \d+", "N = 64", text)
    assert n == 1, "studies/sobol_gain.toml: no 'N = ...' line in [sobol]"
    head, *variants = text.split("\n[[variants]]")
    return head + "".join("\n[[variants]]" + v for v in variants[:1])


@pytest.fixture(scope="module")
def spart_sobol(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sobol_gain_small")
    path = folder / "sobol_gain_small.toml"
    path.write_text(small_flagship_text(), encoding="utf-8")
    return run_study(path, out=folder / "out", jobs=1, progress=False)


def check_report_figures(result):
    """report.md exists and embeds every PNG of its folder; each opens. Returns the names."""
    assert result.report == result.out_dir / "report.md" and result.report.is_file()
    text = result.report.read_text(encoding="utf-8")
    embedded = set(re.findall(r"!\[[^\]]*\]\(([^)\s]+\.png)\)", text))
    assert embedded, "report.md embeds no figure"
    assert embedded == {p.name for p in result.out_dir.glob("*.png")}
    for name in embedded:
        path = result.out_dir / name
        assert path.stat().st_size > 0
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            assert im.format == "PNG" and im.width > 0 and im.height > 0
    return embedded


def test_spart_sobol_report_and_figures(spart_sobol):
    pngs = check_report_figures(spart_sobol)
    for o in ("L_tot", "G"):
        assert {f"sobol_{o}.png", f"s2_{o}.png"} <= pngs
    assert {"gain_ecdf.png", "depth_distributions.png"} <= pngs
    text = spart_sobol.report.read_text(encoding="utf-8")
    assert str(spart_sobol.study.seed) in text and "same_law_twin" in text
    assert (spart_sobol.out_dir / "variants" / "same_law_twin" / "indices.csv").is_file()
    assert ("These are the indices of the base variant, `base`; the other variants' are in "
            "`variants/same_law_twin/indices.csv`.") in text


def test_spart_sobol_indices_csv_columns(spart_sobol):
    ind = pd.read_csv(spart_sobol.out_dir / "indices.csv")
    assert list(ind.columns) == ["output", "parameter", "parameter_2", "index", "value", "conf"]
    assert set(ind.output) == {"L_tot", "G"}
    assert set(ind["index"]) == {"S1", "ST", "S2"}


def test_spart_sobol_samples_parquet_one_row_per_run(spart_sobol):
    study = spart_sobol.study
    s = pd.read_parquet(spart_sobol.out_dir / "samples.parquet")
    d = len(study.names)
    assert len(s) == study.settings["N"] * (2 * d + 2)
    np.testing.assert_array_equal(s.run.to_numpy(), np.arange(len(s)))
    for name, dist in study.inputs.items():
        u = s[f"u_{name}"].to_numpy()
        assert ((u >= 0) & (u <= 1)).all()
        np.testing.assert_allclose(s[name].to_numpy(), dist.ppf(u), rtol=1e-15)
    assert {"L_tot", "G", "status"} <= set(s.columns)
    assert (s.status == "ok").all()


def test_spart_sobol_indices_equal_salib_on_samples_parquet(spart_sobol):
    """SALib's own analyzer on the unit cube and samples.parquet's rows, in order."""
    from SALib.analyze import sobol as salib_sobol
    study = spart_sobol.study
    s = pd.read_parquet(spart_sobol.out_dir / "samples.parquet")
    ind = pd.read_csv(spart_sobol.out_dir / "indices.csv")
    problem = {"num_vars": len(study.names), "names": study.names,
               "bounds": [[0.0, 1.0]] * len(study.names)}
    for o in study.outputs:
        ref = salib_sobol.analyze(problem, s[o].to_numpy(), calc_second_order=True,
                                  num_resamples=10, seed=1)
        mine = ind[ind.output == o]
        for key in ("S1", "ST"):
            got = mine[mine["index"] == key].set_index("parameter").value[study.names]
            np.testing.assert_allclose(got.to_numpy(), ref[key], rtol=0, atol=1e-10)
        s2 = mine[mine["index"] == "S2"]
        for _, r in s2.iterrows():
            j, k = study.names.index(r.parameter), study.names.index(r.parameter_2)
            assert r.value == pytest.approx(ref["S2"][j, k], abs=1e-10)


# -- the study file: parsing round trip ------------------------------------------------

ROUND_TRIP = """
[study]
name = "round_trip"
method = "sobol"
seed = 1234
outputs = ["L_tot", "G"]
description = "a round trip"

[model]
spin = "routh"
engine = "constant_thrust"
v_opt = 45.0
gravity = false

[gain]
twin_drag = "same_law"
thrust_loss = true
spinup_speed_loss = 0.1

[scenario]
row = 3
V_ent = 300.0

[fixed]
D = 0.16

[sobol]
N = 128
second_order = false
num_resamples = 50
conf_level = 0.9
convergence = false
replicates = 3

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
why = "soil"

[inputs.mu0]
dist = "triangular"
low = 0.1
mode = 0.2
high = 0.3

[inputs.B]
dist = "truncnorm"
mean = 11.0
sd = 1.0
low = 9.0
high = 13.0

[inputs.omega0]
dist = "lognormal"
mu = 5.8
sigma = 0.1

[run]
chunk_rows = 333

[[variants]]
name = "dyn"
model.spin = "dynamic"
"""


def test_parse_study_round_trip():
    s = parse_study(ROUND_TRIP, path="rt.toml")
    assert (s.name, s.method, s.seed, s.description) == ("round_trip", "sobol", 1234,
                                                         "a round trip")
    assert s.outputs == ("L_tot", "G") and s.test_model == "spart" and s.needs_gain
    assert s.model == {"spin": "routh", "engine": "constant_thrust", "v_opt": 45.0,
                       "gravity": False}
    assert s.gain == {"twin_drag": "same_law", "thrust_loss": True, "spinup_speed_loss": 0.1}
    assert s.scenarios == ({"row": 3, "M0": 453.0, "M_ch": 36.0, "V_ent": 300.0, "D": 0.16},)
    assert s.fixed == {"D": 0.16}
    assert s.names == ["F0", "mu0", "B", "omega0"]  # file order
    assert s.inputs == {"F0": Distribution("uniform", (22000.0, 33000.0)),
                        "mu0": Distribution("triangular", (0.1, 0.2, 0.3)),
                        "B": Distribution("truncnorm", (11.0, 1.0, 9.0, 13.0)),
                        "omega0": Distribution("lognormal", (5.8, 0.1))}
    assert s.settings == {"N": 128, "second_order": False, "num_resamples": 50,
                          "conf_level": 0.9, "convergence": False, "replicates": 3,
                          "conf_method": "bootstrap"}
    assert s.chunk_rows == 333
    assert [v[0] for v in s.variants] == ["base", "dyn"]
    assert s.variants[1][1] == {**s.model, "spin": "dynamic"} and s.variants[1][2] == s.gain
    assert s.source == ROUND_TRIP and s.path == "rt.toml"


def test_defaults_are_filled_in():
    s = parse_study(MINIMAL, path="min.toml")
    assert s.name == "min" and s.seed == 0 and s.outputs == ("L_tot", "G")
    assert s.model == {"spin": "constant", "engine": "matched", "v_opt": "poncelet",
                       "gravity": True}
    assert s.settings == {"N": 1024, "second_order": True, "num_resamples": 1000,
                          "conf_level": 0.95, "convergence": True, "replicates": 1,
                          "conf_method": "bootstrap"}


def test_canonical_is_json_and_fingerprint_tracks_the_text():
    s = parse_study(ROUND_TRIP, path="rt.toml")
    c = canonical(s)
    assert json.loads(json.dumps(c)) == c
    assert c["seed"] == 1234 and c["method"] == "sobol"
    assert c["inputs"]["F0"] == "uniform(low=22000, high=33000)"
    again = parse_study(ROUND_TRIP, path="elsewhere.toml")
    assert s.fingerprint() == again.fingerprint()
    assert re.fullmatch(r"[0-9a-f]{64}", s.fingerprint())
    reseeded = parse_study(ROUND_TRIP.replace("seed = 1234", "seed = 1235"), path="rt.toml")
    assert reseeded.fingerprint() != s.fingerprint()


def test_shipped_study_files_are_valid():
    mine = ("ishigami_sobol", "ishigami_morris", "spart_mc_batch", "spart_sobol_batch",
            "spart_mc_resume", "spart_mc_nostop")
    for path in [*(REPO / "studies").glob("*.toml"), *(STUDIES / f"{n}.toml" for n in mine)]:
        if _needs_a_posterior_not_yet_computed(path):
            # a study fed by a calibration's posterior is valid once that has run;
            # before, it is refused by name and nothing else is wrong with it
            with pytest.raises(StudyError, match=r"posterior\.file: .* does not exist "
                                                 r"\(run the calibration first\)"):
                load_study(path)
            continue
        load_study(path)


def _needs_a_posterior_not_yet_computed(path):
    import tomllib
    post = tomllib.loads(path.read_text(encoding="utf-8")).get("posterior")
    return post is not None and not (path.parent / post["file"]).exists()


def test_mc_gain_draws_the_flagship_base_variant_s_inputs():
    # mc_gain.toml checks the flagship's summary with independent draws: the same problem
    mc, flag = load_study(REPO / "studies" / "mc_gain.toml"), load_study(REPO / "studies" /
                                                                          "sobol_gain.toml")
    assert mc.method == "montecarlo" and flag.method == "sobol"
    assert mc.inputs == flag.inputs and mc.scenarios == flag.scenarios
    assert (mc.model, mc.gain) == (flag.variants[0][1], flag.variants[0][2])
    assert mc.fixed == flag.fixed and mc.outputs == flag.outputs


# -- validation errors: StudyError naming the file and the key --------------------------

MINIMAL = """
[study]
method = "sobol"

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
"""

BASE = """
[study]
name = "v"
method = "sobol"
seed = 1
outputs = ["L_tot"]

[model]
spin = "constant"

[scenario]
row = 2

[sobol]
N = 64

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
"""
F0_BLOCK = 'dist = "uniform"\nlow = 22000.0\nhigh = 33000.0'


def normal_F0(sd):
    return (F0_BLOCK, f'dist = "normal"\nmean = 27514.68\nsd = {sd}')


#: id -> (replacements on BASE, text appended, words the message must contain)
BAD = {
    "gas input without a gain output": (
        [], '[inputs.nu]\ndist = "uniform"\nlow = 0.5\nhigh = 0.67\n',
        ["inputs.nu", "thrust loss", "no spin-gain output"]),
    "gas input without thrust_loss": (
        [('outputs = ["L_tot"]', 'outputs = ["L_tot", "G"]')],
        '[inputs.alpha_crit]\ndist = "uniform"\nlow = 0.1\nhigh = 0.15\n',
        ["inputs.alpha_crit", "thrust_loss is false", "every variant"]),
    "unknown section": ([], "[bogus]\nx = 1\n", ["bogus", "unknown section"]),
    "unknown key in [sobol]": ([("N = 64", "N = 64\nsamples = 3")], "", ["sobol.samples"]),
    "unknown key in [model]": ([('spin = "constant"', 'spin = "constant"\ncolour = 1')], "",
                               ["model.colour"]),
    "unknown key in [inputs.F0]": ([("high = 33000.0", "high = 33000.0\nshape = 2.0")], "",
                                   ["inputs.F0.shape"]),
    "unknown key in [study]": ([('seed = 1', 'seed = 1\nauthor = "me"')], "", ["study.author"]),
    "unknown parameter": ([("[inputs.F0]", "[inputs.F_0]")], "", ["inputs.F_0",
                                                                  "unknown input"]),
    "unknown distribution": ([('dist = "uniform"', 'dist = "gamma"')], "",
                             ["inputs.F0.dist", "gamma"]),
    "low > high": ([("low = 22000.0", "low = 40000.0")], "", ["inputs.F0", "low", "high"]),
    "low == high": ([("low = 22000.0", "low = 33000.0")], "", ["inputs.F0", "low", "high"]),
    "sd = 0": ([normal_F0(0.0)], "", ["inputs.F0.sd", "> 0"]),
    "sd < 0": ([normal_F0(-5.0)], "", ["inputs.F0.sd", "> 0"]),
    "N not a power of two": ([("N = 64", "N = 48")], "", ["sobol.N", "power of two"]),
    "N a small power of two": ([("N = 64", "N = 8")], "", ["sobol.N", "power of two"]),
    "string for N": ([("N = 64", 'N = "64"')], "", ["sobol.N", "integer"]),
    "no replicates": ([("N = 64", "N = 64\nreplicates = 0")], "", ["sobol.replicates", ">= 1"]),
    "boolean replicates": ([("N = 64", "N = 64\nreplicates = true")], "",
                           ["sobol.replicates", "integer"]),
    "fractional replicates": ([("N = 64", "N = 64\nreplicates = 2.5")], "",
                              ["sobol.replicates", "integer"]),
    "number for spin": ([('spin = "constant"', "spin = 3")], "", ["model.spin", "constant"]),
    "M_ch >= M0 in [scenario]": ([("row = 2", "M0 = 100.0\nM_ch = 150.0")], "",
                                 ["scenario", "M_ch", "M0"]),
    "M_ch == M0 in [scenario]": ([("row = 2", "M0 = 100.0\nM_ch = 100.0")], "",
                                 ["scenario", "M_ch", "M0"]),
    "uncertain M_ch reaching M0": (
        [], '[inputs.M_ch]\ndist = "uniform"\nlow = 1.0\nhigh = 600.0\n',
        ["scenario", "M_ch", "M0 = 533"]),
    "uncertain M0 reaching M_ch": (
        [], '[inputs.M0]\ndist = "uniform"\nlow = 10.0\nhigh = 600.0\n',
        ["scenario", "M_ch = 18", "M0"]),
    "normal F0 reaching negative": ([normal_F0(5000.0)], "", ["inputs.F0", "normal",
                                                              "outside the range"]),
    "morris with a normal input": (
        [("method = \"sobol\"", "method = \"morris\""), ("[sobol]\nN = 64", "[morris]"),
         normal_F0(1000.0)], "", ["inputs.F0", "morris", "bounded"]),
    "morris with a normal input reaching negative": (   # the morris rule is named, not
        [("method = \"sobol\"", "method = \"morris\""), ("[sobol]\nN = 64", "[morris]"),
         normal_F0(5000.0)], "", ["inputs.F0", "morris", "bounded"]),  # the quantile's
    "section of another method": ([("[sobol]", "[montecarlo]")], "", ["montecarlo", "sobol"]),
    "unknown output": ([('outputs = ["L_tot"]', 'outputs = ["depth"]')], "",
                       ["study.outputs", "depth"]),
    "invalid TOML": ([("N = 64", "N = = 64")], "", ["not valid TOML", "line"]),
    "out-of-range [fixed] value": ([], "[fixed]\nbeta_deg = 95.0\n",
                                   ["fixed.beta_deg", "(0, 90)", "95"]),
    "out-of-range [scenario] value": ([("row = 2", "M0 = -5.0\nM_ch = 1.0\nV_ent = 280.0")],
                                      "", ["scenario.M0", "(0, inf)"]),
    "unknown row in rows": ([("row = 2", "rows = [9]")], "", ["scenario.rows", "9", "1-6"]),
    "unknown row": ([("row = 2", "row = 7")], "", ["scenario.row:", "7", "1-6"]),
}


def bad_text(case):
    replacements, appended, _ = BAD[case]
    text = BASE
    for old, new in replacements:
        assert text.count(old) == 1, (case, old)
        text = text.replace(old, new)
    return text + appended


def test_base_of_the_bad_studies_is_valid():
    parse_study(BASE, path="ok.toml")


@pytest.mark.parametrize("case", list(BAD))
def test_validation_error_names_file_and_key(case):
    with pytest.raises(StudyError) as info:
        parse_study(bad_text(case), path="studies/bad_study.toml")
    msg = str(info.value)
    assert msg.startswith("studies/bad_study.toml: "), msg
    assert "\n" not in msg
    for word in BAD[case][2]:
        assert word in msg, f"{case}: {word!r} not in {msg!r}"


def test_load_study_names_the_path(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(bad_text("unknown key in [sobol]"), encoding="utf-8")
    with pytest.raises(StudyError, match=re.escape(str(path))):
        load_study(path)
    with pytest.raises(StudyError, match="cannot read"):
        load_study(tmp_path / "missing.toml")


def snapshot(folder):
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def run_cli(*args, cwd=None):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


def assert_one_line_error(proc):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("spart-uq: error: "), proc.stderr
    return lines[0]


@pytest.mark.parametrize("case", ["invalid TOML", "uncertain M_ch reaching M0",
                                  "normal F0 reaching negative"])
def test_cli_refuses_a_bad_study_before_touching_the_folder(tmp_path, capsys, case):
    bad = tmp_path / "bad.toml"
    bad.write_text(bad_text(case), encoding="utf-8")
    new_dir = tmp_path / "new_out"
    line = assert_one_line_error(run_cli("run", bad, "--out", new_dir, "--quiet"))
    assert str(bad) in line
    assert not new_dir.exists()

    # An existing folder: the same command, in this process (main() is the console script).
    old_dir = tmp_path / "old_out"
    (old_dir / "chunks").mkdir(parents=True)
    (old_dir / "study.toml").write_text(BASE, encoding="utf-8")
    (old_dir / "report.md").write_text("# an earlier report\n", encoding="utf-8")
    (old_dir / "chunks" / "chunk-000000.parquet").write_bytes(b"PAR1 earlier chunk")
    os.utime(old_dir / "report.md", ns=(1_000_000_000, 1_000_000_000))
    before = snapshot(old_dir)
    assert main(["run", str(bad), "--out", str(old_dir), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spart-uq: error: ") and str(bad) in err
    assert snapshot(old_dir) == before


def test_md_table_blank_missing_cells_and_integral_counts():
    # parameter_2 is None on S1/ST rows (SALib's to_df): a blank cell, as NaN is,
    # not "None"; counts held as floats print whole, not as 1.2e+04.
    from spart_uq.studies.report import md_table
    df = pd.DataFrame({"parameter_2": [None, "B"], "value": [12000.0, 0.012344],
                       "conf": [np.nan, 1.5e-7]})
    lines = md_table(df).splitlines()
    assert lines[0] == "| parameter_2 | value | conf |"
    assert lines[2] == "|  | 12000 |  |"
    assert lines[3] == "| B | 0.01234 | 1.5e-07 |"


def test_constant_output_is_named_in_the_report_without_a_warning_flood(tmp_path):
    # With constant spin, mu0 acts on nothing (it sets the friction arm, used by
    # the dynamic and Routh laws): L_ps and L_tot are constant over the design,
    # their indices 0 by SALib's rule.  That used to print the same RuntimeWarning
    # for every convergence step and show "0 +- 0" without a word (helper-12).
    study = tmp_path / "flat.toml"
    study.write_text(BASE.replace('outputs = ["L_tot"]', 'outputs = ["L_ps", "L_tot"]')
                     .replace(F0_BLOCK, F0_BLOCK + '\n\n[inputs.mu0]\ndist = "uniform"\n'
                              'low = 0.15\nhigh = 0.25'), encoding="utf-8")
    text = study.read_text(encoding="utf-8").replace("[inputs.F0]\n" + F0_BLOCK + "\n\n", "")
    study.write_text(text, encoding="utf-8")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)   # none may escape
        res = run_study(study, out=tmp_path / "out", jobs=1, progress=False)
    ind = res.tables["indices"]
    assert (ind.value == 0).all()
    report = res.report.read_text(encoding="utf-8")
    assert "L_ps, L_tot take one value over every run (sd within 1e-9 of the mean)" in report
