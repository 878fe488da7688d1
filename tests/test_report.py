"""The report pipeline: number formatting, findings from the numbers, S2 filtering,
and report.md / report.html from one document, in the same order."""
from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq.studies import findings as fd
from spart_uq.studies.render import Section, fmt_fixed, fmt_number, format_table, render

TESTS = Path(__file__).parent


# -- numbers ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, scale, text", [
    (None, None, ""), (np.nan, None, ""), (0.0, None, "0"), (-0.0, None, "0"),
    (1024.0, None, "1,024"), (np.int64(131072), None, "131,072"),
    (142.4567, None, "142.5"), (0.0009766, None, "0.0009766"), (12345.6, None, "12,346"),
    (2.088e-05, None, "2.088e-05"), (3.9e-17, 0.6, "0"), (-6.9e-18, 0.2, "0"),
    (1.5e-7, 1.5e-7, "1.500e-07"), (2.5e7, None, "25,000,000"),
    (2.5e7 + 0.5, None, "2.500e+07"), (True, None, "True"),
    (np.inf, None, "inf")])
def test_fmt_number_reads_as_a_person_writes(value, scale, text):
    assert fmt_number(value, scale) == text


def test_fmt_fixed_has_no_negative_zero():
    assert fmt_fixed(-2.776e-17) == "0.000"
    assert fmt_fixed(0.58642) == "0.586" and fmt_fixed(-0.1926) == "-0.193"
    assert fmt_fixed(np.nan) == ""


def test_format_table_snaps_rounding_noise_per_column():
    df = pd.DataFrame({"p": ["a", "b", "c"], "value": [0.5864, 3.903e-18, -1.388e-17],
                       "n": [1, 2, 3]})
    cols, rows = format_table(df)
    assert cols == ["p", "value", "n"]
    assert rows == [["a", "0.5864", "1"], ["b", "0", "2"], ["c", "0", "3"]]


# -- findings ------------------------------------------------------------------------

def _summary(output, **stats):
    return pd.DataFrame([(output, k, v, np.nan, np.nan) for k, v in stats.items()],
                        columns=["output", "statistic", "value", "low", "high"])


def test_distribution_of_G_in_the_issue_s_words():
    s = _summary("G", mean=0.024, sd=0.019, q05=-0.002, q95=0.059,
                 **{"P(8%<=G<=10%)": 0.007, "P(G<0)": 0.088})
    assert fd.distribution(s, "G", sampled="the sampled soils") == (
        "G is 2.4 % on average (5-95 %: -0.2 % … 5.9 %). It lies in the paper's 8-10 % "
        "band in 0.7 % of the sampled soils and is negative (the spin costs depth) in 8.8 %.")


def test_distribution_of_a_depth_and_of_a_constant():
    s = pd.concat([_summary("L_tot", mean=142.47, sd=13.1, q05=123.0, q95=167.0),
                   _summary("L_ps", mean=47.7, sd=1e-14, q05=47.7, q95=47.7)])
    assert fd.distribution(s, "L_tot") == "L_tot is 142 m on average (5-95 %: 123 m … 167 m)."
    assert fd.distribution(s, "L_ps") == "L_ps takes one value over every run: 47.7 m."
    assert fd.distribution(s, "T_ps") == ""


def test_drivers_are_the_fewest_inputs_that_make_three_quarters():
    w = pd.Series({"b": 0.586, "Delta": 0.197, "omega0": 0.122, "a": 0.061, "F0": 0.0003})
    assert fd.pick_drivers(w) == ["b", "Delta"]          # 0.783 of 0.966 >= 0.75
    assert fd.pick_drivers(pd.Series({"x": 1.0, "y": 0.0})) == ["x"]
    assert fd.pick_drivers(pd.Series({"x": 0.0, "y": 0.0})) == []
    flat = pd.Series({k: 0.2 for k in "abcde"})
    assert len(fd.pick_drivers(flat)) == fd.MAX_DRIVERS


def test_drivers_sentence_from_indices():
    ind = pd.DataFrame({"output": "G", "parameter": ["b", "Delta", "a"], "parameter_2": None,
                        "index": "ST", "value": [0.586, 0.197, 0.061], "conf": 0.1})
    assert fd.drivers(ind, "G", "ST") == "b and Delta drive it (total indices 0.59 and 0.20)."


