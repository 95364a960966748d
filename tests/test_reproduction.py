"""The paper reproduction report (drillctl.report.reproduction).

The report is built once, from a database the reproduce step filled (``paper_db`` in
conftest.py), with the claims drillctl.claims takes from it.  Checked against an independent
expectation, the findings ``docs/reproduction.md`` reports: each claim's verdict under each
reading and the numbers the document prints.  Checked against the claims: every figure is a
real PNG, the summary verdicts are the claims' ``holds`` flags, and every number shown equals
the claim's ``measured`` value to the printed precision (4 significant digits in the tables,
3 in the one-line summary).
"""

from __future__ import annotations

import base64
import math
import re
from decimal import Decimal
from pathlib import Path

import pytest
from browser import check_report_page, chromium
from htmlpage import PNG_SIGNATURE, Page

from drillctl import claims as C
from drillctl.report.html import MISSING
from drillctl.report.reproduction import ReproductionPaths, build_reproduction_report
from drillctl.report.reproduction_verdicts import HOLDS, NOT_HOLDS

READING_COLUMNS = {"physical": "physical units", "per-a": "per-a reading"}
_Page = Page


def _rows(page: _Page, table_id: str) -> list[dict[str, str]]:
    head, *body = page.tables[table_id]
    return [dict(zip(head, r, strict=True)) for r in body]


@pytest.fixture(scope="module")
def measured(paper_data) -> list:
    return C.all_claims(paper_data)


@pytest.fixture(scope="module")
def built(measured, paper_data, tmp_path_factory) -> tuple[ReproductionPaths, _Page]:
    out = tmp_path_factory.mktemp("repro")
    paths = build_reproduction_report(out, paper_data, measured)
    page = _Page()
    page.feed(paths.html.read_text(encoding="utf-8"))
    page.close()
    return paths, page


#: What docs/reproduction.md reports of each claim (its summary table): per reading, the
#: verdict and the numbers the document prints, as printed (None: the claim has no verdict
#: under that reading).  C1: azimuth RMS difference QB vs linear [rad]; C2: PI's spread [of
#: the step]; C3: PI's azimuth delay margin, QBPI's settling time and delay margin [min];
#: C4: the errors at 180 min [rad], the limit cycle [rad] and [% of the step], the drift
#: cycle's residual [%] and settling times [min]; C5: the box's largest real part [1/s] and
#: the derived a0 bound 6 x 0.42; C6: the random parameter sets.
DOCUMENTED = {
    "C1": {"physical": (HOLDS, ["0.113", "0.303"]), "per-a": None},
    "C2": {"physical": (HOLDS, ["1.4"]), "per-a": (HOLDS, ["0.60"])},
    "C3": {"physical": (NOT_HOLDS, ["12.9"]), "per-a": (HOLDS, ["2.80", "54.5", "7.41"])},
    "C4": {"physical": (NOT_HOLDS, ["0.082", "0.044"]),
           "per-a": (NOT_HOLDS, ["1.2e-3", "8", "2.2", "66", "175"])},
    "C5": {"physical": (HOLDS, ["-0.00179", "2.52"]), "per-a": None},
    "C6": {"physical": (HOLDS, ["300"]), "per-a": (HOLDS, ["300"])},
}


def _half_unit(printed: str) -> float:
    """Half a unit of the last digit of a printed number (its rounding error)."""
    return 0.5 * 10.0 ** Decimal(printed).as_tuple().exponent


def _shows(cell: str, printed: str) -> bool:
    """Whether a table cell shows the number printed in the document, to the precision of
    both."""
    try:
        value = float(cell)
    except ValueError:
        return False
    return abs(value - float(printed)) <= _half_unit(printed) + _half_unit(cell)


@pytest.mark.parametrize("cid", list(DOCUMENTED), ids=list(DOCUMENTED))
def test_page_shows_the_documented_findings(built, cid):
    """What docs/reproduction.md says of each claim is what the page shows: the verdict
    under each reading in the summary table, and every number the document prints for it
    in the claim's table of measured values, under that reading's column."""
    _, page = built
    assert page.errors == [] and page.stack == []  # the page parses, every tag closed
    summary = {r["claim"]: r for r in _rows(page, "summary")}[cid]
    measured = _rows(page, f"measured-{cid.lower()}")
    for reading, column in READING_COLUMNS.items():
        shown = summary[column]
        if DOCUMENTED[cid][reading] is None:
            assert shown.startswith("n/a"), (reading, shown)
            continue
        verdict, numbers = DOCUMENTED[cid][reading]
        assert shown.split(" (")[0] == verdict, (reading, shown)
        cells = [r[column] for r in measured]
        for printed in numbers:
            assert any(_shows(c, printed) for c in cells), (reading, printed, cells)


def test_every_image_is_a_png(built):
    paths, page = built
    # one figure per claim (C1-C6), all embedded: the page is self-contained
    assert len(page.images) == paths.n_figures == len(C.CLAIMS)
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert png[:8] == PNG_SIGNATURE and len(png) > 1024


def _expected_verdict(claim, reading: str) -> str | None:
    names = [r.reading for r in claim.readings]
    if reading not in names:
        return None
    return HOLDS if claim.reading(reading).holds else NOT_HOLDS


