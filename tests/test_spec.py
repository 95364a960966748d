"""Black-box tests of the spec loader (drillctl.spec): units, keys, errors, ``--set``.

Reference values are computed here independently of pint: 1 ft = 0.3048 m exactly,
1 deg = pi/180 rad, 1 hr = 60 min.  Comparisons use ``rel=1e-15``: a converted value may
differ from the hand computation by the rounding of the conversion factor (a few ulp,
2.2e-16 each), nothing more.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from drillctl.errors import SpecError
from drillctl.spec import SCHEMA, load_scenario, parse_set_options, parse_set_value

FT = 0.3048  # m, exact
DEG = math.pi / 180.0
REL = 1e-15

BASE = {
    "study": {"name": "t", "seed": 1},
    "solver": {"duration": "50 min", "step": "0.05 min", "record_every": "1 min"},
    "tool": {"kdls": "8 deg/100ft", "rop": "200 ft/hr", "sensor_offset": "14.997 ft"},
    "initial": {"inc": "15 deg", "azi": "15 deg"},
    "target": {"inc_offset": "0.015 rad", "azi_offset": "0.015 rad"},
    "controller": {"kind": "qbpi", "kpi": 0.15, "kii": "0.01 /min", "kpa": 0.13,
                   "kia": "0.01 /min"},
}


def toml_value(v) -> str:
    """A TOML inline value (strings as JSON strings, which TOML basic strings accept)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_text(doc: dict) -> str:
    lines = []
    for section, body in doc.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in body.items()]
        lines.append("")
    return "\n".join(lines)


def with_keys(changes: dict[str, object], drop: tuple[str, ...] = ()) -> dict:
    """BASE with dotted keys set (None deletes) and dotted keys dropped."""
    doc = {s: dict(b) for s, b in BASE.items()}
    for dotted, v in changes.items():
        s, k = dotted.split(".", 1)
        doc.setdefault(s, {})[k] = v
    for dotted in drop:
        s, k = dotted.split(".", 1)
        doc[s].pop(k)
    return doc


def write(tmp_path: Path, doc: dict | str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else toml_text(doc), encoding="utf-8")
    return p


def load(tmp_path: Path, changes: dict | None = None, drop: tuple[str, ...] = ()):
    return load_scenario(write(tmp_path, with_keys(changes or {}, drop)))[0]


def spec_error(tmp_path: Path, changes: dict | None = None, drop: tuple[str, ...] = (),
               text: str | None = None) -> SpecError:
    path = write(tmp_path, text if text is not None else with_keys(changes or {}, drop))
    with pytest.raises(SpecError) as info:
        load_scenario(path)
    exc = info.value
    msg = str(exc)
    assert "\n" not in msg, "error messages are one line"
    assert exc.file == str(path) and msg.startswith(str(path))
    return exc


# ------------------------------------------------------------------- every SCHEMA key parses

