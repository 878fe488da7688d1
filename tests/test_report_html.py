"""report.html in a real browser: headless Chromium over the DevTools protocol.

A small Ishigami Sobol' study is run and its report.html opened from disk.  The
page must log no console error or warning, every image must decode, the
Findings must be there, and nothing may be fetched but the file itself and its
data: URIs.  A full-page screenshot is kept in tests/artifacts/ (ignored by
git).  Chromium is Debian's `chromium` package (.ci/run installs it); where no
Chromium can be found the test is skipped and says so.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from _chromium import find_chromium, inspect_page
from spart_uq.studies.run import run_study

TESTS = Path(__file__).parent
ARTIFACTS = TESTS / "artifacts"

PAGE = """JSON.stringify({
  images: [...document.images].map(i => ({alt: i.alt, complete: i.complete,
                                          width: i.naturalWidth, height: i.naturalHeight})),
  findings: (document.querySelector('#findings') || {}).innerText || '',
  headings: [...document.querySelectorAll('h2')].map(h => h.innerText),
  cells: document.querySelectorAll('td').length})"""


@pytest.fixture(scope="module")
def ishigami_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report_html")
    text = (TESTS / "studies" / "ishigami_sobol.toml").read_text(encoding="utf-8")
    assert text.count("N = 8192") == 1
    path = folder / "ishigami.toml"
    path.write_text(text.replace("N = 8192", "N = 256"), encoding="utf-8")
    return run_study(path, out=folder / "out", jobs=1, progress=False)


@pytest.mark.slow   # a study, then a browser
def test_report_html_renders_in_chromium(ishigami_report):
    if find_chromium() is None:
        pytest.skip("no Chromium on this machine (Debian: apt-get install chromium)")
    import json
    html = ishigami_report.out_dir / "report.html"
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report_html.png"
    raw, problems, urls = inspect_page(html.as_uri(), PAGE, screenshot=shot)
    print(f"screenshot: {shot}")
    page = json.loads(raw)
    assert problems == [], problems
    assert all(u == html.as_uri() or u.startswith("data:") for u in urls), urls
    names = {p.name for p in ishigami_report.out_dir.glob("*.png")}
    assert {i["alt"] for i in page["images"]} == names and len(names) >= 3
    for img in page["images"]:
        assert img["complete"] and img["width"] > 0 and img["height"] > 0, img
    # the Ishigami function's indices: x1 and x2 carry the variance, x3 only with x1
    assert "Y is 3." in page["findings"] and "x1 and x2 drive it" in page["findings"]
    assert page["headings"][:2] == ["Findings", "Figures"]
    assert page["headings"][-1] == "Settings" and page["cells"] > 20
    assert shot.stat().st_size > 10_000
