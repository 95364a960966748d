"""Every study parameter is declared once, in drillctl.parameters, and the rest is derived.

These checks fail when a parameter is declared a second time somewhere else (a table keyed by
dotted keys outside drillctl/parameters.py, a stored parameter column written into
drillctl/schema.py by hand, a kernel slot or scenario attribute claimed twice) or when a
stored column, a kernel slot or a scenario attribute has no declaration.  The stored values
they derive are checked on the shipped studies: a value written in its column's unit is
stored as written, bit for bit.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from drillctl import parameters as P
from drillctl import scenario as sc
from drillctl import schema
from drillctl.kernels import layout as L
from drillctl.spec.fields import SCHEMA, SUB_FIELDS
from drillctl.study.columns import APPLY, DERIVED_COLUMNS, pack_rows
from drillctl.study.plan import load_study, make_plan
from drillctl.study.runner import batch_context
from drillctl.study.worker import _table, stored_parameters
from drillctl.units import split_quantity
from drillctl.wellpath.plan import WellPlan
from drillctl.wellpath.survey import Survey
from drillctl.wellpath.target import TargetZone
from drillctl.wellpath.uncertainty.propagation import ErrorModel
from drillctl.wellpath.uncertainty.terms import MODELS

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drillctl"
STUDIES = sorted(p for p in (ROOT / "studies").glob("*.toml") if "kharitonov" not in p.name)

#: The scenario's parts (an attribute path prefix) and their dataclasses.
PARTS = {"": sc.Scenario, "solver": sc.AutoSolver, "tool": sc.Tool, "initial": sc.Attitude,
         "target": sc.Attitude, "start": sc.StartPoint, "disturbance": sc.Disturbance,
         "disturbance.random": sc.RandomFormation, "controller": sc.Controller,
         "servo": sc.Servo, "openloop": sc.OpenLoop, "survey": Survey, "plan": WellPlan,
         "survey.error_model": ErrorModel, "target_zone": TargetZone}
#: Attributes that are the structure of a scenario, not one key's value: its parts, the ROP
#: and formation schedules, the integral gains per controller domain (``controller.kii``
#: reads ``kii_internal``), the plan's stations and tie-in (``drillctl.wellpath.plan``), the
#: automatic step's rule version (hashed into the run id, no key).
STRUCTURE = {"solver", "tool", "initial", "target", "start", "disturbance", "controller",
             "servo", "openloop", "survey", "plan", "tool.rop_schedule", "disturbance.steps",
             "disturbance.random", "controller.kii_per_min", "controller.kia_per_min",
             "controller.kii_per_ft", "controller.kia_per_ft", "plan.md_ft", "plan.inc_rad",
             "plan.azi_rad", "plan.tie_md_ft", "plan.tie_pos_ft", "survey.error_model",
             "survey.error_model.slot_allowance", "target_zone", "offset_wells",
             "solver.rule_version"}
#: Attributes whose dataclass default is not the key's: an AutoSolver's tolerance (the key
#: has none, ``step = "auto"`` needs it; the field's value stands over Solver's property).
OWN_DEFAULT = {"solver.tolerance_rad"}


def test_stored_parameter_columns_are_the_declarations():
    """schema.PARAMETERS is derived: the same columns, in declaration order, and no other
    column of the runs table claims a key."""
    assert schema.PARAMETERS == tuple(
        schema.Column(c.name, c.dtype, c.unit, "parameter", c.help, p.key, c.nullable,
                      since=c.since)
        for p, c in P.STORED)
    assert schema.by_role("parameter") == schema.PARAMETERS
    keyed = [c for c in schema.RUNS if c.key]
    assert keyed == list(schema.PARAMETERS)
    for c in keyed:
        assert c.name in {s.name for s in P.param(c.key).columns}
    names = [c.name for c in schema.RUNS]
    assert len(names) == len(set(names))


def test_every_kernel_slot_is_filled_by_one_declaration_or_derived():
    claims: dict[int, list[str]] = {i: [] for i in range(L.N_PARAMS)}
    for p in P.PARAMS.values():
        if p.slot is not None:
            claims[p.slot].append(p.key)
    for slot, what in P.DERIVED_SLOTS.items():
        claims[slot].append(f"derived: {what}")
    assert {s: c for s, c in claims.items() if len(c) != 1} == {}


def _attributes(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)} | {
        n for n, v in vars(cls).items() if isinstance(v, property)}


def test_every_scenario_attribute_is_declared_once_with_its_default():
    declared: dict[str, str] = {}
    for p in P.PARAMS.values():
        if p.attr:
            assert p.attr not in declared, (p.key, declared.get(p.attr))
            declared[p.attr] = p.key
            head, _, name = p.attr.rpartition(".")
            assert name in _attributes(PARTS[head]), p.key
    for prefix, cls in PARTS.items():
        for f in dataclasses.fields(cls):
            path = f"{prefix}.{f.name}" if prefix else f.name
            if path not in declared:
                assert path in STRUCTURE, f"{path}: a scenario attribute without declaration"
                continue
            if f.default is not dataclasses.MISSING and path not in OWN_DEFAULT:
                assert f.default == P.default(declared[path]), path  # the key's default


def test_the_spec_reads_the_declarations():
    keys = {f"{s}.{k}" for s, fields in SCHEMA.items() for k in fields}
    assert keys == {k for k, p in P.PARAMS.items()
                    if "." not in p.name and p.section not in ("plan", "offset_wells")}
    for s, fields in SCHEMA.items():
        for k, f in fields.items():
            assert f is P.param(f"{s}.{k}")
    assert set(SUB_FIELDS["disturbance.random"]) == {"interval", "drop_std", "turn_std"}
    assert set(APPLY) == {k for k, p in P.PARAMS.items() if p.design == "continuous"}
    assert {c.name for _, c in P.STORED if c.derived} == set(DERIVED_COLUMNS)


def test_the_error_models_declared_are_the_term_tables():
    assert P.ERROR_MODELS == tuple(MODELS)


class _Tables(ast.NodeVisitor):
    """Dict literals with two or more declared keys as their own keys."""

    def __init__(self):
        self.found: list[int] = []

    def visit_Dict(self, node):  # noqa: N802 - ast's name
        keys = [k.value for k in node.keys
                if isinstance(k, ast.Constant) and k.value in P.PARAMS and "." in k.value]
        if len(keys) >= 2:
            self.found.append(node.lineno)
        self.generic_visit(node)


def test_no_other_module_declares_a_table_of_parameters():
    """A table keyed by dotted keys (the unit, column or slot of each key) outside
    drillctl/parameters.py is a second declaration: it belongs in the declaration."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "parameters.py" and path.parent == PACKAGE:
            continue
        v = _Tables()
        v.visit(ast.parse(path.read_text(encoding="utf-8")))
        found += [f"{path.relative_to(ROOT)}:{line}" for line in v.found]
    assert found == []


