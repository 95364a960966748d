"""What a study report knows of a study's design, read back from its database record.

Which keys were swept and which sampled is taken from the study's own definition: the
stored ``spec_text`` is parsed again (``tomllib``, the stored ``--set`` overrides applied)
and :func:`drillctl.study.design.build_design` gives each parameter's role and unit, and
:func:`drillctl.spec.scenario_from_raw` the base scenario with its target attitude.  If
the record cannot be parsed (no ``spec_text``, or a spec this drillctl no longer accepts)
the roles are inferred from the columns (a parameter constant within every ``grid_index``
is swept, otherwise sampled) and the target is estimated from the final approach (median
final attitude of the converged runs); the report says so.

:func:`read_definition` returns a :class:`StudyDefinition`: each design parameter's role
(swept or sampled), unit and definition in the study file (:class:`ParameterInfo`), the
sampling method, the grid and sample counts and the target attitude of every run.

The database stores a design parameter once, in its fixed-unit schema column
(:func:`drillctl.schema.key_column`: ``tool.rop`` in ``rop_ft_per_hr``);
:func:`with_design_columns` gives the report its values in the study's own unit under the
dotted key (``tool.rop`` [the unit of the study file]), as the report shows them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..errors import DrillctlError
from ..schema import PARAMETERS, column, key_column

__all__ = ["ParameterInfo", "StudyDefinition", "read_definition", "with_design_columns"]

#: Parameter columns that follow from others when those vary (the delay from the ROP and
#: sensor offset, eq 72; targets and offsets from the initial attitude; the compensator
#: from the controller kind): an inferred design leaves them out when the other varied
#: columns determine them.
_DERIVED = ("delay_min", "inc_target_deg", "azi_target_deg", "inc_target_offset_deg",
            "azi_target_offset_deg", "compensator")


@dataclass(frozen=True)
class ParameterInfo:
    """A design parameter of a study: dotted key, role ("swept" or "sampled"), unit (the
    study's), its definition in the study file (TOML text) when known, and the runs column
    that stores it (:func:`drillctl.schema.key_column`, in that column's unit)."""

    key: str
    role: str
    unit: str
    definition: str = ""
    column: str = ""

    @property
    def stored(self) -> str:
        return self.column or key_column(self.key, self.unit).name


@dataclass(frozen=True)
class StudyDefinition:
    """What the report knows of a study's design.

    Attributes
    ----------
    parameters : tuple of ParameterInfo
    method : str or None
        Monte Carlo sampling method.
    n_grid, n_samples : int
    target_inc_rad, target_azi_rad : ndarray [n_runs] or None
        Target attitude of each run (row order of the runs table) [rad].
    from_spec : bool
        True when parsed from the stored spec text, False when inferred from the columns.
    note : str
        Why the definition was inferred (empty when from the spec).
    plan : WellPlan or None
        The base scenario's well plan (``[plan]``), None for a study with a ``[target]``
        or one whose spec could not be read.
    base : Scenario or None
        The base scenario as the spec resolves it (its survey and error model, target
        zone, offset wells), None when inferred from the columns.
    """

    parameters: tuple[ParameterInfo, ...]
    method: str | None
    n_grid: int
    n_samples: int
    target_inc_rad: np.ndarray | None
    target_azi_rad: np.ndarray | None
    from_spec: bool
    note: str = ""
    plan: Any = None
    base: Any = None

    def keys(self, role: str) -> list[str]:
        return [p.key for p in self.parameters if p.role == role]


# ----------------------------------------------------------------------------- definition


def _definition_text(raw: dict, section: str, key: str) -> str:
    node: Any = raw.get(section, {})
    if section == "montecarlo":
        node = node.get("params", {})
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return ""
        node = node[part]
    return _toml_value(node)


def _toml_value(v: Any) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def read_definition(record: dict, runs: pd.DataFrame) -> StudyDefinition:
    """The study's design and per-run targets, from its stored spec text (or inferred).

    Parameters
    ----------
    record : dict
        :meth:`RunDatabase.read_study`.
    runs : DataFrame or callable
        :meth:`RunDatabase.read_runs` of the study, or a function of a list of column names
        returning those of them the runs table has, over every run (only the columns the
        definition needs are asked for).
    """
    get = runs if callable(runs) else (lambda cols: runs[[c for c in cols if c in runs]])
    try:
        return _definition_from_spec(record, get)
    except (DrillctlError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
        inferred = [c.name for c in PARAMETERS] + ["grid_index", "sample_index"]
        return _inferred_definition(get(inferred),
                                    f"the study's spec could not be used ({exc})")


def _definition_from_spec(record: dict, get) -> StudyDefinition:
    from ..spec import Source, apply_overrides, scenario_from_raw
    from ..spec.fields import STUDY_SECTIONS
    from ..study.stored import stored_design, stored_raw

    raw = stored_raw(record)
    name = str(record.get("file") or "study.toml")
    source = Source(name, record["spec_text"])
    base_raw = {k: v for k, v in raw.items() if k not in STUDY_SECTIONS}
    base = scenario_from_raw(raw, source, overridden=set(record.get("overrides") or {}))
    design = stored_design(record, raw)
    params: list[ParameterInfo] = []
    if design is not None:
        for p in design.parameters:
            sec = "sweep" if p.source == "grid" else "montecarlo"
            params.append(ParameterInfo(p.key, "swept" if p.source == "grid" else "sampled",
                                        p.unit or "", _definition_text(raw, sec, p.key),
                                        key_column(p.key, p.unit).name))
    # Per-run targets: the base target, unless a varied key moves the initial attitude or
    # the target; then every distinct combination of those keys is resolved like the runner.
    moving = [p for p in params if p.key.split(".")[0] in ("initial", "target")]
    runs = get([p.stored for p in moving])
    n = len(runs)
    inc = np.full(n, base.target.inc_rad)
    azi = np.full(n, base.target.azi_rad)
    if moving and n:
        keys = [p.key for p in moving]
        view = with_design_columns(runs, moving)
        for combo, sub in view.groupby(keys, dropna=False):
            ov = {p.key: (f"{float(v)!r} {p.unit}" if p.unit else v)
                  for p, v in zip(moving, combo, strict=True)}
            scen = scenario_from_raw(apply_overrides(base_raw, ov), source)
            pos = runs.index.get_indexer(sub.index)
            inc[pos], azi[pos] = scen.target.inc_rad, scen.target.azi_rad
    return StudyDefinition(
        parameters=tuple(params),
        method=None if design is None else design.method,
        n_grid=1 if design is None else design.n_grid,
        n_samples=1 if design is None else design.n_samples,
        target_inc_rad=inc,
        target_azi_rad=azi,
        from_spec=True,
        plan=base.plan,
        base=base,
    )


def _inferred_definition(runs: pd.DataFrame, why: str) -> StudyDefinition:
    cand = [c.name for c in PARAMETERS if c.name in runs
            and runs[c.name].nunique(dropna=False) > 1]
    for d in _DERIVED:  # determined by the other varied columns: not a design key
        others = [c for c in cand if c != d]
        if d in cand and others and \
                (runs.groupby(others, dropna=False)[d].nunique(dropna=False) <= 1).all():
            cand.remove(d)
    params = []
    for c in cand:
        constant = ("grid_index" in runs.columns
                    and (runs.groupby("grid_index")[c].nunique(dropna=False) <= 1).all())
        col = column(c)
        params.append(ParameterInfo(col.key, "swept" if constant else "sampled", col.unit,
                                    column=c))
    n_grid = int(runs["grid_index"].nunique()) if "grid_index" in runs else 1
    n_samples = int(runs["sample_index"].nunique()) if "sample_index" in runs else 1
    return StudyDefinition(tuple(params), None, n_grid, n_samples, None, None, False,
                           note=why + "; parameter roles are inferred from the columns and "
                           "the target from the final approach.")


def with_design_columns(runs: pd.DataFrame, design) -> pd.DataFrame:
    """The runs with each design parameter also under its dotted key, in the study's unit
    (converted from its stored column), after the index columns; ``design`` a
    :class:`StudyDefinition` or its parameters.  ``attrs["units"]`` gains their units."""
    from ..units import unit_factor

    params = design.parameters if isinstance(design, StudyDefinition) else tuple(design)
    out = runs.copy()
    units = dict(runs.attrs.get("units", {}))
    cols = list(out.columns)
    at = cols.index("sample_index") + 1 if "sample_index" in cols else min(4, len(cols))
    for p in params:
        src = p.stored
        if src not in out or p.key in out:
            continue
        v = out[src]
        if pd.api.types.is_float_dtype(v):
            factor = unit_factor(column(src).unit, p.unit)
            v = v if factor == 1.0 else v * factor
        out.insert(at, p.key, v)
        at += 1
        units[p.key] = p.unit
    out.attrs["units"] = units
    return out
