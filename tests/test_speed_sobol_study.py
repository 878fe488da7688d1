"""[sobol] conf_method through the whole pipeline: study file, indices.csv, report."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq.probability.sampling import sobol_design
from spart_uq.probability.sobol_analysis import analyze
from spart_uq.studies import StudyError, parse_study, run_study

STUDIES = Path(__file__).parent / "studies"


def ishigami_text(conf_method=None, N=512):
    text = (STUDIES / "ishigami_sobol.toml").read_text()
    text = text.replace("N = 8192", f"N = {N}")
    if conf_method is not None:
        text = text.replace("[sobol]\n", f"[sobol]\nconf_method = {conf_method}\n")
    return text


def write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_default_is_the_bootstrap():
    assert parse_study(ishigami_text()).settings["conf_method"] == "bootstrap"


@pytest.mark.parametrize("value", ['"delta"', "1", "true"])
def test_bad_conf_method_names_file_and_key(tmp_path, value):
    path = write(tmp_path, ishigami_text(value))
    with pytest.raises(StudyError, match=r"study\.toml.*sobol\.conf_method"):
        run_study(path, out=tmp_path / "out", jobs=1, progress=False)
    assert not (tmp_path / "out").exists()


def test_asymptotic_study_gives_the_analysers_intervals_and_reuses_the_runs(tmp_path):
    out = tmp_path / "out"
    boot = run_study(write(tmp_path, ishigami_text()), out=out, jobs=1, progress=False)
    asy = run_study(write(tmp_path, ishigami_text('"asymptotic"'), "asy.toml"), out=out,
                    jobs=1, progress=False)
    # an analysis setting: the chunks of the bootstrap run are reused
    assert asy.runs["base"].reused == asy.runs["base"].n_chunks
    ind, ref = asy.tables["indices"], boot.tables["indices"]
    assert np.array_equal(ind["value"], ref["value"])
    # the same numbers as the analyser on the study's own design and model
    X = sobol_design(["x1", "x2", "x3"], 512, second_order=True, seed=7)
    Y = pd.read_parquet(out / "samples.parquet", columns=["Y"])["Y"].to_numpy()
    res = analyze({"num_vars": 3, "names": ["x1", "x2", "x3"]}, Y, conf_method="asymptotic")
    assert X.shape[0] == Y.size
    np.testing.assert_allclose(ind[ind["index"] == "S1"]["conf"], res.S1_conf, rtol=1e-12)
    np.testing.assert_allclose(ind[ind["index"] == "ST"]["conf"], res.ST_conf, rtol=1e-12)
    # near the bootstrap's (200 resamples: ~5 % noise on a standard deviation)
    ratio = ind["conf"].to_numpy() / ref["conf"].to_numpy()
    assert 0.8 < ratio.min() and ratio.max() < 1.25, ratio
    report = asy.report.read_text()
    assert "asymptotic interval" in report and "bootstrap interval (" not in report
    assert "asymptotic (delta-method) intervals" in report   # the convergence figure
    conv = pd.read_csv(out / "convergence.csv")
    last = conv[(conv["N"] == 512) & (conv["index"] == "S1")]["conf"].to_numpy()
    np.testing.assert_allclose(last, res.S1_conf, rtol=1e-12)


def test_the_report_says_where_the_time_went(tmp_path):
    res = run_study(write(tmp_path, ishigami_text('"asymptotic"', N=64)), out=tmp_path / "o",
                    jobs=1, progress=False)
    t = res.timings
    phases = ("start-up [s]", "sampling [s]", "model [s]", "analysis [s]", "figures [s]",
              "writing [s]")
    assert all(t[k] >= 0 for k in phases)
    assert t["model [s]"] == t["base: model runs [s]"]
    assert t["analysis [s]"] == t["base: analysis [s]"]
    text = res.report.read_text()
    assert all(f"| {k.removesuffix(' [s]')} |" in text for k in phases)
