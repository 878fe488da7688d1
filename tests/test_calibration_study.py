"""The calibration study method end to end: files, report, resume, --check, bad input,
and its posterior fed to a montecarlo study (and refused by sobol).

The runs are marked slow (tests/conftest.py); the bad-input cases are not."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate
from spart_uq.studies import StudyError, load_study
from spart_uq.terminal import main

REPO = Path(__file__).resolve().parent.parent
TRUTH = {"F0": 26000.0, "B": 11.5}

STUDY = """
[study]
name = "cal_small"
method = "calibration"
seed = 5
outputs = {outputs}

[data]
{data}

[calibration]
walkers = {walkers}
max_steps = 250

[inputs.F0]
dist = "uniform"
low = 20000.0
high = 34000.0

[inputs.B]
dist = "uniform"
low = 8.0
high = 14.0
"""


def _tests_csv():
    t = pd.DataFrame({"test": [f"T{i}" for i in range(1, 7)],
                      "M0": [300.0, 450.0, 533.0, 612.0, 200.0, 380.0],
                      "M_ch": [0.0, 30.0, 18.0, 0.0, 40.0, 60.0],
                      "V_ent": [300.0, 320.0, 280.2, 260.3, 400.0, 350.0]})
    res = simulate({**{k: t[k].to_numpy() for k in ("M0", "M_ch", "V_ent")}, **TRUTH})
    t["L_tot"] = np.round(res["L_tot"].to_numpy() + [0.4, -0.8, 0.3, 0.6, -0.2, 0.1], 3)
    return t


def _write(folder, *, outputs='["L_tot"]', data='file = "tests.csv"\nsigma_L_tot = 1.0',
           walkers=8, csv=None):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tests.csv").write_text(csv if csv is not None else _tests_csv().to_csv(index=False))
    path = folder / "cal.toml"
    path.write_text(STUDY.format(outputs=outputs, data=data, walkers=walkers))
    return path


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    root = tmp_path_factory.mktemp("cal")
    study = _write(root / "study")
    out = root / "out"
    from spart_uq.probability import importance
    with pytest.MonkeyPatch.context() as mp:  # the check itself: test_calibration_sampler.py
        mp.setattr(importance, "MIN_SAMPLES", 50_000)
        rc = main(["run", str(study), "--out", str(out), "--quiet", "--check", "--jobs", "1"])
    return study, out, rc


@pytest.mark.slow
def test_run_writes_every_output_and_says_it_did_not_converge(calibrated, capsys):
    study, out, rc = calibrated
    assert rc == 0
    for f in ("posterior.parquet", "posterior_summary.csv", "predictive.csv", "diagnostics.csv",
              "is_check.csv", "corner.png", "traces.png", "marginals.png",
              "predictive_L_tot.png", "report.md"):
        assert (out / f).is_file(), f
    post = pd.read_parquet(out / "posterior.parquet")
    assert list(post.columns) == ["walker", "step", "F0", "B", "log_posterior"]
    # the sampler walks normal scores; the file's log-posterior is of the parameters
    from spart_uq.probability.calibration import LogPosterior
    from spart_uq.studies.methods.calibration import load_problem
    s = load_study(study)
    problem, _ = load_problem(s, s.model, s.gain)
    np.testing.assert_allclose(LogPosterior(problem)(post[["F0", "B"]].to_numpy()[:50]),
                               post["log_posterior"].to_numpy()[:50], rtol=1e-10)
    summ = pd.read_csv(out / "posterior_summary.csv")
    assert list(summ.columns[:11]) == ["parameter", "prior", "mean", "sd", "q05", "q50", "q95",
                                       "r_hat", "ess_bulk", "ess_tail", "tau"]
    pred = pd.read_csv(out / "predictive.csv")
    assert {"test", "observed", "mean", "q05", "q95", "residual"} <= set(pred.columns)
    assert list(pred["test"]) == [f"T{i}" for i in range(1, 7)]
    report = (out / "report.md").read_text()
    for words in ("NOT CONVERGED", "## Data", "## Priors", "## Convergence",
                  "Which coefficients the data informed", "## Importance-sampling check",
                  "## Posterior predictive check"):
        assert words in report, words
    # the data inform F0 and B: their posterior sd is far below the prior's
    assert (summ["sd_ratio"] < 0.5).all()
    # golden: the seeded chain's posterior mean of F0 (moves if the sampler or model does)
    assert summ.loc[0, "mean"] == pytest.approx(GOLDEN_F0_MEAN, rel=1e-9)


GOLDEN_F0_MEAN = 26546.537824428986


@pytest.mark.slow
def test_the_unconverged_warning_is_printed(tmp_path, capsys):
    study = _write(tmp_path / "s")
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "spart-uq: warning: calibration 'base' did not converge in 250 steps" in err


@pytest.mark.slow
def test_a_second_run_resumes_and_gives_the_same_posterior(calibrated, tmp_path):
    study, out, _ = calibrated
    before = pd.read_parquet(out / "posterior.parquet")
    from spart_uq.studies import run_study
    res = run_study(study, out=out, progress=False)
    assert res.calibration["base"]["chain"].resumed_at == 250
    pd.testing.assert_frame_equal(pd.read_parquet(out / "posterior.parquet"), before)


@pytest.mark.slow
def test_montecarlo_takes_the_joint_draws_and_sobol_refuses_them(calibrated, tmp_path, capsys):
    _, out, _ = calibrated
    mc = tmp_path / "mc.toml"
    mc.write_text(f"""
