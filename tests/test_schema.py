"""The one schema: every stored column as declared, in every study, readable as one dataset.

Two tiny studies with different designs (one sweeps the ROP, the other samples a turn rate
and varies the controller) are swept into one database; the parts are then read with plain
pyarrow/pandas, as a user would, not with drillctl's reader.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from tiny import tiny_scenario
from typer.testing import CliRunner

from drillctl import schema
from drillctl.cli import app
from drillctl.metrics import METRIC_UNITS, PLAN_METRIC_UNITS
from drillctl.stability.design_margins import RUN_MARGIN_COLUMNS
from drillctl.stability.run_margins import MARGIN_COLUMNS

ROP = '[sweep]\ntool.rop = ["100 ft/hr", "250 ft/hr"]\n'
TURN = ('[sweep]\ncontroller.kind = ["pi", "qbpi"]\n[montecarlo]\nsamples = 3\n'
        '[montecarlo.params]\n'
        'disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", '
        'std = "0.1 deg/100ft" }\n'
        '[storage]\ntimeseries = "none"\n')


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("schema")
    for name, design in (("a-rop", ROP), ("b-turn", TURN)):
        path = tmp / f"{name}.toml"
        path.write_text(tiny_scenario(name, 5) + design)
        res = CliRunner().invoke(app, ["sweep", str(path), "--db", str(tmp / "db"),
                                       "--jobs", "1"])
        assert res.exit_code == 0, res.output
    return tmp / "db"


def _parts(db):
    return sorted((db / "runs").rglob("part-*.parquet"))


def test_every_part_has_the_declared_columns_types_and_units(db):
    declared = {c.name: c for c in schema.RUNS}
    for part in _parts(db):
        s = pq.read_schema(part)
        for c in schema.RUNS:
            f = s.field(c.name)
            assert f.type == c.arrow_type, (part, c.name)
            assert (f.metadata or {}).get(b"unit", b"").decode() == c.unit, (part, c.name)
        assert s.names == list(declared)  # nothing else: no study's own design copies


def test_whole_runs_dataset_reads_with_every_parameter_column(db):
    """pd.read_parquet over all studies (pyarrow takes the first part's schema) loses no
    declared column: every study stores every parameter, varied or not."""
    runs = pd.read_parquet(db / "runs")
    assert len(runs) == 2 + 6
    optional = {c.name for c in schema.by_role("parameter") if c.nullable}
    for c in schema.by_role("parameter"):
        assert c.name in runs.columns, c.name
        assert c.name in optional or runs[c.name].notna().all(), c.name
    a = runs[runs["study_id"] == "a-rop"]
    np.testing.assert_allclose(sorted(a["rop_ft_per_hr"]), [100.0, 250.0], rtol=1e-15)
    np.testing.assert_allclose(runs["kdls_deg_per_100ft"], 8.0, rtol=1e-14)
    np.testing.assert_array_equal(runs["tool_sensor_offset_ft"], 14.997)  # as written
    # the delay of eq (72) stored, as a length tau V_rop the sensor offset again
    np.testing.assert_allclose(runs["delay_min"] * runs["rop_ft_per_hr"] / 60.0, 14.997,
                               rtol=1e-12)
    assert "sensor_offset_ft" not in runs  # one column per fact: the offset is a parameter
    np.testing.assert_allclose(runs["inc_target_deg"] - runs["inc0_deg"],
                               math.degrees(0.015), rtol=1e-12)
    b = runs[runs["study_id"] == "b-turn"]
    assert set(b["controller"]) == {"pi", "qbpi"} and (b["model"] == "lfm").all()
    assert b["turn_rate_deg_per_100ft"].nunique() == 3  # the sampled column, resolved


def _keys():
    """Every key a study can sweep or sample (spec.kind_of accepts it)."""
    from drillctl.errors import SpecError
    from drillctl.spec.fields import SCHEMA, SUB_FIELDS, kind_of

    out = []
    for section, fields in SCHEMA.items():
        for name in fields:
            try:
                kind_of(f"{section}.{name}")
            except SpecError:
                continue
            out.append(f"{section}.{name}")
    out += [f"disturbance.random.{k}" for k in SUB_FIELDS["disturbance.random"]]
    return out


@pytest.mark.parametrize("key", _keys())
def test_every_design_key_has_one_schema_column(key):
    """A design key is stored in one parameter column (the integral gains: one per
    controller domain, told apart by the study's unit)."""
    cols = schema.KEY_COLUMNS[key]
    assert all(c.role == "parameter" for c in cols)
    if key in ("controller.kii", "controller.kia"):
        assert [c.unit for c in cols] == ["1/min", "1/ft"]
        assert schema.key_column(key, "/ft") == cols[1]
        assert schema.key_column(key, "1/min") == cols[0]
    else:
        assert len(cols) == 1 and schema.key_column(key) == cols[0]


def test_schema_matches_what_metrics_and_margins_compute():
    metrics = {c.name: c.unit for c in schema.by_role("metric")}
    assert metrics == {**{f"{ch}_{k}": u for ch in ("inc", "azi")
                          for k, u in METRIC_UNITS.items()}, "saturated_share": "",
                       "max_duty": "", **PLAN_METRIC_UNITS, "final_md_ft": "ft",
                       **schema.units(schema.POSITIONS)}
    from drillctl.wellpath import positioning as wp

    assert set(wp.FLOAT_COLUMNS + wp.BOOL_COLUMNS + wp.TEXT_COLUMNS) == {
        c.name for c in schema.POSITIONS}
    from drillctl.spec import load_scenario
    from drillctl.stability.run_margins import margin_columns

    scen = load_scenario(Path(__file__).resolve().parents[1] / "studies"
                         / "paper-table3-lfm.toml")[0]
    computed = margin_columns([scen])  # what a run stores: exactly the declared margins
    declared = MARGIN_COLUMNS | RUN_MARGIN_COLUMNS
    assert list(computed) == [c.name for c in schema.by_role("margin")] == list(declared)
    assert {c.name: c.unit for c in schema.by_role("margin")} == declared
    names = [c.name for c in schema.RUNS]
    assert len(names) == len(set(names))
    from drillctl.question import PLAN_HEADLINE, STEP_HEADLINE, StudyQuestion
    from drillctl.scenario import StabilitySpec
    from drillctl.stability.study import STABILITY_UNITS, study_stability_frame

    # every column `runs show` picks for a study's question is declared
    for plan in (False, True):
        q = StudyQuestion(plan=plan, model="lfm", saturation_off=True,
                          headline=PLAN_HEADLINE if plan else STEP_HEADLINE)
        every = ["run_id", "controller", "status", *q.headline, "max_duty"]
        assert q.show_columns(names) == every
    frame = study_stability_frame(scen, StabilitySpec())
    assert list(frame.columns) == [c.name for c in schema.STUDY_STABILITY]
    assert set(STABILITY_UNITS) == set(frame.select_dtypes("number").columns)
    with pytest.raises(ValueError, match="unknown role"):
        schema.by_role("metrics")


def test_stored_time_series_are_the_declared_columns(db):
    """A kept run's time series: the declared columns, types and units (run_id the runs
    table's type), the recorded signals in their stored units."""
    parts = sorted((db / "timeseries").rglob("part-*.parquet"))
    assert parts
    s = pq.read_schema(parts[0])
    assert s.names == [c.name for c in schema.TIMESERIES]
    for c in schema.TIMESERIES:
        assert s.field(c.name).type == c.arrow_type, c.name
    assert s.field("run_id").type == schema.column("run_id").arrow_type
    ts = pd.read_parquet(parts[0])
    runs = pd.read_parquet(db / "runs")
    assert set(ts["run_id"]) <= set(runs["run_id"])
    # dls recorded in rad/ft, stored in deg/100ft: |U_dls| never above K_dls (8 deg/100ft)
    assert ts["dls_deg_per_100ft"].abs().max() <= 8.0 * (1 + 1e-12)
    assert set(ts["phase"]) == {1}  # the LFM


def test_a_simulated_run_stores_null_only_where_declared_nullable(db):
    runs = pd.read_parquet(db / "runs")
    ok = runs[runs["status"] != "failed"]
    assert len(ok) == len(runs)
    for c in schema.RUNS:
        if not c.nullable:
            assert ok[c.name].notna().all(), c.name
