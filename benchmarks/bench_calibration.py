"""Calibration speed: time to convergence, model evaluations per second, the IS check.

The problem is studies/calibrate_synthetic.toml: 6 parameters (F0, B, a, b, Delta,
sigma_L_tot) on 20 tests.  Printed:
- the time to convergence (start + chain until the rule holds) against the 60 s goal;
- model runs per second inside the sampler, beside simulate's own rate on one large
  call of the same rows in the same run (their ratio is the per-call overhead);
- the importance-sampling check's time (10^6 prior draws x 20 tests) on --jobs workers.

    python benchmarks/bench_calibration.py [--jobs 2] [--no-check]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from spart_uq import simulate
from spart_uq.probability import calibration as cal
from spart_uq.probability import importance, mcmc
from spart_uq.studies import load_study
from spart_uq.studies.methods import _calibration_run as runmod
from spart_uq.studies.methods.calibration import load_problem

STUDY = Path(__file__).resolve().parent.parent / "studies" / "calibrate_synthetic.toml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-check", action="store_true")
    args = ap.parse_args()
    study = load_study(STUDY)
    s = study.settings
    problem, _ = load_problem(study, study.model, study.gain)
    lp = cal.LogPosterior(problem)
    lp(np.array([[p.ppf([0.5])[0] for p in problem.priors]]))  # numba's first call
    t0 = time.perf_counter()
    start = mcmc.start_walkers(lp, problem.priors, s["walkers"], seed=study.seed)
    t_start = time.perf_counter() - t0
    rows0 = lp.n_rows
    t1 = time.perf_counter()
    ch = mcmc.run_chain(lp, problem.names, start, seed=study.seed, max_steps=s["max_steps"],
                        target_ess=s["target_ess"], progress=False)
    t_chain = time.perf_counter() - t1
    rate = (lp.n_rows - rows0) / t_chain
    print(f"parameters {len(problem.names)}, tests {problem.n_tests}, walkers {s['walkers']}")
    print(f"converged: {ch.converged} after {ch.steps} steps (burn-in {ch.burn}); "
          f"max tau {ch.diagnostics['tau'].max():.1f}, min ESS "
          f"{ch.diagnostics['ess_bulk'].min():.0f}, max R-hat {ch.diagnostics['r_hat'].max():.4f}")
    print(f"time to convergence: {t_start + t_chain:.1f} s (start {t_start:.1f} s, chain "
          f"{t_chain:.1f} s); goal 60 s on 2 cores")
    print(f"model runs in the sampler: {rate:,.0f} /s ({ch.steps} steps, "
          f"{(lp.n_rows - rows0) / max(ch.steps, 1):.0f} runs a step)")
    big = {k: np.tile(v, 5000) for k, v in problem.tests.items()}
    t2 = time.perf_counter()
    simulate({**big, **{k: 1.0 * problem.priors[j].ppf([0.5])[0]
                        for j, k in enumerate(problem.model_names)}}, **problem.model)
    bare = big["M0"].size / (time.perf_counter() - t2)
    print(f"simulate on one call of {big['M0'].size:,} rows: {bare:,.0f} /s; the sampler "
          f"reaches {rate / bare:.3f} of it (one call per half-ensemble of "
          f"{s['walkers'] // 2} walkers x {problem.n_tests} tests)")
    if not args.no_check:
        summ = runmod.summary_table(problem, ch, runmod.posterior_table(ch, 1))
        t3 = time.perf_counter()
        x, logw = importance.importance_sample(lp, problem.priors, importance.MIN_SAMPLES,
                                               seed=study.seed, mapper=runmod._mapper(args.jobs))
        table, ess = importance.compare(problem.names, summ, x, logw)
        t_is = time.perf_counter() - t3
        print(f"importance-sampling check: {t_is:.1f} s for {importance.MIN_SAMPLES:,} prior "
              f"draws x {problem.n_tests} tests on {args.jobs} workers; ESS {ess:.0f}")
        print(importance.verdict(table, ess, importance.MIN_SAMPLES))


if __name__ == "__main__":
    main()