# (dotted key, value in the file, accessor on the Scenario, expected internal value)
CASES = [
    ("study.name", "my-case", lambda s: s.name, "my-case"),
    ("study.model", "hfm", lambda s: s.model, "hfm"),
    ("study.seed", 0, lambda s: s.seed, 0),
    ("study.description", "free text", None, None),
    ("solver.duration", "2 hr", lambda s: s.solver.duration_min, 120.0),
    ("solver.step", "3 s", lambda s: s.solver.step_min, 0.05),
    ("solver.record_every", "0.5 min", lambda s: s.solver.record_every_min, 0.5),
    ("solver.error_bound", "30 deg", lambda s: s.solver.error_bound_rad, 30 * DEG),
    ("solver.servo_step", "2 ms", lambda s: s.solver.servo_step_s, 2e-3),
    ("solver.tolerance", "1e-4 deg", lambda s: s.solver.tolerance_rad, 1e-4 * DEG),
    ("solver.until_md", "0.3 km", lambda s: s.solver.until_md_ft, 300.0 / FT),
    ("tool.kdls", "8 deg/100ft", lambda s: s.tool.kdls_rad_per_ft, 8 * DEG / 100),
    ("tool.rop", "200 ft/hr", lambda s: s.tool.rop_ft_per_min, 200 / 60),
    ("tool.sensor_offset", "4.5 m", lambda s: s.tool.sensor_offset_ft, 4.5 / FT),
    ("tool.delay", "270 s", lambda s: s.tool.delay_min, 4.5),
    ("initial.inc", "0.5 rad", lambda s: s.initial.inc_rad, 0.5),
    ("initial.azi", "90 deg", lambda s: s.initial.azi_rad, 90 * DEG),
    ("initial.md", "1500 ft", lambda s: s.start.md_ft, 1500.0),
    ("initial.tvd", "300 m", lambda s: s.start.tvd_ft, 300 / 0.3048),
    ("initial.north", "-20 ft", lambda s: s.start.north_ft, -20.0),
    ("initial.east", "12.5 ft", lambda s: s.start.east_ft, 12.5),
    ("target.inc", "20 deg", lambda s: s.target.inc_rad, 20 * DEG),
    ("target.azi", "10 deg", lambda s: s.target.azi_rad, 10 * DEG),
    ("target.inc_offset", "0.1 rad", lambda s: s.target.inc_rad, 15 * DEG + 0.1),
    ("target.azi_offset", "-0.2 rad", lambda s: s.target.azi_rad, 15 * DEG - 0.2),
    ("disturbance.drop_rate", "1 deg/100ft", lambda s: s.disturbance.drop_rate_rad_per_ft,
     DEG / 100),
    ("disturbance.turn_rate", "0.5 deg/100ft", lambda s: s.disturbance.turn_rate_rad_per_ft,
     0.5 * DEG / 100),
    ("disturbance.steps", [{"t": "10 min", "drop_rate": "2 deg/100ft"}],
     lambda s: (s.disturbance.steps[0].t_min, s.disturbance.steps[0].drop_rate_rad_per_ft),
     (10.0, 2 * DEG / 100)),
    ("disturbance.random", {"interval": "30 ft", "turn_std": "0.1 deg/100ft"},
     lambda s: (s.disturbance.random.interval_ft, s.disturbance.random.turn_std_rad_per_ft),
     (30.0, 0.1 * DEG / 100)),
    ("controller.kind", "pi", lambda s: (s.controller.kind, s.controller.compensator),
     ("pi", "none")),
    ("controller.compensator", "exact", lambda s: s.controller.compensator, "exact"),
    ("controller.kpi", 0.2, lambda s: s.controller.kpi, 0.2),
    ("controller.kii", "1 s^-1", lambda s: s.controller.kii_per_min, 60.0),
    ("controller.kpa", 1, lambda s: s.controller.kpa, 1.0),
    ("controller.kia", "0.01 /min", lambda s: s.controller.kia_per_min, 0.01),
    ("controller.saturate", True, lambda s: s.controller.saturate, True),
    ("controller.antiwindup", "conditional", lambda s: s.controller.antiwindup, "conditional"),
    ("controller.gain_basis", "per-a", lambda s: s.controller.gain_basis, "per-a"),
    ("controller.domain", "time", lambda s: s.controller.domain, "time"),
    ("controller.predictor", "filtered-smith", lambda s: s.controller.predictor,
     "filtered-smith"),
    ("controller.predictor_kdls_scale", 1.25, lambda s: s.controller.predictor_kdls_scale,
     1.25),
    ("controller.predictor_delay_scale", 0.5, lambda s: s.controller.predictor_delay_scale,
     0.5),
    ("servo.ta", "50 ms", lambda s: s.servo.ta_s, 0.05),
    ("servo.kp", "1 s^-1", lambda s: s.servo.kp_per_s, 1.0),
    ("servo.kvp", 0.7, lambda s: s.servo.kvp, 0.7),
    ("servo.kvi", "6 /s", lambda s: s.servo.kvi_per_s, 6.0),
    ("servo.cycle", "0.5 min", lambda s: s.servo.cycle_s, 30.0),
    ("servo.nutate_rate", "2 pi rad/s", lambda s: s.servo.nutate_rate_rad_per_s, 2 * math.pi),
    ("servo.cycle_mode", "drift", lambda s: s.servo.cycle_mode, "drift"),
    ("survey.interval", "27.432 m", lambda s: s.survey.interval_ft, 90.0),
    ("survey.inc_noise", "0.1 deg", lambda s: s.survey.inc_noise_rad, 0.1 * DEG),
    ("survey.azi_noise", "0.5 deg", lambda s: s.survey.azi_noise_rad, 0.5 * DEG),
    ("survey.inc_bias", "-0.05 deg", lambda s: s.survey.inc_bias_rad, -0.05 * DEG),
    ("survey.azi_bias", "0.002 rad", lambda s: s.survey.azi_bias_rad, 0.002),
    ("survey.error_model", {"model": "ISCWSA MWD Rev5.11", "latitude": "60 deg",
                            "b_total": "50000 nT", "dip": "72 deg", "declination": "-4 deg"},
     None, None),  # validated; the kernels do not draw it (docs/uncertainty.md)
    ("tool.hole_diameter", "8.5 in", lambda s: s.tool.hole_diameter_ft, 8.5 / 12.0),
    ("target_zone.tvd", "1000 ft", lambda s: s.target_zone.tvd_ft, 1000.0),
    ("target_zone.north", "100 ft", lambda s: s.target_zone.north_ft, 100.0),
    ("target_zone.east", "-5 ft", lambda s: s.target_zone.east_ft, -5.0),
    ("target_zone.radius", "10 ft", lambda s: s.target_zone.radius_ft, 10.0),
    ("target_zone.md", "200 ft", lambda s: (s.target_zone.md_ft, s.target_zone.tvd_ft),
     (200.0, 200.0)),  # the end of the plan's vertical part (ZONE_ON_PLAN)
    ("openloop.u_inc", 0.3, lambda s: s.openloop.u_inc, 0.3),
    ("openloop.u_azi", -0.4, lambda s: s.openloop.u_azi, -0.4),
]

