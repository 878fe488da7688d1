"""Dependent inputs through study files: [dependence], groups, given-data indices, shapley."""

import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from spart_uq.studies import run_study
from spart_uq.studies.config import StudyError, load_study, parse_study

SOIL = """
[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
{g}
[inputs.B]
dist = "uniform"
low = 8.87
high = 13.30
{g}
[inputs.b]
dist = "uniform"
low = 0.1
high = 0.3
"""


def spart_study(method, section, dependence='spearman = { "F0,B" = 0.7 }', group="",
                outputs='["L_tot", "G"]'):
    dep = f"[dependence]\n{dependence}\n" if dependence else ""
    return textwrap.dedent(f"""
        [study]
        name = "dep_{method}"
        method = "{method}"
        seed = 11
        outputs = {outputs}
        [scenario]
        row = 2
        {section}
        """) + SOIL.format(g=f'group = "{group}"' if group else "") + dep


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_montecarlo_random_rows_are_correlated_and_chunk_independent(tmp_path):
    text = spart_study("montecarlo", "[montecarlo]\nN = 6000")
    a = run_study(write(tmp_path, text), out=tmp_path / "a", jobs=1, progress=False)
    b = run_study(write(tmp_path, text), out=tmp_path / "b", jobs=1, progress=False,
                  chunk_rows=1000)
    rc = a.tables["rank_correlations"]
    assert list(rc.columns) == ["input", "input_2", "spearman_target", "spearman_realised",
                                "runs"]
    # se of a Spearman estimate at n = 6000 about (1 - 0.49) / sqrt(6000) = 0.007
    assert rc.spearman_realised.iloc[0] == pytest.approx(0.7, abs=0.03)
    pd.testing.assert_frame_equal(a.tables["summary"], b.tables["summary"])
    # pinned: moves if the copula, the streams or the model move
    assert rc.spearman_realised.iloc[0] == pytest.approx(GOLDEN_MC_RANK, abs=1e-12)
    assert (tmp_path / "a" / "rank_correlations.csv").is_file()


GOLDEN_MC_RANK = 0.7136078785446633


def test_montecarlo_lhs_rows_are_correlated(tmp_path):
    text = spart_study("montecarlo", '[montecarlo]\nN = 4000\nsampling = "lhs"',
                       dependence='spearman = { "F0,B" = -0.5 }')
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    assert res.tables["rank_correlations"].spearman_realised.iloc[0] == pytest.approx(
        -0.5, abs=0.04)
    u = pd.read_parquet(tmp_path / "o" / "samples.parquet", columns=["u_F0", "u_B", "u_b"])
    # marginals stay uniform: the LHS's own column F0 keeps one point per stratum
    counts = np.bincount((u.u_F0.to_numpy() * 4000).astype(int), minlength=4000)
    assert counts.max() == 1


def test_given_data_indices_in_indices_csv(tmp_path):
    text = spart_study("montecarlo", '[montecarlo]\nN = 3000\nanalysis = ["delta", "pawn", '
                       '"rbd_fast"]\ngiven_data_rows = 600\nnum_resamples = 5',
                       outputs='["L_tot"]')
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    ind = pd.read_csv(tmp_path / "o" / "indices.csv")
    assert list(ind.columns) == ["output", "parameter", "parameter_2", "index", "value", "conf"]
    assert set(ind["index"]) == {"delta", "PAWN", "PAWN_max", "S1_RBD"}
    v = ind.set_index(["index", "parameter"])["value"]
    # L_tot is driven by the soil: both soil coefficients, correlated, dominate b
    for k in ("delta", "PAWN", "S1_RBD"):
        assert min(v[k, "F0"], v[k, "B"]) > 3 * max(v[k, "b"], 0.02)
    assert v["S1_RBD", "F0"] + v["S1_RBD", "B"] > 1.2   # dependence: shares overlap
    np.testing.assert_allclose(v["delta"].to_numpy(), GOLDEN_DELTA, atol=1e-10)
    assert res.runs["base"].n_chunks == 1   # no model run beyond the study's own
    report = (tmp_path / "o" / "report.md").read_text()
    assert "Given-data sensitivity indices" in report
    assert "By Borgonovo's delta (given data, the first 600 runs), L_tot depends most on" in report


GOLDEN_DELTA = [0.4404805162484526, 0.5617102481934425, 0.0686366363487999]


