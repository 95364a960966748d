"""`drillctl stability FILE` as the study runs: the main table is the loop that runs (surveys,
Smith predictor, along the run), unstable loops show no phase or gain margin, and the worst
over the study's design is named with its design point and what is not covered."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from drillctl.cli import app
from drillctl.stability.design_scan import scan_design
from drillctl.stability.run_margins import margin_columns
from drillctl.study.plan import load_study, point_scenarios

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ROOT / "studies"


def _json(*args):
    res = CliRunner().invoke(app, ["stability", *args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def _smith_file(tmp_path, predictor="smith"):
    """The Smith study's scenario without its design, 4.5 min delay."""
    text = (STUDIES / "smith-predictor.toml").read_text().split("[sweep]")[0]
    path = tmp_path / "smith.toml"
    path.write_text(text.replace('kind = "pi"', f'kind = "pi"\npredictor = "{predictor}"')
                    .replace('sensor_offset = "14.997 ft"',
                             'sensor_offset = "14.997 ft"\ndelay = "4.5 min"'))
    return str(path)


def test_the_main_table_is_the_smith_loop_when_one_is_configured(tmp_path):
    """docs/depth-and-smith.md's table: per-a PI of Table 3 with the nominal Smith predictor
    at 4.5 min: critical plant delay 12.72 / 10.03 min, plant-gain margin 3.6 / 2.3."""
    path = _smith_file(tmp_path)
    d = _json(path)
    pi = {r["loop"]: r for r in d["as_run"] if r["controller"] == "pi/none"}
    assert pi["inclination"]["method"] == "smith"
    assert pi["inclination"]["delay_margin_min"] == pytest.approx(12.72, abs=0.005)
    assert pi["azimuth"]["delay_margin_min"] == pytest.approx(10.03, abs=0.005)
    assert pi["inclination"]["gain_margin"] == pytest.approx(3.6, abs=0.05)
    assert pi["azimuth"]["gain_margin"] == pytest.approx(2.3, abs=0.05)
    text = CliRunner().invoke(app, ["stability", path]).output
    assert "smith = Smith predictor" in text


def test_unstable_loops_show_no_phase_or_gain_margin(tmp_path):
    """Per-a PI azimuth at 15 deg with 4.5 min (Table 3): unstable (critical 2.80 min)."""
    d = _json(_smith_file(tmp_path, "none"))
    azi = [r for r in d["as_run"] if r["controller"] == "pi/none" and r["loop"] == "azimuth"][0]
    assert azi["verdict"] == "unstable"
    assert azi["phase_margin_deg"] is None and azi["gain_margin"] is None
    assert azi["delay_headroom_min"] == pytest.approx(2.796 - 4.5, abs=1e-3)  # kpa = 0.13
    paper = d["margins"]["pi"]["azimuth"]
    assert paper["stable"] is False


def test_the_analysis_follows_the_inclination_along_the_run(tmp_path):
    """A PI step from 30 to 15 deg: the azimuth loop binds at 15 deg, not at the start."""
    text = (STUDIES / "paper-table3-lfm.toml").read_text().split("[sweep]")[0]
    path = tmp_path / "step.toml"
    path.write_text(text)
    d = _json(str(path), "--set", "initial.inc=30 deg", "--set", "target.inc_offset=-15 deg",
              "--set", "controller.kind=pi", "--set", "controller.compensator=none",
              "--set", "controller.gain_basis=per-a")
    azi = [r for r in d["as_run"] if r["controller"] == "pi/none" and r["loop"] == "azimuth"][0]
    assert azi["at_inc_deg"] == pytest.approx(15.0, abs=1e-9)
    assert d["margins"]["pi"]["inc_rad"] == pytest.approx(math.radians(30.0))


def test_the_worst_over_the_design_is_the_worst_stored_run():
    """delay-rop-grid (sensor offset x ROP x controller): the scan's least headroom and its
    design point are those of the runs' own *_run_* columns (the same computation as a sweep
    stores), and its design values name that point."""
    study = load_study(STUDIES / "delay-rop-grid.toml")
    scan = scan_design(study)
    scens = list(point_scenarios(study))
    cols = margin_columns(scens, study.stability.include_drop_rate)
    kinds = np.array([s.controller.kind for s in scens])
    for w in scan.worst:
        ch = "inc" if w.loop == "inclination" else "azi"
        sel = np.flatnonzero(kinds == w.controller.split("/")[0])
        head = cols[f"{ch}_run_delay_headroom_ft"][sel]
        k = sel[int(np.argmin(head))]
        assert w.delay_headroom_ft == pytest.approx(head.min(), rel=1e-12)
        assert w.point_index == k
        assert w.stable_points == int(np.count_nonzero(head > 0.0))  # continuous loops
        rop = float(w.design["tool.rop"].split()[0])
        assert rop == pytest.approx(scens[k].tool.rop_ft_per_min * 60.0, rel=1e-9)
    assert any("saturate" in x for x in scan.warnings)


def test_surveys_and_warnings_in_the_text_output(tmp_path):
    path = tmp_path / "plan-following.toml"
    path.write_text((STUDIES / "plan-following.toml").read_text()
                    .replace("samples = 300", "samples = 8"))
    res = CliRunner().invoke(app, ["stability", str(path)])
    assert res.exit_code == 0, res.output
    out = res.output
    assert "sampled = surveys, sampled and held" in out
    assert "over the study's design (32 points)" in out  # 2 controllers x 2 guidance x 8
    assert "not covered: controller.saturate" in out


def test_time_domain_rop_schedule_is_flagged():
    d = _json("studies/rop-schedule.toml")
    assert any("ROP schedule" in w for w in d["design"]["warnings"])
    assert {r["method"] for r in d["as_run"]} == {"continuous+frozen-rop"}


def test_a_near_vertical_plan_is_flagged(tmp_path):
    path = tmp_path / "vert.toml"
    path.write_text("""[study]
name = "vert"
[tool]
kdls = "8 deg/100ft"
rop = "150 ft/hr"
sensor_offset = "15 ft"
[initial]
md = "1000 ft"
[plan]
stations = [{ md = "0 ft", inc = "0 deg", azi = "75 deg" },
            { md = "800 ft", inc = "10 deg", azi = "75 deg" },
            { md = "1600 ft", inc = "0.2 deg", azi = "75 deg" },
            { md = "3000 ft", inc = "0.2 deg", azi = "75 deg" }]
[sweep]
controller.kind = ["pi", "qbpi"]
""")
    d = _json(str(path))
    assert any("down to 0.2 deg" in w for w in d["design"]["warnings"])