# Further unit spellings of the brief, on top of one case per key.
EXTRA = [
    ("tool.kdls", "4.5809e-3 rad/m", lambda s: s.tool.kdls_rad_per_ft, 4.5809e-3 * FT),
    ("tool.rop", "1.0158 m/min", lambda s: s.tool.rop_ft_per_min, 1.0158 / FT),
    ("controller.kii", "0.01 /min", lambda s: s.controller.kii_per_min, 0.01),
    ("servo.nutate_rate", "360 deg/s", lambda s: s.servo.nutate_rate_rad_per_s, 2 * math.pi),
    ("initial.inc", "15°", lambda s: s.initial.inc_rad, 15 * DEG),
]


def _close(a, b) -> bool:
    if isinstance(b, tuple):
        return all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(b, float):
        return math.isclose(a, b, rel_tol=REL, abs_tol=0.0)
    return a == b and type(a) is type(b)


#: A target zone (each target_zone case changes one of its keys).
ZONE = {"tvd": "900 ft", "north": "20 ft", "east": "30 ft", "radius": "50 ft"}
#: A vertical plan from the surface with the run starting at 100 ft.
ZONE_ON_PLAN = {"plan.stations": [{"md": "0 ft", "inc": "0 deg", "azi": "0 deg"},
                                  {"md": "200 ft", "inc": "0 deg", "azi": "0 deg"},
                                  {"md": "1000 ft", "inc": "40 deg", "azi": "0 deg"}],
                "initial.md": "300 ft"}


def test_cases_cover_every_schema_key():
    covered = {c[0] for c in CASES}
    assert covered == {f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys}


@pytest.mark.parametrize(("key", "value", "get", "expected"), CASES + EXTRA,
                         ids=[f"{c[0]}={c[1]}" for c in CASES + EXTRA])