def test_an_undeclared_runs_column_is_refused(tmp_path):
    study = load_study(STUDIES[0])
    plan = make_plan(study)
    b, _ = plan.batch(0, 1)
    with pytest.raises(ValueError, match="not declared.*kdls_deg_per_100"):
        _table(batch_context(plan), b, {"kdls_deg_per_100": [8.0]})


def _written(raw: dict) -> dict[str, tuple[float, str]]:
    """Dotted key -> (number, unit) of every quantity a file writes for a declared key."""
    out = {}
    for key in P.PARAMS:
        node = raw
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        q = split_quantity(node) if isinstance(node, str) else None
        if q is not None:
            out[key] = q
    return out


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_stored_values_are_the_values_as_written(path):
    """The parameter columns the worker stores hold a design value, and a quantity the file
    writes, as written when given in the column's own unit ("15 deg" -> 15.0 in inc0_deg,
    "8 deg/100ft" -> 8.0 in kdls_deg_per_100ft): equal bit for bit, no trip through
    radians.  (The first 64 runs of each study.)"""
    study = load_study(path)
    plan = make_plan(study)
    b, _ = plan.batch(0, min(len(plan), 64))
    pk, drop, turn = pack_rows(plan.layout, list(b.groups), b.group_of, b.values,
                               b.rows.seed)
    got = stored_parameters(batch_context(plan), b, pk, drop, turn)
    checked = 0
    design = {p.key: p for p in plan.design.parameters}
    for key, p in design.items():
        col = P.param(key).columns[0]
        if p.unit is not None and p.unit.replace(" ", "") == col.unit.replace(" ", ""):
            np.testing.assert_array_equal(got[col.name], b.rows.values[key], err_msg=key)
            checked += 1
    text = tomllib.loads(path.read_text(encoding="utf-8"))
    for key, (number, unit) in _written(text).items():
        cols = [c for c in P.param(key).columns if c.unit.replace(" ", "") == unit]
        if key in design or not cols:
            continue
        np.testing.assert_array_equal(got[cols[0].name], number, err_msg=key)
        checked += 1
    assert checked > 0


def test_a_value_in_another_unit_is_converted_from_it():
    """A value written in another unit than its column's is converted from the unit as
    written, to within a rounding of the exact value (0.5 m/min = 0.5 / 0.3048 * 60 ft/hr)."""
    study = load_study(ROOT / "studies" / "paper-table3-lfm.toml",
                       {"tool.rop": "0.5 m/min", "initial.inc": "0.25 rad"})
    plan = make_plan(study)
    b, _ = plan.batch(0, 1)
    pk, drop, turn = pack_rows(plan.layout, list(b.groups), b.group_of, b.values,
                               b.rows.seed)
    got = stored_parameters(batch_context(plan), b, pk, drop, turn)
    rop = float(Fraction(1, 2) / Fraction(3048, 10000) * 60)
    assert abs(got["rop_ft_per_hr"][0] - rop) <= 2.0 ** -52 * rop
    inc = math.degrees(0.25)
    assert abs(got["inc0_deg"][0] - inc) <= 2.0 ** -52 * inc