def test_significant_pairs_keep_only_intervals_that_exclude_zero():
    ind = pd.DataFrame({"output": "G", "parameter": ["a", "a", "b", "a"],
                        "parameter_2": ["b", "c", "c", None], "index": ["S2", "S2", "S2", "S1"],
                        "value": [0.30, -3.9e-17, -0.2, 0.5], "conf": [0.1, 2e-17, 0.25, 0.1]})
    keep, n = fd.significant_pairs(ind)
    assert n == 3 and list(zip(keep.parameter, keep.parameter_2)) == [("a", "b")]


def test_variants_sentence_says_when_no_variant_reaches_the_band():
    rows = pd.DataFrame({"variant": ["base", "same_law_twin"], "mean G [%]": [2.437, -0.379],
                         "G q95 [%]": [6.06, 1.73]})
    assert fd.variants(rows) == (
        "Across the 2 modelling variants the mean of G ranges from -0.4 % (same_law_twin) to "
        "2.4 % (base). In none of them does even the 95 % quantile reach the paper's 8-10 % "
        "band.")


def test_failures_sentence():
    counts = pd.DataFrame({"status": ["ok", "no_stop"], "count": [1990, 10]})
    assert fd.failures(counts) == "10 of the 2,000 runs have no value (no_stop: 10)."
    assert fd.failures(counts.iloc[:1]) == ""


# -- one pipeline, two files ---------------------------------------------------------

#: A 1x1 PNG, so the pipeline can be tested without drawing.
PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8Dw"
                       "HwAFAAH/iZk9HQAAAABJRU5ErkJggg==")


def test_markdown_and_html_hold_the_same_things_in_the_same_order(tmp_path):
    (tmp_path / "f.png").write_bytes(PNG)
    table = pd.DataFrame({"input": ["x1", "x2"], "S1": [0.31, 3.9e-17]})
    sections = [Section("Indices", "Some `code` and **bold**.", [("f.png", "A figure.")],
                        [("The indices.", table)])]
    settings = Section("Settings", "- runs (base): 1 chunks",
                       tables=[("Versions.", pd.DataFrame({"software": ["numpy"],
                                                           "version": ["2.0"]}))])
    md, html = render(tmp_path, title="Study `t` (sobol)", description="A test.",
                      findings=["Y is 3.5 on average."], sections=sections, settings=settings)
    order = ["## Findings", "Y is 3.5 on average.", "## Figures", "![f.png](f.png)",
             "## Indices", "| x1 | 0.31 |", "| x2 | 0 |", "## Settings", "| numpy | 2.0 |",
             "- runs (base): 1 chunks"]
    assert [md.index(s) for s in order] == sorted(md.index(s) for s in order)
    assert "e-17" not in md and "e-17" not in html
    h_order = ['id="findings"', "Y is 3.5 on average.", 'id="figures"', "data:image/png;base64,",
               "<h2>Indices</h2>", "<td class=\"num\">0</td>", 'id="settings"',
               "<li>runs (base): 1 chunks</li>"]
    assert [html.index(s) for s in h_order] == sorted(html.index(s) for s in h_order)
    assert base64.b64encode(PNG).decode() in html
    assert "<code>code</code> and <strong>bold</strong>" in html
    # self-contained: nothing that a browser would fetch
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", html)
    assert "<script" not in html


def test_html_escapes_text(tmp_path):
    md, html = render(tmp_path, title="t", description="a <b> & c", findings=["x < 1"],
                      sections=[], settings=Section("Settings"))
    assert "a &lt;b&gt; &amp; c" in html and "x &lt; 1" in html


def test_table1_findings_name_the_worst_cell_and_the_misprint():
    t = pd.DataFrame({"row": [2, 5, 4], "quantity": ["L_tot", "L_ps", "L_in"],
                      "paper": [139.9, 319.3, 6.4], "model": [140.6, 299.4, 65.78],
                      "rel_dev": [0.005, -0.0623, 9.28], "kind": ["check", "check", "misprint"],
                      "within_tol": [True, True, False]})
    assert fd.table1(t, 0.07) == [
        "The model reproduces 2 of the 2 checked cells of the paper's Table 1 within 7%; the "
        "largest deviation is -6.2% (L_ps, row 5).",
        "Row 4's L_in = 6.4 m breaks its column's trend: the model gives 65.8 m, a misprint of "
        "the paper."]
