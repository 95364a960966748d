"""Study reports (drillctl.report): build from tiny stored studies, parse back, compare.

The references are independent of the report code: pandas (``Series.quantile``,
``value_counts``) on :meth:`RunDatabase.read_runs`, the defining equation of the Wilson
interval, and Spearman's rho as the Pearson correlation of ranks (numpy).
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import pytest
from browser import WIDTH_PX, check_page, check_report_page, chromium
from htmlpage import PNG_SIGNATURE, Page, parse, png_images
from matplotlib.figure import Figure
from scipy import stats

import drillctl.analysis as A
from drillctl.export import csv_column_name
from drillctl.question import STEP_HEADLINE
from drillctl.report import (
    ReportPaths,
    build_report,
    build_sections,
    open_context,
    read_definition,
    with_design_columns,
)
from drillctl.report.figures import CONTROLLER_COLORS
from drillctl.report.html import MISSING, Plot, Section, Table, render_markdown, render_page
from drillctl.report.labels import metric_words
from drillctl.report.sections.convergence import MIN_RUNS_FOR_PROBABILITY
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study
from drillctl.study.runner import RunOptions, run_study

COMMON = """
[solver]
duration = "100 min"
step = "0.05 min"
[tool]
kdls = "8 deg/100ft"
rop = "200 ft/hr"
sensor_offset = "15 ft"
[initial]
inc = "15 deg"
azi = "15 deg"
[target]
inc_offset = "0.015 rad"
azi_offset = "0.015 rad"
[controller]
gain_basis = "per-a"
"""

STUDIES = {
    # 3 x 2 grid x 2 controllers = 12 runs; the larger offsets diverge (a boundary to draw).
    "grid": """
[study]
name = "t-grid"
seed = 3
""" + COMMON + """
[sweep]
tool.sensor_offset = { start = "0 ft", stop = "40 ft", num = 3 }
tool.rop = ["200 ft/hr", "400 ft/hr"]
controller.kind = ["pi", "qbpi"]
""",
    # 2 controllers x 6 LHS samples = 12 runs; the sampled initial inclination moves the target.
    "mc": """
[study]
name = "t-mc"
seed = 5
""" + COMMON + """
[sweep]
controller.kind = ["pi", "qbpi"]
[montecarlo]
samples = 6
method = "lhs"
[montecarlo.params]
disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.1 deg/100ft" }
tool.sensor_offset = { low = "2 ft", high = "25 ft" }
initial.inc = { low = "10 deg", high = "20 deg" }
""",
    # Saltelli design: 8 base samples x (2 + 2) blocks x 2 controllers = 64 runs.
    "saltelli": """
[study]
name = "t-saltelli"
seed = 9
""" + COMMON.replace('duration = "100 min"', 'duration = "30 min"') + """
[sweep]
controller.kind = ["pi", "qbpi"]
[montecarlo]
samples = 8
method = "saltelli"
[montecarlo.params]
tool.sensor_offset = { low = "2 ft", high = "30 ft" }
tool.rop = { low = "100 ft/hr", high = "300 ft/hr" }
""",
    "hfm": """
