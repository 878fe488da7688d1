"""Events, reliability and design studies end to end: tables, pinned numbers,
reproducibility, and bad input (one line, exit 2, nothing written)."""
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spart_uq.studies import StudyError, run_study
from spart_uq.studies.config import parse_study
from spart_uq.studies.methods.reliability import findings as reliability_findings
from spart_uq.terminal import main

REPO = Path(__file__).resolve().parents[1]
_SRC = (REPO / "studies" / "sobol_gain.toml").read_text()
INPUTS = _SRC[_SRC.index("[inputs.F0]"):_SRC.index("# The same design under")]

RELIABILITY = """
[study]
name = "rel"
method = "reliability"
seed = 11
outputs = ["short"]
[scenario]
row = 2
[events.short]
output = "L_tot"
max = {depth}
[reliability]
event = "short"
target_cov = {cov}
max_runs = {max_runs}
[run]
chunk_rows = 8192
""" + INPUTS

DESIGN = """
[study]
name = "des"
method = "design"
seed = 12
outputs = ["reach"]
[scenario]
row = 2
[events.reach]
output = "L_tot"
min = 150.0
[events.reach_140]
output = "L_tot"
min = 140.0
[design]
variable = "M_ch"
values = {values}
event = ["reach", "reach_140"]
target = {target}
N = 4000
[run]
chunk_rows = 8192
""" + INPUTS + """
[[variants]]
name = "no_spin"
model.spin = "none"
"""

MC_EVENTS = """
[study]
name = "mcev"
method = "montecarlo"
seed = 13
outputs = ["G", "band"]
[scenario]
row = 2
[events.band]
output = "G"
min = 0.08
max = 0.10
[events.short]
output = "L_tot"
max = 125.0
[montecarlo]
N = 20000
""" + INPUTS


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reliability_mc_and_form(tmp_path):
    path = write(tmp_path, RELIABILITY.format(depth=116.0, cov=0.05, max_runs=1_000_000))
    res = run_study(path, out=tmp_path / "out", jobs=1, progress=False)
    t = pd.read_csv(tmp_path / "out" / "reliability.csv")
    assert list(t.columns[:7]) == ["method", "p_f", "low", "high", "beta", "n_runs", "cov"]
    mc, fo = t.iloc[0], t.iloc[1]
    assert (mc["method"], fo["method"]) == ("mc", "form")
    k = round(mc["p_f"] * mc["n_runs"])
    ci = stats.binomtest(k, int(mc["n_runs"])).proportion_ci(0.95, method="exact")
    assert (mc["low"], mc["high"]) == (pytest.approx(ci.low), pytest.approx(ci.high))
    assert mc["cov"] <= 0.1 and mc["beta"] == pytest.approx(-stats.norm.ppf(mc["p_f"]))
    # pinned: seed 11, chunks of 8192 runs
    assert (int(mc["n_runs"]), k) == (GOLDEN_MC_RUNS, GOLDEN_MC_FAILURES)
    assert fo["beta"] == pytest.approx(GOLDEN_FORM_BETA, rel=1e-6)
    assert fo["beta_low"] != fo["beta_low"]   # FORM has no interval
    dp = pd.read_csv(tmp_path / "out" / "design_point.csv")
    assert list(dp["parameter"]) == list(res.study.names)
    assert dp["importance"].sum() == pytest.approx(1.0)
    # the soil decides the depth: B and F0 carry most of beta^2
    top = dp.sort_values("importance", ascending=False)["parameter"].iloc[:2]
    assert set(top) == {"B", "F0"}
    assert (tmp_path / "out" / "importance.png").is_file()
    assert "P_f" in res.report.read_text()


def test_reliability_bitwise_across_jobs_and_resume(tmp_path):
    path = write(tmp_path, RELIABILITY.format(depth=116.0, cov=0.05, max_runs=1_000_000))
    a = run_study(path, out=tmp_path / "a", jobs=1, progress=False).tables["reliability"]
    b = run_study(path, out=tmp_path / "b", jobs=2, progress=False).tables["reliability"]
    pd.testing.assert_frame_equal(a, b)
    for f in sorted((tmp_path / "b" / "chunks").glob("chunk-*"))[1:4]:
        f.unlink()
    c = run_study(path, out=tmp_path / "b", jobs=2, progress=False).tables["reliability"]
    pd.testing.assert_frame_equal(a, c)


