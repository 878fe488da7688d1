"""Calibration speed: time to convergence, model evaluations per second, the IS check.

The problem is studies/calibrate_synthetic.toml: 6 parameters (F0, B, a, b, Delta,
sigma_L_tot) on 20 tests, run as the study runs it (the priors' normal scores, the
study's walkers and moves unless given here).  Printed, for each --moves in turn, in
the same process (compare ratios, not seconds: the machine is shared):
- the time to convergence (start + chain until the rule holds) against the 60 s goal,
  the steps, tau, R-hat and bulk ESS it stopped at, and the time in the convergence checks;
- model runs and walker evaluations per second inside the sampler, beside simulate's
  own rate on one large call of the same rows, and one likelihood call through
  simulate (the DataFrame) against simulate_arrays (the sampler's path);
- the importance-sampling check's time (10^6 prior draws x 20 tests on --jobs workers,
  and its adaptive stage where their ESS is < 100).

    python benchmarks/bench_calibration.py [--jobs 2] [--no-check]
        [--moves independence de stretch] [--walkers 64] [--max-steps 20000]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from spart_uq import simulate
from spart_uq.numerics.simulate import simulate_arrays
from spart_uq.probability import calibration as cal
from spart_uq.probability import mcmc
from spart_uq.studies import load_study
from spart_uq.studies.methods import _calibration_run as runmod
from spart_uq.studies.methods.calibration import load_problem

STUDY = Path(__file__).resolve().parent.parent / "studies" / "calibrate_synthetic.toml"


class _Timed:
    """mcmc._check with its time summed (the convergence checks' share of the run)."""

    def __init__(self):
        self.seconds, self.inner = 0.0, mcmc._check

    def __call__(self, *a, **k):
        t = time.perf_counter()
        try:
            return self.inner(*a, **k)
        finally:
            self.seconds += time.perf_counter() - t


def converge(study, problem, moves, walkers, max_steps):
    """(chain, seconds to convergence, start's seconds, checks' seconds, LogPosterior)."""
    lp = cal.LogPosterior(problem)
    zt = mcmc.PriorTransform(lp, problem.priors)
    zt(np.zeros((1, len(problem.names))))  # numba's first call
    timed = _Timed()
    mcmc._check = timed
    try:
        t0 = time.perf_counter()
        start = mcmc.start_walkers(zt, zt.standard_priors(), walkers, seed=study.seed)
        t_start = time.perf_counter() - t0
        ch = mcmc.run_chain(zt, problem.names, start, seed=study.seed, max_steps=max_steps,
                            target_ess=study.settings["target_ess"], progress=False,
                            to_x=zt.to_x, moves=moves)
        total = time.perf_counter() - t0
    finally:
        mcmc._check = timed.inner
    return ch, total, t_start, timed.seconds, lp


def report_chain(name, walkers, ch, total, t_start, t_checks, lp):
    d = ch.diagnostics
    runs_rate = lp.n_rows / (total - t_start - t_checks)
    print(f"[{name}, {walkers} walkers] converged: {ch.converged} after {ch.steps} steps "
          f"(burn-in {ch.burn}, acceptance {ch.acceptance:.2f}); tau {d['tau'].min():.0f}-"
          f"{d['tau'].max():.0f} steps, min bulk ESS {d['ess_bulk'].min():.0f}, max R-hat "
          f"{d['r_hat'].max():.4f}")
    print(f"  time to convergence: {total:.1f} s (start {t_start:.1f} s, convergence checks "
          f"{t_checks:.1f} s); goal 60 s on 2 cores: {'met' if ch.converged and total <= 60 else 'NOT met'}")
    print(f"  inside the sampler: {runs_rate:,.0f} model runs/s, "
          f"{lp.n_evals / (total - t_start - t_checks):,.0f} walker evaluations/s, "
          f"{ch.steps / (total - t_start - t_checks):,.0f} steps/s")
    return runs_rate


def per_call(problem, walkers, reps=200):
    """(simulate's, simulate_arrays') seconds for one half-ensemble's call."""
    theta = np.array([[p.ppf([0.5])[0] for p in problem.priors]] * (walkers // 2))
    m, n = theta.shape[0], problem.n_tests
    inputs = dict(problem.fixed)
    inputs.update({k: np.tile(v, m) for k, v in problem.tests.items()})
    inputs.update({k: np.repeat(theta[:, j], n) for j, k in enumerate(problem.names)
                   if not k.startswith(cal.SIGMA)})
    out = []
    for f in (simulate, simulate_arrays):
        f(inputs, **problem.model)
        t = time.perf_counter()
        for _ in range(reps):
            f(inputs, **problem.model)
        out.append((time.perf_counter() - t) / reps)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-check", action="store_true")
    ap.add_argument("--moves", nargs="+", default=None, choices=mcmc.MOVES,
                    help="compare these moves in this run (default: the study's)")
    ap.add_argument("--walkers", type=int, default=None)
    ap.add_argument("--max-steps", type=int, default=None)
    args = ap.parse_args()
    study = load_study(STUDY)
    s = study.settings
    problem, _ = load_problem(study, study.model, study.gain)
    walkers = args.walkers or s["walkers"]
    print(f"parameters {len(problem.names)}, tests {problem.n_tests}, walkers {walkers}")
    t_df, t_arr = per_call(problem, walkers)
    print(f"one likelihood call of {walkers // 2} walkers x {problem.n_tests} tests: simulate "
          f"{t_df * 1e3:.2f} ms, simulate_arrays {t_arr * 1e3:.2f} ms (ratio {t_df / t_arr:.2f})")
    first = None
    for name in args.moves or [s["moves"]]:
        ch, total, t_start, t_checks, lp = converge(study, problem, name, walkers,
                                                    args.max_steps or s["max_steps"])
        rate = report_chain(name, walkers, ch, total, t_start, t_checks, lp)
        first = first or (name, ch, rate)
    big = {k: np.tile(v, 5000) for k, v in problem.tests.items()}
    t2 = time.perf_counter()
    simulate({**big, **{k: problem.priors[j].ppf([0.5])[0]
                        for j, k in enumerate(problem.model_names)}}, **problem.model)
    bare = big["M0"].size / (time.perf_counter() - t2)
    print(f"simulate on one call of {big['M0'].size:,} rows: {bare:,.0f} runs/s; the sampler "
          f"with {first[0]} reaches {first[2] / bare:.3f} of it")
    if not args.no_check:
        check(study, problem, first[1], args.jobs)


def check(study, problem, ch, jobs):
    summ = runmod.summary_table(problem, ch,
                                runmod.posterior_table(ch, 1, cal.LogPosterior(problem)))
    t3 = time.perf_counter()
    table, ess, n, how = runmod.is_check(problem, summ, study.seed,
                                         {"jobs": jobs, "progress": False})
    t_is = time.perf_counter() - t3
    print(f"importance-sampling check: {t_is:.1f} s on {jobs} workers ({how}); ESS {ess:.0f}")
    from spart_uq.probability import importance
    print(importance.verdict(table, ess, n, how))


if __name__ == "__main__":
    main()