def test_given_data_indices_on_posterior_draws(tmp_path):
    # A calibration's joint draws (here F0 and B, correlated 0.8) as inputs of a
    # montecarlo study: the given-data indices cover them beside [inputs].
    rng = np.random.default_rng(0)
    z = rng.multivariate_normal([0, 0], [[1, 0.8], [0.8, 1]], size=2000)
    pd.DataFrame({"F0": 27514.68 + 2000 * z[:, 0], "B": 11.087 + z[:, 1]}).to_parquet(
        tmp_path / "posterior.parquet")
    text = textwrap.dedent("""
        [study]
        name = "post"
        method = "montecarlo"
        seed = 4
        outputs = ["L_tot"]
        [scenario]
        row = 2
        [montecarlo]
        N = 2000
        analysis = ["delta", "pawn", "rbd_fast"]
        given_data_rows = 500
        num_resamples = 5
        [posterior]
        file = "posterior.parquet"
        [inputs.b]
        dist = "uniform"
        low = 0.1
        high = 0.3
        """)
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    v = res.tables["indices"].set_index(["index", "parameter"])["value"]
    assert set(res.tables["indices"].parameter) == {"b", "F0", "B"}
    assert v["delta", "F0"] > 5 * v["delta", "b"] and v["delta", "B"] > 5 * v["delta", "b"]


def test_shapley_study_on_ishigami_matches_closed_form(tmp_path):
    text = textwrap.dedent("""
        [study]
        name = "sh_ishigami"
        method = "shapley"
        model = "ishigami"
        seed = 3
        outputs = ["Y"]
        [shapley]
        N = 3000
        [inputs.x1]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        [inputs.x2]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        [inputs.x3]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        """)
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    ind = res.tables["indices"]
    exact = np.array([0.4358, 0.4424, 0.1218])
    assert np.all(np.abs(ind.value.to_numpy() - exact) < 2.5 * ind.conf.to_numpy())
    assert ind.value.sum() == pytest.approx(1.0, abs=1e-12)
    assert (tmp_path / "o" / "shapley_Y.png").is_file()
    np.testing.assert_allclose(ind.value.to_numpy(), GOLDEN_ISHIGAMI, atol=1e-10)


GOLDEN_ISHIGAMI = [0.43131422697548333, 0.4352691157838938, 0.13341665724062277]


def test_shapley_study_with_dependence_reports_rank_correlations(tmp_path):
    text = spart_study("shapley", "[shapley]\nN = 200", outputs='["L_tot"]')
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    assert "rank_correlations" in res.tables
    report = (tmp_path / "o" / "report.md").read_text()
    assert "Shapley effects" in report and "F0-B 0.7" in report


def test_sobol_groups_on_ishigami_as_salib(tmp_path):
    # SALib's test_regression_sobol_groups: G1 = (x1, x3), G2 = x2 -> S1 = ST = (0.55, 0.44)
    text = textwrap.dedent("""
        [study]
        name = "grp"
        method = "sobol"
        model = "ishigami"
        seed = 2
        outputs = ["Y"]
        [sobol]
        N = 4096
        num_resamples = 100
        convergence = false
        [inputs.x1]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        group = "G1"
        [inputs.x2]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        [inputs.x3]
        dist = "uniform"
        low = -3.141592653589793
        high = 3.141592653589793
        group = "G1"
        """)
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    ind = res.tables["indices"].set_index(["index", "parameter"])["value"]
    assert list(res.tables["indices"].query("index == 'S1'").parameter) == ["G1", "x2"]
    np.testing.assert_allclose([ind["S1", "G1"], ind["S1", "x2"]], [0.5576, 0.4424], atol=0.03)
    np.testing.assert_allclose([ind["ST", "G1"], ind["ST", "x2"]], [0.5576, 0.4424], atol=0.03)


def test_sobol_accepts_dependence_within_a_group():
    study = parse_study(spart_study("sobol", "[sobol]\nN = 64", group="soil"))
    assert study.groups == {"F0": "soil", "B": "soil"}
    assert study.dependence.pairs == [("F0", "B", 0.7)]
    assert "dependence" in study.run_spec() and "groups" in study.run_spec()


def test_a_file_without_dependence_keeps_its_fingerprint():
    study = load_study("studies/sobol_gain.toml")
    spec = study.run_spec()
    assert "dependence" not in spec and "groups" not in spec


