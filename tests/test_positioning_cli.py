"""Survey positions, target zone and offset wells through the command line: every bad input
as exit 2 with one message naming file, line and key (nothing written), and a sweep that
stores the new columns and time series, read back by the report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from test_wellpath_cli import invoke, one_error_line
from tiny import tiny_scenario

from drillctl import schema
from drillctl.report.context import open_context
from drillctl.report.sections.positions import positions_section
from drillctl.store import RunDatabase

SURVEY = """
[survey]
interval = "30 ft"
inc_noise = "0.05 deg"
azi_noise = "0.2 deg"

[survey.error_model]
model = "ISCWSA MWD Rev4"
latitude = "60 deg"
b_total = "50000 nT"
dip = "72 deg"
declination = "-4 deg"
"""
ZONE = """
[target_zone]
tvd = "150 ft"
north = "40 ft"
east = "10 ft"
radius = "25 ft"
"""
OFFSET = """
[[offset_wells]]
name = "A-1"
stations = [
  { md = "0 ft", inc = "0 deg", azi = "0 deg" },
  { md = "400 ft", inc = "20 deg", azi = "20 deg" },
]
tie_in = { md = "0 ft", tvd = "0 ft", north = "30 ft", east = "-20 ft" }
hole_diameter = "8.5 in"

[[offset_wells]]
name = "B-2"
stations = [
  { md = "0 ft", inc = "0 deg", azi = "0 deg" },
  { md = "500 ft", inc = "10 deg", azi = "200 deg" },
]
tie_in = { md = "0 ft", tvd = "0 ft", north = "-60 ft", east = "40 ft" }

