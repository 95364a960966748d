"""``[criteria]``: every run stores ``accepted`` and the criteria it failed; the report's
accepted share per controller; a tuning that requires a share of accepted runs.

The reference is the runs' own stored metrics and margins: a run is accepted exactly when
its status is ok and each stored value is on the right side of its bound, which the test
recomputes with pandas from the same columns.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from tiny import tiny_scenario
from typer.testing import CliRunner

from drillctl.cli import app
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study, make_plan

STUDY = tiny_scenario("crit", 3).replace('duration = "50 min"', 'duration = "100 min"') + """
[sweep]
controller.kind = ["pi", "qbpi"]
tool.rop = ["50 ft/hr", "100 ft/hr", "200 ft/hr", "300 ft/hr"]

[criteria]
delay_margin = "30 ft"
azi_settling_time = "60 min"
phase_margin = "0.5 rad"
"""


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    root = tmp_path_factory.mktemp("crit")
    study = root / "crit.toml"
    study.write_text(STUDY.replace("[controller]", "[controller]\ngain_basis = \"per-a\""))
    res = invoke("sweep", study, "--db", root / "db", "--jobs", "1")
    assert res.exit_code in (0, 1), res.output
    return root, RunDatabase(root / "db").read_runs("crit")


def test_every_run_stores_accepted_and_its_failures(swept):
    _, runs = swept
    ok = runs["status"] == "ok"
    dm = np.minimum(runs["inc_delay_margin_ft"], runs["azi_delay_margin_ft"]) >= 30.0
    settle = runs["azi_settling_time_min"].fillna(np.inf) <= 60.0
    pm = np.minimum(runs["inc_phase_margin_deg"], runs["azi_phase_margin_deg"]) >= \
        np.degrees(0.5)
    assert (runs["accepted"] == (ok & dm & settle & pm)).all()
    assert runs["accepted"].any() and not runs["accepted"].all()
    for _, r in runs.iterrows():
        expected = "status" if r["status"] != "ok" else ",".join(
            n for n, good in (("delay_margin", r["inc_delay_margin_ft"] >= 30
                               and r["azi_delay_margin_ft"] >= 30),
                              ("azi_settling_time", r["azi_settling_time_min"] <= 60),
                              ("phase_margin", min(r["inc_phase_margin_deg"],
                                                   r["azi_phase_margin_deg"])
                               >= np.degrees(0.5))) if not good)
        assert r["failed_criteria"] == expected


def test_no_criteria_accepts_the_ok_runs_and_keeps_run_ids(tmp_path):
    with_c, without = tmp_path / "a.toml", tmp_path / "b.toml"
    with_c.write_text(STUDY)
    without.write_text(STUDY.split("[criteria]")[0])
    ids = [list(make_plan(load_study(p)).run_ids_all()) for p in (with_c, without)]
    assert ids[0] == ids[1]  # criteria judge runs, they do not change them
    res = invoke("sweep", without, "--db", tmp_path / "db", "--jobs", "1")
    assert res.exit_code in (0, 1), res.output
    runs = RunDatabase(tmp_path / "db").read_runs("crit")
    ok = runs["status"] == "ok"
    assert (runs["accepted"] == ok).all()
    assert (runs["failed_criteria"] == np.where(ok, "", "status")).all()


def test_report_shows_the_accepted_share_per_controller(swept):
    root, runs = swept
    res = invoke("report", "crit", "--db", root / "db", "--out", root / "rep")
    assert res.exit_code == 0, res.output
    md = (root / "rep" / "summary.md").read_text()
    assert "## Acceptance" in md
    for kind, label in (("pi", "PI"), ("qbpi", "QBPI")):
        sub = runs[runs["controller"] == kind]
        k = int(sub["accepted"].sum())
        assert f"| {label} | {len(sub)} | {k} |" in md


BAD = [
    ("unknown", 'azi_settling_time = "60 min"', 'azi_settle = "60 min"', "criteria.azi_settle",
     "unknown criterion; did you mean 'azi_settling_time'"),
    ("plan-metric", 'azi_settling_time = "60 min"', 'max_plan_distance = "10 ft"',
     "criteria.max_plan_distance", "needs a [plan]"),
    ("no-unit", 'delay_margin = "30 ft"', "delay_margin = 30", "criteria.delay_margin",
     "expected a length or a time with its unit"),
    ("dimension", 'phase_margin = "0.5 rad"', 'phase_margin = "0.5 ft"',
     "criteria.phase_margin", "has dimension [length]"),
]


@pytest.mark.parametrize(("old", "new", "key", "expected"), [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_criteria_exit_2(tmp_path, old, new, key, expected):
    text = STUDY.replace(old, new)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    res = invoke("sweep", p, "--db", tmp_path / "db")
    assert res.exit_code == 2, res.output
    line = text.splitlines().index(new) + 1
    assert f"{p}:{line}: {key}: " in res.stderr and expected in res.stderr, res.stderr
    assert not (tmp_path / "db").exists()


def test_tuning_requires_a_share_of_accepted_runs(tmp_path):
    text = tiny_scenario("crit", 3).replace('duration = "50 min"', 'duration = "100 min"') \
        .replace("[controller]", "[controller]\ngain_basis = \"per-a\"") \
        .replace('"0.01 /min"', '"0.001 /min"') + """
[sweep]
tool.rop = ["150 ft/hr", "200 ft/hr", "250 ft/hr", "300 ft/hr"]

[criteria]
azi_settling_time = "90 min"

[tune]
objective = { metric = "azi_iae_rad_min", statistic = "mean" }
budget = 12
tradeoff = 0
[tune.params]
controller.kpa = { low = 0.005, high = 0.5, scale = "log" }
controller.kpi = { tie = "controller.kpa" }
[tune.require]
delay_margin = "15 ft"
accepted = { statistic = "mean", min = 0.75 }
"""
    p = tmp_path / "t.toml"
    p.write_text(text)
    res = invoke("tune", p, "--db", tmp_path / "db", "--json", "--out", tmp_path / "o.toml")
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    share = next(r for r in info["requirements"] if r["requirement"] == "mean(accepted)")
    assert share["at_least"] == "0.75" and share["value"] >= 0.75
    res = invoke("sweep", tmp_path / "o.toml", "--db", tmp_path / "db", "--jobs", "1")
    runs = RunDatabase(tmp_path / "db").read_runs("crit-tuned")
    assert runs["accepted"].mean() == share["value"]
