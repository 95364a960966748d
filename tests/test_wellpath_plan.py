"""[plan] reading (inline stations, CSV, tie-in, look-ahead), the plan at any depth,
resampling, and every bad input named by file, station (or CSV line) and key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillctl.errors import SpecError
from drillctl.spec.sections import read_plan
from drillctl.spec.source import Context, Source
from drillctl.wellpath import plan as P

R = math.radians


def err(key, msg):
    return SpecError(msg, file="t.toml", key=key)


def parse(body, tmp_path=None, text=""):
    """A ``[plan]`` read as a file's: its stations by wellpath.plan, its declared settings
    (look_ahead) by the spec."""
    name = str((tmp_path or "") and tmp_path / "t.toml") or "t.toml"
    return read_plan(Context(Source(name, text), set()), {"plan": body})


STATIONS = [{"md": "0 ft", "inc": "0 deg", "azi": "75 deg"},
            {"md": "1500 ft", "inc": "0 deg", "azi": "75 deg"},
            {"md": "2500 ft", "inc": "35 deg", "azi": "75 deg"},
            {"md": "3500 ft", "inc": "35 deg", "azi": "75 deg"}]


def test_inline_stations_in_feet_and_metres_agree():
    ft = parse({"stations": STATIONS})
    m = parse({"stations": [{"md": f"{float(s['md'].split()[0]) * 0.3048} m",
                             "inc": s["inc"], "azi": s["azi"]} for s in STATIONS]})
    np.testing.assert_allclose(m.md_ft, ft.md_ft, rtol=1e-14)
    assert ft.md_ft == (0.0, 1500.0, 2500.0, 3500.0)
    assert ft.inc_rad[2] == pytest.approx(R(35.0))


def test_csv_with_units_equals_inline(tmp_path):
    (tmp_path / "plan.csv").write_text(
        "md,inc,azi,comment\n0,0,75,surface\n457.2,0,75,kop\n\n762,35,75,eob\n1066.8,35,75,\n")
    csv = parse({"file": "plan.csv", "units": {"md": "m", "inc": "deg", "azi": "deg"}},
                tmp_path)
    inline = parse({"stations": STATIONS})
    np.testing.assert_allclose(csv.md_ft, inline.md_ft, rtol=1e-12)
    np.testing.assert_allclose(csv.inc_rad, inline.inc_rad, rtol=1e-14)


def test_build_section_position_and_resampling_against_the_closed_form():
    plan = parse({"stations": STATIONS, "tie_in": {"md": "0 ft", "tvd": "30 ft"}})
    kappa = R(35.0) / 1000.0
    r = 1.0 / kappa
    out = P.resample(plan, 100.0)
    assert tuple(out) == P.RESAMPLE_COLUMNS
    np.testing.assert_allclose(out["md_ft"], np.arange(0.0, 3501.0, 100.0))
    md = out["md_ft"]
    build = (md >= 1500.0) & (md <= 2500.0)
    inc = kappa * (md[build] - 1500.0)
    np.testing.assert_allclose(out["inc_deg"][build], np.degrees(inc), atol=1e-12)
    np.testing.assert_allclose(out["tvd_ft"][build], 30.0 + 1500.0 + r * np.sin(inc),
                               atol=1e-8)
    horiz = r * (1.0 - np.cos(inc))
    np.testing.assert_allclose(out["east_ft"][build], horiz * math.sin(R(75.0)), atol=1e-8)
    dls = out["dls_deg_per_100ft"]
    np.testing.assert_allclose(dls[(md >= 1500.0) & (md < 2500.0)], 3.5, rtol=1e-12)
    np.testing.assert_array_equal(dls[md < 1500.0], 0.0)
    np.testing.assert_allclose(dls[md >= 2500.0], 0.0, atol=1e-12)


def test_resampling_keeps_the_last_station():
    plan = parse({"stations": STATIONS[:3]})
    md = P.resample(plan, 300.0)["md_ft"]
    np.testing.assert_allclose(md, [0, 300, 600, 900, 1200, 1500, 1800, 2100, 2400, 2500])


def test_tie_in_moves_the_plan_and_look_ahead_reads_ahead():
    plan = parse({"stations": STATIONS, "tie_in": {"md": "1500 ft", "tvd": "1000 ft",
                                                   "north": "5 ft", "east": "-2 ft"},
                  "look_ahead": "100 ft"})
    _, _, pos = P.plan_at(plan, [1500.0, 0.0])
    np.testing.assert_allclose(pos, [[1000.0, 5.0, -2.0], [-500.0, 5.0, -2.0]], atol=1e-9)
    inc, _ = P.reference_attitude(plan, [1500.0])
    assert inc[0] == pytest.approx(R(3.5))  # 100 ft into the 3.5 deg/100 ft build


def test_beyond_the_last_station_the_plan_holds():
    plan = parse({"stations": STATIONS})
    inc, azi, pos = P.plan_at(plan, [3500.0, 3600.0])
    assert inc[1] == pytest.approx(R(35.0)) and azi[1] == pytest.approx(R(75.0))
    assert pos[1, 0] - pos[0, 0] == pytest.approx(100.0 * math.cos(R(35.0)))


def _station(i, **kw):
    st = [dict(s) for s in STATIONS]
    st[i].update(kw)
    return st


BAD_INLINE = {
    "non-increasing md": ({"stations": _station(2, md="1500 ft")}, "plan.stations[2].md",
                          "does not increase strictly"),
    "one station": ({"stations": STATIONS[:1]}, "plan.stations", "at least two stations"),
    "inc above 180": ({"stations": _station(3, inc="181 deg")}, "plan.stations[3].inc",
                      "outside [0, 180] deg"),
    "negative inc": ({"stations": _station(1, inc="-1 deg")}, "plan.stations[1].inc",
                     "outside [0, 180] deg"),
    "missing unit": ({"stations": _station(1, md=1500)}, "plan.stations[1].md", "no unit"),
    "missing key": ({"stations": [{"md": "0 ft", "inc": "0 deg"}, STATIONS[1]]},
                    "plan.stations[0].azi", "missing"),
    "wrong dimension": ({"stations": _station(2, azi="75 ft")}, "plan.stations[2].azi",
                        "dimension"),
    "unknown station key": ({"stations": _station(0, tvd="0 ft")}, "plan.stations[0].tvd",
                            "unknown key"),
    "both sources": ({"stations": STATIONS, "file": "p.csv"}, "plan.file", "not both"),
    "no source": ({"look_ahead": "10 ft"}, "plan", "missing plan.stations"),
    "unknown plan key": ({"stations": STATIONS, "lookahead": "1 ft"}, "plan.lookahead",
                         "unknown key"),
    "tie-in outside": ({"stations": STATIONS, "tie_in": {"md": "4000 ft"}}, "plan.tie_in.md",
                       "outside"),
    "negative look-ahead": ({"stations": STATIONS, "look_ahead": "-5 ft"}, "plan.look_ahead",
                            "non-negative"),
    "reversal": ({"stations": [STATIONS[0], {"md": "100 ft", "inc": "180 deg",
                                             "azi": "0 deg"}]}, "plan.stations[1].inc",
                 "reverses"),
}


@pytest.mark.parametrize("case", list(BAD_INLINE), ids=list(BAD_INLINE))
def test_bad_inline_plans(case):
    body, key, text = BAD_INLINE[case]
    with pytest.raises(SpecError) as exc:
        parse(body)
    assert exc.value.key == key
    assert text in exc.value.message
    assert exc.value.file == "t.toml"


def test_station_errors_carry_the_station_line():
    text = ('[plan]\nstations = [\n  { md = "0 ft", inc = "0 deg", azi = "0 deg" },\n'
            '  { md = "0 ft", inc = "5 deg", azi = "0 deg" },\n]\n')
    body = {"stations": [{"md": "0 ft", "inc": "0 deg", "azi": "0 deg"},
                         {"md": "0 ft", "inc": "5 deg", "azi": "0 deg"}]}
    with pytest.raises(SpecError) as exc:
        P.plan_from_raw(body, err, "t.toml", text)
    assert exc.value.line == 4
    assert str(exc.value).startswith("t.toml:4: plan.stations[1].md: ")


UNITS = {"md": "ft", "inc": "deg", "azi": "deg"}
BAD_CSV = {
    "missing column": ("md,inc\n0,0\n100,1\n", UNITS, 1, "azi", "missing column 'azi'"),
    "bad value": ("md,inc,azi\n0,0,0\n100,x,0\n", UNITS, 3, "inc", "expected a number"),
    "empty cell": ("md,inc,azi\n0,0,0\n100,,0\n", UNITS, 3, "inc", "expected a number"),
    "short row": ("md,inc,azi\n0,0,0\n100,1\n", UNITS, 3, "azi", "expected a number"),
    "non-increasing": ("md,inc,azi\n0,0,0\n100,1,0\n100,2,0\n", UNITS, 4, "md",
                       "does not increase"),
    "inc range": ("md,inc,azi\n0,0,0\n100,190,0\n", UNITS, 3, "inc", "outside [0, 180]"),
    "one row": ("md,inc,azi\n0,0,0\n", UNITS, None, None, "at least two stations"),
    "empty file": ("", UNITS, 1, None, "empty file"),
}


@pytest.mark.parametrize("case", list(BAD_CSV), ids=list(BAD_CSV))
def test_bad_csv_plans(tmp_path, case):
    content, units, line, key, text = BAD_CSV[case]
    (tmp_path / "p.csv").write_text(content)
    with pytest.raises(SpecError) as exc:
        parse({"file": "p.csv", "units": units}, tmp_path)
    assert exc.value.file == str(tmp_path / "p.csv")
    assert exc.value.line == line
    assert exc.value.key == key
    assert text in exc.value.message


BAD_UNITS = {
    "no units": (None, "plan.units", "missing"),
    "missing unit": ({"md": "ft", "inc": "deg"}, "plan.units.azi", "missing"),
    "wrong kind": ({"md": "deg", "inc": "deg", "azi": "deg"}, "plan.units.md", "dimension"),
    "a number": ({"md": "1 ft", "inc": "deg", "azi": "deg"}, "plan.units.md", "unit name"),
    "unknown column": ({"md": "ft", "inc": "deg", "azi": "deg", "tvd": "ft"},
                       "plan.units.tvd", "unknown column"),
}


@pytest.mark.parametrize("case", list(BAD_UNITS), ids=list(BAD_UNITS))
def test_bad_csv_units(tmp_path, case):
    units, key, text = BAD_UNITS[case]
    (tmp_path / "p.csv").write_text("md,inc,azi\n0,0,0\n100,1,0\n")
    body = {"file": "p.csv"} | ({"units": units} if units is not None else {})
    with pytest.raises(SpecError) as exc:
        parse(body, tmp_path)
    assert exc.value.key == key
    assert text in exc.value.message


def test_missing_csv_file(tmp_path):
    with pytest.raises(SpecError) as exc:
        parse({"file": "nope.csv", "units": UNITS}, tmp_path)
    assert exc.value.key == "plan.file" and "no such file" in exc.value.message