[offset_wells.error_model]
model = "ISCWSA MWD Rev5.11"
latitude = "60 deg"
b_total = "50000 nT"
dip = "72 deg"
declination = "-4 deg"
"""


def scenario(name: str = "pos", seed: int = 3) -> str:
    return (tiny_scenario(name, seed).replace('inc = "15 deg"', 'inc = "25 deg"')
            + SURVEY + ZONE + OFFSET)


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


#: case -> (text replaced, its replacement (the last occurrence of the text), the line the
#: message names (the last line holding this), the message after "file:line: ")
BAD = {
    "draw without stations": (
        SURVEY, SURVEY.replace('interval = "30 ft"\ninc_noise = "0.05 deg"\n'
                               'azi_noise = "0.2 deg"\n', "") + "draw = true\n",
        "draw = true",
        "survey.error_model.draw: draw = true draws the errors into survey stations"),
    "radius zero": ('radius = "25 ft"', 'radius = "0 ft"', "radius =",
                    "target_zone.radius: expected a positive value"),
    "radius negative": ('radius = "25 ft"', 'radius = "-3 m"', "radius =",
                        "target_zone.radius: expected a positive value"),
    "radius missing": ('radius = "25 ft"\n', "", "[target_zone]",
                       "target_zone.radius: missing"),
    "centre incomplete": ('north = "40 ft"\n', "", "[target_zone]",
                          "target_zone.north: missing"),
    "centre by depth without a plan": ('tvd = "150 ft"\nnorth = "40 ft"\neast = "10 ft"\n',
                                       'md = "120 ft"\n', 'md = "120 ft"',
                                       "target_zone.md: a centre given by measured depth is "
                                       "the plan's position there"),
    "both centres": ('tvd = "150 ft"', 'tvd = "150 ft"\nmd = "100 ft"', 'tvd = "150 ft"',
                     "target_zone.tvd: give the centre as target_zone.md"),
    "zone radius bare number": ('radius = "25 ft"', "radius = 25", "radius =",
                                "target_zone.radius: a bare number"),
    "offset unknown key": ('hole_diameter = "8.5 in"', 'hole_diamter = "8.5 in"',
                           "hole_diamter", "offset_wells[0].hole_diamter: unknown key; did "
                           "you mean 'hole_diameter'?"),
    "offset bad dip": ('dip = "72 deg"', 'dip = "90 deg"', 'dip = "90 deg"',
                       "offset_wells[1].error_model.dip: 90 deg is outside (-90, 90)"),
    "offset station order": ('{ md = "500 ft", inc = "10 deg", azi = "200 deg" }',
                             '{ md = "0 ft", inc = "10 deg", azi = "200 deg" }',
                             '{ md = "0 ft", inc = "10 deg"',
                             "offset_wells[1].stations[1].md: measured depth 0 ft does not "
                             "increase strictly"),
    "offset hole diameter unit": ('hole_diameter = "8.5 in"', 'hole_diameter = "8.5 deg"',
                                  "hole_diameter =", "offset_wells[0].hole_diameter: "
                                  "'8.5 deg' has dimension"),
    "offsets without error model": (SURVEY, SURVEY.split("[survey.error_model]")[0],
                                    "[[offset_wells]]", "offset_wells: the separation "
                                    "factor needs the run's survey stations and their error "
                                    "model"),
}


def _bad(case: str) -> tuple[str, int, str]:
    """The scenario with a case's change (at the text's last occurrence: the offset well
    B-2's header comes after the run's), the line its message names, the message."""
    old, new, marker, message = BAD[case]
    text = scenario()
    assert old in text, old
    head, _, tail = text.rpartition(old)
    text = head + new + tail
    lines = text.splitlines()
    hits = [i for i, ln in enumerate(lines, 1) if marker in ln]
    line = hits[0] if marker.startswith("[[") else hits[-1]
    return text, line, message


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exits_2_naming_file_line_and_key(tmp_path, case):
    text, line, message = _bad(case)
    path = write(tmp_path, text)
    one_error_line(invoke("simulate", path), f"{path}:{line}: {message}")
    db = tmp_path / "db"
    res = invoke("sweep", path, "--db", db)
    one_error_line(res, f"{path}:{line}: {message}")
    assert not db.exists()  # nothing written


def test_a_sweep_stores_the_positions_and_the_report_reads_them(tmp_path):
    """Three runs (ROP 150, 200, 250 ft/hr): every new column has a value, the time series
    carry the known position and the separation factor, the stored row is the value
    ``simulate --json`` gives the same run, and the report's section counts them."""
    text = scenario("pos-sweep", 5) + """
[sweep]
"tool.rop" = ["150 ft/hr", "200 ft/hr", "250 ft/hr"]
"""
    path = write(tmp_path, text)
    db = tmp_path / "db"
    res = invoke("sweep", path, "--db", db, "--jobs", "1")
    assert res.exit_code == 0, res.output
    runs = RunDatabase(db).read_runs("pos-sweep").sort_values("rop_ft_per_hr")
    assert len(runs) == 3
    for c in schema.POSITIONS:
        if c.name in ("surveyed_max_plan_distance_ft", "surveyed_final_plan_distance_ft",
                      "surveyed_max_dls_deg_per_100ft", "surveyed_unwanted_curvature_deg",
                      "surveyed_unwanted_curvature_pct_of_plan"):
            assert runs[c.name].isna().all(), c.name  # no plan
            continue
        assert runs[c.name].notna().all(), c.name
    assert set(runs["min_separation_offset"]) <= {"A-1", "B-2"}
    assert (runs["survey_error_model"] == "ISCWSA MWD Rev4").all()
    assert (runs["target_zone_radius_ft"] == 25.0).all()
    assert (runs["survey_errors_drawn"] == False).all()  # noqa: E712 - a stored flag
    np.testing.assert_allclose(runs["final_md_ft"], runs["rop_ft_per_hr"] * 50.0 / 60.0,
                               rtol=1e-12)
    ts = pd.read_parquet(db / "timeseries")
    for c in ("surveyed_tvd_ft", "surveyed_north_ft", "surveyed_east_ft",
              "separation_factor"):
        assert ts[c].notna().all(), c
    row = runs[runs["rop_ft_per_hr"] == 200.0].iloc[0]
    one = invoke("simulate", write(tmp_path, scenario("pos-sweep", int(row["seed"])),
                                   "one.toml"), "--json")  # the run's own seed
    met = json.loads(one.stdout)["metrics"]
    for c in ("survey_error_north_ft", "target_zone_probability", "min_separation_factor"):
        assert row[c] == met[c], c
    # the report's section: its tables count the stored runs; without a plan the
    # ellipses are along the first drawn run's hole (stations every 30 ft from its start),
    # no error spread without drawn errors
    section = positions_section(open_context(RunDatabase(db), "pos-sweep"))
    zone, sep = (t.frame for t in section.tables)
    assert zone["through the zone (true hole)"].sum() == runs["target_zone_hit"].sum()
    assert sep["min separation factor [-]"].min() == runs["min_separation_factor"].min()
    figs = section.figures
    assert [p.caption.split(" ")[0] for p in figs] == ["The", "ISCWSA"]
    first = runs.sort_values("point_index").iloc[0]
    ref = next(ln for ln in figs[0].figure.axes[1].get_lines() if ln.get_gid() == "reference")
    hole = ts[ts["run_id"] == first["run_id"]].sort_values("t_min")
    np.testing.assert_allclose(ref.get_ydata(), np.interp(
        hole["md_ft"].iloc[0] + 30.0 * np.arange(ref.get_ydata().size), hole["md_ft"],
        hole["north_ft"]), atol=1e-3)  # minimum curvature vs linear between 1 min records


def test_draw_is_read_with_the_hfm(tmp_path):
    from drillctl.spec import load_scenario

    text = scenario().replace('declination = "-4 deg"\n\n[target_zone]',
                              'declination = "-4 deg"\ndraw = true\n\n[target_zone]')
    text = text.replace('[study]\n', '[study]\nmodel = "hfm"\n', 1)
    scen = load_scenario(write(tmp_path, text))[0]
    assert scen.survey.draw_errors and scen.survey.error_model.model == "ISCWSA MWD Rev4"
