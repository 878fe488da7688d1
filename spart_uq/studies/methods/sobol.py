"""Method 'sobol': Saltelli's design and Sobol' indices of every output."""
from __future__ import annotations

from . import Method


def design(study):
    """Saltelli's design, of the groups where inputs have a ``group``; with
    [dependence] (only within groups) its rows are correlated by the copula,
    which acts on each group's columns alone, so a row that takes a group from
    B keeps the joint law of every group."""
    from ...probability.sampling import sobol_design
    from ..dependence import salib_groups
    s = study.settings
    u = sobol_design(study.names, s["N"], second_order=s["second_order"], seed=study.seed,
                     replicates=s["replicates"], groups=salib_groups(study))
    return u if study.dependence is None else study.dependence.correlate(u)


def run(study, result, opts):
    from . import _common
    _common.run_chunked(study, result, opts, _common.timed_design(result, design, study),
                        analyse)


def analyse(study, folder, ev):
    from ...probability.analysis import sobol_rows_per_base
    from . import _common
    # a Saltelli design's base points are the independent units: each with its
    # 2d + 2 runs that share coordinates
    from ..dependence import factors
    group = sobol_rows_per_base(len(factors(study)), study.settings["second_order"])
    # the inputs' columns too where [dependence] asks for their realised rank correlations
    columns = tuple(study.names) if study.dependence is not None else ()
    return _common.analyse_variant(study, folder, ev, indices=indices, group=group,
                                   columns=columns)


def indices(study, data):
    """The indices (and convergence) tables of a Sobol' study's outputs.

    A constant output gets indices 0 (SALib's rule) and the report says so
    once; its RuntimeWarning, raised for every convergence step, is not shown.
    """
    import pandas as pd

    from ...probability import analysis
    from ...probability.sobol_analysis import constant_output_quiet
    from ..dependence import factors
    s, idx, conv, names = study.settings, [], [], factors(study)   # groups' names, if any
    with constant_output_quiet():
        for o in study.outputs:
            Y = data[o].to_numpy()
            kw = dict(output=o, second_order=s["second_order"], conf_level=s["conf_level"],
                      seed=study.seed, replicates=s["replicates"],
                      conf_method=s["conf_method"])
            idx.append(analysis.sobol_indices(names, Y, num_resamples=s["num_resamples"], **kw))
            if s["convergence"]:
                conv.append(analysis.sobol_convergence(names, Y, n_base=s["N"], **kw))
    out = {"indices": pd.concat(idx, ignore_index=True)}
    if conv:
        out["convergence"] = pd.concat(conv, ignore_index=True)
    if study.dependence is not None:   # over every run: Saltelli's matrices move whole groups
        from ..dependence import rank_table
        out["rank_correlations"] = rank_table(study, data)
    return out


def parse(raw, study):
    s = dict(study.settings)
    if s["N"] < 16 or s["N"] & (s["N"] - 1):
        raise ValueError(f"sobol.N: must be a power of two >= 16 (Sobol' sequence); got {s['N']}")
    return s


def report(result):
    """Its sections of report.md and report.html (:func:`..sections.sobol_report`)."""
    from ..sections import sobol_report
    return sobol_report(result)


def findings(result):
    """Its Findings (:func:`..sections.sobol_findings`)."""
    from ..sections import sobol_findings
    return sobol_findings(result)


METHOD = Method(
    name="sobol",
    defaults={"N": 1024, "second_order": True, "num_resamples": 1000, "conf_level": 0.95,
              "convergence": True, "replicates": 1, "conf_method": "bootstrap"},
    design_keys=("N", "second_order", "replicates"),
    # sobol_analysis.CONF_METHODS, written out: this module imports nothing heavy
    choices={"conf_method": ("bootstrap", "asymptotic")},
    run=run, parse=parse, report=report, findings=findings)
