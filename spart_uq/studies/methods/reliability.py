"""Method 'reliability': the probability of a failure event, by plain Monte Carlo
(chunked, stopped at a target c.o.v.) or subset simulation, beside FORM.

``[reliability]``: ``event`` (an event of the file: the failure), ``method``
("mc" or "subset"), ``target_cov``, ``max_runs``, ``conf_level``, ``form``
(run FORM too), ``form_method`` ("slsqp", default, or "hlrf": see
:func:`~spart_uq.probability.form.form`), ``subset_n`` (samples per level of subset simulation).
Writes reliability.csv (one row per estimate) and design_point.csv (FORM).
"""
from __future__ import annotations

import math
import time

from . import Method, Section

FIRST_ROUND = 4      # chunks of the first Monte Carlo round
MARGIN = 1.2         # later rounds ask for 1.2 times the runs the estimate needs
_SUBSET_KEY = 7      # spawn key of subset simulation's stream (sampling.py uses 0-4)


def parse(raw, study):
    from . import _posterior
    s = _posterior.parse(raw, study)   # [posterior]: a calibration's draws as inputs
    if s.get("posterior") and s["method"] == "subset":
        raise ValueError("reliability.method: 'subset' walks the independent inputs' standard "
                         "normal space, which a posterior's correlated draws do not have; use "
                         "method = \"mc\" with [posterior]")
    if s["event"] not in study.events:
        known = ", ".join(study.events) or "none: add [events.NAME]"
        raise ValueError(f"reliability.event: {s['event']!r} is not an event of the file; "
                         f"events: {known}")
    if len(study.scenarios) > 1:
        raise ValueError("scenario.rows: method 'reliability' takes one scenario; use 'row'")
    return s


def evaluator_for(study, mdl, gain, scenarios, n_design, columns=()):
    """The chunk task of plain Monte Carlo rows whose chunks hold only ``columns``."""
    from dataclasses import replace

    from . import _common
    ev = _common.evaluator(study, mdl, gain, scenarios, None, n_design, study.chunk_rows)
    return replace(ev, columns=tuple(columns))


def run(study, result, opts):
    from . import _common
    for k, (name, mdl, gain) in enumerate(study.variants):
        folder = result.out_dir if k == 0 else result.out_dir / "variants" / name
        t = time.perf_counter()
        tables = run_variant(study, name, mdl, gain, folder, result, opts)
        result.timings[f"{name}: reliability [s]"] = time.perf_counter() - t
        for key, df in tables.items():
            _common.write_csv(df, folder / f"{key}.csv")
            result.tables[key if name == "base" else f"{name}/{key}"] = df


def run_variant(study, name, mdl, gain, folder, result, opts):
    import pandas as pd

    from ...probability import reliability as rel
    s = study.settings
    event = study.events[s["event"]]
    ev = evaluator_for(study, mdl, gain, study.scenarios, s["max_runs"],
                       columns=(event.output, event.name))
    rows, out = [], {}
    if s["method"] == "mc":
        rows.append(_monte_carlo(study, name, ev, event, folder, result, opts))
    else:
        folder.mkdir(parents=True, exist_ok=True)
        rows.append(_subset(study, ev, event))
    if s["form"] and s.get("posterior"):
        rows.append({"method": "form", "p_f": float("nan"), "low": float("nan"),
                     "high": float("nan"), "beta": float("nan"), "n_runs": 0,
                     "cov": float("nan"), "note": "not run: FORM needs independent inputs, "
                     "and the posterior's draws are correlated"})
    elif s["form"]:
        res = _form(study, ev, event)
        rows.append(_form_row(res))
        out["design_point"] = res.design_point().assign(
            beta=res.beta, converged=res.converged, message=res.message)
    table = pd.DataFrame(rows)
    lo_hi = [rel.beta_interval(lo, hi) for lo, hi in zip(table["low"], table["high"])]
    table["beta_low"] = [b[0] for b in lo_hi]
    table["beta_high"] = [b[1] for b in lo_hi]
    cols = ["method", "p_f", "low", "high", "beta", "n_runs", "cov", "beta_low", "beta_high",
            "note"]
    out["reliability"] = table[cols]
    return out


