"""Black-box tests of the ``drillctl`` command line (typer.testing.CliRunner).

Simulations are tiny (50 min at a 0.05 min step) so the whole file runs in a few seconds.
Numbers are checked against independent facts of the scenario: the record grid, the
initial attitude, the PI output at t = 0 (k_p * e0, the integrator starting at 0), the
curvature demand |U| K_dls and the toolface atan2(U_azi, U_inc) of eqs (2)-(3).
"""

from __future__ import annotations

import io
import json
import math
import re

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from tiny import tiny_scenario
from typer.testing import CliRunner

from drillctl.cli import app
from drillctl.scenario_result import run_scenario
from drillctl.spec import load_scenario
from drillctl.store.db import RunDatabase

SCENARIO = tiny_scenario("tiny", 3)

STUDY = SCENARIO.replace('name = "tiny"', 'name = "tinystudy"') + """
[sweep]
controller.kind = ["pi", "qbpi"]

[montecarlo]
samples = 2
method = "lhs"
[montecarlo.params]
disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.1 deg/100ft" }
"""

TS_COLUMNS = ["t_min", "inc_rad", "azi_rad", "inc_meas_rad", "azi_meas_rad", "u_inc", "u_azi",
              "toolface_rad", "dls_deg_per_100ft"]
TS_UNITS = {"t_min": "min", "inc_rad": "rad", "azi_rad": "rad", "inc_meas_rad": "rad",
            "azi_meas_rad": "rad", "toolface_rad": "rad", "dls_deg_per_100ft": "deg/100ft"}


