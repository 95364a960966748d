"""Study reports of plan-following studies: the well-path figures against the stored data.

Tiny LFM studies (a 2-run grid drawn run by run, a 40-run Monte Carlo drawn as envelopes)
follow a plan whose final azimuth is 90 deg, so the vertical section is the east
coordinate (an independent reference for the projection).  The figures' data are compared
with what :meth:`RunDatabase.read_timeseries` and ``read_runs`` return, with the dogleg
formula of the SPE/ISCWSA minimum-curvature method written out here
(cos beta = cos(i2 - i1) - sin i1 sin i2 (1 - cos(a2 - a1))), and with the plan's build
rate as written in the file.
"""

from __future__ import annotations

import numpy as np
import pytest
from browser import check_report_page, chromium
from reportstudies import run_text, swept_reports

from drillctl.report import build_report, open_context
from drillctl.report.responses import read_responses
from drillctl.report.sections.guidance import guidance_section
from drillctl.report.sections.wellpath import wellpath_section
from drillctl.report.wellpath import COURSE_FT, GRID_STEP_FT, MIN_SHARE, read_wellpath
from drillctl.report.wellpath_figures import (
    depth_figure,
    offset_figure,
    position_figure,
    vertical_exaggeration,
)

BUILD_DEG_PER_100FT = 3.0  # the plan's build between 0 and 500 ft (stations below)
LOOK_AHEAD_FT = 20.0

BASE = f"""
[solver]
duration = "200 min"
step = "0.05 min"
record_every = "1 min"
[tool]
kdls = "8 deg/100ft"
rop = "150 ft/hr"
sensor_offset = "5 ft"  # 2 min at 150 ft/hr: below the per-a PI's 2.8 min margin
[initial]
md = "0 ft"
[plan]
stations = [
  {{ md = "0 ft",    inc = "20 deg", azi = "90 deg" }},
  {{ md = "500 ft",  inc = "35 deg", azi = "90 deg" }},
  {{ md = "2000 ft", inc = "35 deg", azi = "90 deg" }},
]
look_ahead = "{LOOK_AHEAD_FT:g} ft"
[disturbance]
drop_rate = "1 deg/100ft"
turn_rate = "0.5 deg/100ft"
[controller]
gain_basis = "per-a"
kpi = 0.15
kii = "0.01 /min"
kpa = 0.13
kia = "0.01 /min"
[sweep]
controller.kind = ["pi", "qbpi"]
"""

#: The grid's MWD stations (a 4-minute hold at 150 ft/hr: far inside the loop's margin).
SURVEY_FT = 10.0

STUDIES = {
    "grid": '[study]\nname = "t-plan-grid"\nseed = 2\n' + BASE + f"""
[survey]
interval = "{SURVEY_FT:g} ft"
""",
    # 20 samples per controller: at SMALL_GRID_RUNS, so drawn as envelopes.
    "mc": '[study]\nname = "t-plan-mc"\nseed = 4\n' + BASE + """
[montecarlo]
samples = 20
method = "lhs"
[montecarlo.params]
tool.rop = { low = "100 ft/hr", high = "200 ft/hr" }
disturbance.drop_rate = { low = "0 deg/100ft", high = "2 deg/100ft" }
""",
    # the same runs with attitude and with position guidance, a start 10 ft off the plan
    "guided": '[study]\nname = "t-plan-guided"\nseed = 6\n' + BASE.replace(
        'look_ahead = "', 'convergence_length = "200 ft"\nlook_ahead = "').replace(
        'md = "0 ft"\n', 'md = "0 ft"\neast = "10 ft"\n').replace(
        'controller.kind = ["pi", "qbpi"]',
        'controller.kind = ["pi", "qbpi"]\nplan.guidance = ["attitude", "position"]'),
}


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    return swept_reports(tmp_path_factory.mktemp("wellpath"), STUDIES)


def _lines(fig, prefix: str, ax_index: int = 0) -> dict:
    ax = fig.axes[ax_index]
    return {ln.get_gid(): ln for ln in ax.get_lines() if str(ln.get_gid()).startswith(prefix)}