def _monte_carlo(study, name, ev, event, folder, result, opts):
    """Plain Monte Carlo in rounds of chunks, stopped on the first prefix of chunks
    that meets target_cov (or max_runs): the same numbers for any worker count,
    chunking of the rounds, or resumption."""
    import pyarrow.parquet as pq

    from ...probability import reliability as rel
    from ...runner import run_chunks
    from ...runner.store import chunk_path
    s = study.settings
    n_total = ev.n_chunks
    fingerprint = {"study_sha256": study.fingerprint(), "variant": name, "model": ev.model,
                   "gain": ev.gain, "seed": study.seed, "max_runs": s["max_runs"],
                   "chunk_rows": ev.chunk_rows, "columns": list(ev.columns)}
    failures, sizes, m, fresh = [], [], min(FIRST_ROUND, n_total), opts["fresh"]
    t = time.perf_counter()
    while True:
        stats = run_chunks(ev, m, out_dir=folder, fingerprint=fingerprint,
                           rows_per_chunk=ev.chunk_rows, desc=f"{study.name}:{name}",
                           **{**opts, "fresh": fresh})
        fresh = False
        for i in range(len(failures), m):
            col = pq.read_table(chunk_path(folder, i), columns=[event.name]).column(0)
            hit = col.to_numpy(zero_copy_only=False)
            failures.append(int((hit == 1.0).sum()))
            sizes.append(len(hit))
        stop = rel.stop_prefix(failures, sizes, target_cov=s["target_cov"],
                               max_runs=s["max_runs"])
        if stop is not None:
            break
        k, n = sum(failures), sum(sizes)
        need = rel.runs_for_cov(k / n, s["target_cov"]) * MARGIN if k else 4 * n
        m = min(n_total, max(m + 1, math.ceil(need / ev.chunk_rows)))
    result.timings[f"{name}: model runs [s]"] = time.perf_counter() - t
    result.runs[name] = stats
    k, n = sum(failures[:stop]), sum(sizes[:stop])
    row = rel.mc_row(k, n, conf_level=s["conf_level"])
    if n >= s["max_runs"] and k and row["cov"] > s["target_cov"]:
        row["note"] += f"; max_runs reached before target_cov {s['target_cov']:g}"
    return row


def _limit_state(ev, event, names):
    """g(X) for (n, d) input values in physical units: the event's signed distance
    in the output's units (<= 0: failure), from the runs' own model call."""
    def g(X):
        values = {n: X[:, j] for j, n in enumerate(names)}
        return event.limit_state(ev.outputs_at(0, values)[event.output].to_numpy())
    return g


def _form(study, ev, event):
    """FORM on the study's model.  The solver's depths carry errors of about 1e-6
    relative (1e-4 m at 100 m), so the differences use a step of 0.05 in u (noise
    ~1e-3 m/u against gradients of metres per u) and the iteration stops at steps
    below 1e-3 in u, a precision of beta far beyond what the priors justify."""
    from ...probability.form import form
    g, dists = _limit_state(ev, event, study.names), ev.dists
    if study.dependence is not None:   # [dependence]: FORM in the copula's independent normals
        from ..dependence import nataf, nataf_point
        g, dists = nataf(g, ev.dists, study.dependence)
    res = form(g, dists, names=study.names, tol=1e-3, h=0.05,
               method=study.settings["form_method"])
    return res if study.dependence is None else nataf_point(res, ev.dists, study.dependence)


def _form_row(res):
    note = res.message if res.converged else f"FORM {res.message}: estimate not reliable"
    return {"method": "form", "p_f": res.p_f, "low": float("nan"), "high": float("nan"),
            "beta": res.beta, "n_runs": res.evaluations, "cov": float("nan"), "note": note}