[study]
name = "t-hfm"
seed = 5
model = "hfm"
[solver]
duration = "20 min"
step = "0.05 min"
servo_step = "5 ms"
[tool]
kdls = "8 deg/100ft"
rop = "200 ft/hr"
sensor_offset = "5 ft"
[initial]
inc = "15 deg"
azi = "15 deg"
[target]
inc_offset = "0.015 rad"
azi_offset = "0.015 rad"
[controller]
gain_basis = "per-a"
[sweep]
controller.kind = ["pi", "qbpi"]
[montecarlo]
samples = 2
[montecarlo.params]
disturbance.turn_rate = { low = "0.2 deg/100ft", high = "0.8 deg/100ft" }
""",
}


def _run(tmp: Path, kind: str) -> tuple[RunDatabase, str]:
    path = tmp / f"{kind}.toml"
    path.write_text(STUDIES[kind], encoding="utf-8")
    study = load_study(path)
    db = RunDatabase(tmp / "db")
    with warnings.catch_warnings():
        # simulate.py casts the NaN phase of a diverged run to int8 (a RuntimeWarning that
        # pytest would turn into an error); it does not touch the stored metrics.
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)
        run_study(study, db, RunOptions(jobs=1))
    return db, study.study_id


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, tuple[RunDatabase, str, ReportPaths]]:
    tmp = tmp_path_factory.mktemp("report")
    out = {}
    for kind in ("grid", "mc"):
        db, sid = _run(tmp, kind)
        out[kind] = (db, sid, build_report(db, sid, tmp / "out" / sid))
    return out


# ----------------------------------------------------------------------------- HTML parsing

_Page = Page
_parse = parse


def _frame(page: _Page, table_id: str) -> pd.DataFrame:
    rows = page.tables[table_id]
    return pd.DataFrame(rows[1:], columns=rows[0])


def _num(text: str) -> float:
    return math.nan if text == MISSING else float(text)


# ----------------------------------------------------------------------------- the reports


def _check_page(paths: ReportPaths) -> _Page:
    page = _parse(paths.html)
    assert page.errors == [] and page.stack == [], (page.errors, page.stack)
    assert len(page.images) == paths.n_figures > 0
    for png in png_images(page):
        assert png[:8] == PNG_SIGNATURE and len(png) > 1024
    return page


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_report_builds_and_parses(built, kind):
    db, sid, paths = built[kind]
    for p in (paths.html, paths.markdown, paths.csv):
        assert p.is_file() and p.stat().st_size > 0
    page = _check_page(paths)
    for table_id in ("headline", "provenance", "parameters", "status", "metric-percentiles",
                     "side-by-side", "constants", "convergence"):
        assert table_id in page.tables
    md = paths.markdown.read_text(encoding="utf-8")
    assert "| metric | unit | controller | n [runs] |" in md
    # the Markdown summary links every figure, and each link names a file beside it
    linked = re.findall(r"!\[[^\]]*\]\((fig-[^)]+\.png)\)", md)
    assert linked == [p.name for p in paths.figures] and len(linked) == paths.n_figures
    assert all((paths.html.parent / name).is_file() for name in linked)
    # the study's own provenance is on the page, the answer first and the record last
    assert db.read_study(sid)["spec_hash"] in paths.html.read_text(encoding="utf-8")
    assert paths.sections[0] == "summary" and paths.sections[-1] == "provenance"


def _constant(values) -> bool:
    """Independent: every value finite and max - min within 1e-9 of the magnitude."""
    v = np.asarray(values, dtype=float)
    if not np.isfinite(v).any():
        return True
    return bool(np.isfinite(v).all() and np.ptp(v) <= 1e-9 * np.abs(v).max())


def _constants(ok: pd.DataFrame) -> list[str]:
    return [c for c in A.metric_columns(ok)
            if all(_constant(sub[c].astype(float)) for _, sub in ok.groupby("controller"))]


_FACTOR = {"rad": 180 / math.pi, "rad*min": 180 / math.pi, "rad^2*min": (180 / math.pi) ** 2}
_SHOWN = {"rad": "deg", "rad*min": "deg*min", "rad^2*min": "deg^2*min"}


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_constants_are_named_once_with_their_value(built, kind):
    """The Constants table holds exactly the metric columns that do not vary within a
    controller (the stored delay margins at one operating point), with their values; they
    get no percentile row."""
    db, sid, paths = built[kind]
    ok = db.read_runs(sid, where="status == 'ok'")
    page = _parse(paths.html)
    table = _frame(page, "constants")
    want = _constants(ok)
    assert list(table["column"]) == want and len(want) >= 2
    for row in table.to_dict("records"):
        col = row["column"]
        f = _FACTOR.get(ok.attrs["units"].get(col, ""), 1.0)
        for ctl, lab in (("pi", "PI"), ("qbpi", "QBPI")):
            v = ok.loc[ok["controller"] == ctl, col].astype(float)
            want_v = float(v.median()) * f if v.notna().any() else math.nan
            np.testing.assert_allclose(_num(row[lab]), want_v, rtol=5e-4)
    shown = set(_frame(page, "metric-percentiles")["metric"])
    assert not shown & {metric_words(c) for c in want}


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_summary_headline_and_defaults(built, kind):
    """The summary's headline table is the median and 5-95 % of the settling times and
    final errors over the ok runs; the study leaves the gains out and saturation off, and
    the summary says so with the curvature demand the runs asked for."""
    db, sid, paths = built[kind]
    runs = db.read_runs(sid)
    ok = runs[runs["status"] == "ok"]
    table = _frame(_parse(paths.html), "headline").set_index("metric")
    varying = [c for c in STEP_HEADLINE if c not in _constants(ok)]
    assert list(table.index) == [metric_words(c) for c in varying]
    for c in varying:
        f = _FACTOR.get(runs.attrs["units"][c], 1.0)
        for ctl, lab in (("pi", "PI"), ("qbpi", "QBPI")):
            v = ok.loc[ok["controller"] == ctl, c].astype(float)
            # a run that never settled is infinitely late: sorted last, a quantile that
            # falls among them (or between the last settled one and them) is missing
            srt = np.sort(v.fillna(np.inf).to_numpy()) if "settling" in c else \
                np.sort(v.dropna().to_numpy())
            for q, name in ((0.5, "median"), (0.05, "5 %"), (0.95, "95 %")):
                pos = q * (len(srt) - 1)
                lo, hi = srt[int(math.floor(pos))], srt[int(math.ceil(pos))]
                want = lo + (hi - lo) * (pos - math.floor(pos)) if np.isfinite(hi) else \
                    math.nan
                np.testing.assert_allclose(_num(table.loc[metric_words(c), f"{lab} {name}"]),
                                           want * f, rtol=5e-4)
            assert int(table.loc[metric_words(c), f"{lab} finite [runs]"]) == v.notna().sum()
            assert int(table.loc[metric_words(c), f"{lab} ok [runs]"]) == len(v)
    text = paths.html.read_text(encoding="utf-8")
    # COMMON gives gain_basis only: the Table 3 gains, named
    assert "leaves controller.kpi, controller.kii, controller.kpa, controller.kia out" in text
    assert "kpi = 0.15" in text and "kia = 0.01 /min" in text
    lfm = runs[(runs["status"].isin(["ok", "diverged"])) & ~runs["saturate"]]
    over = lfm[lfm["saturated_share"] > 0]
    assert f"Saturation is off in {len(lfm)} LFM run(s)" in text
    if len(over):
        assert f"{len(over)} demanded more curvature than K_dls" in text
        assert f"{lfm['max_duty'].max():.3g} x K_dls" in text


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_metrics_csv_is_the_runs_table(built, kind):
    db, sid, paths = built[kind]
    runs = db.read_runs(sid)  # with its design values in the study's units, as reported
    runs = with_design_columns(runs, read_definition(db.read_study(sid), runs))
    # text columns that may be empty throughout (no [criteria]: accepted, failed_criteria)
    got = pd.read_csv(paths.csv, dtype={"run_id": str, "message": str, "study_id": str,
                                        "accepted": str, "failed_criteria": str})
    # CSV headers carry units: dotted design keys as "key [unit]" (drillctl.export)
    units = runs.attrs.get("units", {})
    assert list(got.columns) == [csv_column_name(c, units.get(c)) for c in runs.columns]
    assert any(h.endswith("]") for h in got.columns)  # the grid's design keys have units
    got.columns = list(runs.columns)
    for c in runs.columns:
        if pd.api.types.is_numeric_dtype(runs[c]) and not pd.api.types.is_bool_dtype(runs[c]):
            # floats are written as the shortest text of the double: they read back exactly
            np.testing.assert_array_equal(got[c].to_numpy(float), runs[c].to_numpy(float))
        else:
            # (a text column null in every run, e.g. guidance without a plan, reads back
            # from the CSV as floats: compared as objects)
            assert got[c].astype(object).fillna("").astype(str).tolist() == \
                runs[c].astype(object).fillna("").astype(str).tolist()


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_percentile_table_matches_pandas(built, kind):
    db, sid, paths = built[kind]
    ok = db.read_runs(sid, where="status == 'ok'")
    table = _frame(_parse(paths.html), "metric-percentiles")
    varying = [c for c in A.metric_columns(ok) if c not in _constants(ok)]
    assert len(table) == len(varying) * ok["controller"].nunique()
    key_of = {metric_words(c): c for c in varying}
    ctl_of = {"PI": "pi", "QBPI": "qbpi"}
    checked = 0
    for row in table.to_dict("records"):
        col = key_of[row["metric"]]
        v = ok.loc[ok["controller"] == ctl_of[row["controller"]], col].astype(float)
        v = v[np.isfinite(v)]
        assert int(row["n [runs]"]) == len(v)
        stored = ok.attrs["units"].get(col, "")
        # angles are shown in degrees: rad -> deg, rad*min -> deg*min, rad^2*min -> deg^2*min
        factor = _FACTOR.get(stored, 1.0)
        assert row["unit"] == (_SHOWN.get(stored, stored) or "-")
        for q in (5, 25, 50, 75, 95):
            want = v.quantile(q / 100) * factor if len(v) else math.nan
            got = _num(row[f"p{q}"])
            # cells are printed with 4 significant digits: relative rounding <= 5e-4
            np.testing.assert_allclose(got, want, rtol=5e-4, atol=1e-300)
            checked += 1
    assert checked > 50


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_status_and_convergence_tables_match_pandas(built, kind):
    db, sid, paths = built[kind]
    runs = db.read_runs(sid)
    page = _parse(paths.html)
    status = _frame(page, "status").set_index("controller")
    label = {"pi": "PI", "qbpi": "QBPI", "all": "all"}
    for ctl, sub in [*runs.groupby("controller"), ("all", runs)]:
        vc = sub["status"].value_counts()
        for s in ("ok", "diverged", "failed"):
            assert int(status.loc[label[ctl], f"{s} [runs]"]) == int(vc.get(s, 0))
    conv = _frame(page, "convergence").set_index("controller")
    for ctl, sub in runs.groupby("controller"):
        k = int(((sub["status"] == "ok") & sub["inc_converged"] & sub["azi_converged"]).sum())
        assert int(conv.loc[label[ctl], "converged [runs]"]) == k
        assert int(conv.loc[label[ctl], "n [runs]"]) == len(sub)
        np.testing.assert_allclose(_num(conv.loc[label[ctl], "P(converged) [-]"]),
                                   k / len(sub), rtol=5e-4)


def _figure(section, title: str):
    return next(p.figure for p in section.figures if p.figure.get_suptitle().startswith(title))


def test_sweep_maps_and_tables_are_the_stored_runs(built):
    """The grid sweeps sensor offset (3 values) x ROP (2): a map of each headline metric
    over them, one panel per controller, each cell the metric of its one run (a settling
    time missing where the run never settled or diverged); a table per swept value of the
    medians; the delay-margin map first, its black line the stored margins times the ROP."""
    db, sid, paths = built["grid"]
    ctx = open_context(db, sid)
    (sweep,) = build_sections(ctx, ["sweep"])
    runs = ctx.runs()
    fig = _figure(sweep, "inclination settling time over sensor offset x ROP")
    for ax, ctl in zip(fig.axes[:2], ("pi", "qbpi"), strict=True):
        sub = runs[runs["controller"] == ctl]
        want = sub.pivot_table(index="tool.rop", columns="tool.sensor_offset",
                               values="inc_settling_time_min", aggfunc="first", dropna=False)
        bad = sub.pivot_table(index="tool.rop", columns="tool.sensor_offset",
                              values="status", aggfunc="first") != "ok"
        cells = np.ma.filled(ax.collections[0].get_array(), np.nan).reshape(want.shape)
        np.testing.assert_array_equal(cells, want.where(~bad).to_numpy(float))
    # the delay-margin map: tau* V_rop per ROP, from the runs' stored margins
    dm = _figure(sweep, "Delay margin over sensor offset x ROP")
    for ax, ctl in zip(dm.axes[:2], ("pi", "qbpi"), strict=True):
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == f"critical-{ctl}"]
        x, y = (np.asarray(a, float) for a in line.get_data())
        sub = runs[runs["controller"] == ctl]
        tau = sub[["inc_delay_margin_min", "azi_delay_margin_min"]].min(axis=1)
        want = (tau * sub["rop_ft_per_hr"] / 60.0).groupby(sub["tool.rop"]).median()
        np.testing.assert_array_equal(y, want.index.to_numpy(float))
        lo, hi = ax.get_xlim()
        np.testing.assert_allclose(x, np.clip(want.to_numpy(float), lo, hi), rtol=1e-12)
    # a table per swept value: runs, diverged and the medians of the ok runs
    table = _frame(_parse(paths.html), "sweep-tool.rop")
    for row in table.to_dict("records"):
        rop = float(row["ROP"].split()[0])
        sub = runs[(runs["tool.rop"] == rop) & (runs["controller"] == row["controller"].lower())]
        okr = sub[sub["status"] == "ok"]
        assert int(row["runs"]) == len(sub)
        assert int(row["diverged [runs]"]) == int((sub["status"] == "diverged").sum())
        # a run that never settles counts as infinitely late: the median of 3 is missing
        # when 2 never settle
        t = okr["azi_settling_time_min"].astype(float).fillna(np.inf)
        med = float(np.median(t)) if len(t) else math.nan
        want = med if np.isfinite(med) else math.nan
        np.testing.assert_allclose(_num(row["azimuth settling time median [min]"]), want,
                                   rtol=5e-4)
    html = paths.html.read_text(encoding="utf-8")
    assert "critical sensor offset" in html
    assert f"at least {MIN_RUNS_FOR_PROBABILITY} runs per controller" in html
    assert 'id="sweep"' in html and 'id="montecarlo"' not in html


def test_montecarlo_sensitivity_and_sobol_note(built):
    db, sid, paths = built["mc"]
    ok = db.read_runs(sid, where="status == 'ok'")
    ok = with_design_columns(ok, read_definition(db.read_study(sid), ok))
    page = _parse(paths.html)
    sens = _frame(page, "spearman-long")
    key_of = {"turn rate": "disturbance.turn_rate", "sensor offset": "tool.sensor_offset",
              "initial inclination": "initial.inc"}
    assert set(sens["parameter"]) == set(key_of)
    metric_of = {metric_words(c): c for c in A.metric_columns(ok)}
    # neither a constant column nor an identity is correlated: at the one ROP of the study
    # the azimuth margin as hole length is the margin in minutes times a constant
    assert not set(sens["metric"]) & {metric_words(c) for c in _constants(ok)}
    ratio = ok["azi_delay_margin_ft"] / ok["azi_delay_margin_min"]
    assert np.ptp(ratio) <= 1e-12 * ratio.max() and "azi_delay_margin_ft" not in _constants(ok)
    assert metric_words("azi_delay_margin_ft") not in set(sens["metric"])
    assert ("azimuth delay margin as hole length = a constant x azimuth delay margin"
            in paths.html.read_text("utf-8"))
    checked = 0
    for row in sens.to_dict("records"):
        sub = ok[ok["controller"] == row["controller"].lower()]
        x = sub[key_of[row["parameter"]]].astype(float)
        y = sub[metric_of[row["metric"]]].astype(float)
        keep = np.isfinite(x) & np.isfinite(y)
        # Spearman rho = Pearson correlation of the (average) ranks; 3 decimals shown
        rx, ry = stats.rankdata(x[keep]), stats.rankdata(y[keep])
        want = np.corrcoef(rx, ry)[0, 1]
        np.testing.assert_allclose(_num(row["ρ [-]"]), want, rtol=0, atol=5e-4)
        checked += 1
    assert checked > 10
    assert "Sobol indices: not available for this design" in paths.html.read_text("utf-8")


def test_targets_follow_sampled_initial_inclination(built):
    db, sid, _ = built["mc"]
    runs = db.read_runs(sid)
    defn = read_definition(db.read_study(sid), runs)
    assert defn.from_spec
    runs = with_design_columns(runs, defn)
    # target.inc_offset = 0.015 rad on top of the sampled initial inclination (spec.py)
    np.testing.assert_allclose(defn.target_inc_rad,
                               np.radians(runs["initial.inc"].astype(float)) + 0.015,
                               rtol=1e-12)


@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_inferred_definition_agrees_with_spec(built, kind):
    db, sid, _ = built[kind]
    runs = db.read_runs(sid)
    spec = read_definition(db.read_study(sid), runs)
    inferred = read_definition({}, runs)  # no spec_text: roles from the columns
    assert not inferred.from_spec and "inferred" in inferred.note
    assert {p.key: p.role for p in inferred.parameters} == \
        {p.key: p.role for p in spec.parameters}


def test_stability_table_is_shown(built, tmp_path):
    db, sid, _ = built["grid"]
    stab = pd.DataFrame({"loop": ["inc", "azi"], "kharitonov_verdict": ["stable", "unstable"],
                         "delay_margin_min": [4.25, 0.5]})
    db.write_stability(sid, stab, {"delay_margin_min": "min"})
    paths = build_report(db, sid, tmp_path / "with-stability")
    table = _frame(_parse(paths.html), "stability")
    assert list(table.columns) == ["loop", "kharitonov verdict", "delay margin [min]"]
    assert [float(x) for x in table["delay margin [min]"]] == [4.25, 0.5]


def test_report_shows_the_stability_the_runner_stored(built):
    """Every sweep stores the study's stability table (eq 71 and both controllers' delay
    margins at the base scenario): the report shows those rows."""
    db, sid, paths = built["mc"]
    stab = db.read_stability(sid)
    table = _frame(_parse(paths.html), "stability")
    assert len(stab) >= 5 and len(table) == len(stab)
    for want, got in zip(stab.to_dict("records"), table.to_dict("records"), strict=True):
        assert got["analysis"] == want["analysis"].replace("_", " ")
        assert got["unit"] == (want["unit"] or "-")
        # values printed with 4 significant digits: relative rounding <= 5e-4
        np.testing.assert_allclose(_num(got["value"]), want["value"], rtol=5e-4)


def test_sobol_table_matches_scipy_on_the_stored_runs(tmp_path):
    """The report's S1/ST equal scipy.stats.sobol_indices on f_A, f_B, f_AB assembled here
    from read_runs (A: samples [0, n), B: [n, 2n), AB_i: [(2 + i) n, (3 + i) n))."""
    db, sid = _run(tmp_path, "saltelli")
    paths = build_report(db, sid, tmp_path / "out")
    page = _check_page(paths)
    wide = _frame(page, "sobol").set_index("metric")
    wide.index = [{metric_words(c): c for c in A.metric_columns(db.read_runs(sid))}[m]
                  for m in wide.index]
    long = _frame(page, "sobol-long")
    long["controller"] = long["controller"].str.lower()
    long["metric"] = [{metric_words(c): c for c in A.metric_columns(db.read_runs(sid))}[m]
                      for m in long["metric"]]
    runs = db.read_runs(sid)
    n, keys = 8, ["tool.sensor_offset", "tool.rop"]
    labels = {"pi": "PI", "qbpi": "QBPI"}
    computed = missing = 0
    for ctl, sub in runs.groupby("controller"):
        by_sample = {int(r.sample_index): r for r in sub.itertuples(index=False)}
        assert sorted(by_sample) == list(range(n * (len(keys) + 2)))
        for metric in wide.index:
            def f(j, metric=metric, by_sample=by_sample):
                r = by_sample[j]
                return getattr(r, metric) if r.status == "ok" else math.nan
            f_a = np.array([[f(j) for j in range(n)]], dtype=float)
            f_b = np.array([[f(n + j) for j in range(n)]], dtype=float)
            f_ab = np.array([[[f((2 + i) * n + j) for j in range(n)]] for i in range(2)],
                            dtype=float)
            words = {"tool.sensor_offset": "sensor offset", "tool.rop": "ROP"}
            cells = {(w, p): _num(wide.loc[metric, f"{labels[ctl]}: {w}({words[p]}) [-]"])
                     for w in ("S1", "ST") for p in keys}
            bad = int((~np.isfinite(np.concatenate([f_a.ravel(), f_b.ravel(),
                                                     f_ab.ravel()]))).sum())
            notes = set(long[(long["controller"] == ctl) & (long["metric"] == metric)]["note"])
            if bad or np.var(np.concatenate([f_a, f_b])) == 0:
                assert all(math.isnan(v) for v in cells.values())
                if bad:
                    assert notes == {f"not available: {bad} non-finite evaluations"}
                missing += 1
                continue
            ref = stats.sobol_indices(func={"f_A": f_a, "f_B": f_b, "f_AB": f_ab}, n=n)
            got_s1 = [cells["S1", p] for p in keys]
            got_st = [cells["ST", p] for p in keys]
            # index cells carry 3 decimals: rounding <= 5e-4
            np.testing.assert_allclose(got_s1, np.ravel(ref.first_order), rtol=0, atol=5e-4)
            np.testing.assert_allclose(got_st, np.ravel(ref.total_order), rtol=0, atol=5e-4)
            assert notes == {"ok"}
            computed += 1
    assert computed >= 10 and missing >= 1  # both branches exercised
    assert "Sobol indices: not available" not in paths.html.read_text("utf-8")


def test_hfm_report_shows_target_control_and_servo(tmp_path):
    """The HFM time responses: attitude against the target of the spec (initial + 0.015
    rad), the duty |U| and the servo's toolface from the stored time series, and a servo
    row in the figure (4 rows of panels instead of 3)."""
    from drillctl.report.responses import read_responses, response_figure

    db, sid = _run(tmp_path, "hfm")
    resp = read_responses(open_context(db, sid))
    assert resp.per_run and resp.hfm  # 2 runs per controller: one curve each
    ts = db.read_timeseries(sid).sort_values(["run_id", "t_min"]).reset_index(drop=True)
    got = resp.frame.sort_values(["run_id", "t_min"]).reset_index(drop=True)
    assert len(got) == len(ts)
    # [initial] inc = azi = 15 deg, [target] offsets 0.015 rad (the study text above)
    target = math.radians(15.0) + 0.015
    np.testing.assert_allclose(got["e_inc_deg"], np.degrees(target - ts["inc_rad"]),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["r_azi_deg"], math.degrees(target), rtol=1e-12)
    np.testing.assert_allclose(got["duty"], np.hypot(ts["u_inc"], ts["u_azi"]), rtol=1e-12)
    servo = np.degrees(np.angle(np.exp(1j * ts["toolface_rad"].to_numpy())))
    np.testing.assert_allclose(got["tf_servo_deg"], servo, atol=1e-9)
    fig = response_figure(resp)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(fig.axes) == 8 and "Servo toolface angle (recorded)" in titles
    paths = build_report(db, sid, tmp_path / "out")
    _check_page(paths)
    assert "toolface servo" in paths.html.read_text("utf-8")


def test_small_grid_draws_every_run_with_its_parameters(built):
    """A grid of 6 runs per controller is drawn run by run (no median of runs), each
    legend label naming the run's sensor offset and ROP as stored."""
    from drillctl.report.responses import read_responses, response_figure

    db, sid, _ = built["grid"]
    ctx = open_context(db, sid)
    runs = ctx.runs()
    resp = read_responses(ctx)
    assert resp.per_run and set(resp.labels) == set(runs["run_id"])
    for r in runs.to_dict("records"):
        label = resp.labels[r["run_id"]]
        assert label.startswith({"pi": "PI", "qbpi": "QBPI"}[r["controller"]])
        assert f"sensor offset {r['tool.sensor_offset']:.4g} ft" in label
        assert f"ROP {r['tool.rop']:.4g} ft/hr" in label
        assert label.endswith("(diverged)") == (r["status"] == "diverged")
    fig = response_figure(resp)
    # one line per run in the first panel, plus one dotted target line per run
    assert len(fig.axes[0].get_lines()) == 2 * len(runs)
    # the legend is the figure's, outside the panels
    assert fig.legends and all(ax.get_legend() is None for ax in fig.axes)