def test_reliability_zero_failures_reports_the_bound(tmp_path):
    text = RELIABILITY.format(depth=60.0, cov=0.05, max_runs=20000)
    path = write(tmp_path, text + '\n[[variants]]\nname = "dyn"\nmodel.spin = "dynamic"\n')
    res = run_study(path, out=tmp_path / "out", jobs=1, progress=False)
    t = res.tables["reliability"]
    assert (tmp_path / "out" / "variants" / "dyn" / "reliability.csv").is_file()
    assert res.tables["dyn/reliability"].iloc[0]["n_runs"] == 20000
    assert sum(f.startswith("dyn: no failure") for f in reliability_findings(res)) == 1
    mc = t.iloc[0]
    assert mc["n_runs"] == 20000 and mc["low"] == 0
    assert mc["p_f"] == pytest.approx(1 - 0.05 ** (1 / 20000)) and mc["p_f"] > 0
    assert "upper bound" in mc["note"]


def test_reliability_subset(tmp_path):
    text = RELIABILITY.format(depth=113.7, cov=0.05, max_runs=1_000_000).replace(
        'target_cov', 'method = "subset"\nsubset_n = 2000\nform = false\ntarget_cov')
    t = run_study(write(tmp_path, text), out=tmp_path / "out", jobs=1,
                  progress=False).tables["reliability"]
    sub = t.iloc[0]
    assert sub["method"] == "subset" and len(t) == 1
    # P(L_tot <= 113.7 m) is about 1e-4 (2e6 plain draws: 1.0e-4); within 3 c.o.v.
    assert abs(np.log(sub["p_f"] / 1e-4)) < 3 * sub["cov"]
    assert sub["p_f"] == pytest.approx(GOLDEN_SUBSET, rel=1e-9)


def test_design_curve_study(tmp_path):
    path = write(tmp_path, DESIGN.format(values="{ low = 10.0, high = 50.0, n = 9 }",
                                         target=0.95))
    res = run_study(path, out=tmp_path / "out", jobs=2, progress=False)
    curve = pd.read_csv(tmp_path / "out" / "design_curve.csv")
    req = pd.read_csv(tmp_path / "out" / "required.csv")
    assert list(curve.columns) == ["variant", "event", "value", "n_runs", "successes", "p",
                                   "low", "high"]
    for _, c in curve.groupby(["variant", "event"]):
        # common random numbers: more propellant never loses a success
        assert np.all(np.diff(c["successes"]) >= 0)
    r = req.set_index(["variant", "event"])
    base, nospin = r.loc[("base", "reach")], r.loc[("no_spin", "reach")]
    assert 10 < base["low"] <= base["value"] <= base["high"] < 50
    assert nospin["value"] > base["value"]   # spin (constant, the paper's) saves propellant
    assert nospin["minus_first"] == pytest.approx(nospin["value"] - base["value"])
    assert r.loc[("base", "reach_140"), "value"] < base["value"]   # a shallower goal, less
    assert base["value"] == pytest.approx(GOLDEN_REQUIRED, rel=1e-9)
    assert (tmp_path / "out" / "design_curve.png").is_file()
    again = run_study(path, out=tmp_path / "again", jobs=1, progress=False)
    pd.testing.assert_frame_equal(res.tables["design_curve"], again.tables["design_curve"])


def test_events_in_montecarlo_rsa_and_summary(tmp_path):
    res = run_study(write(tmp_path, MC_EVENTS), out=tmp_path / "out", jobs=1, progress=False)
    rsa = pd.read_csv(tmp_path / "out" / "rsa.csv")
    assert list(rsa.columns) == ["event", "parameter", "ks", "p_value", "n_in", "n_out"]
    assert set(rsa["event"]) == {"band", "short"}
    band = rsa[rsa["event"] == "band"].set_index("parameter")
    assert band["ks"].idxmax() == "b"           # the drag law's b decides G (README)
    short = rsa[rsa["event"] == "short"].set_index("parameter")
    assert short["ks"].idxmax() == "B"          # the soil decides the depth
    assert short.loc["mu0", "p_value"] > 0.001  # mu0 acts only through friction (constant spin)
    summ = res.tables["summary"]
    p = summ[(summ["output"] == "band") & (summ["statistic"] == "P")].iloc[0]
    g = summ[(summ["output"] == "G") & (summ["statistic"] == "P(8%<=G<=10%)")].iloc[0]
    assert p["value"] == g["value"] and (p["low"], p["high"]) == (g["low"], g["high"])
    assert (tmp_path / "out" / "rsa_band.png").is_file()