def test_every_key_parses_with_units(tmp_path, key, value, get, expected):
    drop = ("target.inc_offset",) if key == "target.inc" else (
        ("target.azi_offset",) if key == "target.azi" else ())
    auto = {"solver.step": "auto"} if key == "solver.tolerance" else {}  # the pair
    if key.startswith("survey.") and key != "survey.interval":
        auto = {"survey.interval": "90 ft"}  # errors need stations
    if key.startswith("target_zone."):  # a whole zone, on a plan for a centre by depth
        auto = {f"target_zone.{k}": v for k, v in ZONE.items() if key != "target_zone.md"}
    if key == "target_zone.md":
        doc = with_keys({key: value, "target_zone.radius": "10 ft", **ZONE_ON_PLAN})
        del doc["target"], doc["initial"]["inc"], doc["initial"]["azi"]
        scen = load_scenario(write(tmp_path, doc))[0]
    else:
        scen = load(tmp_path, {**auto, key: value}, drop=drop)
    if get is not None:
        assert _close(get(scen), expected), (get(scen), expected)


def test_kdls_in_drilling_notation_is_exact(tmp_path):
    # "8 deg/100ft" is 8 degrees per 100 feet (not 8 deg / 100 * ft): to the last bit.
    assert load(tmp_path).tool.kdls_rad_per_ft == math.radians(8) / 100


def test_delay_defaults_to_sensor_offset_over_rop(tmp_path):
    # eq (72): tau = d_t / V_rop = 14.997 ft / (200/60 ft/min)
    assert math.isclose(load(tmp_path).tool.delay0_min, 14.997 * 60 / 200, rel_tol=REL)


# ------------------------------------------------------------------- unit errors

DIMENSIONAL = [(k, f.kind) for s, keys in SCHEMA.items() for k2, f in keys.items()
               for k in [f"{s}.{k2}"] if f.kind in
               ("angle", "curvature", "speed", "length", "time", "rate", "angular_rate")]
EXPECTED_UNIT = {"angle": "deg", "curvature": "deg/100ft", "speed": "ft/hr", "length": "ft",
                 "time": "min", "rate": "/min", "angular_rate": "rad/s"}


@pytest.mark.parametrize(("key", "kind"), DIMENSIONAL, ids=[k for k, _ in DIMENSIONAL])
def test_bare_number_names_the_expected_unit(tmp_path, key, kind):
    drop = (key + "_offset",) if key in ("target.inc", "target.azi") else ()
    exc = spec_error(tmp_path, {key: 5}, drop=drop)
    assert exc.key == key
    assert "bare number" in exc.message
    assert kind.replace("_", " ") in exc.message and EXPECTED_UNIT[kind] in exc.message


@pytest.mark.parametrize(
    ("key", "value", "dimension"),
    [("tool.rop", "200 ft", "[length]"), ("tool.kdls", "8 deg", "dimensionless"),
     ("solver.step", "0.05 ft", "[length]"), ("controller.kii", "0.01 min", "[time]")],
    ids=["rop-length", "kdls-angle", "step-length", "kii-time"],
)
def test_wrong_dimension(tmp_path, key, value, dimension):
    exc = spec_error(tmp_path, {key: value})
    assert exc.key == key and dimension in exc.message and "expected" in exc.message


def test_unreadable_quantity(tmp_path):
    exc = spec_error(tmp_path, {"tool.rop": "fast"})
    assert exc.key == "tool.rop" and "ft/hr" in exc.message


# ------------------------------------------------------------------- keys and sections


@pytest.mark.parametrize(
    ("key", "hint"),
    [("tool.rpo", "rop"), ("tool.sensor_ofset", "sensor_offset"), ("initial.incl", "inc"),
     ("controller.saturation", "saturate")],
    ids=["rpo", "sensor_ofset", "incl", "saturation"],
)
def test_unknown_key_suggests_closest(tmp_path, key, hint):
    exc = spec_error(tmp_path, {key: "1 ft"})
    assert exc.key == key
    assert f"did you mean {hint!r}" in exc.message
    text = (tmp_path / "s.toml").read_text().splitlines()
    leaf = key.split(".")[1]
    assert text[exc.line - 1].startswith(f"{leaf} =")