def test_log_colour_map_floors_at_the_resolution_and_keeps_zeros(tmp_path):
    """Values below the floor are drawn at the floor colour, exact zeros in the 'under'
    colour (white), not at the smallest positive value."""
    from drillctl.report.sweep_figures import sweep_map_figure

    vals = np.array([0.0, 1e-15, 1e-3, 1e-1])
    runs = pd.DataFrame({"controller": "pi", "x": [0.0, 1.0, 0.0, 1.0],
                         "y": [0.0, 0.0, 1.0, 1.0], "m": vals, "status": "ok",
                         "_converged": True})
    fig = sweep_map_figure(runs, "x", "y", "m", x_label="x", y_label="y", metric_label="m",
                           log_color=True, log_floor=1e-9)
    mesh = fig.axes[0].collections[0]
    assert mesh.norm.vmin == 1e-9
    cells = np.ma.filled(mesh.get_array(), np.nan).reshape(2, 2)
    assert cells[0, 1] == 1e-9  # 1e-15 is round-off: drawn at the floor
    white = mesh.cmap(mesh.norm(cells[0, 0]))
    assert white == matplotlib.colors.to_rgba("#ffffff")  # exact zero
    assert mesh.cmap(mesh.norm(cells[1, 0])) != white


# ----------------------------------------------------------------------------- helpers


