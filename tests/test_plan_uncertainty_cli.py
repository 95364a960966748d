"""``drillctl plan`` with ``[survey.error_model]``: the listing's uncertainty columns against
the library, the table, every bad header as exit 2 with one message naming file, line and
key (nothing on stdout), and a scenario file that carries the section."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_wellpath_cli import PLAN, invoke, one_error_line
from tiny import tiny_scenario

from drillctl.wellpath import plan as wp
from drillctl.wellpath.uncertainty.propagation import ErrorModel, station_covariance

FT = 0.3048

HEADER = """
[survey.error_model]
model = "ISCWSA MWD Rev5.11"
latitude = "60 deg"
b_total = "50000 nT"
dip = "72 deg"
declination = "-4 deg"
"""
UNCERTAINTY_KEYS = {"sigma_north_ft", "sigma_east_ft", "sigma_tvd_ft", "cov_nev_ft2",
                    "semi_axes_ft", "semi_axis_directions_nev", "semi_axis_directions_hla",
                    "sigma_high_side_ft", "sigma_lateral_ft", "sigma_along_hole_ft"}


def write(tmp_path, text, name="p.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_json_carries_the_library_covariance(tmp_path):
    p = write(tmp_path, PLAN + HEADER)
    rows = json.loads(invoke("plan", p, "--json", "--step", "95 ft").stdout)["stations"]
    assert UNCERTAINTY_KEYS <= set(rows[0])
    md = np.array([r["md_ft"] for r in rows])
    inc = np.radians([r["inc_deg"] for r in rows])
    azi = np.radians([r["azi_deg"] for r in rows])
    tvd = np.array([r["tvd_ft"] for r in rows])
    em = ErrorModel("ISCWSA MWD Rev5.11", math.radians(60), 50000.0, math.radians(72),
                    math.radians(-4))
    cov = station_covariance(em, md, inc, azi, tvd)
    got = np.array([r["cov_nev_ft2"] for r in rows])
    np.testing.assert_allclose(got, cov, rtol=1e-12, atol=1e-12 * cov.max())
    last = rows[-1]
    assert last["sigma_tvd_ft"] == pytest.approx(math.sqrt(cov[-1, 2, 2]), rel=1e-12)
    axes = np.array(last["semi_axes_ft"])
    assert np.all(np.diff(axes) <= 0) and axes[0] ** 2 == pytest.approx(
        np.linalg.eigvalsh(cov[-1])[-1], rel=1e-9)
    hla = [last["sigma_high_side_ft"], last["sigma_lateral_ft"], last["sigma_along_hole_ft"]]
    assert sum(h * h for h in hla) == pytest.approx(np.trace(cov[-1]), rel=1e-12)
    assert rows[0]["sigma_north_ft"] == 0.0  # the tie-in


def test_table_shows_the_sigmas_and_a_plain_plan_has_none(tmp_path):
    res = invoke("plan", write(tmp_path, PLAN + HEADER))
    assert res.exit_code == 0, res.output
    assert "sigma_north_ft" in res.stdout and "ISCWSA MWD Rev5.11" in res.stdout
    plain = json.loads(invoke("plan", write(tmp_path, PLAN, "q.toml"), "--json").stdout)
    assert not UNCERTAINTY_KEYS & set(plain["stations"][0])


BAD = {
    "unknown model": ('model = "ISCWSA MWD Rev5.11"', 'model = "MWD Rev9"',
                      ":11: survey.error_model.model: expected one of 'ISCWSA MWD Rev4', "
                      "'ISCWSA MWD Rev5.11', got 'MWD Rev9'"),
    "missing b_total": ('b_total = "50000 nT"\n', "",
                        "survey.error_model.b_total: missing"),
    "wrong dimension": ('b_total = "50000 nT"', 'b_total = "50000 m"',
                        ":13: survey.error_model.b_total: '50000 m' has dimension [length]"),
    "latitude": ('latitude = "60 deg"', 'latitude = "95 deg"',
                 ":12: survey.error_model.latitude: 95 deg is outside [-90, 90] deg"),
    "bare number": ('dip = "72 deg"', "dip = 72",
                    ":14: survey.error_model.dip: a bare number"),
    "unknown key": ('dip = "72 deg"', 'dip = "72 deg"\ndeclinaton = "1 deg"',
                    "survey.error_model.declinaton: unknown key; did you mean 'declination'?"),
    "gravity unit": ('dip = "72 deg"', 'dip = "72 deg"\ngravity = "9.8 m/s"',
                     "survey.error_model.gravity: '9.8 m/s' has dimension"),
    "dip 90": ('dip = "72 deg"', 'dip = "90 deg"', "survey.error_model.dip: 90 deg is outside"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_headers_exit_2(tmp_path, case):
    old, new, message = BAD[case]
    text = PLAN + HEADER.replace(old, new)
    res = invoke("plan", write(tmp_path, text), "--json")
    one_error_line(res, message)
    assert res.stdout == ""


def test_a_scenario_with_an_error_model_runs_and_a_bad_one_exits_2(tmp_path):
    """The section is validated wherever the file is read; this round the kernels do not
    draw it, so the run is the run without it."""
    base = tiny_scenario("em", 3)
    ok = write(tmp_path, base + HEADER, "ok.toml")
    a = json.loads(invoke("simulate", ok, "--json").stdout)
    b = json.loads(invoke("simulate", write(tmp_path, base, "plain.toml"), "--json").stdout)
    assert a["metrics"] == b["metrics"]
    bad = write(tmp_path, base + HEADER.replace('"60 deg"', '"-91 deg"'), "bad.toml")
    one_error_line(invoke("simulate", bad), "bad.toml:", "survey.error_model.latitude")


def test_listing_matches_resample(tmp_path):
    """The plan's own columns are unchanged by the error model."""
    with_em = json.loads(invoke("plan", write(tmp_path, PLAN + HEADER), "--json").stdout)
    plan = wp.WellPlan((0.0, 1500.0, 2500.0, 3000.0),
                       tuple(map(math.radians, (0.0, 0.0, 35.0, 35.0))), (math.radians(75),) * 4)
    cols = wp.resample(plan, 100.0)
    for c in wp.RESAMPLE_COLUMNS:
        np.testing.assert_allclose([r[c] for r in with_em["stations"]], cols[c], rtol=1e-12,
                                   atol=1e-9)