def test_unknown_section(tmp_path):
    doc = with_keys({})
    doc["contoller"] = {"kpi": 0.1}
    exc = spec_error(tmp_path, text=toml_text(doc))
    assert exc.key == "contoller" and "did you mean 'controller'" in exc.message
    assert (tmp_path / "s.toml").read_text().splitlines()[exc.line - 1] == "[contoller]"


@pytest.mark.parametrize("key", ["tool.kdls", "tool.rop", "initial.inc", "initial.azi"])
def test_missing_required_key(tmp_path, key):
    exc = spec_error(tmp_path, drop=(key,))
    assert exc.key == key and "missing" in exc.message and "expected" in exc.message


def test_toml_syntax_error_has_its_line(tmp_path):
    text = toml_text(BASE).replace('rop = "200 ft/hr"', 'rop = "200 ft/hr')
    lineno = text.splitlines().index('rop = "200 ft/hr') + 1
    exc = spec_error(tmp_path, text=text)
    assert exc.line == lineno and "TOML" in exc.message
    assert str(exc).startswith(f"{tmp_path / 's.toml'}:{lineno}:")


def test_error_message_has_file_key_and_line(tmp_path):
    exc = spec_error(tmp_path, {"controller.kpi": "high"})
    lines = (tmp_path / "s.toml").read_text().splitlines()
    lineno = lines.index('kpi = "high"') + 1
    assert (exc.file, exc.key, exc.line) == (str(tmp_path / "s.toml"), "controller.kpi", lineno)
    assert str(exc).startswith(f"{exc.file}:{lineno}: controller.kpi: expected a number")


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [("controller.kind", "qbip", "'qbpi'"), ("controller.saturate", "yes", "true or false"),
     ("study.seed", 1.5, "integer"), ("study.seed", -1, "non-negative"),
     ("controller.kpi", -0.1, "non-negative"), ("tool.rop", "0 ft/hr", "positive"),
     ("solver.step", "100 min", "exceeds duration")],
    ids=["enum-typo", "bool", "seed-float", "seed-negative", "gain-negative", "rop-zero",
         "step-gt-duration"],
)
def test_bad_values_say_what_was_expected(tmp_path, key, value, expected):
    exc = spec_error(tmp_path, {key: value})
    assert exc.key == key and expected in exc.message


# ------------------------------------------------------------------- range and consistency


@pytest.mark.parametrize(
    ("key", "value"),
    [("initial.inc", "0 deg"), ("initial.inc", "0.5 deg"), ("initial.inc", "179.5 deg"),
     ("initial.inc", "180 deg"), ("target.inc", "0.2 deg"), ("target.inc_offset", "-14.5 deg")],
    ids=["inc0-0", "inc0-0.5", "inc0-179.5", "inc0-180", "target-0.2", "target-offset"],
)
def test_inclination_near_singularity_refused(tmp_path, key, value):
    drop = ("target.inc_offset",) if key == "target.inc" else ()
    exc = spec_error(tmp_path, {key: value}, drop=drop)
    assert exc.key == key
    assert "1/sin" in exc.message and "singular" in exc.message and "180" in exc.message


def test_record_every_must_be_a_multiple_of_step(tmp_path):
    exc = spec_error(tmp_path, {"solver.record_every": "0.07 min"})
    assert exc.key == "solver.record_every" and "multiple of solver.step" in exc.message
    # 0.15 = 3 x 0.05 in floating point up to rounding: accepted
    assert load(tmp_path, {"solver.record_every": "0.15 min"}).solver.record_every_min == 0.15


