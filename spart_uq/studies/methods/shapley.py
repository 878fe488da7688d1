"""Method 'shapley': Shapley effects of every output, for independent or dependent inputs.

The design is :class:`~spart_uq.probability.shapley.ShapleyDesign` (Song,
Nelson & Staum 2016, exact permutations, conditional sampling from the
Gaussian copula of ``[dependence]``): ``N`` outer draws for each of the
2^d - 2 proper subsets of the inputs, each with ``inner`` conditional draws,
and ``N * inner`` independent draws for the output variance.  Its rows are
generated on demand by the workers, block by block, so the runs go through the
worker pool (``--jobs``, ``--backend``, resuming) like any chunked method.

``[shapley]``: ``N`` (outer draws per subset, default 4096), ``inner``
(default 3, the paper's choice with exact permutations), ``num_resamples``
(bootstrap, default 200), ``conf_level``.
"""
from __future__ import annotations

from . import Method, Section


def design(study):
    from ...probability.shapley import ShapleyDesign
    import numpy as np
    s, d = study.settings, len(study.names)
    corr = np.eye(d) if study.dependence is None else study.dependence.corr
    return ShapleyDesign(corr, s["N"], s["inner"], s["N"] * s["inner"], study.seed)


def run(study, result, opts):
    from . import _common
    # millions of runs: the chunks keep only what the analysis reads (the inputs
    # are a function of the seed, ShapleyDesign.rows)
    columns = ("scenario", *study.outputs, "status", *study.events)
    _common.run_chunked(study, result, opts, None, analyse, source=design(study),
                        columns=columns)


def analyse(study, folder, ev):
    """indices (and rank_correlations), summary and status_counts of one variant.

    The summary is of the N * inner independent draws of the variance block: a
    plain sample of the inputs' joint law (over all the millions of runs, whose
    inner draws share coordinates, its clustered intervals took 17 s of 24).
    """
    import pandas as pd

    from ...probability import analysis
    from . import _common
    s = study.settings
    data = _common.read_runs(folder, ev.n_chunks, list(study.outputs))
    out = indices(study, data)
    n_total = design(study).n_total
    out["summary"] = pd.concat([analysis.summarize(data[o].to_numpy()[:n_total], output=o,
                                                   conf_level=s["conf_level"], seed=study.seed)
                                for o in study.outputs], ignore_index=True)
    out["status_counts"] = _common.status_counts(folder, ev.n_chunks)
    return out


def indices(study, data):
    """Shapley effects of every output (indices) and, with [dependence], the realised
    rank correlations over the variance draws."""
    from ...probability import shapley
    s, des = study.settings, design(study)
    Y = data[list(study.outputs)].to_numpy(float)
    res = shapley.analyze(des, study.names, Y, outputs=study.outputs,
                          num_resamples=s["num_resamples"], conf_level=s["conf_level"],
                          seed=study.seed)
    out = {"indices": res.to_df()}
    if study.dependence is not None:   # ranks of the unit points are the inputs' ranks
        import pandas as pd

        from ..dependence import rank_table
        out["rank_correlations"] = rank_table(study, pd.DataFrame(des.block(0),
                                                                  columns=study.names))
    return out


def parse(raw, study):
    from ...probability.shapley import MAX_INPUTS
    s = dict(study.settings)
    if len(study.scenarios) > 1:
        raise ValueError("scenario.rows: method 'shapley' takes one scenario; use 'row'")
    if not 2 <= len(study.names) <= MAX_INPUTS:
        raise ValueError(f"inputs: method 'shapley' needs 2 to {MAX_INPUTS} uncertain inputs "
                         f"(its runs grow as 2^d); got {len(study.names)}")
    return s


def report(result):
    from .. import figures as fg
    from ..given_data import rank_sections
    from ..sections import figure, summary_table
    study, tables = result.study, result.tables
    s, ind = study.settings, tables["indices"]
    figures = [figure(result.out_dir, f"shapley_{o}.png", f"Shapley effects of {o} with their "
                      f"{s['conf_level']:.0%} bootstrap intervals; they sum to one.",
                      fg.plot_shapley, ind, o) for o in study.outputs]
    runs, runs_total = design(study).n_rows, design(study).n_total
    text = (f"Each input's Shapley effect is its share of the output variance: the mean, over "
            f"every order of the {len(study.names)} inputs, of the variance explained when it "
            "joins the inputs before it. The shares sum to one and stay meaningful for "
            "correlated inputs, where Sobol' indices do not; for independent inputs each lies "
            "between the input's S1 and ST. Estimator: Song, Nelson & Staum (2016), exact "
            f"permutations, {s['N']:,} outer and {s['inner']} inner draws for each of the "
            f"{2 ** len(study.names) - 2} subsets, {runs:,} runs. `conf` is the half-width of "
            f"the {s['conf_level']:.0%} bootstrap interval ({s['num_resamples']} resamples of "
            "the outer draws); an effect within it of 0 is no effect that this design can "
            "see.")
    if study.dependence is not None:
        pairs = ", ".join(f"{a}-{b} {r:g}" for a, b, r in study.dependence.pairs)
        text += (f" Inputs dependent through a Gaussian copula with Spearman correlations "
                 f"{pairs}; the conditional draws are exact for it.")
    out = [Section("Shapley effects", text, figures,
                   [(f"Shapley effects of {o} (indices.csv).",
                     ind[ind.output == o][["parameter", "value", "conf"]])
                    for o in study.outputs]),
           Section("Summary statistics", f"Over the {runs_total:,} independent draws of the "
                   "variance block, a sample of the inputs' joint law.",
                   tables=[("summary.csv", summary_table(tables["summary"]))])]
    out += rank_sections(result)
    out.append(Section("Run status", tables=[("Runs by status.", tables["status_counts"])]))
    return out


def findings(result):
    """The largest effect of each output, and the soil coefficients' joint share."""
    ind = result.tables["indices"]
    out = []
    for o in result.study.outputs:
        rows = ind[ind["output"] == o].sort_values("value", ascending=False)
        top = rows.iloc[0]
        line = (f"{o}: {top['parameter']} has the largest Shapley effect, {top['value']:.3f} "
                f"± {top['conf']:.3f}")
        sh = rows.set_index("parameter")["value"]
        if "F0" in sh and "B" in sh:
            line += (f"; the soil coefficients F0 and B take {sh['F0'] + sh['B']:.3f} of the "
                     f"variance (F0 {sh['F0']:.3f}, B {sh['B']:.3f})")
        out.append(line + ".")
    return out


METHOD = Method(
    name="shapley",
    defaults={"N": 4096, "inner": 3, "num_resamples": 200, "conf_level": 0.95},
    design_keys=("N", "inner"),
    ranges={"N": (2, None), "inner": (2, None), "num_resamples": (2, None)},
    run=run, parse=parse, report=report, findings=findings)
