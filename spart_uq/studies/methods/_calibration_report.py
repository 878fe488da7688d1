"""The calibration method's report: sections, figures and findings."""
from __future__ import annotations

import numpy as np


from . import Section

INFORMED, WEAK = 0.5, 0.9  # posterior sd / prior sd: below 0.5 informed, above 0.9 not


def informed_word(ratio):
    """How much the data informed a parameter, from posterior sd / prior sd."""
    if ratio < INFORMED:
        return "informed"
    return "weakly informed" if ratio < WEAK else "not informed (the prior returns)"


def findings(result):
    out = []
    for name, c in result.calibration.items():
        ch, summ = c["chain"], c["tables"]["posterior_summary"]
        tag = "" if name == "base" else f" (variant {name})"
        out.append(_convergence_sentence(ch) + tag)
        for r in summ.itertuples():
            out.append(f"{r.parameter}{tag}: posterior mean {r.mean:.4g} (90 % {r.q05:.4g} "
                       f"to {r.q95:.4g}) against the prior's {r.prior_mean:.4g}; sd ratio "
                       f"{r.sd_ratio:.2f}, {informed_word(r.sd_ratio)}.")
        pred = c["tables"]["predictive"]
        out.append(f"{int(pred['inside_90'].sum())} of {len(pred)} observations{tag} lie in "
                   "their 90 % posterior predictive band.")
        if "is" in c:
            out.append(c["is"][2] + tag)
    return out


def _convergence_sentence(ch):
    if ch.converged:
        return (f"The chain converged: after {ch.steps} steps every parameter meets the rule "
                "(kept chain >= 50 tau, R-hat < 1.01, bulk ESS >= target_ess).")
    return (f"NOT CONVERGED: after {ch.steps} steps the convergence rule does not hold for "
            "every parameter; the posterior below is provisional.")


def sections(result):
    secs = []
    for name, c in result.calibration.items():
        prefix = "" if name == "base" else f"variants/{name}/"
        tag = "" if name == "base" else f" (variant {name})"
        secs += [_data(result, c, tag), _priors(c, tag),
                 _convergence(result, c, prefix, tag), _summary(c, prefix, tag),
                 _predictive(c, prefix, tag)]
        if "is" in c:
            secs.append(_is(c, tag))
    secs.append(_forward(result))
    return secs


def _data(result, c, tag):
    p, frame = c["problem"], c["frame"]
    lines = [f"{p.n_tests} tests from `{result.study.settings['data_file']}`; "
             f"likelihood {p.likelihood}" + (f" (nu = {p.nu:g})" if p.likelihood == "student_t"
                                             else "") + "."]
    for o, y in p.observed.items():
        s, seen = p.sigma[o], np.isfinite(y)
        how = (f"unknown, calibrated as `{s}`" if isinstance(s, str) else
               f"{s[seen].min():.4g}-{s[seen].max():.4g} per test"
               if np.ptp(s[seen]) else f"{s[seen][0]:.4g}")
        lines.append(f"- {o}: observed in {int(np.isfinite(y).sum())} tests; measurement "
                     f"error sd {how}")
    tables = [("The tests (an empty cell: not observed).", frame)] if len(frame) <= 60 else []
    return Section(f"Data{tag}", "\n".join(lines), tables=tables)


def _priors(c, tag):
    s = c["tables"]["posterior_summary"]
    return Section(f"Priors{tag}", "The `[inputs.*]` sections are the priors.",
                   tables=[("Priors.", s[["parameter", "prior", "prior_mean", "prior_sd"]])])