def test_fixed_step_must_divide_record_every(tmp_path):
    exc = spec_error(tmp_path, {"solver.step": "0.3 min", "solver.record_every": "1 min"})
    assert exc.key == "solver.record_every" and exc.line is not None
    assert "whole multiple of solver.step (0.3 min)" in exc.message


# ------------------------------------------------------------------- step = "auto"


def test_auto_step_is_chosen_once_and_divides_the_record_grid(tmp_path):
    scen = load(tmp_path, {"solver.step": "auto", "solver.tolerance": "1e-6 rad"})
    sv = scen.solver
    assert sv.tolerance_rad == 1e-6
    n = sv.record_every_min / sv.step_min  # record_every / 2**k
    assert n == round(n) and int(n) & (int(n) - 1) == 0
    # a looser tolerance never asks for a smaller step
    loose = load(tmp_path, {"solver.step": "auto", "solver.tolerance": "1e-4 rad"})
    assert loose.solver.step_min >= sv.step_min


def test_auto_step_follows_a_design_point(tmp_path):
    """A study re-resolves the auto step per design point (it depends on ROP, gains...)."""
    import pandas as pd

    from drillctl.stepsize import resolve
    from drillctl.store.db import RunDatabase
    from drillctl.study.plan import load_study, point_scenarios
    from drillctl.study.runner import RunOptions, run_study

    doc = with_keys({"solver.step": "auto", "solver.tolerance": "1e-6 rad",
                     "controller.gain_basis": "per-a", "tool.sensor_offset": "0 ft",
                     "solver.duration": "20 min"})
    text = toml_text(doc) + '[sweep]\ncontroller.kpi = [0.15, 3.0]\n'
    study = load_study(write(tmp_path, text))
    # the worker chooses each run's step from its own values (controller.kpi is a design
    # column packed into the kernel arrays, not a scenario per run)
    run_study(study, RunDatabase(tmp_path / "db"), RunOptions(jobs=1))
    runs = pd.read_parquet(tmp_path / "db" / "runs").sort_values("point_index")
    steps = runs["step_min"].tolist()
    assert steps[1] < steps[0]  # 20x the gain: a wider bandwidth, a smaller step
    assert steps == [resolve(s).solver.step_min for s in point_scenarios(study)]


@pytest.mark.parametrize(
    ("changes", "key", "expected"),
    [({"solver.step": "auto"}, "solver.step", "needs solver.tolerance"),
     ({"solver.tolerance": "1e-6 rad"}, "solver.tolerance", 'needs step = "auto"'),
     ({"solver.step": "auto", "solver.tolerance": "1e-6"}, "solver.tolerance", "unit"),
     ({"solver.step": "auto", "solver.tolerance": 1e-6}, "solver.tolerance", "bare number"),
     ({"solver.step": "auto", "solver.tolerance": "1e-6 min"}, "solver.tolerance", "angle"),
     ({"solver.step": "auto", "solver.tolerance": "0 rad"}, "solver.tolerance", "between"),
     ({"solver.step": "auto", "solver.tolerance": "-1e-6 rad"}, "solver.tolerance",
      "between"),
     ({"solver.step": "auto", "solver.tolerance": "0.2 rad"}, "solver.tolerance", "between"),
     ({"solver.step": "auto", "solver.tolerance": "1e-13 rad"}, "solver.tolerance",
      "between"),
     ({"solver.step": "auto", "solver.tolerance": "1e-6 rad", "study.model": "hfm"},
      "solver.step", "servo_step"),
     ({"solver.step": "automatic"}, "solver.step", "time")],
    ids=["auto-without-tolerance", "tolerance-with-fixed-step", "tolerance-unitless-string",
         "tolerance-bare-number", "tolerance-wrong-dimension", "tolerance-zero",
         "tolerance-negative", "tolerance-too-loose", "tolerance-too-tight", "auto-hfm",
         "step-typo"],
)
def test_auto_step_bad_input(tmp_path, changes, key, expected):
    exc = spec_error(tmp_path, changes)
    assert exc.key == key and exc.line is not None and expected in exc.message


