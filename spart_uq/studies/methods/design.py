"""Method 'design': P(success) as a curve over a design variable, and the smallest
value that reaches a target probability.

``[design]``: ``variable`` (M_ch, M0, V_ent or any input not uncertain in the
file), ``values`` (a list, or ``{low, high, n}``), ``event`` (the success, an
event of the file, or a list of events: a curve each), ``target`` (e.g. 0.95),
``N`` (runs per value), ``conf_level``.  Every value sees the same N draws of the uncertain inputs
(common random numbers: run j of every value takes design row j), so the
curve's steps are the design's, not sampling noise.  Each variant and event
gets its curve; design_curve.csv and required.csv in the output folder hold
all of them, with ``variant`` and ``event`` columns.
"""
from __future__ import annotations

import time

from . import Method, Section


def parse(raw, study):
    from ... import model
    from ...probability.reliability import grid_values
    from ..config import ALL_INPUTS
    from . import _posterior
    s = _posterior.parse(raw, study)   # [posterior]: a calibration's draws as inputs
    t = raw.get("design", {})
    var = s["variable"]
    if var not in ALL_INPUTS:
        raise ValueError(f"design.variable: {var!r} is not an input; allowed: "
                         f"{', '.join(ALL_INPUTS)}")
    if var in study.inputs:
        raise ValueError(f"design.variable: {var!r} is also an uncertain input; the design "
                         "variable takes the listed values, remove [inputs." + var + "]")
    if var in (s.get("posterior") or {}).get("inputs", ()):
        raise ValueError(f"design.variable: {var!r} is also drawn from the [posterior]; name "
                         "its other inputs in posterior.inputs")
    if var in study.fixed:
        raise ValueError(f"design.variable: {var!r} is also in [fixed]; the design variable "
                         "takes the listed values, remove it there")
    if "values" not in t:
        raise ValueError("design.values: missing; a list of values or {low, high, n}")
    values = grid_values(t["values"], "design.values")
    for v in values:
        try:
            model._check_range(var, float(v))
        except ValueError as e:
            raise ValueError(f"design.values: {e}") from None
    _check_masses(study, var, values)
    s["events"] = _event_names(s["event"], study.events)
    if len(study.scenarios) > 1:
        raise ValueError("scenario.rows: method 'design' takes one scenario; use 'row'")
    s["values"] = [float(v) for v in values]
    return s


def _event_names(spec, events):
    """design.event as a list of event names (a name, or a list of names)."""
    if spec is None:
        raise ValueError("design.event: missing; name the success event (or a list of events)")
    names = [spec] if isinstance(spec, str) else spec
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise TypeError(f"design.event: an event's name or a list of names; got {spec!r}")
    for n in names:
        if n not in events:
            known = ", ".join(events) or "none: add [events.NAME]"
            raise ValueError(f"design.event: {n!r} is not an event of the file; events: {known}")
    if len(set(names)) != len(names):
        raise ValueError("design.event: an event is named twice")
    return names


def _check_masses(study, var, values):
    """M_ch < M0 at every design value, over the inputs' whole support."""
    from ... import model
    if var not in ("M_ch", "M0"):
        return
    scen = study.scenarios[0]

    def extreme(k, which):
        if k in study.inputs:
            return study.inputs[k].ppf([0.0, 1.0])[which]
        return scen.get(k, model.NOMINAL[k])
    for v in values:
        m_ch = v if var == "M_ch" else extreme("M_ch", 1)
        m0 = v if var == "M0" else extreme("M0", 0)
        if not m_ch < m0:
            raise ValueError(f"design.values: at {var} = {v:g}, M_ch = {m_ch:g} kg is not "
                             f"below M0 = {m0:g} kg (the propellant is part of the mass)")


def scenarios(study):
    """One scenario per design value: the study's scenario with the variable set."""
    s = study.settings
    base = {k: v for k, v in study.scenarios[0].items()}
    return tuple({**base, s["variable"]: v} for v in s["values"])


def run(study, result, opts):
    import pandas as pd

    from . import _common
    curves, required = [], []
    for k, (name, mdl, gain) in enumerate(study.variants):
        folder = result.out_dir if k == 0 else result.out_dir / "variants" / name
        t = time.perf_counter()
        for event, (curve, req) in run_variant(study, name, mdl, gain, folder, result,
                                               opts).items():
            curves.append(curve.assign(variant=name, event=event))
            required.append({"variant": name, "event": event, **req})
        result.timings[f"{name}: design curve [s]"] = time.perf_counter() - t
    curve = pd.concat(curves, ignore_index=True)
    curve = curve[["variant", "event", *[c for c in curve.columns
                                         if c not in ("variant", "event")]]]
    req = pd.DataFrame(required)
    first = req["value"].iloc[0]   # the base variant's first event
    req.insert(req.columns.get_loc("high") + 1, "minus_first", req["value"] - first)
    for key, df in (("design_curve", curve), ("required", req)):
        _common.write_csv(df, result.out_dir / f"{key}.csv")
        result.tables[key] = df