def test_event_in_sobol_study(tmp_path):
    text = (REPO / "tests" / "studies" / "ishigami_sobol.toml").read_text()
    text = text.replace('outputs = ["Y"]', 'outputs = ["Y", "high"]').replace(
        "N = 8192", "N = 1024") + '\n[events.high]\noutput = "Y"\nmin = 8.0\n'
    res = run_study(write(tmp_path, text), out=tmp_path / "out", jobs=1, progress=False)
    idx = res.tables["indices"]
    st = idx[(idx["output"] == "high") & (idx["index"] == "ST")].set_index("parameter")
    assert st["value"].to_dict() == pytest.approx(GOLDEN_SOBOL_EVENT_ST, rel=1e-9)


@pytest.mark.parametrize("edit,msg", [
    (lambda t: t.replace('event = "short"', 'event = "nope"'),
     "reliability.event: 'nope' is not an event"),
    (lambda t: t.replace('output = "L_tot"', 'output = "G"'),
     "events.short.output: 'G' is not an output this study computes"),
    (lambda t: t.replace("max = 120.0", "min = 130.0\nmax = 120.0"),
     "events.short: min must be <= max"),
    (lambda t: t.replace('outputs = ["short"]', 'outputs = ["short", "later"]'),
     "study.outputs: unknown output 'later'"),
    (lambda t: t.replace("max_runs = 100000", "max_runs = 10"), "reliability.max_runs: must be >= 1000"),
    (lambda t: t + "\n[events.x]\nmax = 1.0\n", "events.x.output: missing"),
    (lambda t: t.replace("target_cov = 0.1", "target_cov = 0.1\nmethod = \"form\""),
     "reliability.method: must be one of mc, subset"),
])
def test_bad_reliability_files(tmp_path, capsys, edit, msg):
    path = write(tmp_path, edit(RELIABILITY.format(depth=120.0, cov=0.1, max_runs=100000)))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("edit,msg", [
    (lambda t: t.replace("target = 0.95", "target = 1.5"), "design.target: must be a number in (0, 1)"),
    (lambda t: t.replace("target = 0.95", "target = 0.0"), "design.target: must be a number in (0, 1)"),
    (lambda t: t.replace('event = ["reach", "reach_140"]', 'event = "far"'),
     "design.event: 'far' is not an event"),
    (lambda t: t.replace('event = ["reach", "reach_140"]', 'event = ["reach", "reach"]'),
     "design.event: an event is named twice"),
    (lambda t: t.replace("n = 9", "n = 1"), "design.values.n: must be an int >= 2"),
    (lambda t: t.replace("high = 50.0", "high = 600.0"), "design.values: at M_ch = 600"),
    (lambda t: t.replace('variable = "M_ch"', 'variable = "F0"'),
     "design.variable: 'F0' is also an uncertain input"),
    (lambda t: t.replace("row = 2", "row = 2\n[fixed]\nM_ch = 3.0"),
     "design.variable: 'M_ch' is also in [fixed]"),
])
def test_bad_design_files(tmp_path, capsys, edit, msg):
    text = edit(DESIGN.format(values="{ low = 10.0, high = 50.0, n = 9 }", target=0.95))
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0], err
    assert not out.exists()


def test_check_command_accepts_the_methods(tmp_path, capsys):
    for i, text in enumerate((RELIABILITY.format(depth=120.0, cov=0.1, max_runs=100000),
                              DESIGN.format(values="[10.0, 20.0]", target=0.9))):
        assert main(["check", str(write(tmp_path, text, f"{i}.toml"))]) == 0
    assert capsys.readouterr().out.count(": ok (") == 2


