"""Study reports of depth-domain and Smith-predictor studies: figures against stored data.

Tiny LFM studies: ROP x controller.domain x controller.kind (12 runs, time series of every
run) and delay x controller.predictor (4 runs, no time series).  The margin figures'
points must be the stored margins of the runs table, the attitude-vs-depth curves the
stored time series; a study that sweeps neither key shows no such section.
"""

from __future__ import annotations

import numpy as np
import pytest
from browser import check_report_page, chromium
from reportstudies import run_text, swept_reports

from drillctl.report import open_context, read_definition, with_design_columns
from drillctl.report.domains import (
    MARGIN_PANELS,
    attitude_figure,
    domain_keys,
    domain_section,
    margin_axis,
    margin_figure,
)

BASE = """
[solver]
duration = "120 min"
step = "0.05 min"
record_every = "1 min"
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
[disturbance]
drop_rate = "1 deg/100ft"
turn_rate = "0.5 deg/100ft"
"""

STUDIES = {
    "rop": '[study]\nname = "t-rop"\nseed = 3\n' + BASE + """
[controller]
kpi = 0.15
kpa = 0.13
[sweep]
tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]
controller.domain = ["time", "depth"]
controller.kind = ["pi", "qbpi"]
""",
    "smith": '[study]\nname = "t-smith"\nseed = 5\n' + BASE + """
[controller]
kind = "pi"
gain_basis = "per-a"
kpi = 0.15
kii = "0.01 /min"
kpa = 0.13
kia = "0.01 /min"
[sweep]
tool.delay = ["1 min", "4 min"]
controller.predictor = ["none", "smith"]
[storage]
timeseries = "none"
""",
}



@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    return swept_reports(tmp_path_factory.mktemp("domains"), STUDIES)


def _check_margin_points(fig, runs, x, keys):
    """Every line of the margin figure is one group's stored margins over ``x``."""
    rows = [r for r in MARGIN_PANELS if all(c in runs for c, _, _ in r)]
    axes = np.asarray(fig.axes).reshape(len(rows), 2)
    n_lines = 0
    for r, row in enumerate(rows):
        for c, (col, _, _) in enumerate(row):
            lines = {ln.get_gid(): ln for ln in axes[r, c].get_lines()}
            for key_vals, sub in runs.groupby([*keys, "controller"]):
                got = lines[f"{col}|{key_vals}"]
                sub = sub.sort_values(x)
                xs, ys = (np.asarray(a, float) for a in got.get_data())
                # one run per point: the median is the stored value itself
                np.testing.assert_array_equal(xs, sub[x].to_numpy(float))
                np.testing.assert_array_equal(ys, sub[col].to_numpy(float))
                n_lines += 1
            unit = col.rsplit("_", 1)[-1]
            xs, ys = (np.asarray(a, float) for a in lines[f"own-delay-{unit}"].get_data())
            # the delay in minutes, or as a length of hole: tau V_rop (ft/hr over 60)
            own = runs["delay_min"] * (1.0 if unit == "min" else runs["rop_ft_per_hr"] / 60.0)
            ref = own.groupby(runs[x]).median()
            np.testing.assert_allclose(ys, ref.to_numpy(float), rtol=1e-12)
    return n_lines


def test_margins_over_rop_are_the_stored_margins(studies):
    db, sid, runs, defn, paths = studies["rop"]
    keys = domain_keys(runs)
    assert keys == ["controller.domain"]
    assert margin_axis(runs, defn) == ("rop_ft_per_hr", "ft/hr")
    fig = margin_figure(runs, "rop_ft_per_hr", "ROP [ft/hr]", keys)
    assert _check_margin_points(fig, runs, "rop_ft_per_hr", keys) == 4 * 4
    # the invariance the figure is there to show: a depth-domain loop's margin in feet is
    # the same at every ROP, a time-domain loop's is not (stored columns, ROP x 3)
    for dom, flat in (("depth", True), ("time", False)):
        ft = runs.loc[runs["controller.domain"] == dom].groupby("controller")[
            "inc_delay_margin_ft"]
        spread = (ft.max() - ft.min()) / ft.median()
        assert bool((spread < 1e-6).all()) is flat
    assert 'id="domains"' in paths.html.read_text(encoding="utf-8")


def test_attitude_over_depth_is_the_stored_time_series(studies):
    db, sid, runs, defn, _ = studies["rop"]
    ts = db.read_timeseries(sid, run_ids=runs["run_id"].tolist()).sort_values(
        ["run_id", "t_min"])
    fig = attitude_figure(ts, runs, domain_keys(runs))
    lines = {ln.get_gid(): ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid()}
    assert len(lines) == 2 * len(runs)
    for rid, sub in ts.groupby("run_id"):
        for ch in ("inc", "azi"):
            md, deg = (np.asarray(a, float) for a in lines[f"run-{rid}-{ch}"].get_data())
            np.testing.assert_array_equal(md, sub["md_ft"].to_numpy())
            np.testing.assert_allclose(deg, np.degrees(sub[f"{ch}_rad"].to_numpy()),
                                       rtol=1e-15)
    # 120 min at 100/200/300 ft/hr: 200, 400 and 600 ft of hole
    ends = ts.groupby("run_id")["md_ft"].max()
    rop = runs.set_index("run_id")["rop_ft_per_hr"]
    np.testing.assert_allclose(ends.to_numpy(), rop.reindex(ends.index).to_numpy() * 2.0,
                               rtol=1e-9)


def test_predictor_margins_are_drawn_over_the_swept_delay(studies):
    db, sid, runs, defn, paths = studies["smith"]
    keys = domain_keys(runs)
    assert keys == ["controller.predictor"]
    assert margin_axis(runs, defn) == ("tool.delay", "min")
    sec = domain_section(open_context(db, sid))
    assert len(sec.figures) == 1  # no time series stored: no attitude figure
    assert _check_margin_points(sec.figures[0].figure, runs, "tool.delay", keys) == 4 * 2


def test_a_study_without_domain_or_predictor_shows_no_domain_section(tmp_path):
    db, sid = run_text(tmp_path, "plain", '[study]\nname = "t-plain"\nseed = 1\n' + BASE + """
[sweep]
tool.rop = ["100 ft/hr", "200 ft/hr"]
""")
    runs = db.read_runs(sid)
    defn = read_definition(db.read_study(sid), runs)
    runs = with_design_columns(runs, defn)
    assert domain_keys(runs) == []
    assert domain_section(open_context(db, sid)) is None


@pytest.mark.skipif(chromium() is None, reason="no Chromium on PATH")
def test_domain_report_in_a_headless_browser(studies):
    _, sid, _, _, paths = studies["rop"]
    check_report_page(paths.html, paths.n_figures, f"report-{sid}")