def test_render_page_is_reusable():
    fig = Figure(figsize=(3, 2))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1], color=CONTROLLER_COLORS["qbpi"])
    df = pd.DataFrame({"claim": ["C1 <b>"], "value": [1.0 / 3.0], "ok": [True]})
    sections = [Section("Claims", paragraphs=("a & b",),
                        tables=(Table(df, caption="t", table_id="claims"),), figures=(fig,))]
    text = render_page("Reproduction", sections)
    page = _Page()
    page.feed(text)
    assert page.errors == [] and page.stack == []
    assert len(page.images) == 1
    rows = page.tables["claims"]
    assert rows == [["claim", "value", "ok"], ["C1 <b>", "0.3333", "yes"]]
    assert "| C1 <b> | 0.3333 | yes |" in render_markdown("Reproduction", sections)


def test_boundary_segments_follow_cell_edges():
    from drillctl.report.sweep_figures import boundary_segments

    xe, ye = np.array([0.0, 1.0, 2.0]), np.array([0.0, 10.0, 20.0])
    inside = np.array([[True, False], [False, False]])  # only the lower-left cell
    segs = sorted(boundary_segments(xe, ye, inside))
    # its right edge (x = 1, y 0..10) and its top edge (y = 10, x 0..1)
    assert segs == [((0.0, 10.0), (1.0, 10.0)), ((1.0, 0.0), (1.0, 10.0))]
    assert boundary_segments(xe, ye, np.ones((2, 2), bool)) == []