@pytest.mark.parametrize("reading", list(READING_COLUMNS), ids=list(READING_COLUMNS))
def test_summary_verdicts_are_the_claims_flags(built, measured, reading):
    paths, page = built
    rows = {r["claim"]: r for r in _rows(page, "summary")}
    assert list(rows) == [c.id for c in measured]
    for c, v in zip(measured, paths.verdicts, strict=True):
        shown = rows[c.id][READING_COLUMNS[reading]]
        want = _expected_verdict(c, reading)
        if want is None:  # a claim measured under the other reading only says so
            assert shown.startswith("n/a"), (c.id, shown)
        else:
            # the verdict, with the curvature demand when a run asked more than K_dls
            assert shown.split(" (")[0] == want, (c.id, shown)
            duty = [v.get("max_duty") for v in c.reading(reading).measured.values()
                    if isinstance(v, dict) and v.get("max_duty") is not None]
            over = bool(duty) and max(duty) > 1.0
            assert ("curvature demand up to" in shown) is over, (c.id, shown)
            if over:
                assert f"{max(duty):.3g} x K_dls" in shown
        assert v[READING_COLUMNS[reading]] == shown  # the returned table is the shown one
        assert rows[c.id]["paper's statement"] == c.statement


def _leaves(d, prefix=()):
    """Independent walk of a measured dict: (path, value), lists as key[i]."""
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, (*prefix, str(k)))
        elif isinstance(v, list | tuple):
            for i, x in enumerate(v):
                yield (*prefix, f"{k}[{i}]"), x
        else:
            yield (*prefix, str(k)), v


def _matches(shown: str, value) -> bool:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return shown == "–"
    if isinstance(value, bool):
        return shown == ("yes" if value else "no")
    if isinstance(value, int | float):
        # 4 significant digits printed: relative rounding error <= 5e-4
        try:
            return math.isclose(float(shown), float(value), rel_tol=5.1e-4, abs_tol=1e-300)
        except ValueError:
            return False
    return shown == str(value)


@pytest.mark.parametrize("cid", list(C.CLAIMS), ids=list(C.CLAIMS))
def test_measured_tables_show_every_measured_value(built, measured, cid):
    """Every leaf of the claim's ``measured`` dicts is shown, under its reading's column in
    the leaf table or in the table of cases it belongs to, and nothing else is: the cells
    of the measured tables are, as a multiset, the measured values to the printed
    precision."""
    _, page = built
    claim = next(c for c in measured if c.id == cid)
    tid = f"measured-{cid.lower()}"
    shown = [cell for r in _rows(page, tid) for col, cell in r.items()
             if col in READING_COLUMNS.values()]
    for t in (t for t in page.tables if t.startswith(tid + "-cases-")):
        _, *body = page.tables[t]
        shown += [cell for r in body for cell in r[1:]]  # the first column names the case
    pool = list(shown)
    for v in (v for r in claim.readings for _, v in _leaves(r.measured)):
        j = next((i for i, c in enumerate(pool) if _matches(c, v)), None)
        assert j is not None, (cid, v, pool)
        pool.pop(j)
    # what is left: cells of a reading that lacks the quantity (measured under one only)
    assert all(c == MISSING for c in pool), (cid, pool)


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


@pytest.mark.parametrize("cid", list(C.CLAIMS), ids=list(C.CLAIMS))
def test_summary_numbers_come_from_measured(built, measured, cid):
    _, page = built
    claim = next(c for c in measured if c.id == cid)
    text = {r["claim"]: r for r in _rows(page, "summary")}[cid]["measured"]
    leaves = [float(v) for r in claim.readings for _, v in _leaves(r.measured)
              if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)]
    numbers = [float(x) for x in _NUMBER.findall(text)]
    assert numbers, text
    for x in numbers:
        # printed to 3 significant digits: relative rounding error <= 5e-3
        assert any(math.isclose(x, v, rel_tol=5.1e-3, abs_tol=1e-12) for v in leaves), (cid, x)


def test_markdown_has_the_same_summary(built, measured):
    paths, _ = built
    md = paths.markdown.read_text(encoding="utf-8")
    # every figure is linked as the PNG file written beside the page
    linked = re.findall(r"!\[[^\]]*\]\((fig-[^)]+\.png)\)", md)
    assert len(linked) == paths.n_figures
    assert all((paths.markdown.parent / name).is_file() for name in linked)
    for v in paths.verdicts:
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {v['claim']} |"))
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        assert cells[2:4] == [v["physical units"], v["per-a reading"]]


def test_subset_of_claims(tmp_path: Path, paper_data):
    # C6 alone: one figure, one summary row
    paths = build_reproduction_report(tmp_path / "sub", paper_data, [C.claim_c6(paper_data)])
    page = _Page()
    page.feed(paths.html.read_text(encoding="utf-8"))
    assert page.errors == [] and page.stack == []
    assert paths.n_figures == len(page.images) == 1
    assert [r["claim"] for r in _rows(page, "summary")] == ["C6"]
    assert [v["claim"] for v in paths.verdicts] == ["C6"]


@pytest.mark.skipif(chromium() is None,
                    reason="no Chromium on PATH (Debian: apt-get install chromium; .ci/run "
                           "installs it)")
def test_reproduction_page_in_a_headless_browser(built):
    """No horizontal overflow, every figure decoded; screenshot kept in reports/screenshots/."""
    paths, _ = built
    _, shot = check_report_page(paths.html, paths.n_figures, "reproduction")
    assert shot.stat().st_size > 10_000