def run_variant(study, name, mdl, gain, folder, result, opts):
    """event name -> (curve DataFrame, required-value dict) of one variant."""
    import numpy as np

    from ...probability import reliability as rel
    from ...runner import read_chunks, run_chunks
    from .reliability import evaluator_for
    s = study.settings
    events = s["events"]
    ev = evaluator_for(study, mdl, gain, scenarios(study), s["N"],
                       columns=("scenario", *events))
    fingerprint = {"study_sha256": study.fingerprint(), "variant": name, "model": mdl,
                   "gain": gain, "seed": study.seed, "n_runs": ev.n_runs,
                   "chunk_rows": ev.chunk_rows, "columns": list(ev.columns)}
    t = time.perf_counter()
    result.runs[name] = run_chunks(ev, ev.n_chunks, out_dir=folder, fingerprint=fingerprint,
                                   rows_per_chunk=ev.chunk_rows, desc=f"{study.name}:{name}",
                                   **opts)
    result.timings[f"{name}: model runs [s]"] = time.perf_counter() - t
    data = read_chunks(folder, ev.n_chunks, columns=["scenario", *events], verify=False)
    out = {}
    for e in events:
        hits = np.bincount(data["scenario"].to_numpy(), weights=(data[e].to_numpy() == 1.0),
                           minlength=len(s["values"]))
        curve = rel.design_curve(s["values"], hits.astype(np.int64), s["N"],
                                 conf_level=s["conf_level"])
        out[e] = (curve, rel.required_value(curve, s["target"]))
    return out


def findings(result):
    """Sentences from required.csv: the value each variant and event needs."""
    s, events = result.study.settings, result.study.events
    out = []
    for i, r in result.tables["required"].iterrows():
        what = f"{r['variant']}, P({events[r['event']].describe()})"
        if not r["reached"]:
            out.append(f"{what} does not reach {s['target']:g} on the grid ({r['note']}).")
            continue
        diff = "" if i == 0 or r["minus_first"] != r["minus_first"] else (
            f"; {r['minus_first']:+.3g} against the first")
        out.append(f"{what} >= {s['target']:g} needs {s['variable']} = {r['value']:.4g} "
                   f"({r['low']:.4g} - {r['high']:.4g} from the curve's {s['conf_level']:.0%} "
                   f"band){diff}.")
    return out


def _labelled(table, several):
    """The table with variant renamed 'variant / event' where there are several events."""
    if not several:
        return table
    return table.assign(variant=table["variant"] + " / " + table["event"])


def report(result):
    from ..figures import save_figure
    from ..figures.reliability import plot_design_curve
    s, events = result.study.settings, result.study.events
    several = len(s["events"]) > 1
    ax = plot_design_curve(_labelled(result.tables["design_curve"], several), s["target"],
                           required=_labelled(result.tables["required"], several),
                           variable=s["variable"])
    what = " or ".join(events[e].describe() for e in s["events"])
    ax.set_ylabel("P(success) [-]" if several else f"P({what}) [-]")
    save_figure(ax, result.out_dir / "design_curve.png")
    text = (f"Each of the {len(s['values'])} values of {s['variable']} is run on the same "
            f"{s['N']:,} draws of the uncertain inputs (common random numbers). The band is "
            f"each value's Clopper-Pearson {s['conf_level']:.0%} interval. The required value "
            "is where the curve crosses the target, read linearly between grid values; its "
            "interval runs from where the upper band crosses it to where the lower band does. "
            "Events: " + "; ".join(f"{e}: {events[e].describe()}" for e in s["events"]) + ".")
    return [Section(f"Design: {s['variable']} for P(success) >= {s['target']:g}",
                    text=text,
                    figures=[("design_curve.png", "P(success) against the design variable, "
                              "with its band, the target (dashed) and the required values "
                              "(dotted).")],
                    tables=[("required.csv", result.tables["required"]),
                            ("design_curve.csv", result.tables["design_curve"])])]


METHOD = Method(
    name="design",
    defaults={"variable": "M_ch", "values": None, "event": None, "target": 0.95, "N": 100_000,
              "conf_level": 0.95},
    design_keys=("variable", "values", "event", "N", "posterior"),
    sections=("posterior",),
    parse=parse, run=run, report=report, findings=findings)