def test_controller_colour_follows_the_kind_not_the_position():
    """The same controller has the same colour in every figure: with the rows given QBPI
    first, bars and histogram outlines still take each kind's own colour."""
    from drillctl.report.figures import convergence_figure, histogram_figure

    prob = pd.DataFrame({"controller": ["qbpi", "pi"], "n": [10, 10], "converged": [9, 4],
                         "p_converged": [0.9, 0.4], "ci_low": [0.6, 0.17],
                         "ci_high": [0.98, 0.69]})
    fig = convergence_figure(prob)
    bars = fig.axes[0].patches
    assert [matplotlib.colors.to_hex(b.get_facecolor(), keep_alpha=False) for b in bars] == \
        [CONTROLLER_COLORS["qbpi"].lower(), CONTROLLER_COLORS["pi"].lower()]
    assert [b.get_height() for b in bars] == [0.9, 0.4]
    runs = pd.DataFrame({"controller": ["qbpi"] * 5 + ["pi"] * 5,
                         "inc_iae_rad_min": np.r_[np.arange(5.0), np.arange(5.0) + 2]})
    fig = histogram_figure(runs, [("inc_iae_rad_min", "IAE")])
    outlines = {p.get_label(): matplotlib.colors.to_hex(p.get_edgecolor(), keep_alpha=False)
                for p in fig.axes[0].patches if str(p.get_label()).endswith("(n = 5)")}
    assert outlines == {"PI (n = 5)": CONTROLLER_COLORS["pi"].lower(),
                        "QBPI (n = 5)": CONTROLLER_COLORS["qbpi"].lower()}