def invoke(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


def no_traceback(result) -> None:
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


@pytest.fixture
def scenario_file(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(SCENARIO)
    return p


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A study swept once into a fresh database (4 runs)."""
    d = tmp_path_factory.mktemp("swept")
    (d / "study.toml").write_text(STUDY)
    result = invoke("sweep", d / "study.toml", "--db", d / "db", "--jobs", "1")
    return d, result


# ------------------------------------------------------------------- simulate


def test_simulate_json(scenario_file):
    result = invoke("simulate", scenario_file, "--json")
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)  # exactly one JSON object on stdout
    assert isinstance(obj, dict) and obj["status"] == "ok"
    # the library's own result, bit for bit (JSON keeps floats' repr)
    lib = run_scenario(load_scenario(scenario_file)[0]).summary()
    assert obj["metrics"].keys() == lib["metrics"].keys()
    for k, v in lib["metrics"].items():
        assert obj["metrics"][k] == (None if isinstance(v, float) and math.isnan(v) else v), k
    # the largest error is the initial step of 0.015 rad (the response does not overshoot)
    assert obj["metrics"]["inc_max_abs_error_rad"] == pytest.approx(0.015, rel=1e-12)
    assert obj["delay_min"] == pytest.approx(14.997 / (200 / 60), rel=1e-15)  # eq (72)


def test_simulate_table(scenario_file):
    result = invoke("simulate", scenario_file)
    assert result.exit_code == 0
    assert "settling_time_min" in result.stdout and "status: ok" in result.stdout


def test_simulate_out_parquet(scenario_file, tmp_path):
    out = tmp_path / "ts.parquet"
    result = invoke("simulate", scenario_file, "--out", out, "--json")
    assert result.exit_code == 0 and out.is_file()
    assert str(out) in result.stderr and json.loads(result.stdout)["status"] == "ok"
    table = pq.read_table(out)
    assert set(TS_COLUMNS) <= set(table.column_names)
    for name, unit in TS_UNITS.items():
        assert table.schema.field(name).metadata[b"unit"].decode() == unit, name
    df = table.to_pandas()
    np.testing.assert_array_equal(df["t_min"], np.arange(51) * 1.0)  # 50 min every 1 min
    assert df["inc_rad"].iloc[0] == math.radians(15)
    # before the delay (4.5 min) the sensor still reads the initial attitude
    early = df["t_min"] < 14.997 / (200 / 60)
    np.testing.assert_array_equal(df.loc[early, "inc_meas_rad"], math.radians(15))
    # PI at t = 0: integrator empty, U_inc = k_pi * e0 (rounding of 0.015 and 0.15 only)
    assert df["u_inc"].iloc[0] == pytest.approx(0.15 * 0.015, rel=1e-12)
    # curvature demand |U| * K_dls (8 deg/100ft), direction atan2(U_azi, U_inc)
    np.testing.assert_allclose(df["dls_deg_per_100ft"], 8 * np.hypot(df["u_inc"], df["u_azi"]),
                               rtol=1e-12)
    np.testing.assert_allclose(df["toolface_rad"], np.arctan2(df["u_azi"], df["u_inc"]),
                               rtol=1e-12, atol=1e-15)


def test_simulate_set_overrides(scenario_file):
    result = invoke("simulate", scenario_file, "--json", "--set", "tool.rop=150 ft/hr",
                    "--set", "controller.kpi=0.2", "--set", "controller.saturate=true")
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert obj["delay_min"] == pytest.approx(14.997 / (150 / 60), rel=1e-15)


def test_simulate_diverged_exits_1(scenario_file):
    # an error bound below the initial error (0.015 rad) makes the run diverged at once
    result = invoke("simulate", scenario_file, "--json", "--set",
                    'solver.error_bound="0.001 rad"')
    assert result.exit_code == 1
    assert json.loads(result.stdout)["status"] == "diverged"


# ------------------------------------------------------------------- validate


def test_validate_scenario(scenario_file):
    result = invoke("validate", scenario_file)
    assert result.exit_code == 0
    for section in ("[solver]", "[tool]", "[initial]", "[controller]"):
        assert section in result.stdout
    # in the file's units, labelled, no reprs; an LFM scenario has no servo or open loop
    assert re.search(r"^\s+kdls\s+= 8 deg/100ft\s+open-loop curvature capability K_dls$",
                     result.stdout, re.M)
    assert "np.float64" not in result.stdout and "((" not in result.stdout
    assert "[servo]" not in result.stdout and "[openloop]" not in result.stdout
    assert "design" not in result.stdout


def test_validate_study(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(STUDY)
    result = invoke("validate", p)
    assert result.exit_code == 0
    assert "design: 4 runs = 2 grid points x 2 samples" in result.stdout
    first = json.loads(invoke("validate", p, "--json").stdout)["design"]["head"][0]
    # the first points with their values at 6 significant digits and their units
    turn = float(first["disturbance.turn_rate"].split()[0])
    assert (f"point 0 (grid 0, sample 0): controller.kind = pi, disturbance.turn_rate = "
            f"{turn:.6g} deg/100ft") in result.stdout
    obj = json.loads(invoke("validate", p, "--json").stdout)
    assert obj["design"]["points"] == 4 and len(obj["design"]["head"]) == 4
    assert [h["controller.kind"] for h in obj["design"]["head"]] == ["pi", "pi", "qbpi", "qbpi"]
    # common random numbers: sample j has the same value at both grid points
    head = obj["design"]["head"]
    assert head[0]["disturbance.turn_rate"] == head[2]["disturbance.turn_rate"]


# ------------------------------------------------------------------- bad input

BAD = [
    ('kdls = "8 deg/100ft"', "kdls = 8", "tool.kdls", "deg/100ft"),
    ('kpi = 0.15', "kpii = 0.15", "controller.kpii", "did you mean 'kpi'"),
    ('inc = "15 deg"', 'inc = "0.2 deg"', "initial.inc", "1/sin"),
    ('rop = "200 ft/hr"', 'rop = "200 ft/hr', None, "TOML"),
    ('record_every = "1 min"', 'record_every = "0.07 min"', "solver.record_every", "multiple"),
]


@pytest.mark.parametrize("command", ["simulate", "validate", "sweep"])
@pytest.mark.parametrize(("old", "new", "key", "expected"), BAD,
                         ids=["bare-number", "typo", "inclination", "toml-syntax", "record"])
def test_bad_input_exit_2(tmp_path, command, old, new, key, expected):
    text = STUDY.replace(old, new)
    assert text != STUDY
    p = tmp_path / "bad.toml"
    p.write_text(text)
    line = text.splitlines().index(new) + 1
    out, db = tmp_path / "ts.parquet", tmp_path / "db"
    extra = {"simulate": ["--out", out], "validate": [], "sweep": ["--db", db, "--jobs", "1"]}
    result = invoke(command, p, *extra[command])
    assert result.exit_code == 2, result.output
    no_traceback(result)
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1 and result.stdout == ""
    assert f"{p}:{line}:" in err and expected in err
    if key:
        assert f" {key}: " in err
    assert not out.exists() and not db.exists()


def test_bad_set_exit_2(scenario_file, tmp_path):
    out = tmp_path / "ts.parquet"
    result = invoke("simulate", scenario_file, "--set", "tool.rop=150", "--out", out)
    assert result.exit_code == 2
    no_traceback(result)
    assert "--set: tool.rop: a bare number" in result.stderr and "ft/hr" in result.stderr
    assert not out.exists()


def test_missing_file_exit_2(tmp_path):
    result = invoke("simulate", tmp_path / "nope.toml")
    assert result.exit_code == 2 and "nope.toml: no such file" in result.stderr
    no_traceback(result)


# ------------------------------------------------------------------- sweep output, runs


def test_sweep_progress_and_summary_non_tty(swept):
    d, result = swept
    assert result.exit_code == 0, result.output
    err = result.stderr
    assert "\x1b[" not in err  # plain lines, no terminal control codes
    lines = err.strip().splitlines()
    assert lines[0].startswith("tinystudy: 0/4 runs stored (0 before this run)")
    assert any(line.startswith("tinystudy: 4/4 runs") for line in lines)
    m = re.fullmatch(r"tinystudy: 4 runs planned, 0 already stored, 4 run: 4 ok, 0 diverged, "
                     r"0 failed; ([0-9.]+) s wall; stored in (.+)", lines[-2])
    assert m, lines[-2]
    # saturation is off (the default): the summary says how much curvature the runs asked
    runs = RunDatabase(d / "db").read_runs("tinystudy")
    assert not runs["saturate"].any() and (runs["saturated_share"] == 0).all()
    assert lines[-1] == (f"note: saturation is off in 4 LFM run(s); none demanded more than "
                         f"K_dls; largest demand {runs['max_duty'].max():.3g} x K_dls")
    assert float(m.group(1)) > 0 and m.group(2) == str((d / "db").resolve())
    assert result.stdout == ""


def test_runs_list(swept):
    d, _ = swept
    result = invoke("runs", "list", "--db", d / "db", "--format", "json")
    assert result.exit_code == 0
    (row,) = json.loads(result.stdout)
    assert row["study_id"] == "tinystudy" and row["n_runs"] == 4 and row["n_ok"] == 4
    table = invoke("runs", "list", "--db", d / "db")
    assert table.exit_code == 0 and "tinystudy" in table.stdout


@pytest.mark.parametrize("fmt", ["csv", "json", "table"])
def test_runs_show_formats(swept, fmt):
    d, _ = swept
    result = invoke("runs", "show", "tinystudy", "--db", d / "db", "--where", "status == 'ok'",
                    "--columns", "run_id,status", "--format", fmt)
    assert result.exit_code == 0, result.output
    ref = RunDatabase(d / "db").read_runs("tinystudy")
    if fmt == "csv":
        df = pd.read_csv(io.StringIO(result.stdout))
        assert list(df.columns) == ["run_id", "status"]
        assert sorted(df["run_id"]) == sorted(ref["run_id"]) and set(df["status"]) == {"ok"}
    elif fmt == "json":
        rows = json.loads(result.stdout)
        assert sorted(r["run_id"] for r in rows) == sorted(ref["run_id"])
        assert all(r.keys() == {"run_id", "status"} for r in rows)
    else:
        assert "(4 rows)" in result.stdout
        assert all(rid[:10] in result.stdout for rid in ref["run_id"])


def test_runs_show_filters(swept):
    d, _ = swept
    result = invoke("runs", "show", "tinystudy", "--db", d / "db", "--where",
                    "controller == 'pi'", "--columns", "run_id,controller", "--format", "csv")
    df = pd.read_csv(io.StringIO(result.stdout))
    assert len(df) == 2 and set(df["controller"]) == {"pi"}


@pytest.mark.parametrize(
    ("args", "code", "expected"),
    [(["runs", "show", "nostudy"], 2, "nostudy"),
     (["runs", "show", "tinystudy", "--where", "nocol > 1"], 2, "available columns"),
     (["runs", "show", "tinystudy", "--columns", "run_id,nocol"], 2, "'nocol'"),
     (["runs", "show", "tinystudy", "--format", "xml"], 2, "table, csv or json")],
    ids=["unknown-study", "bad-where", "bad-column", "bad-format"],
)
def test_runs_show_errors(swept, args, code, expected):
    d, _ = swept
    result = invoke(*args, "--db", d / "db")
    assert result.exit_code == code
    no_traceback(result)
    assert expected in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_stability_json_has_margins_and_the_inclination_curve(tmp_path):
    """`drillctl stability --json`: eq (71) eigenvalues, both controllers' loop margins and
    the azimuth delay margin vs inclination; QBPI's margin is the same at every inclination
    (its compensator removes 1/sin), PI's is largest at 90 deg where the two coincide."""
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace("[controller]", '[controller]\ngain_basis = "per-a"'))
    res = CliRunner().invoke(app, ["stability", str(path), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["eigen"]["exponentially_stable"] is True
    assert set(d["margins"]) == {"pi", "qbpi"}
    curve = d["delay_margin_vs_inclination"]
    q, p = curve["qbpi_delay_margin_min"], curve["pi_delay_margin_min"]
    assert max(q) - min(q) < 1e-9 * max(q)
    i90 = [round(math.degrees(x)) for x in curve["inc_rad"]].index(90)
    assert p[i90] == pytest.approx(q[i90], rel=1e-9) and max(p) <= p[i90] * (1 + 1e-9)


def test_validate_refuses_a_design_over_the_ceiling_with_its_size(tmp_path):
    """samples = 10**12 used to end in a numpy MemoryError traceback: now one line, exit 2,
    the count, nothing drawn."""
    path = tmp_path / "huge.toml"
    path.write_text(tiny_scenario("huge", 1) + "[montecarlo]\nsamples = 1000000000000\n"
                    "[montecarlo.params]\n"
                    'tool.rop = { dist = "normal", mean = "200 ft/hr", std = "20 ft/hr" }\n')
    result = invoke("validate", path)
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "1,000,000,000,000 runs" in result.stderr and "at most 1,000,000,000" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_validate_prints_a_large_design_without_drawing_it(tmp_path):
    path = tmp_path / "large.toml"
    path.write_text(tiny_scenario("large", 1) + "[montecarlo]\nsamples = 2000000\n"
                    'method = "sobol"\n[montecarlo.params]\n'
                    'tool.rop = { low = "100 ft/hr", high = "300 ft/hr" }\n')
    result = invoke("validate", path)
    assert result.exit_code == 0, result.output
    assert "design: 2000000 runs = 1 grid points x 2000000 samples" in result.stdout


def test_validate_names_a_sampled_point_that_breaks_the_scenario(tmp_path):
    """The columns are validated whole: a normal ROP whose draws go negative fails before
    anything runs, naming the sampled key, its line and the first point with that value."""
    path = tmp_path / "neg.toml"
    path.write_text(tiny_scenario("neg", 1) + "[montecarlo]\nsamples = 500\n"
                    "[montecarlo.params]\n"
                    'tool.rop = { dist = "normal", mean = "20 ft/hr", std = "20 ft/hr" }\n')
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    err = result.stderr.strip()
    line = 1 + path.read_text().splitlines().index(
        'tool.rop = { dist = "normal", mean = "20 ft/hr", std = "20 ft/hr" }')
    assert f"{path}:{line}: montecarlo.params.tool.rop: design point " in err
    assert "positive" in err
    from drillctl.study.plan import load_study

    design = load_study(path).design
    point = int(re.search(r"design point (\d+)", err)[1])
    column = design.rows(0, len(design)).values["tool.rop"]
    assert column[point] == column.min() < 0  # the named point is the worst draw


def test_sweep_refuses_a_stability_only_file(tmp_path):
    """studies/paper-kharitonov.toml has a [stability] section and nothing to sweep: sweep
    exits 2 with a pointer to `drillctl stability`, writes nothing; stability accepts it."""
    from pathlib import Path

    file = Path(__file__).resolve().parent.parent / "studies" / "paper-kharitonov.toml"
    db = tmp_path / "db"
    res = CliRunner().invoke(app, ["sweep", str(file), "--db", str(db)])
    assert res.exit_code == 2, res.output
    assert f"drillctl stability {file}" in " ".join(res.output.split())
    assert "Traceback" not in res.output and not db.exists()
    assert CliRunner().invoke(app, ["stability", str(file), "--json"]).exit_code == 0


# ------------------------------------------------------------------- what a study relies on

#: PI with the Table 3 gains (left out: the defaults) under both readings, saturation off
#: (the default): per-a has a 2.8 min delay margin against a 4.5 min delay, so it grows
#: until it leaves the error bound, demanding ever more curvature.
RELIES = tiny_scenario("relies", 5, controller=False).replace(
    'duration = "50 min"', 'duration = "100 min"') + """
[controller]
kind = "pi"

[sweep]
controller.gain_basis = ["physical", "per-a"]
"""


@pytest.fixture(scope="module")
def relies(tmp_path_factory):
    d = tmp_path_factory.mktemp("relies")
    (d / "study.toml").write_text(RELIES)
    result = invoke("sweep", d / "study.toml", "--db", d / "db", "--jobs", "1", "--json")
    return d, result


def test_sweep_says_how_much_curvature_the_unclipped_runs_demanded(relies):
    d, result = relies
    assert result.exit_code == 0, result.output
    demand = json.loads(result.stdout)["curvature_demand"]
    runs = RunDatabase(d / "db").read_runs("relies")
    over = runs[runs["saturated_share"] > 0]
    assert demand["n_unclipped"] == 2 and demand["n_over"] == len(over) >= 1
    assert demand["max_duty"] == runs["max_duty"].max() > 1.0
    top = runs.loc[runs["max_duty"].idxmax()]
    assert (demand["run_id"], demand["status"]) == (top["run_id"], top["status"])


def test_runs_show_marks_a_diverged_run(relies):
    d, _ = relies
    runs = RunDatabase(d / "db").read_runs("relies")
    assert set(runs["status"]) == {"ok", "diverged"}
    res = invoke("runs", "show", "relies", "--db", d / "db")
    assert res.exit_code == 0, res.output
    rows = [ln for ln in res.stdout.splitlines() if ln.startswith("│")]
    for r in runs.to_dict("records"):
        (row,) = [ln for ln in rows if r["run_id"][:10] in ln]
        assert ("diverged*" in row) == (r["status"] == "diverged")
    assert "* 1 run(s) not ok: a diverged run's metrics cover only the records" in res.stderr
    # saturation off: the largest demand is a default column (headers wrap after "_")
    lines = res.stdout.splitlines()
    top = next(i for i, ln in enumerate(lines) if ln.startswith("┏"))
    bottom = next(i for i, ln in enumerate(lines) if ln.startswith("┡"))
    cells = [[c.strip() for c in ln.strip("┃").split("┃")] for ln in lines[top + 1:bottom]]
    assert ["".join(col) for col in zip(*cells, strict=True)] == [
        "run_id", "gain_basis", "controller", "status", "inc_settling_time_min",
        "azi_settling_time_min", "inc_final_abs_error_rad", "azi_final_abs_error_rad",
        "max_duty"]


def test_validate_says_which_defaults_the_study_runs(tmp_path):
    p = tmp_path / "relies.toml"
    p.write_text(RELIES)
    res = invoke("validate", p)
    assert res.exit_code == 0, res.output
    notes = [ln for ln in res.stdout.splitlines() if ln.startswith("note: ")]
    assert len(notes) == 2
    assert notes[0].startswith("note: The study leaves controller.kpi, controller.kii, "
                               "controller.kpa, controller.kia out: it runs the paper's "
                               "Table 3 gains (kpi = 0.15, kii = 0.01 /min, kpa = 0.13, "
                               "kia = 0.01 /min) under the gain bases the design varies")
    assert notes[1].startswith("note: controller.saturate is false (the default)")
    # an HFM scenario shows its servo, an LFM one does not
    hfm = tmp_path / "hfm.toml"
    hfm.write_text(tiny_scenario("hfm", 1).replace('seed = 1', 'seed = 1\nmodel = "hfm"'))
    out = invoke("validate", hfm).stdout
    assert "[servo]" in out and re.search(r"^\s+ta\s+= 0\.05 s\s+actuator lag T_a$", out, re.M)
    assert "[servo]" not in res.stdout
