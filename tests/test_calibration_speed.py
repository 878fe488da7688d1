"""What makes a calibration fast (issue 15, "Speed"), and that none of it moves a number.

- simulate_arrays: simulate's checks and numbers without its result table, bit for bit;
- the moves ([calibration] moves): each samples a known posterior, seeded, resumable;
  our snooker move against the conjugate posterior;
- the convergence checks that stop at the first failed criterion give the verdict
  of the full check, and the returned diagnostics are always the full table.
"""
from __future__ import annotations

import numpy as np
import pytest

from _linear_problem import NOISE, PRIOR, X, Linear
from spart_uq import simulate
from spart_uq.numerics.simulate import simulate_arrays
from spart_uq.probability import calibration as cal
from spart_uq.probability import mcmc
from spart_uq.probability.distributions import make_distribution as md
from spart_uq.studies import StudyError, parse_study
from spart_uq.studies.methods import calibration as method

OPTIONS = [{}, {"spin": "dynamic"}, {"spin": "routh", "engine": "constant_thrust"},
           {"v_opt": "numeric", "gravity": False}, {"spin": "none", "chunk_size": 7}]


def _wide_rows(n=200):
    rng = np.random.default_rng(0)
    return {"F0": rng.uniform(5e3, 6e4, n), "B": rng.uniform(2, 30, n),
            "a": rng.uniform(0.01, 0.6, n), "b": rng.uniform(0, 0.6, n),
            "Delta": rng.uniform(50, 1500, n), "V_ent": rng.uniform(20, 400, n),
            "M0": rng.uniform(200, 700, n), "M_ch": rng.uniform(0, 150, n),
            "omega0": rng.uniform(0, 600, n), "alpha": np.where(rng.random(n) < 0.2, 0.01, 0.0)}


@pytest.mark.parametrize("opts", OPTIONS)
def test_simulate_arrays_is_simulate_bit_for_bit(opts):
    rows = _wide_rows()
    frame, arrays = simulate(rows, **opts), simulate_arrays(rows, **opts)
    assert set(arrays) == set(frame.columns)
    for k in frame.columns.drop("status"):
        np.testing.assert_array_equal(arrays[k], frame[k].to_numpy(), err_msg=k)
    np.testing.assert_array_equal(arrays["status"], frame["status"].cat.codes.to_numpy())
    if not opts:
        assert (arrays["status"] != 0).any()   # failed rows are compared too


def test_simulate_arrays_makes_simulates_checks():
    with pytest.raises(ValueError, match="'B'"):
        simulate_arrays({"B": -1.0})
    with pytest.raises(ValueError, match="'M_ch' must be < M0"):
        simulate_arrays({"M0": 100.0, "M_ch": 100.0})


TESTS = {"M0": np.array([300.0, 450.0, 533.0, 612.0]), "M_ch": np.array([0.0, 30.0, 18.0, 0.0]),
         "V_ent": np.array([300.0, 320.0, 280.2, 260.3])}


def test_predict_equals_simulate_on_the_same_rows():
    pri = {k: md(k, {"dist": "uniform", "low": lo, "high": hi}) for k, lo, hi in
           (("F0", 20000.0, 34000.0), ("B", 8.0, 14.0), ("b", 0.1, 0.3))}
    p = cal.make_problem(pri, TESTS, {"L_tot": [50.0, 160.0, 140.0, 100.0],
                                      "T_ps": [np.nan, 1.0, 0.5, np.nan]},
                         {"L_tot": 1.0, "T_ps": 0.1})
    theta = np.array([[26000.0, 11.5, 0.2], [21000.0, 13.0, 0.12], [33000.0, 8.5, 0.29]])
    got = cal.predict(p, theta)
    for i, t in enumerate(theta):
        ref = simulate({**TESTS, "F0": t[0], "B": t[1], "b": t[2]})
        for o in ("L_tot", "T_ps"):
            np.testing.assert_array_equal(got[o][i], ref[o].to_numpy())
        assert got["ok"][i].all()
    # golden: the model's depth of the first row, test 2
    assert got["L_tot"][0, 1] == GOLDEN_L_TOT_ROW0_TEST2


GOLDEN_L_TOT_ROW0_TEST2 = 161.1544167270469


# -- the moves ---------------------------------------------------------------------------

def _linear():
    rng = np.random.default_rng(5)
    return Linear(0.3 + 1.7 * X + rng.normal(0, NOISE, X.size))


