"""One pipeline, two files: report.md and report.html from the same document.

A document is a title, a description, the findings (plain sentences), the
method's sections and the settings section.  :func:`render` formats every
number once (:func:`format_table`), then feeds the same context to two Jinja2
templates (``templates/report.md`` and ``templates/report.html``), so the two
files hold the same things in the same order: Findings, the figures, the
tables, the settings.  The HTML file is self-contained: its figures are
embedded as base64 PNG, its style is inline, and it loads nothing.
"""
from __future__ import annotations

import base64
import math
import re
from pathlib import Path

import jinja2
import markupsafe
import numpy as np
import pandas as pd

from .methods import Section  # noqa: F401  (the type of the sections rendered)

#: Cells whose magnitude is this far below the largest of their column are
#: rounding noise (an S2 of 3.9e-17 beside indices of 0.5) and print as 0.
NOISE = 1e-9


def fmt_number(v, scale=None, digits=4):
    """A number as a reader wants it in a table.

    Parameters
    ----------
    v : number or None -- the value; None and NaN give an empty string.
    scale : float, optional -- the largest magnitude of its column: a value
        within ``NOISE * scale`` of 0 prints as ``0``.
    digits : int -- significant digits.

    Returns
    -------
    str -- integers (and whole floats) with thousands separators; other
    values with ``digits`` significant digits, in plain notation from 1e-4 to
    1e6 and scientific notation outside it; never ``-0``.
    """
    if v is None or v is pd.NA:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return f"{int(v):,}"
    v = float(v)
    if math.isnan(v):
        return ""
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0 or (scale and abs(v) <= NOISE * scale):
        return "0"
    if v.is_integer() and abs(v) < 1e15:
        return f"{int(v):,}"
    a = abs(v)
    if a >= 1e6:
        text = f"{v:.{digits - 1}e}"
    elif a >= 10 ** (digits - 1):
        text = f"{v:,.0f}"
    elif a >= 1e-4:
        text = f"{v:.{digits}g}"
    else:
        text = f"{v:.{digits - 1}e}"
    return "0" if float(text.replace(",", "")) == 0 else text


def fmt_fixed(v, decimals=3):
    """``v`` with a fixed number of decimals (Sobol' indices), '' for NaN, no ``-0.000``."""
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return ""
    text = f"{float(v):.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def format_table(df):
    """A DataFrame as (columns, rows) of strings, every number through :func:`fmt_number`.

    Float columns are formatted against their own largest magnitude, so rounding
    noise shows as 0; strings (pre-formatted cells) are kept as they are.
    """
    columns = [str(c) for c in df.columns]
    cells = []
    for c in df.columns:
        col = df[c]
        scale = None
        if pd.api.types.is_float_dtype(col):
            finite = np.abs(col.to_numpy(float))
            finite = finite[np.isfinite(finite)]
            scale = float(finite.max()) if finite.size else None
        cells.append([_cell(v, scale) for v in col])
    return columns, [list(r) for r in zip(*cells)] if cells else []


def _cell(v, scale):
    if isinstance(v, str):
        return v
    if v is None or v is pd.NA or isinstance(v, (int, float, np.number, bool, np.bool_)):
        return fmt_number(v, scale)
    return str(v)


_NUMBER = re.compile(r"[-+]?[\d,]*\.?\d+(e[-+]?\d+)?( ± [\d.e+-]+)?")


def md_cell(text):
    """A cell of a markdown table: pipes escaped, line breaks as spaces."""
    return str(text).replace("|", "\\|").replace("\n", " ")


_INLINE = [(re.compile(r"`([^`]+)`"), r"<code>\1</code>"),
           (re.compile(r"\*\*([^*]+)\*\*"), r"<strong>\1</strong>"),
           (re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])"), r"<em>\1</em>")]


def md_inline(text):
    """The inline markdown of the report's text (code, bold, italics) as safe HTML."""
    html = str(markupsafe.escape(text))
    for pattern, repl in _INLINE:
        html = pattern.sub(repl, html)
    return markupsafe.Markup(html)


def md_blocks(text):
    """Markdown paragraphs and ``- `` lists as safe HTML (the subset the report writes)."""
    out = []
    for block in re.split(r"\n\s*\n", text.strip()) if text and text.strip() else []:
        lines = block.splitlines()
        if all(line.startswith("- ") for line in lines):
            items = "".join(f"<li>{md_inline(line[2:])}</li>" for line in lines)
            out.append(f"<ul>{items}</ul>")
        else:
            out.append(f"<p>{md_inline(' '.join(lines))}</p>")
    return markupsafe.Markup("\n".join(out))


def _environment():
    env = jinja2.Environment(loader=jinja2.PackageLoader("spart_uq.studies", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)
    env.filters.update(md_inline=md_inline, md_blocks=md_blocks, md_cell=md_cell)
    env.tests["number_like"] = lambda v: bool(_NUMBER.fullmatch(str(v)))
    return env


def _png_data_uri(path):
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _context(out_dir, title, description, findings, sections, settings):
    """What both templates are fed: every table formatted, every figure numbered."""
    figures, number = [], 0
    for sec in sections:
        for name, caption in sec.figures:
            number += 1
            figures.append({"name": name, "caption": caption, "number": number,
                            "section": sec.title, "path": Path(out_dir) / name})

    def tables(sec):
        return [{"caption": cap, **dict(zip(("columns", "rows"), format_table(df)))}
                for cap, df in sec.tables]

    shown = [{"title": s.title, "text": s.text, "tables": tables(s)}
             for s in sections if s.text or s.tables]
    return {"title": title, "description": description or "", "findings": list(findings),
            "figures": figures, "sections": shown,
            "settings": {"title": settings.title, "text": settings.text,
                         "tables": tables(settings)}}


def render(out_dir, *, title, description, findings, sections, settings):
    """report.md and report.html of one document, as two strings.

    Parameters
    ----------
    out_dir : Path -- the output folder, where the figures' PNG files are (the
        HTML embeds them; the markdown links them by name).
    title : str -- the report's heading (markdown inline).
    description : str -- the study's description, may be empty.
    findings : list of str -- plain sentences from the numbers, first in both files.
    sections : list of Section -- the method's sections, in order.
    settings : Section -- what was run: tables and text, last in both files.

    Returns
    -------
    (str, str) -- the markdown and the HTML.

    Raises
    ------
    OSError -- a figure's file cannot be read.
    """
    ctx = _context(out_dir, title, description, findings, sections, settings)
    env = _environment()
    md = env.get_template("report.md").render(**ctx)
    for fig in ctx["figures"]:
        fig["src"] = _png_data_uri(fig["path"])
    html = env.get_template("report.html").render(**ctx)
    return md, html