[study]
name = "fwd"
method = "montecarlo"
seed = 1
outputs = ["L_tot"]
[montecarlo]
N = 3000
[posterior]
file = "{out / 'posterior.parquet'}"
[inputs.mu0]
dist = "uniform"
low = 0.1
high = 0.3
""")
    assert main(["run", str(mc), "--out", str(tmp_path / "fwd"), "--quiet", "--jobs", "1"]) == 0
    s = pd.read_parquet(tmp_path / "fwd" / "samples.parquet")
    post = pd.read_parquet(out / "posterior.parquet")
    assert np.corrcoef(s["F0"], s["B"])[0, 1] == pytest.approx(
        np.corrcoef(post["F0"], post["B"])[0, 1], abs=0.05)
    assert set(s["F0"]) <= set(post["F0"])  # resampled draws, not new values
    sob = tmp_path / "sob.toml"
    sob.write_text(mc.read_text().replace("montecarlo", "sobol").replace("N = 3000", "N = 64"))
    capsys.readouterr()
    assert main(["check", str(sob)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "given-data indices" in err and "independent" in err


T_PS = 'file = "tests.csv"\nsigma_L_tot = 1.0\nsigma_T_ps = 0.1'


@pytest.mark.parametrize("kw, match", [
    ({"csv": None, "data": 'file = "nope.csv"'}, "data.file: cannot read"),
    ({"csv": "M0,V_ent,colour,L_tot\n300,300,1,50\n"}, "column 'colour' is neither"),
    ({"csv": "M0,V_ent,L_tot\n300,300,50\n310,300,abc\n"}, "row 2, column L_tot: 'abc' is not"),
    ({"data": 'file = "tests.csv"\nsigma_L_tot = -1.0'},
     "data.sigma_L_tot: test 1: a measurement error must be"),
    ({"csv": "M0,V_ent,L_tot\n"}, "no data rows"),
    ({"outputs": '["L_twin"]'}, "'L_twin' cannot be observed"),
    ({"csv": "M0,V_ent,L_tot\n300,-5,50\n"}, "data.V_ent: test 1"),
    ({"walkers": 3}, "calibration.walkers: must be >= 2 x the 2 parameters"),
    ({"outputs": '["L_tot", "T_ps"]', "data": T_PS}, "no column 'T_ps'"),
    ({"csv": "M0,V_ent,L_tot,T_ps\n300,300,50,1.0\n310,300,,\n"}, "test 2 has no observation"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, kw, match):
    if kw.get("csv") is None and "csv" in kw:
        kw.pop("csv")
        study = _write(tmp_path / "s", **kw)
        (tmp_path / "s" / "tests.csv").unlink()
    else:
        if "T_ps" in kw.get("csv", ""):
            kw.update(outputs='["L_tot", "T_ps"]', data=T_PS)
        study = _write(tmp_path / "s", **kw)
    out = tmp_path / "out"
    assert main(["run", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(study) in err and match in err, err
    assert not out.exists()
    with pytest.raises(StudyError, match=match):
        load_study(study)


def test_check_flag_is_refused_by_other_methods(capsys):
    rc = main(["run", str(REPO / "studies" / "table1.toml"), "--check", "--out", "/nonexistent"])
    assert rc == 2 and "--check" in capsys.readouterr().err


def test_shipped_calibration_studies_are_valid():
    for name in ("calibrate_synthetic", "calibrate_table1"):
        s = load_study(REPO / "studies" / f"{name}.toml")
        assert s.method == "calibration" and s.settings["check"]


@pytest.mark.slow
def test_a_killed_runs_chain_of_another_study_is_refused_and_fresh_clears_it(calibrated,
                                                                             tmp_path, capsys):
    import shutil
    _, out, _ = calibrated
    other = _write(tmp_path / "s")
    other.write_text(other.read_text().replace("seed = 5", "seed = 6"))
    target = tmp_path / "out"
    target.mkdir()
    shutil.copytree(out / "chain", target / "chain")   # as a killed run leaves it
    assert main(["run", str(other), "--out", str(target), "--quiet"]) == 2
    assert "holds the chain of another calibration" in capsys.readouterr().err
    assert main(["run", str(other), "--out", str(target), "--quiet", "--fresh"]) == 0
    assert (target / "posterior.parquet").is_file()