def _run(lp, moves, steps=1500, walkers=8, seed=3, **kw):
    start = mcmc.start_walkers(lp, PRIOR, walkers, seed=seed)
    return mcmc.run_chain(lp, ("t0", "t1"), start, seed=seed, max_steps=steps,
                          target_ess=10**9, progress=False, moves=moves, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("moves", ["independence", "de-snooker", "de", "kde",
                                   [(mcmc.snooker_move(), 1.0)]])
def test_each_move_samples_the_conjugate_posterior(moves):
    lp = _linear()
    # the KDE move refits scipy's gaussian_kde at every step, so it takes fewer: its
    # draws are nearly independent (tau about 2), and 600 steps passed for seeds 3-8
    ch = _run(lp, moves, steps=600 if moves == "kde" else 1500)
    kept = ch.positions[ch.burn:].reshape(-1, 2)
    mean, cov = lp.exact()
    tau = ch.diagnostics["tau"].max()
    se = np.sqrt(np.diag(cov) * tau / kept.shape[0])
    assert np.all(np.abs(kept.mean(axis=0) - mean) < 4 * se), (kept.mean(axis=0), mean, se)
    np.testing.assert_allclose(kept.std(axis=0), np.sqrt(np.diag(cov)), rtol=0.1)
    assert 0.1 < ch.acceptance < 0.95


@pytest.mark.slow
def test_the_snooker_move_samples_a_correlated_gaussian_in_five_dimensions():
    """A narrow correlated target, where emcee 3.1.6's unnormalised snooker drifts."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(5, 5))
    cov = A @ A.T + 0.05 * np.eye(5)
    prec = np.linalg.inv(cov)
    lp = lambda t: -0.5 * np.einsum("ij,jk,ik->i", np.atleast_2d(t), prec,  # noqa: E731
                                    np.atleast_2d(t))
    start = rng.normal(size=(16, 5)) @ np.linalg.cholesky(cov).T
    ch = mcmc.run_chain(lp, tuple("abcde"), start, seed=1, max_steps=6000, target_ess=10**9,
                        progress=False, moves=[(mcmc.snooker_move(), 1.0)])
    kept = ch.positions[ch.burn:].reshape(-1, 5)
    np.testing.assert_allclose(np.cov(kept.T).diagonal(), cov.diagonal(), rtol=0.15)
    tau = ch.diagnostics["tau"].max()
    assert np.all(np.abs(kept.mean(axis=0)) < 4 * np.sqrt(cov.diagonal() * tau / len(kept)))


@pytest.mark.slow
def test_the_default_moves_give_a_pinned_chain_and_resume_exactly(tmp_path):
    lp = _linear()
    fp = {"case": "moves"}
    whole = _run(lp, "independence", steps=750, folder=tmp_path / "a", fingerprint=fp)
    _run(lp, "independence", steps=250, folder=tmp_path / "b", fingerprint=fp)
    resumed = _run(lp, "independence", steps=750, folder=tmp_path / "b", fingerprint=fp)
    assert resumed.resumed_at == 250
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.accepted, whole.accepted)
    # golden: the seeded chain's last position of walker 0 (moves if emcee's or our moves do)
    np.testing.assert_allclose(whole.positions[-1, 0], GOLDEN_INDEPENDENCE_LAST, rtol=1e-12)


GOLDEN_INDEPENDENCE_LAST = [0.3000969414499713, 1.863154385510632]


def test_moves_are_named_and_an_unknown_one_is_refused():
    assert method.MOVES == mcmc.MOVES
    assert method.METHOD.defaults["moves"] in mcmc.MOVES
    for name in mcmc.MOVES:
        mcmc.make_moves(name)
    with pytest.raises(ValueError, match="calibration.moves: must be one of independence, "
                                         "de, de-snooker, stretch, kde; got 'walk'"):
        mcmc.make_moves("walk")
    with pytest.raises(StudyError, match="calibration.moves: must be one of"):
        parse_study('[study]\nname = "c"\nmethod = "calibration"\nseed = 1\n'
                    'outputs = ["L_tot"]\n[calibration]\nmoves = "walk"\n'
                    '[inputs.F0]\ndist = "uniform"\nlow = 2e4\nhigh = 3e4\n', path="c.toml")


# -- the convergence checks --------------------------------------------------------------

def test_the_staged_check_gives_the_full_checks_verdict():
    rng = np.random.default_rng(4)
    names = ("p", "q")
    for n, tau_like in ((400, 50.0), (4000, 1.0), (4000, 30.0)):
        white = rng.standard_normal((n, 12, 2))
        pos = np.cumsum(white, axis=0) * (1 / tau_like) + white  # slow walks
        full, ok_full = mcmc.diagnose(names, pos, 0, 2000)
        staged, ok_staged = mcmc.diagnose(names, pos, 0, 2000, full=False)
        assert ok_full == ok_staged
        np.testing.assert_array_equal(full["tau"], staged["tau"])
        if ok_staged:
            assert not staged.isna().any().any()
    assert not full.isna().any().any()


@pytest.mark.slow
def test_an_unconverged_chain_reports_the_full_diagnostics():
    ch = _run(_linear(), "de-snooker", steps=300)
    assert not ch.converged
    assert not ch.diagnostics.drop(columns="parameter").isna().any().any()
