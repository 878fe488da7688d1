"""Method 'morris': Morris trajectories and elementary-effect screening."""
from __future__ import annotations

from . import Method


def design(study):
    from ...probability.sampling import morris_design
    s = study.settings
    return morris_design(study.names, s["trajectories"], levels=s["levels"], seed=study.seed)


def run(study, result, opts):
    from . import _common
    _common.run_chunked(study, result, opts, _common.timed_design(result, design, study),
                        analyse)


def analyse(study, folder, ev):
    from . import _common
    # a Morris design's points are a grid that shares coordinates along each
    # trajectory: they get no intervals
    return _common.analyse_variant(study, folder, ev, indices=indices,
                                   columns=[f"u_{n}" for n in study.names], intervals=False)


def indices(study, data):
    import pandas as pd

    from ...probability import analysis
    s, names = study.settings, study.names
    X = data[[f"u_{n}" for n in names]].to_numpy()
    return {"indices": pd.concat(
        [analysis.morris_indices(names, X, data[o].to_numpy(), output=o, levels=s["levels"],
                                 num_resamples=s["num_resamples"], conf_level=s["conf_level"],
                                 seed=study.seed)
         for o in study.outputs], ignore_index=True)}


def parse(raw, study):
    s = study.settings
    if s["levels"] < 2 or s["levels"] % 2:
        raise ValueError(f"morris.levels: must be an even number >= 2; got {s['levels']}")
    if s["trajectories"] < 2:
        raise ValueError(f"morris.trajectories: must be >= 2; got {s['trajectories']}")
    return dict(s)


def report(result):
    """Its sections of report.md and report.html (:func:`..sections.morris_report`)."""
    from ..sections import morris_report
    return morris_report(result)


def findings(result):
    """Its Findings (:func:`..sections.morris_findings`)."""
    from ..sections import morris_findings
    return morris_findings(result)


METHOD = Method(
    name="morris",
    defaults={"trajectories": 20, "levels": 4, "num_resamples": 1000, "conf_level": 0.95},
    design_keys=("trajectories", "levels"),
    run=run, parse=parse, report=report, findings=findings)
