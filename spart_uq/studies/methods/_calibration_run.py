"""The calibration method's run: chain, posterior, summary, predictive check, IS check."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from ...cores import usable_cores
from ...probability import calibration as cal
from ...probability import importance, mcmc
from ...runner import ExecutionError, StaleRunError
from ._common import write_csv
from .calibration import load_problem

PREDICTIVE_DRAWS = 4000  # posterior draws for the posterior predictive check
FIGURE_PRIOR = 20000     # prior draws for the figures


def run(study, result, opts):
    """Every variant of ``study`` calibrated; the base in the output folder, the
    others in ``variants/<name>/``.  ``opts['check']`` (``--check``) adds the
    importance-sampling check, as does ``[calibration] check = true``."""
    result.calibration = {}
    result.warnings = getattr(result, "warnings", [])
    check = bool(study.settings["check"] or opts.get("check"))
    for k, (name, mdl, gain) in enumerate(study.variants):
        folder = result.out_dir if k == 0 else result.out_dir / "variants" / name
        folder.mkdir(parents=True, exist_ok=True)
        out = run_variant(study, name, mdl, gain, folder, result, opts, check)
        result.calibration[name] = out
        for key, df in out["tables"].items():
            write_csv(df, folder / f"{key}.csv")
            result.tables[key if name == "base" else f"{name}/{key}"] = df
        if not out["chain"].converged:
            result.warnings.append(
                f"calibration '{name}' did not converge in {out['chain'].steps} steps "
                f"(max_steps = {study.settings['max_steps']}); its posterior is not to be "
                "trusted yet: raise max_steps and run again to continue the chain")


def run_variant(study, name, mdl, gain, folder, result, opts, check):
    s = study.settings
    problem, frame = load_problem(study, mdl, gain)
    logpost = cal.LogPosterior(problem)
    # emcee walks the priors' normal scores (mcmc.PriorTransform): no hard walls
    zpost = mcmc.PriorTransform(logpost, problem.priors)
    fp = {"study_sha256": study.fingerprint(), "variant": name, "model": mdl, "gain": gain,
          "seed": study.seed, "walkers": s["walkers"], "coordinates": "normal scores",
          "moves": s["moves"]}
    t = time.perf_counter()
    try:
        chain = mcmc.run_chain(
            zpost, problem.names,
            lambda: mcmc.start_walkers(zpost, zpost.standard_priors(), s["walkers"],
                                       seed=study.seed),
            seed=study.seed, max_steps=s["max_steps"], target_ess=s["target_ess"],
            folder=folder / "chain", fingerprint=fp, progress=opts.get("progress", True),
            desc=f"{study.name}:{name}", to_x=zpost.to_x, moves=s["moves"])
    except mcmc.CheckpointMismatch as e:
        raise StaleRunError(str(e)) from None
    except OSError as e:
        raise ExecutionError(f"cannot write the chain in {folder / 'chain'}: "
                             f"{e.strerror or e}") from None
    result.timings[f"{name}: sampler [s]"] = time.perf_counter() - t
    post = posterior_table(chain, s["thin"], logpost)
    _write_parquet(post, folder / "posterior.parquet")
    tables = {"posterior_summary": summary_table(problem, chain, post),
              "diagnostics": chain.diagnostics,
              "predictive": predictive_table(problem, post, frame, study.seed)}
    if check:
        t = time.perf_counter()
        tables["is_check"], ess, n, how = is_check(problem, tables["posterior_summary"],
                                                  study.seed, opts)
        result.timings[f"{name}: importance check [s]"] = time.perf_counter() - t
    out = {"chain": chain, "problem": problem, "frame": frame, "posterior": post,
           "counts": logpost.counts(), "tables": tables, "folder": folder}
    if check:
        out["is"] = (ess, n, importance.verdict(tables["is_check"], ess, n, how))
    out["prior_draws"] = prior_draws(problem, study.seed)
    return out


def posterior_table(chain, thin, logpost=None):
    """The kept draws, positions[burn::thin]: walker, step, each parameter, log_posterior
    (of the parameters, not of the sampler's normal scores: ``logpost`` gives the prior)."""
    kept = chain.positions[chain.burn::thin]
    steps = np.arange(chain.burn, chain.steps, thin)
    n, w, d = kept.shape
    df = pd.DataFrame({"walker": np.tile(np.arange(w, dtype=np.int32), n),
                       "step": np.repeat(steps.astype(np.int64), w)})
    for j, k in enumerate(chain.names):
        df[k] = kept[:, :, j].ravel()
    lp = chain.log_prob[chain.burn::thin].ravel()
    if chain.coords is not None:  # log L + log phi(z) -> log L + log prior(x)
        z = chain.coords[chain.burn::thin].reshape(-1, d)
        lp = lp + 0.5 * (z * z).sum(axis=1) + logpost.log_prior(kept.reshape(-1, d))
    df["log_posterior"] = lp
    return df


def summary_table(problem, chain, post):
    """posterior_summary.csv: parameter, prior, mean, sd, q05, q50, q95, r_hat, ess_bulk,
    ess_tail, tau, then mcse_mean, mcse_sd, prior_mean, prior_sd and sd_ratio (posterior
    sd / prior sd: near 1, the data did not inform it)."""
    diag = chain.diagnostics.set_index("parameter")
    rows = []
    for k, p in zip(problem.names, problem.priors):
        x = post[k].to_numpy()
        q = np.quantile(x, [0.05, 0.5, 0.95])
        pm, ps = cal.prior_moments(p)
        g = diag.loc[k]
        rows.append({"parameter": k, "prior": p.describe(), "mean": x.mean(), "sd": x.std(ddof=1),
                     "q05": q[0], "q50": q[1], "q95": q[2], "r_hat": g.r_hat,
                     "ess_bulk": g.ess_bulk, "ess_tail": g.ess_tail, "tau": g.tau,
                     "mcse_mean": g.mcse_mean, "mcse_sd": g.mcse_sd, "prior_mean": pm,
                     "prior_sd": ps, "sd_ratio": x.std(ddof=1) / ps})
    return pd.DataFrame(rows)


def predictive_table(problem, post, frame, seed, draws=PREDICTIVE_DRAWS):
    """predictive.csv: per test and observed output, the observation, the posterior
    predictive mean, sd and 5/95 % quantiles (model plus measurement noise), and the
    standardised residual (observed - mean) / sd."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(cal._PURPOSE, 4)))
    theta = post[list(problem.names)].to_numpy()
    theta = theta[rng.choice(len(theta), min(draws, len(theta)), replace=False)]
    pred = cal.predict(problem, theta)
    rows = []
    for o, y in problem.observed.items():
        s = problem.sigma[o]
        sd = theta[:, [problem.names.index(s)]] if isinstance(s, str) else s[None, :]
        z = rng.standard_normal(pred[o].shape) if problem.likelihood == "normal" else \
            rng.standard_t(problem.nu, pred[o].shape)
        sim = pred[o] + sd * z
        for i in np.flatnonzero(np.isfinite(y)):
            v = sim[:, i]
            m, v_sd = v.mean(), v.std(ddof=1)
            q05, q95 = np.quantile(v, [0.05, 0.95])
            rows.append({"test": _label(frame, i), "output": o, "observed": y[i],
                         "model_mean": pred[o][:, i].mean(), "mean": m, "sd": v_sd,
                         "q05": q05, "q95": q95, "residual": (y[i] - m) / v_sd,
                         "inside_90": bool(q05 <= y[i] <= q95)})
    return pd.DataFrame(rows)


def _label(frame, i):
    return str(frame["test"].iloc[i]) if "test" in frame else str(i + 1)


def is_check(problem, summary, seed, opts):
    """The importance-sampling check: (table, ESS, draws, which estimate).

    10^6 prior draws weighted by the likelihood; where they are worth fewer than
    importance.MIN_ESS draws (a posterior narrow against its priors), the adaptive
    stage (population Monte Carlo fitted to those draws, still without the chain)
    gives the estimate, and the table's ``estimate`` column says so."""
    logpost = cal.LogPosterior(problem)
    n = importance.MIN_SAMPLES
    mapper = _mapper(opts.get("jobs"))
    x, logw = importance.importance_sample(logpost, problem.priors, n, seed=seed,
                                           mapper=mapper, progress=opts.get("progress", True))
    table, ess = importance.compare(problem.names, summary, x, logw)
    how = f"{n:,} prior draws weighted by their likelihood"
    if ess < importance.MIN_ESS:
        x, logw, rounds = importance.adaptive_sample(logpost, problem.priors, x, logw,
                                                     seed=seed, mapper=mapper,
                                                     progress=opts.get("progress", True))
        prior_ess = ess
        table, ess = importance.compare(problem.names, summary, x, logw)
        n = len(x)
        how = (f"adaptive importance sampling: the {importance.MIN_SAMPLES:,} prior draws were "
               f"worth {prior_ess:.0f}, so a population Monte Carlo proposal fitted to their "
               f"best {importance.ADAPT_TOP:,} and refitted {rounds - 1} times to its own "
               f"weighted draws (a {importance.DEFENSIVE:.0%} share of the prior kept in it) "
               f"gave these {n:,} draws")
    table.insert(1, "estimate", "prior" if n == importance.MIN_SAMPLES else "adaptive")
    return table, float(ess), n, how


def _mapper(jobs):
    """map over a loky pool of ``jobs`` processes (default: the usable cores), in order."""
    from joblib import Parallel, delayed
    n = jobs or usable_cores()
    if n == 1:
        return map
    # max_nbytes=None: nothing large is sent, and joblib's memory-mapped arrays would
    # confuse loky's resource tracker where a chunked study of the same process has
    # set loky's workers to come from the forkserver (runner.pools)
    return lambda f, items: Parallel(n_jobs=n, return_as="generator", max_nbytes=None)(
        delayed(f)(i) for i in items)


def prior_draws(problem, seed, n=FIGURE_PRIOR):
    """Prior draws for the figures (their own child stream)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(cal._PURPOSE, 5)))
    u = rng.random((n, len(problem.priors)))
    return pd.DataFrame({k: p.ppf(u[:, j]) for j, (k, p) in
                         enumerate(zip(problem.names, problem.priors))})


def _write_parquet(df, path: Path):
    tmp = path.with_name(path.name + ".tmp")
    try:
        df.to_parquet(tmp, index=False)
        tmp.replace(path)
    except OSError as e:
        raise ExecutionError(f"cannot write {path}: {e.strerror or e}") from None