def test_auto_step_bad_input_exits_2_and_writes_nothing(tmp_path):
    from typer.testing import CliRunner

    from drillctl.cli import app

    path = write(tmp_path, with_keys({"solver.step": "auto"}))
    db = tmp_path / "db"
    res = CliRunner().invoke(app, ["sweep", str(path), "--db", str(db)])
    assert res.exit_code == 2
    assert "solver.step" in res.output and "needs solver.tolerance" in res.output
    assert not db.exists() or not any(db.rglob("*.parquet"))


def test_target_absolute_and_offset(tmp_path):
    scen = load(tmp_path, {"target.inc": "20 deg"}, drop=("target.inc_offset",))
    assert scen.target.inc_rad == pytest.approx(20 * DEG, rel=REL)
    assert scen.target.azi_rad == pytest.approx(15 * DEG + 0.015, rel=REL)  # offset kept
    exc = spec_error(tmp_path, {"target.inc": "20 deg"})
    assert exc.key == "target.inc" and "not both" in exc.message


def test_no_target_means_hold_the_initial_attitude(tmp_path):
    doc = with_keys({})
    del doc["target"]
    scen = load_scenario(write(tmp_path, doc))[0]
    assert scen.target == scen.initial


# ------------------------------------------------------------------- ROP schedule, formation


def test_rop_schedule(tmp_path):
    sched = [{"t": "0 min", "rop": "200 ft/hr"}, {"t": "100 min", "rop": "100 ft/hr"}]
    scen = load(tmp_path, {"tool.rop": sched})
    got = scen.tool.rop_schedule
    assert [t for t, _ in got] == [0.0, 100.0]
    assert got[0][1] == pytest.approx(200 / 60, rel=REL)
    assert got[1][1] == pytest.approx(100 / 60, rel=REL)
    assert scen.tool.delay0_min == pytest.approx(14.997 * 60 / 200, rel=REL)


@pytest.mark.parametrize(
    ("sched", "key", "expected"),
    [([{"t": "5 min", "rop": "200 ft/hr"}], "tool.rop", "start at t"),
     ([{"t": "0 min", "rop": "200 ft/hr"}, {"t": "0 min", "rop": "1 ft/hr"}], "tool.rop",
      "increase"),
     ([{"t": "0 min"}], "tool.rop[0].rop", "missing"),
     ([{"t": "0 min", "rop": "200 ft"}], "tool.rop[0].rop", "[length]"),
     ([{"t": "0 min", "rpm": "2 ft/hr"}], "tool.rop[0].rpm", "did you mean"),
     ([], "tool.rop", "empty")],
    ids=["late-start", "not-increasing", "missing-rop", "wrong-unit", "unknown-key", "empty"],
)
def test_rop_schedule_errors(tmp_path, sched, key, expected):
    exc = spec_error(tmp_path, {"tool.rop": sched})
    assert exc.key == key and expected in exc.message


def test_formation_steps_carry_forward(tmp_path):
    steps = [{"t": "10 min", "drop_rate": "2 deg/100ft"},
             {"t": "20 min", "turn_rate": "1 deg/100ft"}]
    scen = load(tmp_path, {"disturbance.turn_rate": "0.5 deg/100ft", "disturbance.steps": steps})
    (s1, s2) = scen.disturbance.steps
    assert (s1.t_min, s2.t_min) == (10.0, 20.0)
    assert s1.drop_rate_rad_per_ft == pytest.approx(2 * DEG / 100, rel=REL)
    assert s1.turn_rate_rad_per_ft == pytest.approx(0.5 * DEG / 100, rel=REL)  # unchanged
    assert s2.drop_rate_rad_per_ft == s1.drop_rate_rad_per_ft  # carried forward
    assert s2.turn_rate_rad_per_ft == pytest.approx(DEG / 100, rel=REL)


