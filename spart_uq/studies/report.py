"""The report layer's frame: report.md and report.html, from a StudyResult.

The method supplies its sections and findings (:mod:`.sections`); this module
adds what every report has -- the title, the settings, versions and timings --
and hands the document to :func:`.render.render`, which writes both files from
one context.  Order, in both: Findings, figures, tables, settings.
"""
from __future__ import annotations

import json
import platform
import sys
import time
from importlib import metadata

import numpy as np
import pandas as pd

from .methods import REGISTRY, Section
from .render import render

PACKAGES = ("spart_uq", "numpy", "scipy", "SALib", "pandas", "seaborn", "joblib", "pyarrow",
            "numba", "jinja2")


def md_table(df, floatfmt="{:.4g}"):
    """A pandas DataFrame as a GitHub markdown table.

    Missing values (NaN, None) are blank cells; whole numbers held as floats
    (counts such as n_runs) print as integers, not as 1.2e+04.
    """
    def cell(v):
        if v is None or v is pd.NA:
            return ""
        if isinstance(v, (float, np.floating)):
            if np.isnan(v):
                return ""
            if v.is_integer() and abs(v) < 1e15:
                return str(int(v))
            return floatfmt.format(v)
        return str(v)
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def write_report(result):
    """Figures, report.md and report.html in ``result.out_dir``.

    Parameters
    ----------
    result : StudyResult -- a finished run: its study, tables, runs and timings.

    Returns
    -------
    Path -- report.md (report.html lies beside it).

    Raises
    ------
    OSError -- a figure or either file cannot be written.
    """
    study, out = result.study, result.out_dir
    method = REGISTRY[study.method]
    # the sections first: they may add tables that the findings read (variants)
    t = time.perf_counter()
    from .sections import drawn_together
    with drawn_together(result.jobs):
        sections = method.report(result) if method.report else []
        findings = method.findings(result) if method.findings else []
    # nearly all of it drawing and saving the figures
    result.timings["figures [s]"] = time.perf_counter() - t
    md, html = render(out, title=f"Study `{study.name}` ({study.method})",
                      description=study.description, findings=findings,
                      sections=sections, settings=settings_section(result))
    (out / "report.html").write_text(html, encoding="utf-8")
    path = out / "report.md"
    path.write_text(md, encoding="utf-8")
    return path


def settings_section(result):
    """What was run, as tables: the study's settings, inputs, scenarios, versions,
    timings; the runs of each variant as lines of text."""
    s = result.study
    tables = [("The study file's settings, defaults filled in.",
               pd.DataFrame(_setting_rows(s), columns=["setting", "value"]))]
    if s.inputs:
        tables.append(("Uncertain inputs.", pd.DataFrame(
            [(f"`{k}`", d.describe()) for k, d in s.inputs.items()],
            columns=["input", "distribution"])))
    if REGISTRY[s.method].chunked:
        tables.append(("Scenarios (fixed inputs of each).",
                       pd.DataFrame([dict(x) for x in s.scenarios])))
    tables += [("Versions.", pd.DataFrame(_versions(), columns=["software", "version"])),
               ("Timings.", pd.DataFrame([(k.removesuffix(" [s]"), f"{v:.3g}")
                                          for k, v in result.timings.items()],
                                         columns=["step", "seconds"]))]
    lines = []
    if REGISTRY[s.method].chunked:
        lines.append(f"The spin-gain twin: omega0 = 0, k_rot = 0, entry speed V_ent / "
                     f"(1 - {s.gain['spinup_speed_loss']}).")
    lines += [f"- {line}" for line in _run_lines(result)]
    return Section("Settings", "\n\n".join(_join_list(lines)), tables=tables)


def _join_list(lines):
    """Consecutive '- ' lines as one markdown list block."""
    out = []
    for line in lines:
        if out and line.startswith("- ") and out[-1].startswith("- "):
            out[-1] += "\n" + line
        else:
            out.append(line)
    return out


def _value(v):
    """A setting as the study file writes it (true, 0.05, "poncelet")."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v, default=str)
    return str(v)


def _setting_rows(s):
    rows = [("study file", f"`{s.path}` (copied to `study.toml`)"),
            ("[study] method", s.method), ("[study] seed (root)", str(s.seed))]
    if REGISTRY[s.method].chunked:
        rows += [("[study] outputs", ", ".join(s.outputs)),
                 ("[run] chunk_rows", str(s.chunk_rows))]
    rows += [(f"[{s.method}] {k}", _value(v)) for k, v in s.settings.items()]
    rows += [(f"[model] {k}", _value(v)) for k, v in s.model.items()]
    if REGISTRY[s.method].chunked:
        rows += [(f"[gain] {k}", _value(v)) for k, v in s.gain.items()]
    rows += [(f"[fixed] {k}", _value(v)) for k, v in s.fixed.items()] or \
        [("[fixed]", "paper nominal values")]
    if len(s.variants) > 1:
        rows.append(("variants", ", ".join(v[0] for v in s.variants)))
    return rows


def _run_lines(result):
    lines = []
    for name, st in result.runs.items():
        where = (f"backend {st.backend}, jobs {st.jobs}" if st.computed
                 else "nothing to compute")
        lines.append(f"runs ({name}): {st.n_chunks} chunks, {len(st.computed)} computed, "
                     f"{st.reused} reused from disk, {len(st.recomputed_corrupt)} damaged "
                     f"and recomputed, {len(st.retried)} retried after a worker died; {where}")
    return lines


def _versions():
    rows = [("Python", sys.version.split()[0]), ("platform", platform.platform())]
    for p in PACKAGES:
        try:
            rows.append((p, metadata.version(p)))
        except metadata.PackageNotFoundError:
            rows.append((p, "not installed"))
    return rows