def _subset(study, ev, event):
    import numpy as np
    from scipy import stats

    from ...probability.form import to_physical
    from ...probability.subset import subset_simulation
    s = study.settings
    g = _limit_state(ev, event, study.names)
    seed = np.random.SeedSequence(study.seed, spawn_key=(_SUBSET_KEY,))
    L = None if study.dependence is None else study.dependence.chol   # z = L u: the copula
    res = subset_simulation(lambda U: g(to_physical(U if L is None else U @ L.T, ev.dists)),
                            len(study.names), seed=seed, n_per_level=s["subset_n"])
    # an interval from the c.o.v., lognormal so that it stays positive
    z = float(stats.norm.ppf(0.5 + s["conf_level"] / 2))
    width = np.sqrt(np.log1p(res.cov**2)) if np.isfinite(res.cov) else np.inf
    low, high = res.p_f * np.exp(-z * width), min(res.p_f * np.exp(z * width), 1.0)
    note = (f"{len(res.probabilities)} levels, thresholds "
            + ", ".join(f"{b:.4g}" for b in res.thresholds) + f"; {res.message}; "
            "interval lognormal from the c.o.v.")
    beta = float(-stats.norm.ppf(res.p_f)) if res.p_f > 0 else float("inf")
    return {"method": "subset", "p_f": res.p_f, "low": low, "high": high, "beta": beta,
            "n_runs": res.n_runs, "cov": res.cov, "note": note}


def _variant_tables(result, key):
    """(variant, table) for each variant that has table ``key``, base first."""
    for name, _, _ in result.study.variants:
        t = result.tables.get(key if name == "base" else f"{name}/{key}")
        if t is not None:
            yield name, t


def findings(result):
    """Plain sentences from reliability.csv: each estimate with its interval."""
    s, out = result.study.settings, []
    event = result.study.events[s["event"]]
    for name, table in _variant_tables(result, "reliability"):
        for _, r in table.iterrows():
            out.append(f"{name}: " + _sentence(r, event, s["conf_level"]))
    return out


def _sentence(r, event, conf):
    if r["method"] == "form":
        return f"FORM: beta = {r['beta']:.3f}, P_f = {r['p_f']:.3g} ({r['note']})."
    if r["cov"] != r["cov"] and r["method"] == "mc":   # NaN: no failure observed
        return (f"no failure ({event.describe()}) in {int(r['n_runs']):,} runs: "
                f"P_f <= {r['p_f']:.3g} ({conf:.0%}, one-sided), beta >= {r['beta']:.3f}.")
    return (f"{r['method']}: P_f = P({event.describe()}) = {r['p_f']:.4g} ({conf:.0%}: "
            f"{r['low']:.4g} - {r['high']:.4g}), beta = {r['beta']:.3f} "
            f"({r['beta_low']:.3f} - {r['beta_high']:.3f}), c.o.v. {r['cov']:.3f}, "
            f"{int(r['n_runs']):,} runs.")


def report(result):
    from ..figures import save_figure
    from ..figures.reliability import plot_importance
    study = result.study
    event = study.events[study.settings["event"]]
    sec = Section(f"Probability of failure: {event.name} ({event.describe()})",
                  text=("Plain Monte Carlo is stopped at the first prefix of chunks whose "
                        "coefficient of variation reaches target_cov (or at max_runs); its "
                        "interval is Clopper-Pearson's, exact, and beta = -Phi^-1(P_f). FORM "
                        "linearises the limit state at the design point in the inputs' "
                        "standard normal space (SLSQP or improved HL-RF, central "
                        "differences): P_f,FORM = Phi(-beta_FORM) has no interval, and "
                        "differs from the sampled P_f where the limit state is curved there. "
                        "Variants' tables are in variants/<name>/."),
                  tables=[(f"reliability.csv ({name})", t)
                          for name, t in _variant_tables(result, "reliability")])
    dp = result.tables.get("design_point")
    if dp is not None:
        sec.tables.append(("design_point.csv (base): the most likely failure point (x_star, "
                           "in the inputs' units) and the importance factors alpha²", dp))
        if dp["importance"].notna().all():
            save_figure(plot_importance(dp), result.out_dir / "importance.png")
            sec.figures.append(("importance.png", "FORM importance factors alpha² at the "
                                "design point (base): each input's share of beta²."))
    return [sec]


METHOD = Method(
    name="reliability",
    defaults={"event": "", "method": "mc", "target_cov": 0.05, "max_runs": 10_000_000,
              "conf_level": 0.95, "form": True, "form_method": "slsqp", "subset_n": 10_000},
    design_keys=("event", "method", "max_runs", "subset_n", "posterior"),
    sections=("posterior",),
    choices={"method": ("mc", "subset"), "form_method": ("slsqp", "hlrf")},
    ranges={"subset_n": (100, None), "max_runs": (1000, None)},
    parse=parse, run=run, report=report, findings=findings)