def test_formation_step_errors(tmp_path):
    steps = [{"t": "20 min", "drop_rate": "2 deg/100ft"}, {"t": "10 min"}]
    exc = spec_error(tmp_path, {"disturbance.steps": steps})
    assert exc.key == "disturbance.steps[1].t" and "increasing" in exc.message
    exc = spec_error(tmp_path, {"disturbance.steps": [{"drop_rate": "2 deg/100ft"}]})
    assert exc.key == "disturbance.steps[0].t" and "missing" in exc.message


def test_random_formation(tmp_path):
    rnd = {"interval": "30 ft", "drop_std": "0.2 deg/100ft", "turn_std": "0.1 deg/100ft"}
    r = load(tmp_path, {"disturbance.random": rnd}).disturbance.random
    assert r.interval_ft == 30.0
    assert r.drop_std_rad_per_ft == pytest.approx(0.2 * DEG / 100, rel=REL)
    assert r.turn_std_rad_per_ft == pytest.approx(0.1 * DEG / 100, rel=REL)
    exc = spec_error(tmp_path, {"disturbance.random": {"drop_std": "0.2 deg/100ft"}})
    assert exc.key == "disturbance.random.interval" and "missing" in exc.message
    exc = spec_error(tmp_path, {"disturbance.random": {"interval": "0 ft"}})
    assert exc.key == "disturbance.random.interval" and "positive" in exc.message


# ------------------------------------------------------------------- --set


@pytest.mark.parametrize(
    ("item", "key", "value"),
    [("tool.rop=150 ft/hr", "tool.rop", "150 ft/hr"), ("controller.kpi=0.2", "controller.kpi", 0.2),
     ("controller.saturate=true", "controller.saturate", True),
     ('tool.rop="150 ft/hr"', "tool.rop", "150 ft/hr"), ("study.seed=7", "study.seed", 7),
     (' controller.kind = pi ', "controller.kind", "pi"),
     ('tool.rop=[{t = "0 min", rop = "1 ft/min"}]', "tool.rop",
      [{"t": "0 min", "rop": "1 ft/min"}])],
    ids=["unit-string", "float", "bool", "quoted", "int", "spaces", "inline-table"],
)
def test_set_parsing(item, key, value):
    got = parse_set_options([item])
    assert got == {key: value} and type(got[key]) is type(value)


def test_set_value_toml_else_string():
    assert parse_set_value("1e-3") == 1e-3 and parse_set_value("0.01 /min") == "0.01 /min"


def test_set_overrides_are_validated_and_named(tmp_path):
    path = write(tmp_path, BASE)
    scen = load_scenario(path, parse_set_options(
        ["tool.rop=150 ft/hr", "controller.kpi=0.2", "controller.saturate=true"]))[0]
    assert scen.tool.rop_ft_per_min == pytest.approx(150 / 60, rel=REL)
    assert scen.controller.kpi == 0.2 and scen.controller.saturate is True
    for item, key, expected in [("tool.rop=150", "tool.rop", "bare number"),
                                ("tool.rpo=1 ft/hr", "tool.rpo", "did you mean 'rop'"),
                                ("tol.rop=1 ft/hr", "tol", "did you mean 'tool'")]:
        with pytest.raises(SpecError) as info:
            load_scenario(path, parse_set_options([item]))
        assert info.value.file == "--set" and info.value.key == key
        assert expected in info.value.message and "\n" not in str(info.value)


@pytest.mark.parametrize("item", ["tool.rop", "rop=1 ft/hr", ".rop=1 ft/hr"],
                         ids=["no-equals", "no-section", "empty-section"])
def test_set_malformed(tmp_path, item):
    with pytest.raises(SpecError) as info:
        load_scenario(write(tmp_path, BASE), parse_set_options([item]))
    assert info.value.file == "--set" and "section.key=VALUE" in info.value.message


def test_missing_file(tmp_path):
    with pytest.raises(SpecError) as info:
        load_scenario(tmp_path / "nope.toml")
    assert info.value.file == str(tmp_path / "nope.toml") and "no such file" in str(info.value)
