"""The figures of where the well is (drillctl.report.positions_figures) against closed
forms, and the report's section drawing what the database holds.

* The ellipse of a 2 x 2 covariance C at k sigma: every point has x^T C^-1 x = k^2, and its
  bounding box has half-widths k sqrt(C_xx), k sqrt(C_yy) (the support function of an
  ellipse).
* A view's covariance: VS = N cos a + E sin a gives var VS = c^2 C_NN + 2 c s C_NE +
  s^2 C_EE and cov(VS, V) = c C_NV + s C_EV, written out here.
* The share inside the k-sigma ellipse of a two-dimensional normal is the chi-square(2)
  probability 1 - exp(-k^2 / 2); 20,000 draws from a fixed seed agree within 4 binomial
  standard deviations (0.0024 each at k = 2).
* A stored Monte Carlo (8 HFM runs with drawn ISCWSA errors on a plan, a target zone and
  two offset wells): the section's figures draw the target zone at its centre and radius,
  the ellipses at k sigma of the model's covariance along the plan, the stored true and
  surveyed paths and separation factors of the runs drawn, and every run's stored survey
  error against the ellipse of its own last station.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_positioning_cli import OFFSET, SURVEY, write
from test_wellpath_cli import invoke
from tiny import tiny_scenario

from drillctl.report import positions_figures as PF
from drillctl.report.context import open_context
from drillctl.report.positions import SAMPLE_RUNS
from drillctl.report.sections.positions import positions_section
from drillctl.store import RunDatabase
from drillctl.wellpath.plan import resample
from drillctl.wellpath.uncertainty.propagation import station_covariance

C_NEV = np.array([[4.0, 1.2, -0.7], [1.2, 2.5, 0.4], [-0.7, 0.4, 1.5]])


def test_the_ellipse_is_the_k_sigma_contour():
    cov = np.array([[3.0, -1.1], [-1.1, 0.8]])
    pts = PF.ellipse_points(cov, 2.5, n=20001)
    q = np.einsum("ni,ij,nj->n", pts, np.linalg.inv(cov), pts)
    np.testing.assert_allclose(q, 2.5**2, rtol=1e-12)
    # the polygon's vertices are 2 pi / 20000 apart: the extremes within 1 - cos(pi/20000)
    np.testing.assert_allclose(pts.max(axis=0), 2.5 * np.sqrt(np.diag(cov)), rtol=2e-8)
    np.testing.assert_allclose(pts.min(axis=0), -2.5 * np.sqrt(np.diag(cov)), rtol=2e-8)


def test_a_views_covariance():
    a = math.radians(35.0)
    c, s = math.cos(a), math.sin(a)
    sec = PF.view_covariance(C_NEV, "section", a)
    want = [[c * c * 4.0 + 2 * c * s * 1.2 + s * s * 2.5, c * -0.7 + s * 0.4],
            [c * -0.7 + s * 0.4, 1.5]]
    np.testing.assert_allclose(sec, want, rtol=1e-14)
    np.testing.assert_array_equal(PF.view_covariance(C_NEV, "plan"), [[2.5, 1.2], [1.2, 4.0]])


def test_the_share_inside_is_the_chi_square_coverage():
    rng = np.random.default_rng(11)
    cov = np.array([[3.0, -1.1], [-1.1, 0.8]])
    pts = rng.multivariate_normal([0.0, 0.0], cov, 20_000)
    want = 1.0 - math.exp(-2.0)
    sd = math.sqrt(want * (1.0 - want) / len(pts))
    assert abs(PF.inside_share(pts, cov, 2.0) - want) < 4.0 * sd
    # each point against its own covariance: points scaled by f have f^2 C
    f = rng.uniform(0.5, 3.0, len(pts))
    assert PF.inside_share(pts * f[:, None], cov * (f**2)[:, None, None], 2.0) == \
        PF.inside_share(pts, cov, 2.0)


PLAN = """
[plan]
stations = [
  { md = "0 ft", inc = "25 deg", azi = "15 deg" },
  { md = "80 ft", inc = "25 deg", azi = "15 deg" },
  { md = "300 ft", inc = "35 deg", azi = "25 deg" },
]
"""


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """8 HFM runs (ROP 150-250 ft/hr) with drawn errors on a plan: (db, study id)."""
    tmp = tmp_path_factory.mktemp("positions")
    text = tiny_scenario("pos-plan", 7).replace('[study]\n', '[study]\nmodel = "hfm"\n', 1)
    text = text.replace('[initial]\ninc = "15 deg"\nazi = "15 deg"\n', '[initial]\nmd = "0 ft"\n')
    text = text.replace('[target]\ninc_offset = "0.015 rad"\nazi_offset = "0.015 rad"\n', PLAN)
    text += SURVEY.replace('declination = "-4 deg"\n', 'declination = "-4 deg"\ndraw = true\n')
    text += '\n[target_zone]\nmd = "150 ft"\nradius = "3 ft"\n' + OFFSET
    text += ('\n[montecarlo]\nsamples = 8\n[montecarlo.params]\n'
             '"tool.rop" = {low = "150 ft/hr", high = "250 ft/hr"}\n')
    db = tmp / "db"
    res = invoke("sweep", write(tmp, text), "--db", db, "--jobs", "1")
    assert res.exit_code == 0, res.output
    return RunDatabase(db), "pos-plan"


def _lines(fig, prefix: str, panel: int | None = None) -> dict:
    """gid -> line of the figure's lines whose gid starts with ``prefix`` (of one panel)."""
    axes = fig.axes if panel is None else [fig.axes[panel]]
    return {ln.get_gid(): ln for ax in axes for ln in ax.get_lines()
            if str(ln.get_gid()).startswith(prefix)}