def _convergence(result, c, prefix, tag):
    from ..figures import calibration as fc
    from ..figures import save_figure
    ch = c["chain"]
    n = c["counts"]
    text = [_convergence_sentence(ch),
            f"{ch.positions.shape[1]} walkers, moves {result.study.settings['moves']!r}, "
            f"{ch.steps} steps"
            + (f" ({ch.resumed_at} resumed from the checkpoint)" if ch.resumed_at else "")
            + f", burn-in {ch.burn} steps (3 x the largest tau, at most half), acceptance "
            f"fraction {ch.acceptance:.2f}.",
            f"Walker evaluations {n['walker evaluations']:,}: "
            f"{n['outside the prior or a range']:,} outside a prior's support or an input's "
            f"range, {n['failed model runs (status not ok)']:,} with a test whose model run "
            f"failed (status not ok: log-likelihood -inf); {n['model runs']:,} model runs."]
    axes = fc.plot_traces(ch.positions, ch.names, ch.burn)
    save_figure(axes[0], result.out_dir / f"{prefix}traces.png")
    return Section(f"Convergence{tag}", "\n\n".join(text),
                   figures=[(f"{prefix}traces.png", "Trace of each parameter (16 walkers); "
                             "the burn-in is shaded.")],
                   tables=[("Per parameter on the kept chain: integrated autocorrelation time "
                            "tau (emcee), rank-normalised split R-hat, bulk and tail ESS (arviz), "
                            "Monte Carlo errors, kept steps / tau.", ch.diagnostics)])


def _summary(c, prefix, tag):
    from ..figures import calibration as fc
    from ..figures import save_figure
    s, post, prior = c["tables"]["posterior_summary"], c["posterior"], c["prior_draws"]
    names = list(c["chain"].names)
    out = c["folder"]
    fig = fc.plot_corner(post.sample(min(len(post), 20000), random_state=0), names, prior)
    save_figure(fig.axes[0], out / "corner.png")
    axes = fc.plot_marginals(post, prior, names)
    save_figure(axes[0], out / "marginals.png")
    inf = s[["parameter", "prior_sd", "sd", "sd_ratio"]].copy()
    inf["the data"] = [informed_word(r) for r in inf["sd_ratio"]]
    return Section(f"Posterior{tag}", "`posterior_summary.csv`; the draws are in "
                   f"`{prefix}posterior.parquet`.",
                   figures=[(f"{prefix}corner.png", "The posterior (blue, 50 and 90 % contours) "
                             "over its priors (grey)."),
                            (f"{prefix}marginals.png", "Prior and posterior marginals.")],
                   tables=[("Posterior summary.", s.drop(columns=["prior_mean", "prior_sd"])),
                           (f"Which coefficients the data informed: posterior sd / prior sd "
                            f"(below {INFORMED}: informed; above {WEAK}: the prior returns).",
                            inf)])


def _predictive(c, prefix, tag):
    from ..figures import calibration as fc
    from ..figures import save_figure
    pred = c["tables"]["predictive"]
    figs = []
    for o in pred["output"].unique():
        ax = fc.plot_predictive(pred, o)
        save_figure(ax, c["folder"] / f"predictive_{o}.png")
        figs.append((f"{prefix}predictive_{o}.png", f"Posterior predictive check of {o}: "
                     "observed against predicted, 90 % bands (model plus noise) per test."))
    text = (f"{int(pred['inside_90'].sum())} of {len(pred)} observations lie in their 90 % "
            "band (about 90 % expected); a standardised residual beyond +-2 marks a test the "
            "calibrated model does not explain.")
    return Section(f"Posterior predictive check{tag}", text, figures=figs,
                   tables=[("`predictive.csv`.", pred)])


def _is(c, tag):
    ess, n, verdict = c["is"]
    return Section(f"Importance-sampling check{tag}",
                   f"{verdict} The ESS is Kish's, (sum w)^2 / sum w^2; the table's "
                   "`estimate` says which estimate it is: `prior` (the prior draws weighted "
                   "by their likelihood) or `adaptive` (population Monte Carlo, where the "
                   "prior draws' ESS is below 100).",
                   tables=[("MCMC against importance sampling (`is_check.csv`); z: difference "
                            "over the combined Monte Carlo error.", c["tables"]["is_check"])])


def _forward(result):
    out = result.out_dir / "posterior.parquet"
    return Section("Using the posterior", "A `montecarlo` study takes its inputs from these "
                   f"joint draws with `[posterior] file = \"{out}\"` (resampled with "
                   "replacement, seeded; other `[inputs.*]` stay independent). Sobol' and "
                   "Morris designs need independent inputs and refuse it.")