def test_figures_are_written_as_png_and_svg_beside_the_page(tmp_path):
    """write_figures: each figure as a PNG of the figure's pixel size (inches x dpi) and an
    SVG of its size in points; the page embeds the very bytes of the PNG file."""
    from PIL import Image

    from drillctl.report.html import write_figures

    fig = Figure(figsize=(3.0, 2.0))
    fig.subplots().plot([1, 2])
    sections = [Section("One", figures=(Plot(fig, caption="a line", dpi=100),), anchor="one")]
    (tmp_path / "fig-09-stale.png").write_bytes(b"old")
    files = write_figures(sections, tmp_path)
    ff = files[id(fig)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig-01-one.png", "fig-01-one.svg"]
    with Image.open(tmp_path / ff.png_name) as im:
        assert im.size == (300, 200)
    svg = ET.parse(tmp_path / ff.svg_name).getroot()
    assert svg.tag.endswith("svg") and svg.get("width") == "216pt"  # 3 in x 72 pt/in
    page = _Page()
    page.feed(render_page("t", sections, figure_files=files))
    assert png_images(page) == [(tmp_path / ff.png_name).read_bytes()]
    md = render_markdown("t", sections, figure_files=files)
    assert "![a line](fig-01-one.png)" in md


# ----------------------------------------------------------------------------- browser



@pytest.mark.skipif(chromium() is None,
                    reason="no Chromium on PATH (Debian: apt-get install chromium; .ci/run "
                           "installs it)")
@pytest.mark.parametrize("kind", ["grid", "mc"], ids=["grid", "montecarlo"])
def test_report_in_a_headless_browser(built, kind):
    """The page as a browser lays it out: no horizontal overflow of the body (wide tables
    scroll inside their box), every image decoded (naturalWidth > 0); a screenshot of the
    whole page is kept in reports/screenshots/ (git-ignored)."""
    _, sid, paths = built[kind]
    got, shot = check_report_page(paths.html, paths.n_figures, f"report-{sid}")
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size[0] == WIDTH_PX and im.size[1] >= min(got["height"], 16000) - 1


@pytest.mark.skipif(chromium() is None, reason="no Chromium on PATH")
def test_wide_table_scrolls_inside_its_box(tmp_path):
    """A table far wider than the window scrolls in its box; the body does not overflow
    (the same page without the box's overflow rule does: the check can fail)."""
    df = pd.DataFrame({f"a very long column header number {i}": [1.0] for i in range(30)})
    text = render_page("t", [Section("s", tables=(Table(df, table_id="wide"),))])
    page = tmp_path / "wide.html"
    page.write_text(text, encoding="utf-8")
    got = check_page(page)
    assert got["scroll_width"] <= got["inner_width"], got
    page.write_text(text.replace("overflow-x: auto", "overflow-x: visible"), encoding="utf-8")
    assert check_page(page)["scroll_width"] > got["inner_width"]
    assert got["empty"] == []
    # a section with a heading and nothing under it is found (the check can fail)
    page.write_text(render_page("t", [Section("full", paragraphs=("x" * 50,)),
                                      Section("nothing", anchor="nothing")]), encoding="utf-8")
    assert check_page(page)["empty"] == ["nothing"]