def test_shipped_studies_parse():
    for name in ("design_mch", "reliability_depth"):
        s = parse_study((REPO / "studies" / f"{name}.toml").read_text(), path=name)
        assert s.events
    s = parse_study((REPO / "studies" / "design_mch.toml").read_text())
    assert [v[0] for v in s.variants] == ["base", "no_spin", "dynamic_spin"]
    with pytest.raises(StudyError, match="events.x.output"):
        parse_study(_SRC.replace("[sobol]", '[events.x]\noutput = "nope"\nmax = 1.0\n[sobol]'))


# seeded results, pinned (they move if the sampler, the model or the rules do)
GOLDEN_MC_RUNS, GOLDEN_MC_FAILURES = 155648, 416   # 19 chunks of 8192: three rounds
GOLDEN_FORM_BETA = 2.385872083416094
GOLDEN_SUBSET = 0.00012450000000000002
GOLDEN_REQUIRED = 30.192307692307693
GOLDEN_SOBOL_EVENT_ST = {"x1": 0.744083564072135, "x2": 0.49205526011221873,
                         "x3": 0.642072107707407}


def test_figure_functions_take_data_and_ax():
    from matplotlib.figure import Figure

    from spart_uq.studies.figures.reliability import (plot_design_curve, plot_event_cdfs,
                                                      plot_importance)
    ax = Figure().add_subplot()
    df = pd.DataFrame({"x": np.arange(10.0), "e": [0.0, 1.0] * 5})
    assert plot_event_cdfs(df, "x", "e", ax=ax) is ax
    assert len(ax.get_lines()) == 2
    curve = pd.DataFrame({"value": [1.0, 2.0], "p": [0.5, 0.99], "low": [0.4, 0.97],
                          "high": [0.6, 1.0]})
    ax = plot_design_curve(curve, 0.95, required=pd.DataFrame({"value": [1.9]}))
    assert ax.get_ylabel() == "P(success) [-]"
    assert plot_importance(pd.DataFrame({"parameter": ["a"], "importance": [1.0]})) is not None
    with pytest.raises(ValueError, match="missing column"):
        plot_event_cdfs(df, "y", "e")
    with pytest.raises(TypeError, match="DataFrame"):
        plot_design_curve({"value": [1]}, 0.95)


def _fake_posterior(path, n=2000):
    """A posterior.parquet of correlated F0, B draws, as the calibration writes them."""
    rng = np.random.default_rng(0)
    F0 = rng.normal(27500.0, 1500.0, n)
    B = 11.087 * (0.5 + 0.5 * F0 / 27500.0) + rng.normal(0.0, 0.3, n)
    pd.DataFrame({"walker": np.arange(n) % 32, "step": np.arange(n) // 32, "F0": F0, "B": B,
                  "log_posterior": 0.0}).to_parquet(path)


def test_reliability_and_design_take_a_posterior(tmp_path):
    _fake_posterior(tmp_path / "posterior.parquet")
    head = RELIABILITY[:RELIABILITY.index("[inputs.F0]")]
    rest = INPUTS[INPUTS.index("[inputs.mu0]"):]
    text = (head.format(depth=120.0, cov=0.1, max_runs=100000)
            + '[posterior]\nfile = "posterior.parquet"\n' + rest)
    res = run_study(write(tmp_path, text), out=tmp_path / "r", jobs=1, progress=False)
    t = res.tables["reliability"]
    assert t.iloc[0]["method"] == "mc" and t.iloc[0]["p_f"] > 0
    assert t.iloc[1]["method"] == "form" and "not run" in t.iloc[1]["note"]
    with pytest.raises(StudyError, match="reliability.method: 'subset'"):
        parse_study(text.replace('target_cov', 'method = "subset"\ntarget_cov'),
                    path=str(tmp_path / "s.toml"))
    dhead = DESIGN[:DESIGN.index("[inputs.F0]")]
    dtext = (dhead.format(values="[20.0, 30.0, 40.0]", target=0.9)
             + '[posterior]\nfile = "posterior.parquet"\n' + rest)
    a = run_study(write(tmp_path, dtext, "d.toml"), out=tmp_path / "d", jobs=1,
                  progress=False).tables["design_curve"]
    b = run_study(write(tmp_path, dtext, "d.toml"), out=tmp_path / "d2", jobs=2,
                  progress=False).tables["design_curve"]
    pd.testing.assert_frame_equal(a, b)
    assert np.all(np.diff(a[a["event"] == "reach"]["successes"]) >= 0)
