"""Design columns -> kernel arrays: how each varied key lands in a batch, with no scenarios.

A study's design keys fall into two kinds:

* **discrete** keys (:func:`is_discrete`): the model, the solver settings, the formation
  draws (``disturbance.random.*``), the integral gains (their unit follows the controller's
  domain), the ``[plan]`` and ``[survey]`` keys (and in a file with a plan the start and
  target keys, :data:`ON_PLAN`), and every str/bool/int key (controller kind, compensator,
  domain, predictor, saturation, anti-windup, gain basis, cycle mode).  They take finitely
  many values (a grid axis or ``dist = "choice"``); each combination is one :class:`Group`,
  resolved once through :func:`drillctl.spec.scenario_from_raw` into a validated base
  scenario and its packed kernel row.
* **continuous** keys (:data:`APPLY`, the keys :mod:`drillctl.parameters` declares
  ``design = "continuous"``): the tool, attitudes, formation rates, gains, the predictor's
  model scales, servo and open-loop values.  A batch's values of such a key are one float64
  array in internal units that :func:`pack_rows` writes straight into the key's slot of the
  kernel arrays of :mod:`drillctl.kernels.layout`, and the entries derived from it too
  (targets given as offsets follow the initial attitude, formation schedules follow the
  rates, the ROP schedule follows the ROP; the slots of
  :data:`drillctl.parameters.DERIVED_SLOTS` by :func:`drillctl.packing.derive_slots`).  The
  values are exactly those :func:`drillctl.packing.pack` gives the scenario the whole file
  would resolve to at that point (a test checks it bit for bit).

The stored parameter columns (:func:`parameter_columns`) are read from the same
declarations: a value as written (a design value, or a quantity the file or a discrete
design value writes: :func:`written_values`) converted from its own unit to the column's,
else the key's slot or scenario attribute converted from the scenario's unit, or for the
columns declared ``derived`` their rule in :data:`DERIVED_COLUMNS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np

from ..constants import factor
from ..kernels import layout as L
from ..packing import (
    Packed,
    delay0_min,
    derive_slots,
    draw_arrays,
    formation_of,
    stack,
    survey_draws,
    survey_stations,
)
from ..parameters import PARAMS, STORED, Param, Stored, attr_of
from ..scenario import Disturbance, FormationStep, Scenario
from .points import DesignRows, Parameter

#: Continuous key -> the params column it sets (None: its physics in :func:`pack_rows`:
#: the ROP schedule, targets as offsets, the formation rates, the predictor's model K_dls).
APPLY: dict[str, int | None] = {k: p.slot for k, p in PARAMS.items()
                                if p.design == "continuous"}
#: The continuous keys :func:`run_scenario` reads back from their slot.
_READ_BACK: tuple[Param, ...] = tuple(p for p in PARAMS.values()
                                      if p.design == "continuous" and p.slot is not None)


#: Keys resolved per value in a file with a ``[plan]``: the start depth places the run on
#: the plan (its attitude, position and reference there) and the initial attitude picks the
#: plan azimuth's branch, as :mod:`drillctl.spec` resolves them.
ON_PLAN = frozenset(k for k in APPLY if k.split(".", 1)[0] in ("initial", "target"))


def is_discrete(p: Parameter, follows_plan: bool = False) -> bool:
    """Whether a design parameter is resolved per combination (:class:`Group`);
    ``follows_plan``: the study file has a ``[plan]`` (:data:`ON_PLAN` keys then are)."""
    return (p.key not in APPLY or p.kind in ("str", "bool", "int")
            or (follows_plan and p.key in ON_PLAN))


@dataclass(frozen=True)
class Target:
    """How the file gives one target channel: an absolute value (``offset`` None, the
    group's packed target kept) or an offset from the initial attitude [rad]."""

    offset: float | None


@dataclass(frozen=True)
class Group:
    """One combination of the design's discrete values: the validated scenario of the file
    with those values (continuous keys at the file's own values) and its kernel row.

    Attributes
    ----------
    scenario : Scenario
    packed : Packed
        ``pack([scenario])``.
    digest : bytes
        Hash of the scenario's canonical text (name and seed left out): the run ids of the
        group's runs are hashed from it, the continuous values and the seed.
    written : mapping of str to float
        Stored column -> the value the group's file (and discrete design values) write for
        it, in the column's unit (:func:`written_values`).
    """

    scenario: Scenario
    packed: Packed
    digest: bytes
    written: Mapping[str, float] = field(default_factory=dict)

    @property
    def batch_key(self) -> tuple:
        """Runs of groups with equal keys share one kernel call."""
        return (self.scenario.model, self.scenario.solver)


@dataclass(frozen=True)
class Layout:
    """What :func:`pack_rows` needs to know of the study file (same for every group).

    Attributes
    ----------
    continuous : tuple of Parameter
        The design's continuous parameters (internal values in :class:`DesignRows` order).
    inc, azi : Target
        How the file gives each target channel.
    steps_set_drop, steps_set_turn : tuple of bool
        Per ``disturbance.steps`` entry: whether a drop (turn) rate is written at or before
        it (else it carries the run's base rate, as :mod:`drillctl.spec` resolves it).
    stored_factors : tuple of float
        Per continuous parameter: the factor from its design unit to its stored column's
        unit (1 for the same unit: a value is stored as written).
    """

    continuous: tuple[Parameter, ...]
    inc: Target
    azi: Target
    steps_set_drop: tuple[bool, ...] = ()
    steps_set_turn: tuple[bool, ...] = ()
    stored_factors: tuple[float, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.continuous)


@dataclass(frozen=True)
class RunBatch:
    """A batch of runs as arrays.

    Attributes
    ----------
    run_id : object ndarray [n]
        Content ids (:meth:`drillctl.study.plan.Plan.run_ids`).
    rows : DesignRows
        The runs' design rows (index, seeds, values in the design's units).
    values : float64 ndarray [n, k]
        The continuous design values in internal units (:attr:`Layout.continuous` order).
    group_of : int64 ndarray [n]
        Each run's group, as a position in ``groups``.
    groups : tuple of Group
        The groups of the batch's runs.
    """

    run_id: np.ndarray
    rows: DesignRows
    values: np.ndarray
    group_of: np.ndarray
    groups: tuple[Group, ...]

    def __len__(self) -> int:
        return len(self.run_id)

    def take(self, sel: np.ndarray) -> RunBatch:
        """The runs at ``sel`` (index array or mask); the same groups."""
        return RunBatch(self.run_id[sel], self.rows.take(sel), self.values[sel],
                        self.group_of[sel], self.groups)


def layout_of(continuous: tuple[Parameter, ...], raw: Mapping, convert_offset) -> Layout:
    """The :class:`Layout` of a study file (``raw``: its TOML, overrides applied).

    ``convert_offset(channel) -> float`` parses the file's ``target.<channel>_offset``
    (0 when absent).
    """
    target = raw.get("target", {})
    keys = {p.key for p in continuous}

    def channel(ch: str) -> Target:
        if "plan" in raw:  # the plan's reference at the start (per group: ON_PLAN keys)
            return Target(None)
        if f"target.{ch}" in keys:
            return Target(None)
        if f"target.{ch}_offset" in keys:
            return Target(0.0)
        return Target(None if ch in target else convert_offset(ch))

    steps = raw.get("disturbance", {}).get("steps", [])
    drop = tuple(any("drop_rate" in s for s in steps[: i + 1]) for i in range(len(steps)))
    turn = tuple(any("turn_rate" in s for s in steps[: i + 1]) for i in range(len(steps)))
    return Layout(continuous, channel("inc"), channel("azi"), drop, turn,
                  tuple(_unit_factor(p.unit, PARAMS[p.key].columns[0].unit)
                        for p in continuous))


def _unit_factor(unit: str | None, column_unit: str) -> float:
    """The factor from a value's unit as written to its column's: 1 for the same text (or a
    plain number), pint's otherwise (NaN: another dimension)."""
    if unit is None or unit.replace(" ", "") == column_unit.replace(" ", ""):
        return 1.0
    from ..units import same_dimension, unit_factor  # the parent only: the design is built there

    return unit_factor(unit, column_unit) if same_dimension(unit, column_unit) else math.nan


def written_values(raw: Mapping) -> dict[str, float]:
    """Stored column -> its value as a file writes it: every quantity ``"<number> <unit>"``
    of a key with a stored column, converted from the unit written to the column's
    (``"15 deg"`` -> 15.0 in ``inc0_deg``, exactly); of a key stored in a column per unit
    (the integral gains) the column of its dimension.  A column holds the written value of
    its own key only (``inc_target_offset_deg`` that of ``target.inc_offset``), so a value
    the file writes is the run's value of that column."""
    from ..units import split_quantity  # the parent only

    out: dict[str, float] = {}
    for p in PARAMS.values():
        if not p.columns or p.unit is None:
            continue
        node = raw
        for part in p.key.split("."):
            node = node.get(part) if isinstance(node, Mapping) else None
        parts = split_quantity(node) if isinstance(node, str) else None
        if parts is None:
            continue
        number, unit = parts
        for c in p.columns:
            f = _unit_factor(unit, c.unit)
            if not math.isnan(f):
                out[c.name] = number * f
    return out


def internal_columns(rows: DesignRows, continuous: tuple[Parameter, ...]) -> np.ndarray:
    """float64 [n, k]: the continuous design values of the rows in internal units."""
    out = np.empty((len(rows), len(continuous)))
    for j, p in enumerate(continuous):
        out[:, j] = np.asarray(rows.values[p.key], dtype=np.float64) * p.factor
    return out


def pack_rows(layout: Layout, groups: list[Group], group_of: np.ndarray,
              values: np.ndarray, seeds: np.ndarray) -> tuple[Packed, np.ndarray, np.ndarray]:
    """The kernel arrays of a batch: each run's group row with its continuous values set.

    Parameters
    ----------
    layout : Layout
    groups : list of Group
        The groups of the batch.
    group_of : int64 ndarray [n]
        Position in ``groups`` of each run's group.
    values : float64 ndarray [n, k]
        :func:`internal_columns` of the runs.
    seeds : int64 ndarray [n]
        The runs' seeds (random formations draw from them).

    Returns
    -------
    packed : Packed
    drop_rad_per_ft, turn_rad_per_ft : float64 ndarray [n]
        Each run's base formation rates (``disturbance.drop_rate`` / ``turn_rate``, before
        steps and random draws).
    """
    pk = stack([g.packed for g in groups]).take(group_of)
    p = pk.params
    col = {key: values[:, j] for j, key in enumerate(layout.keys)}
    for key, v in col.items():
        if APPLY[key] is not None:
            p[:, APPLY[key]] = v
    if "tool.rop" in col:  # a constant ROP replaces the file's schedule
        pk.rop_t_min[:] = np.inf
        pk.rop_t_min[:, 0] = 0.0
        pk.rop_ft_per_min[:] = 1.0
        pk.rop_ft_per_min[:, 0] = col["tool.rop"]
        pk.rop_n[:] = 1
    for ch, t, r, x0 in (("inc", layout.inc, L.R_INC, L.INC0), ("azi", layout.azi, L.R_AZI,
                                                                 L.AZI0)):
        if f"target.{ch}" not in col and t.offset is not None:
            # eq: target = initial + offset, as the spec adds them
            p[:, r] = p[:, x0] + col.get(f"target.{ch}_offset", t.offset)
    ctl = [g.scenario.controller for g in groups]
    scale = col.get("controller.predictor_kdls_scale")
    if scale is None:
        scale = np.array([c.predictor_kdls_scale for c in ctl])[group_of]
    derive_slots(p, pk.rop_ft_per_min[:, 0], scale,
                 np.array([c.gain_basis == "per-a" for c in ctl])[group_of],
                 np.array([c.domain == "depth" for c in ctl])[group_of])
    _formations(pk, layout, groups, group_of, col, seeds)
    rates = np.array([(g.scenario.disturbance.drop_rate_rad_per_ft,
                       g.scenario.disturbance.turn_rate_rad_per_ft) for g in groups])[group_of]
    drop = np.array(col.get("disturbance.drop_rate", rates[:, 0]), dtype=np.float64)
    turn = np.array(col.get("disturbance.turn_rate", rates[:, 1]), dtype=np.float64)
    pk = _surveys(pk, layout, groups, group_of, seeds, drop, turn)
    return pk, drop, turn



def packed_batches(plan, chunk: int):
    """The design of ``plan`` in chunks of ``chunk`` runs, packed as a sweep's worker packs
    them (:func:`pack_rows`): ``(batch, groups, packed, drop, turn)`` for each chunk that
    holds runs."""
    for start in range(0, len(plan), chunk):
        b, _ = plan.batch(start, start + chunk)
        if b is None:
            continue
        groups = list(b.groups)
        pk, drop, turn = pack_rows(plan.layout, groups, b.group_of, b.values, b.rows.seed)
        yield b, groups, pk, drop, turn

def _surveys(pk: Packed, layout: Layout, groups: list[Group], group_of: np.ndarray,
             seeds: np.ndarray, drop: np.ndarray, turn: np.ndarray) -> Packed:
    """Each surveyed run's stations (:func:`drillctl.packing.survey_stations`: they follow
    its ROP, sensor offset, delay and seed) and drawn errors
    (:func:`drillctl.packing.survey_draws`) in place of its group's."""
    has = np.array([g.scenario.survey is not None for g in groups], dtype=bool)[group_of]
    if not has.any():
        return pk
    rows = np.flatnonzero(has)
    scens = [run_scenario(groups[group_of[i]].scenario, layout, pk, int(i), float(drop[i]),
                          float(turn[i]), int(seeds[i])) for i in rows]
    st = [survey_stations(sc) for sc in scens]
    k = max([1, pk.survey.shape[1]] + [x.shape[0] for x in st])
    drawn: list = [None] * len(group_of)
    for i, sc, x in zip(rows.tolist(), scens, st, strict=True):
        drawn[i] = survey_draws(sc, x.shape[0])
    survey = np.full((len(group_of), k, 4), np.inf)
    survey[:, : pk.survey.shape[1]] = pk.survey
    count = pk.survey_n.copy()
    for i, x in zip(rows.tolist(), st, strict=True):
        survey[i] = np.inf
        survey[i, : x.shape[0]] = x
        count[i] = x.shape[0]
    return replace(pk, survey=survey, survey_n=count, draws=draw_arrays(drawn, k))


def _formations(pk: Packed, layout: Layout, groups: list[Group], group_of: np.ndarray,
                col: dict, seeds: np.ndarray) -> None:
    """Formation schedules: the rates written in place where the file has neither steps nor
    random draws; otherwise each run's schedule built as the scenario would build it."""
    drop, turn = col.get("disturbance.drop_rate"), col.get("disturbance.turn_rate")
    simple = np.array([not g.scenario.disturbance.steps and g.scenario.disturbance.random
                       is None for g in groups])[group_of]
    if simple.all():
        if drop is not None:
            pk.dist_alpha_rad_per_ft[:, 0] = drop
        if turn is not None:
            pk.dist_vtr_rad_per_ft[:, 0] = turn
        return
    scheds = []
    for i in range(len(group_of)):
        s = groups[group_of[i]].scenario
        d = s.disturbance
        if not simple[i] or drop is not None or turn is not None:
            d = _disturbance(d, layout, None if drop is None else float(drop[i]),
                             None if turn is None else float(turn[i]))
        rop = tuple((float(t), float(v)) for t, v in
                    zip(pk.rop_t_min[i, : pk.rop_n[i]], pk.rop_ft_per_min[i, : pk.rop_n[i]],
                        strict=True))
        scheds.append(formation_of(d, int(seeds[i]), rop, s.solver.duration_min))
    width = max(len(f) for f in scheds)
    if width > pk.dist_t_min.shape[1]:
        n = len(group_of)
        extra = width - pk.dist_t_min.shape[1]
        object.__setattr__(pk, "dist_t_min", np.hstack([pk.dist_t_min,
                                                        np.full((n, extra), np.inf)]))
        for name in ("dist_alpha_rad_per_ft", "dist_vtr_rad_per_ft"):
            object.__setattr__(pk, name, np.hstack([getattr(pk, name), np.zeros((n, extra))]))
    for i, f in enumerate(scheds):
        k = len(f)
        pk.dist_n[i] = k
        pk.dist_t_min[i, :] = np.inf
        pk.dist_alpha_rad_per_ft[i, :] = 0.0
        pk.dist_vtr_rad_per_ft[i, :] = 0.0
        pk.dist_t_min[i, :k] = [x[0] for x in f]
        pk.dist_alpha_rad_per_ft[i, :k] = [x[1] for x in f]
        pk.dist_vtr_rad_per_ft[i, :k] = [x[2] for x in f]


def run_scenario(s: Scenario, layout: Layout, pk: Packed, i: int, drop: float,
                 turn: float, seed: int) -> Scenario:
    """Run ``i`` of a packed batch as a :class:`Scenario`: its group's scenario ``s`` with
    the run's continuous values read back from the kernel arrays (for the code that needs a
    scenario per run: the automatic step, the depth-domain and Smith-predictor margins)."""
    p = pk.params[i]
    keys = set(layout.keys)
    values: dict[str, object] = {}
    for q in _READ_BACK:  # every continuous key with a slot, from it
        v = float(p[q.slot])
        values[q.attr] = None if q.default is None and math.isnan(v) else v
    if "controller.predictor_kdls_scale" in keys:  # the model's K_dls over the tool's
        values["controller.predictor_kdls_scale"] = float(p[L.SMITH_KDLS] / p[L.KDLS])
    k = int(pk.rop_n[i])
    values["tool.rop_schedule"] = tuple((float(t), float(v)) for t, v in zip(
        pk.rop_t_min[i, :k], pk.rop_ft_per_min[i, :k], strict=True))
    out = _with_attrs(replace(s, seed=seed), values)
    if keys & {"disturbance.drop_rate", "disturbance.turn_rate"}:
        out = replace(out, disturbance=_disturbance(s.disturbance, layout, drop, turn))
    return out


def _disturbance(d: Disturbance, layout: Layout, drop: float | None,
                 turn: float | None) -> Disturbance:
    """The disturbance with new base rates; steps that write no rate of their own carry the
    new one (as the spec carries the base rate into them)."""
    drop = d.drop_rate_rad_per_ft if drop is None else drop
    turn = d.turn_rate_rad_per_ft if turn is None else turn
    steps = tuple(
        FormationStep(st.t_min,
                      st.drop_rate_rad_per_ft if layout.steps_set_drop[i] else drop,
                      st.turn_rate_rad_per_ft if layout.steps_set_turn[i] else turn)
        for i, st in enumerate(d.steps)
    )
    return replace(d, drop_rate_rad_per_ft=drop, turn_rate_rad_per_ft=turn, steps=steps)


def _with_attrs(obj, values: Mapping[str, object]):
    """``obj`` with the values at dotted attribute paths replaced (frozen dataclasses)."""
    here: dict[str, object] = {}
    below: dict[str, dict[str, object]] = {}
    for path, v in values.items():
        head, _, rest = path.partition(".")
        if rest:
            below.setdefault(head, {})[rest] = v
        else:
            here[head] = v
    for head, sub in below.items():
        here[head] = _with_attrs(getattr(obj, head), sub)
    return replace(obj, **here)


# ----------------------------------------------------------------------- runs columns


def _scale(column: str) -> float:
    """The factor from a stored column's key's unit (the scenario's) to the column's."""
    q, c = _STORED_BY_NAME[column]
    return factor(q.unit, c.unit)


_STORED_BY_NAME = {c.name: (q, c) for q, c in STORED}

#: The rule of each stored column declared ``derived``: values in the column's unit from
#: a batch's view (``p``: params [n, N_PARAMS], ``rop0``: ROP at t = 0 [ft/min], ``drop``,
#: ``turn``: base formation rates [rad/ft], ``depth``: depth-domain runs).
DERIVED_COLUMNS: dict[str, Callable[[SimpleNamespace], np.ndarray]] = {
    "rop_ft_per_hr": lambda v: v.rop0 * _scale("rop_ft_per_hr"),
    "delay_min": lambda v: delay0_min(v.p, v.rop0) * _scale("delay_min"),
    "inc_target_offset_deg": lambda v: (v.p[:, L.R_INC] - v.p[:, L.INC0])
    * _scale("inc_target_offset_deg"),
    "azi_target_offset_deg": lambda v: (v.p[:, L.R_AZI] - v.p[:, L.AZI0])
    * _scale("azi_target_offset_deg"),
    "drop_rate_deg_per_100ft": lambda v: v.drop * _scale("drop_rate_deg_per_100ft"),
    "turn_rate_deg_per_100ft": lambda v: v.turn * _scale("turn_rate_deg_per_100ft"),
    # an integral gain: the slot's value (1/min or 1/ft, its domain's) in its domain's
    # column, null in the other
    "kii_per_min": lambda v: np.where(v.depth, np.nan, v.p[:, L.KII]),
    "kii_per_ft": lambda v: np.where(v.depth, v.p[:, L.KII], np.nan),
    "kia_per_min": lambda v: np.where(v.depth, np.nan, v.p[:, L.KIA]),
    "kia_per_ft": lambda v: np.where(v.depth, v.p[:, L.KIA], np.nan),
}


def parameter_columns(pk: Packed, groups: list[Group], group_of: np.ndarray,
                      drop_rad_per_ft: np.ndarray, turn_rad_per_ft: np.ndarray,
                      design: Mapping[str, np.ndarray] | None = None) -> dict:
    """The ``parameter`` columns of :data:`drillctl.schema.RUNS` of a batch, in the schema's
    units, from the declarations of :mod:`drillctl.parameters` (module docstring).

    Parameters
    ----------
    pk : Packed
        The batch's kernel arrays (:func:`pack_rows`).
    groups, group_of
        The batch's groups (their scenarios give the names, flags and the values no slot
        holds; their :attr:`Group.written` values) and each run's group.
    drop_rad_per_ft, turn_rad_per_ft : float64 ndarray [n]
        Each run's base formation rates.
    design : mapping of str to ndarray [n], optional
        The batch's continuous design values by key, in the key's column unit (as drawn
        or written: a design value is stored as it is).
    """
    p = pk.params
    design = design or {}

    def per_group(values, dtype):
        return np.array(list(values), dtype=dtype)[group_of]

    view = SimpleNamespace(p=p, rop0=pk.rop_ft_per_min[:, 0], drop=drop_rad_per_ft,
                           turn=turn_rad_per_ft,
                           depth=per_group((g.scenario.controller.domain == "depth"
                                            for g in groups), bool))
    out = {}
    for q, c in STORED:
        if c.dtype != "float64":
            out[c.name] = _named(q, c, p, groups, group_of)
            continue
        if q.key in design:
            out[c.name] = np.array(design[q.key], dtype=np.float64, copy=True)
            continue
        if c.derived:
            v = np.asarray(DERIVED_COLUMNS[c.name](view), dtype=np.float64)
        elif q.slot is not None:
            v = p[:, q.slot] * factor(q.unit, c.unit)
        else:  # NaN (stored as null) where the scenario has no such part
            v = per_group((_number(attr_of(g.scenario, q.attr)) for g in groups),
                          np.float64) * factor(q.unit, c.unit)
        written = np.array([g.written.get(c.name, np.nan) for g in groups])
        given = ~np.isnan(written)
        if given.all():
            out[c.name] = written[group_of]
        elif given.any():
            out[c.name] = np.where(given[group_of], written[group_of], v)
        else:
            out[c.name] = v
    return out


def _number(v) -> float:
    return np.nan if v is None else float(v)


def _named(q: Param, c: Stored, p: np.ndarray, groups: list[Group], group_of: np.ndarray):
    """A text or flag column: the group scenario's value (a flag with a slot: the slot's)."""
    if c.dtype == "bool" and q.slot is not None:
        return p[:, q.slot] != 0.0
    flag = c.dtype == "bool" and not c.nullable  # a nullable flag keeps None: null
    return np.array([attr_of(g.scenario, q.attr) for g in groups],
                    dtype=bool if flag else object)[group_of]


def margin_inputs(pk: Packed, groups: list[Group], group_of: np.ndarray,
                  drop_rad_per_ft: np.ndarray) -> dict[str, np.ndarray]:
    """The arguments of :func:`drillctl.stability.run_margins.attitude_margin_columns` for a
    batch, from its kernel arrays: each run's gains, gain basis and compensator (its group),
    K_dls, the ROP and delay at t = 0 (eq 72), the initial inclination and the base drop
    rate ``drop_rad_per_ft``."""
    p = pk.params
    rop0 = pk.rop_ft_per_min[:, 0]

    def flag(get):
        return np.array([get(g.scenario.controller) for g in groups], dtype=bool)[group_of]

    return {
        "kpi": p[:, L.KPI], "kii_per_min": p[:, L.KII],
        "kpa": p[:, L.KPA], "kia_per_min": p[:, L.KIA],
        "per_a": flag(lambda c: c.gain_basis == "per-a"),
        "azimuth_compensated": flag(lambda c: c.compensator != "none"),
        "kdls_rad_per_ft": p[:, L.KDLS], "rop_ft_per_min": rop0,
        "inc_rad": p[:, L.INC0],
        "delay_min": delay0_min(p, rop0),
        "drop_rate_rad_per_ft": drop_rad_per_ft,
    }