@pytest.mark.parametrize("method, section, dependence, group, message", [
    ("montecarlo", "", 'spearman = { "F0,mu0" = 0.5 }', "",
     "'mu0' is not an uncertain input of the study"),
    ("montecarlo", "", 'spearman = { "F0,B" = 1.5 }', "", "must lie in [-1, 1]; got 1.5"),
    ("montecarlo", "", 'names = ["F0", "B", "b"]\nmatrix = [[1, 0.9, 0.9], [0.9, 1, -0.9], '
     '[0.9, -0.9, 1]]', "", "are not consistent"),
    ("morris", "", 'spearman = { "F0,B" = 0.5 }', "",
     "method 'morris' does not take dependent inputs"),
    ("sobol", "[sobol]\nN = 64", 'spearman = { "F0,B" = 0.5 }', "",
     "are not in one group; a sobol study accepts [dependence] only between inputs of one"),
    ("montecarlo", "", "", "soil", "only a sobol study groups inputs"),
    ("montecarlo", "", 'spearman = { "F0,B" = 0.5 }\nmatrix = [[1]]', "",
     "not both"),
])
def test_bad_dependence_one_line_exit_2_nothing_written(tmp_path, method, section, dependence,
                                                         group, message):
    path = write(tmp_path, spart_study(method, section, dependence, group))
    out = tmp_path / "out"
    with pytest.raises(StudyError) as e:
        load_study(path)
    assert message in str(e.value)
    proc = subprocess.run([sys.executable, "-m", "spart_uq.terminal", "run", str(path),
                           "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and message in proc.stderr
    assert not out.exists()


def reliability_study(method, dependence, form="true"):
    return textwrap.dedent(f"""
        [study]
        name = "rel_dep"
        method = "reliability"
        seed = 8
        outputs = ["L_tot", "short"]
        [scenario]
        row = 2
        [events.short]
        output = "L_tot"
        max = 125.0
        [reliability]
        event = "short"
        method = "{method}"
        target_cov = 0.1
        max_runs = 200000
        form = {form}
        subset_n = 2000
        """) + SOIL.format(g="") + (f"[dependence]\n{dependence}\n" if dependence else "")


def test_reliability_with_dependence_mc_form_and_subset_agree(tmp_path):
    # Positive rank correlation of F0 and B makes a weak soil in both terms, and so a
    # short penetration, more likely: P_f rises; FORM (through the copula's Nataf
    # transform) and subset simulation see the same rise.
    dep = 'spearman = { "F0,B" = 0.7 }'
    runs = {}
    for tag, method, d in [("mc", "mc", dep), ("subset", "subset", dep), ("indep", "mc", "")]:
        res = run_study(write(tmp_path, reliability_study(method, d), f"{tag}.toml"),
                        out=tmp_path / tag, jobs=1, progress=False)
        runs[tag] = res.tables["reliability"].set_index("method")
    mc, sub, ind = runs["mc"].loc["mc"], runs["subset"].loc["subset"], runs["indep"].loc["mc"]
    assert mc.p_f > 1.5 * ind.p_f and mc.low > ind.high
    assert sub.low < mc.high and mc.low < sub.high          # two estimators, one P_f
    form_dep, form_ind = runs["mc"].loc["form"], runs["indep"].loc["form"]
    assert form_dep.beta < form_ind.beta                    # FORM sees the rise too
    assert 0.5 < form_dep.p_f / mc.p_f < 2.0
    point = pd.read_csv(tmp_path / "mc" / "design_point.csv").set_index("parameter")
    assert 22000 <= point.loc["F0", "x_star"] <= 33000 and 8.87 <= point.loc["B", "x_star"] <= 13.3


def test_sobol_with_dependence_reports_the_realised_rank_correlations(tmp_path):
    text = spart_study("sobol", "[sobol]\nN = 256\nconvergence = false\nnum_resamples = 50",
                       group="soil", outputs='["L_tot"]')
    res = run_study(write(tmp_path, text), out=tmp_path / "o", jobs=1, progress=False)
    table = pd.read_csv(tmp_path / "o" / "rank_correlations.csv")
    row = table.set_index(["input", "input_2"]).loc[("F0", "B")]
    # every run of the Saltelli design: 256 base points x (2 groups + 2), second order
    assert row.runs == 256 * 6 and row.spearman_target == 0.7
    samples = pd.read_parquet(tmp_path / "o" / "samples.parquet", columns=["F0", "B"])
    assert row.spearman_realised == pytest.approx(samples.F0.rank().corr(samples.B.rank()),
                                                  abs=1e-12)
    assert abs(row.spearman_realised - 0.7) < 0.05
    assert "Dependent inputs" in (tmp_path / "o" / "report.md").read_text()