def test_vertical_section_and_plan_view_are_the_stored_positions(studies):
    db, sid, runs, defn, _ = studies["grid"]
    data = read_wellpath(open_context(db, sid))
    assert data.per_run and np.isclose(np.degrees(data.vs_azi_rad), 90.0)
    fig = position_figure(data)
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    vs_lines, pv_lines = _lines(fig, "run-", 0), _lines(fig, "run-", 1)
    assert set(vs_lines) == {f"run-{r}" for r in runs["run_id"]} == set(pv_lines)
    for rid, sub in ts.sort_values("t_min").groupby("run_id"):
        # plan final azimuth 90 deg: the vertical section is the east coordinate
        vs, tvd = (np.asarray(a, float) for a in vs_lines[f"run-{rid}"].get_data())
        np.testing.assert_allclose(vs, sub["east_ft"], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(tvd, sub["tvd_ft"])
        east, north = (np.asarray(a, float) for a in pv_lines[f"run-{rid}"].get_data())
        np.testing.assert_array_equal(east, sub["east_ft"])
        np.testing.assert_array_equal(north, sub["north_ft"])
        assert sub["md_ft"].max() > 400.0  # 200 min at 150 ft/hr: 500 ft of hole
    assert fig.axes[0].yaxis_inverted() and not fig.axes[1].yaxis_inverted()
    plan = _lines(fig, "plan", 0)["plan"]
    # the plan is drawn over the drilled depths: from the tie-in (0 ft) to past the bit
    md = data.plan["md_ft"]
    assert md[0] == 0.0 and md[-1] >= ts["md_ft"].max()
    assert np.all(np.diff(md) <= GRID_STEP_FT + 1e-9)
    # the plan starts at 20 deg inclination in the vertical plane of azimuth 90 deg
    vs_p, tvd_p = (np.asarray(a, float) for a in plan.get_data())
    assert np.isclose(np.degrees(np.arctan2(vs_p[1] - vs_p[0], tvd_p[1] - tvd_p[0])), 20.0,
                      atol=0.5)


def _dogleg_rad(i1, a1, i2, a2):
    c = np.cos(i2 - i1) - np.sin(i1) * np.sin(i2) * (1.0 - np.cos(a2 - a1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def test_dls_along_the_hole_is_the_dogleg_over_the_recorded_attitude(studies):
    db, sid, runs, defn, _ = studies["grid"]
    data = read_wellpath(open_context(db, sid))
    fig = depth_figure(data, "dls")
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    lines = _lines(fig, "run-")
    for rid, sub in ts.sort_values("t_min").groupby("run_id"):
        md, dls = (np.asarray(a, float) for a in lines[f"run-{rid}"].get_data())
        # 150 ft/hr recorded every minute: a station every 2.5 ft, 40 stations a course
        k = int(round(COURSE_FT / 2.5))
        inc, azi = sub["inc_rad"].to_numpy(), sub["azi_rad"].to_numpy()
        ref = np.degrees(_dogleg_rad(inc[:-k], azi[:-k], inc[k:], azi[k:])) * 100 / COURSE_FT
        np.testing.assert_allclose(md, sub["md_ft"].to_numpy()[k:], rtol=0, atol=1e-6)
        # arccos near 1 loses ~sqrt(eps) rad: 1e-8 rad over 100 ft is 6e-7 deg/100ft
        np.testing.assert_allclose(dls, ref, rtol=0, atol=1e-5)
        # the runs table's max DLS is over the same courses (at the kernel's resolution)
        stored = float(runs.set_index("run_id").loc[rid, "max_dls_deg_per_100ft"])
        assert dls.max() <= stored * 1.02 + 1e-6 and dls.max() >= 0.8 * stored
    pmd, pdls = (np.asarray(a, float) for a in _lines(fig, "plan")["plan"].get_data())
    build = pmd < 500.0
    np.testing.assert_allclose(pdls[build], BUILD_DEG_PER_100FT, rtol=1e-9)
    np.testing.assert_allclose(pdls[(pmd >= 500.0)], 0.0, atol=1e-9)


def test_envelopes_and_ecdf_are_the_stored_runs(studies):
    db, sid, runs, defn, paths = studies["mc"]
    data = read_wellpath(open_context(db, sid))
    assert not data.per_run
    fig = depth_figure(data, "distance")
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    for kind in ("pi", "qbpi"):
        ids = runs.loc[(runs["controller"] == kind) & (runs["status"] == "ok"), "run_id"]
        grid, med = (np.asarray(a, float) for a in _lines(fig, f"median-{kind}")
                     [f"median-{kind}"].get_data())
        # independent: each run interpolated onto the grid, the median over those present
        vals = np.full((len(ids), grid.size), np.nan)
        for i, rid in enumerate(ids):
            sub = ts[ts["run_id"] == rid].sort_values("t_min")
            md = sub["md_ft"].to_numpy()
            inside = (grid >= md[0]) & (grid <= md[-1])
            vals[i, inside] = np.interp(grid[inside], md, sub["plan_distance_ft"])
        assert np.all(np.isfinite(vals).sum(axis=0) >= MIN_SHARE * len(ids))
        np.testing.assert_allclose(med, np.nanmedian(vals, axis=0), rtol=1e-12, atol=1e-12)
    page = paths.html.read_text(encoding="utf-8")
    assert 'id="wellpath"' in page and "ECDF per controller" in page
    sec = wellpath_section(open_context(db, sid))
    ecdf = next(p.figure for p in sec.figures if p.figure.get_suptitle().startswith(
        "Distance to the plan per run"))
    for ax, col in zip(ecdf.axes[:2], ("max_plan_distance_ft", "final_plan_distance_ft"),
                       strict=True):
        got = {ln.get_label().split(" ")[0]: ln for ln in ax.get_lines()}
        for kind, lab in (("pi", "PI"), ("qbpi", "QBPI")):
            stored = runs.loc[(runs["controller"] == kind) & (runs["status"] == "ok"), col]
            x, y = (np.asarray(a, float) for a in got[lab].get_data())
            np.testing.assert_array_equal(x[1:], np.sort(stored.to_numpy(float)))
            np.testing.assert_allclose(y[1:], np.arange(1, len(stored) + 1) / len(stored))


def test_time_responses_follow_the_plan_reference(studies):
    db, sid, runs, defn, _ = studies["grid"]
    resp = read_responses(open_context(db, sid))
    assert resp.plan and "well plan" in resp.text
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist()).sort_values(
        ["run_id", "t_min"])
    f = resp.frame.sort_values(["run_id", "t_min"])
    ahead = ts["md_ft"].to_numpy() + LOOK_AHEAD_FT
    build = ahead < 500.0
    # on the build the plan's inclination rises linearly from 20 deg at 3 deg/100 ft
    np.testing.assert_allclose(f["r_inc_deg"].to_numpy()[build],
                               20.0 + BUILD_DEG_PER_100FT * ahead[build] / 100.0, atol=1e-9)
    np.testing.assert_allclose(f["r_inc_deg"].to_numpy()[~build], 35.0, atol=1e-9)
    np.testing.assert_allclose(f["r_azi_deg"], 90.0, atol=1e-9)


def test_reports_without_a_plan_show_no_well_path(studies, tmp_path):
    _, _, _, _, paths = studies["grid"]
    text = STUDIES["grid"].replace('name = "t-plan-grid"', 'name = "t-target"')
    i, j = text.index("[initial]"), text.index("[disturbance]")
    text = text[:i] + ('[initial]\ninc = "15 deg"\nazi = "15 deg"\n'
                       '[target]\ninc_offset = "0.015 rad"\nazi_offset = "0.015 rad"\n') + text[j:]
    tdb, tsid = run_text(tmp_path, "target", text)
    plain = build_report(tdb, tsid, tmp_path / "out").html.read_text(encoding="utf-8")
    assert 'id="wellpath"' not in plain and 'id="domains"' not in plain
    planned = paths.html.read_text(encoding="utf-8")
    assert 'id="wellpath"' in planned and 'id="wellpath-runs"' in planned


def test_offsets_from_the_plan_are_the_stored_distance_resolved(studies):
    """The high/low and left/right offsets drawn for each run: their root sum of squares is
    the kernel's stored distance to the plan (computed apart from the report, on the
    plan's arcs), and the view down the plan draws the same two offsets."""
    db, sid, runs, defn, _ = studies["grid"]
    data = read_wellpath(open_context(db, sid))
    fig = offset_figure(data)
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    high, right, down = (_lines(fig, "run-", i) for i in range(3))
    for rid, sub in ts.sort_values("t_min").groupby("run_id"):
        md, hs = (np.asarray(a, float) for a in high[f"run-{rid}"].get_data())
        _, rt = (np.asarray(a, float) for a in right[f"run-{rid}"].get_data())
        np.testing.assert_array_equal(md, sub["md_ft"].to_numpy())
        # 1e-6 ft: the distance on the arcs against the offsets in the frame at the
        # nearest point, both in float64 over 500 ft of hole
        np.testing.assert_allclose(np.hypot(hs, rt), sub["plan_distance_ft"], rtol=0,
                                   atol=1e-6)
        x, y = (np.asarray(a, float) for a in down[f"run-{rid}"].get_data())
        np.testing.assert_array_equal(x, rt)
        np.testing.assert_array_equal(y, hs)


def test_plan_view_marks_landmarks_depths_and_survey_stations(studies):
    """The build from the first station (20 deg, not vertical: no kick-off) ends at 500 ft;
    the survey stations are every SURVEY_FT from the start while the sensor (5 ft behind
    the bit) passed them, drawn at the run's recorded position there."""
    db, sid, runs, defn, _ = studies["grid"]
    data = read_wellpath(open_context(db, sid))
    assert [(lm.md_ft, lm.short) for lm in data.landmarks] == [(0.0, "SOB"), (500.0, "EOB")]
    fig = position_figure(data)
    texts = {t.get_text() for t in fig.axes[0].texts}
    assert "EOB 500 ft" in texts and "SOB 0 ft" in texts
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    for rid, sub in ts.sort_values("t_min").groupby("run_id"):
        st = data.stations[data.stations["run_id"] == rid]
        end = sub["md_ft"].max() - 5.0
        np.testing.assert_allclose(st["md_ft"], np.arange(0.0, end + 1e-9, SURVEY_FT),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(st["east_ft"], np.interp(st["md_ft"], sub["md_ft"],
                                                            sub["east_ft"]), rtol=1e-12)
    marks = {ln.get_gid() for ln in fig.axes[1].get_lines()}
    assert {"stations-pi", "stations-qbpi", "plan-md-ticks"} <= marks
    # at true scale: this hole spans more depth than displacement
    assert fig.axes[0].get_title() == "Vertical section (true scale)"


def test_vertical_exaggeration_only_where_a_lateral_would_flatten():
    assert vertical_exaggeration([0.0, 1000.0], [1000.0, 3000.0]) == 1.0
    # 3000 ft of lateral within 200 ft of TVD: x15 would square it, shown as x10
    assert vertical_exaggeration([0.0, 3000.0], [5000.0, 5200.0]) == 10.0
    assert vertical_exaggeration([0.0, 3000.0], [5000.0, 5500.0]) == 5.0


def test_responses_of_a_plan_study_are_over_measured_depth(studies):
    """Over MD the plan's reference is one curve for every run: on the build it is the
    plan's inclination at the bit + look-ahead, 20 deg + 3 deg/100 ft x (MD + 20 ft)."""
    db, sid, runs, defn, paths = studies["mc"]
    resp = read_responses(open_context(db, sid))
    assert resp.plan and not resp.per_run and resp.x_label == "measured depth [ft]"
    ref = resp.reference
    build = ref["x"] + LOOK_AHEAD_FT < 500.0
    np.testing.assert_allclose(ref.loc[build, "r_inc_deg"],
                               20.0 + BUILD_DEG_PER_100FT * (ref.loc[build, "x"]
                                                             + LOOK_AHEAD_FT) / 100.0,
                               atol=1e-9)
    # the envelopes are on a depth grid every 10 ft, each run's last record above it
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    f = resp.frame
    for rid, sub in list(f.groupby("run_id"))[:3]:
        rec = ts[ts["run_id"] == rid].sort_values("t_min")
        np.testing.assert_allclose(np.diff(sub["x"]), 10.0)
        at = np.searchsorted(rec["md_ft"].to_numpy(), sub["x"].to_numpy(), side="right") - 1
        np.testing.assert_allclose(sub["inc_deg"], np.degrees(rec["inc_rad"].to_numpy()[at]),
                                   rtol=1e-12)
    assert "Responses over measured depth" in paths.html.read_text(encoding="utf-8")


@pytest.mark.skipif(chromium() is None, reason="no Chromium on PATH")
@pytest.mark.parametrize("kind", ["grid", "mc"])
def test_plan_report_in_a_headless_browser(studies, kind):
    """The plan reports as a browser lays them out (no overflow, every image, no empty
    section): run by run with survey stations, and as envelopes."""
    _, sid, _, _, paths = studies[kind]
    check_report_page(paths.html, paths.n_figures, f"report-{sid}")


def test_guidance_section_compares_the_stored_distances(studies):
    """A study sweeping plan.guidance: the section's median curves are the medians of the
    stored distance to the plan of each (controller, guidance) group's runs on the grid,
    the position-guided runs end nearer the plan than the attitude-guided ones (started
    10 ft off it, attitude guidance never steers back), and a study with one guidance law
    has no such section."""
    db, sid, runs, defn, paths = studies["guided"]
    sec = guidance_section(open_context(db, sid))
    lines = {ln.get_gid(): ln for ln in sec.figures[0].figure.axes[0].get_lines()
             if ln.get_gid()}
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist())
    final = {}
    for kind in ("pi", "qbpi"):
        for law in ("attitude", "position"):
            grid, med = (np.asarray(a, float) for a in lines[f"guidance-{kind}-{law}"]
                         .get_data())
            ids = runs.loc[(runs["controller"] == kind) & (runs["guidance"] == law),
                           "run_id"]
            vals = [np.interp(grid, sub["md_ft"], sub["plan_distance_ft"])
                    for _, sub in ts[ts["run_id"].isin(ids)].sort_values("t_min")
                    .groupby("run_id")]
            np.testing.assert_allclose(med, np.median(vals, axis=0), rtol=1e-12, atol=1e-12)
            final[kind, law] = med[-1]
        assert final[kind, "position"] < 0.5 * final[kind, "attitude"]
    assert 'id="guidance"' in paths.html.read_text(encoding="utf-8")
    assert guidance_section(open_context(*studies["grid"][:2])) is None