def test_the_section_draws_what_is_stored(stored):
    db, sid = stored
    ctx = open_context(db, sid)
    runs, defn = ctx.runs(), ctx.definition
    section = positions_section(ctx)
    ellipses, spread, separation = (p.figure for p in section.figures)
    k = PF.ELLIPSE_K
    # the target zone: the plan's position at 150 ft MD, radius 3 ft, in both views
    plan = resample(defn.plan, 30.0)
    at = {c: np.interp(150.0, plan["md_ft"], plan[c]) for c in ("tvd_ft", "north_ft",
                                                                   "east_ft")}
    vs_azi = math.radians(25.0)
    vs = at["north_ft"] * math.cos(vs_azi) + at["east_ft"] * math.sin(vs_azi)
    zones = [p for ax in ellipses.axes for p in ax.patches if p.get_gid() == "target-zone"]
    np.testing.assert_allclose([z.get_center() for z in zones],
                               [(vs, at["tvd_ft"]), (at["east_ft"], at["north_ft"])],
                               atol=0.05)  # the plan between 30 ft stations: circular arcs
    assert [z.radius for z in zones] == [3.0, 3.0]
    # the ellipses along the plan: k sigma of the model's covariance at its stations
    cov = station_covariance(defn.base.survey.error_model, plan["md_ft"],
                             np.radians(plan["inc_deg"]), np.radians(plan["azi_deg"]),
                             plan["tvd_ft"])
    plan_view = _lines(ellipses, "ellipse-plan-")
    assert len(plan_view) >= 5
    for gid, ln in plan_view.items():
        j = int(gid.rsplit("-", 1)[1])
        x, y = ln.get_xdata(), ln.get_ydata()
        half = 0.5 * np.array([x.max() - x.min(), y.max() - y.min()])
        np.testing.assert_allclose(half, k * np.sqrt([cov[j, 1, 1], cov[j, 0, 0]]), rtol=2e-3)
    # true and surveyed paths: the stored time series of the runs the context samples
    drawn = ctx.sample(SAMPLE_RUNS)  # the context's fixed sample of runs to draw
    ts = db.read_timeseries(sid, run_ids=drawn["run_id"].tolist()).sort_values("t_min")
    true, surveyed = _lines(ellipses, "true-", 1), _lines(ellipses, "surveyed-", 1)
    assert len(true) == len(surveyed) == SAMPLE_RUNS
    for lines, col in ((true, "east_ft"), (surveyed, "surveyed_east_ft")):
        assert sorted(tuple(ln.get_xdata()) for ln in lines.values()) == \
            sorted(tuple(g[col]) for _, g in ts.groupby("run_id"))
    # every run's survey error against the ellipse of its own last station
    pts = np.concatenate([c.get_offsets() for ax in spread.axes for c in ax.collections
                          if str(c.get_gid()).startswith("errors-plan")])
    want = runs[["survey_error_east_ft", "survey_error_north_ft"]].to_numpy(float)
    np.testing.assert_array_equal(np.sort(pts, axis=0), np.sort(want, axis=0))
    assert "inside their own ellipse" in spread.axes[0].get_title()
    # the separation factor over depth: the stored one
    sf = _lines(separation, "separation-")
    got = sorted(tuple(ln.get_ydata()) for gid, ln in sf.items() if gid != "separation-limit")
    assert got == sorted(tuple(g["separation_factor"]) for _, g in ts.groupby("run_id"))
