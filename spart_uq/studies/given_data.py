"""The tables a montecarlo study adds for its inputs: given-data indices
(``[montecarlo] analysis``) and, with ``[dependence]``, the realised rank
correlations.  They reuse the study's runs: no model run is added."""
from __future__ import annotations

import pandas as pd

from ..probability.sampling import bootstrap_rng
from . import dependence

_GIVEN_DATA_KEY = 17  # bootstrap stream of the given-data indices (clear of 1 and 2)


def tables(study, data):
    """``indices`` (given-data indices of every output over the first
    ``given_data_rows`` runs: independent draws, so a prefix is a random subsample)
    and ``rank_correlations`` (with [dependence], over all runs)."""
    s, out = study.settings, {}
    if s["analysis"]:
        out["indices"] = indices(study, data.iloc[:s["given_data_rows"]])
    if study.dependence is not None:
        out["rank_correlations"] = dependence.rank_table(study, data)
    return out


def input_names(study):
    """The inputs the runs vary: [inputs], then a [posterior]'s calibrated inputs
    (joint draws, dependent among themselves)."""
    post = study.settings.get("posterior") or {}
    return list(study.names) + list(post.get("inputs", []))


def indices(study, data):
    """Given-data indices of every output over the runs in ``data``."""
    from ..probability.given_data import given_data_indices
    names = input_names(study)
    s, X = study.settings, data[names].to_numpy(float)
    rng = bootstrap_rng(study.seed, _GIVEN_DATA_KEY)
    return pd.concat([given_data_indices(names, X, data[o].to_numpy(float), output=o,
                                         methods=s["analysis"], seed=rng,
                                         num_resamples=s["num_resamples"],
                                         conf_level=s["conf_level"])
                      for o in study.outputs], ignore_index=True)


def note(study):
    """What the given-data indices of a montecarlo study's table are."""
    s = study.settings
    dependent = study.dependence is not None or study.settings.get("posterior")
    dep = (" The inputs are dependent ([dependence] or [posterior]): an index measures what knowing that "
           "input, and what it implies about the inputs correlated with it, says about the "
           "output, so correlated inputs share their influence and the indices do not sum "
           "to one; the Shapley effects (method = \"shapley\") divide the variance among them."
           if dependent else "")
    return ("Given-data indices from the study's own runs (the first "
            f"{s['given_data_rows']:,}), through SALib: `delta` is Borgonovo's moment-independent "
            "delta (bias-reduced, SALib's `delta_balanced`), `PAWN` and `PAWN_max` the median and "
            "maximum over 10 slices of the Kolmogorov-Smirnov distance between the conditional "
            "and unconditional output distributions, `S1_RBD` RBD-FAST's first-order index. "
            f"`conf` is the half-width of the {s['conf_level']:.0%} bootstrap interval "
            f"({s['num_resamples']} resamples; PAWN has none).{dep}")


def indices_section(result):
    """The report's section of a montecarlo study's given-data indices."""
    from .methods import Section
    return Section("Given-data sensitivity indices", note(result.study),
                   tables=[("Given-data indices (indices.csv).", result.tables["indices"])])


def rank_sections(result):
    """The report's section on [dependence]: target and realised rank correlations."""
    from .methods import Section
    if "rank_correlations" not in result.tables:
        return []
    return [Section("Dependent inputs", "The inputs were sampled with a Gaussian copula of the "
                    "Spearman rank correlations of [dependence] (normal scores of the sampler's "
                    "points correlated by Cholesky; the marginals are those of [inputs]).",
                    tables=[("Target and realised rank correlations of the sampled inputs "
                             "(rank_correlations.csv).", result.tables["rank_correlations"])])]


def findings(result):
    """One sentence per output: the inputs with the largest Borgonovo delta."""
    from . import findings as fd
    ind = result.tables.get("indices")
    if ind is None or not (ind["index"] == "delta").any():
        return []
    out = []
    for o in result.study.outputs:
        w = ind[(ind.output == o) & (ind["index"] == "delta")].set_index("parameter")["value"]
        top = fd.pick_drivers(w.astype(float))
        if top:
            out.append(f"By Borgonovo's delta (given data, the first "
                       f"{result.study.settings['given_data_rows']:,} runs), {o} depends most "
                       f"on {fd.names(top)} ({fd.names(f'{w[p]:.2f}' for p in top)}).")
    return out
