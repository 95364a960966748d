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
* **continuous** keys (:data:`APPLY`): the tool, attitudes, formation rates, gains, the
  predictor's model scales, servo and open-loop values.  A batch's values of such a key are
  one float64 array in internal units that :func:`pack_rows` writes straight into the
  kernel arrays of :mod:`drillctl.kernels.layout` (the derived entries too: targets given
  as offsets follow the initial attitude, per-a gain scales follow the ROP and K_dls,
  formation schedules follow the rates, the predictor's model K_dls follows the tool's and
  its scale).  The values are exactly those :func:`drillctl.packing.pack` gives the
  scenario the whole file would resolve to at that point (a test checks it bit for bit).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..constants import RAD_PER_FT_TO_DEG_PER_100FT
from ..gains import gain_scales
from ..kernels import layout as L
from ..packing import Packed, formation_of, stack, survey_stations
from ..scenario import Disturbance, FormationStep, Scenario
from .points import DesignRows, Parameter

#: Continuous key -> the params column it sets (None: handled by name in pack_rows).
APPLY: dict[str, int | None] = {
    "tool.kdls": L.KDLS,
    "tool.rop": None,
    "tool.sensor_offset": L.D_T,
    "tool.delay": L.DELAY,
    "initial.inc": L.INC0,
    "initial.azi": L.AZI0,
    "initial.md": L.MD0,
    "initial.tvd": L.TVD0,
    "initial.north": L.NORTH0,
    "initial.east": L.EAST0,
    "target.inc": None,
    "target.azi": None,
    "target.inc_offset": None,
    "target.azi_offset": None,
    "disturbance.drop_rate": None,
    "disturbance.turn_rate": None,
    "controller.kpi": L.KPI,
    "controller.kpa": L.KPA,
    "controller.predictor_kdls_scale": None,
    "controller.predictor_delay_scale": L.SMITH_DELAY_SCALE,
    "servo.ta": L.TA_S,
    "servo.kp": L.KP_S,
    "servo.kvp": L.KVP,
    "servo.kvi": L.KVI_S,
    "servo.cycle": L.CYCLE_S,
    "servo.nutate_rate": L.NUTATE_S,
    "openloop.u_inc": L.U_INC_OL,
    "openloop.u_azi": L.U_AZI_OL,
}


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
    """

    scenario: Scenario
    packed: Packed
    digest: bytes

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
    """

    continuous: tuple[Parameter, ...]
    inc: Target
    azi: Target
    steps_set_drop: tuple[bool, ...] = ()
    steps_set_turn: tuple[bool, ...] = ()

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
    return Layout(continuous, channel("inc"), channel("azi"), drop, turn)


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
        if f"target.{ch}" in col:
            p[:, r] = col[f"target.{ch}"]
        elif t.offset is not None:  # eq: target = initial + offset, as the spec adds them
            p[:, r] = p[:, x0] + col.get(f"target.{ch}_offset", t.offset)
    if "tool.kdls" in col or "controller.predictor_kdls_scale" in col:
        # the predictor's model K_dls: the tool's times the model's scale
        scale = col.get("controller.predictor_kdls_scale")
        if scale is None:
            scale = np.array([g.scenario.controller.predictor_kdls_scale
                              for g in groups])[group_of]
        p[:, L.SMITH_KDLS] = p[:, L.KDLS] * scale
    per_a = np.array([g.scenario.controller.gain_basis == "per-a" for g in groups])[group_of]
    if per_a.any():
        depth = np.array([g.scenario.controller.domain == "depth" for g in groups])[group_of]
        p[:, L.GAIN_SCALE] = gain_scales(per_a, depth, pk.rop_ft_per_min[:, 0], p[:, L.KDLS])
    _formations(pk, layout, groups, group_of, col, seeds)
    rates = np.array([(g.scenario.disturbance.drop_rate_rad_per_ft,
                       g.scenario.disturbance.turn_rate_rad_per_ft) for g in groups])[group_of]
    drop = np.array(col.get("disturbance.drop_rate", rates[:, 0]), dtype=np.float64)
    turn = np.array(col.get("disturbance.turn_rate", rates[:, 1]), dtype=np.float64)
    pk = _surveys(pk, layout, groups, group_of, seeds, drop, turn)
    return pk, drop, turn


def _surveys(pk: Packed, layout: Layout, groups: list[Group], group_of: np.ndarray,
             seeds: np.ndarray, drop: np.ndarray, turn: np.ndarray) -> Packed:
    """Each surveyed run's stations (:func:`drillctl.packing.survey_stations`: they follow
    its ROP, sensor offset, delay and seed) in place of its group's."""
    has = np.array([g.scenario.survey is not None for g in groups], dtype=bool)[group_of]
    if not has.any():
        return pk
    rows = np.flatnonzero(has)
    st = [survey_stations(run_scenario(groups[group_of[i]].scenario, layout, pk, int(i),
                                       float(drop[i]), float(turn[i]), int(seeds[i])))
          for i in rows]
    k = max([1, pk.survey.shape[1]] + [x.shape[0] for x in st])
    survey = np.full((len(group_of), k, 4), np.inf)
    survey[:, : pk.survey.shape[1]] = pk.survey
    count = pk.survey_n.copy()
    for i, x in zip(rows.tolist(), st, strict=True):
        survey[i] = np.inf
        survey[i, : x.shape[0]] = x
        count[i] = x.shape[0]
    return replace(pk, survey=survey, survey_n=count)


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
    kdls_scale = s.controller.predictor_kdls_scale
    if "controller.predictor_kdls_scale" in keys:  # the model's K_dls over the tool's
        kdls_scale = float(p[L.SMITH_KDLS] / p[L.KDLS])
    k = int(pk.rop_n[i])
    tool = replace(s.tool, kdls_rad_per_ft=float(p[L.KDLS]), sensor_offset_ft=float(p[L.D_T]),
                   rop_schedule=tuple((float(t), float(v)) for t, v in zip(
                       pk.rop_t_min[i, :k], pk.rop_ft_per_min[i, :k], strict=True)),
                   delay_min=None if np.isnan(p[L.DELAY]) else float(p[L.DELAY]))
    out = replace(s, seed=seed, tool=tool,
                  initial=replace(s.initial, inc_rad=float(p[L.INC0]), azi_rad=float(p[L.AZI0])),
                  target=replace(s.target, inc_rad=float(p[L.R_INC]), azi_rad=float(p[L.R_AZI])),
                  controller=replace(s.controller, kpi=float(p[L.KPI]), kpa=float(p[L.KPA]),
                                     predictor_delay_scale=float(p[L.SMITH_DELAY_SCALE]),
                                     predictor_kdls_scale=kdls_scale),
                  servo=replace(s.servo, ta_s=float(p[L.TA_S]), kp_per_s=float(p[L.KP_S]),
                                kvp=float(p[L.KVP]), kvi_per_s=float(p[L.KVI_S]),
                                cycle_s=float(p[L.CYCLE_S]),
                                nutate_rate_rad_per_s=float(p[L.NUTATE_S])),
                  openloop=replace(s.openloop, u_inc=float(p[L.U_INC_OL]),
                                   u_azi=float(p[L.U_AZI_OL])),
                  start=replace(s.start, md_ft=float(p[L.MD0]), tvd_ft=float(p[L.TVD0]),
                                north_ft=float(p[L.NORTH0]), east_ft=float(p[L.EAST0])))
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


# ----------------------------------------------------------------------- runs columns


def parameter_columns(pk: Packed, groups: list[Group], group_of: np.ndarray,
                      drop_rad_per_ft: np.ndarray, turn_rad_per_ft: np.ndarray) -> dict:
    """The ``parameter`` columns of :data:`drillctl.schema.RUNS` from a batch's kernel
    arrays (numbers), base formation rates and groups (names), in the schema's units."""
    p = pk.params
    rop0 = pk.rop_ft_per_min[:, 0]

    def text(get):
        return np.array([get(g.scenario) for g in groups], dtype=object)[group_of]

    def number(get):
        return np.array([get(g.scenario) for g in groups], dtype=np.float64)[group_of]

    fixed = p[:, L.DELAY]
    offset_over_rop = p[:, L.D_T] / rop0  # eq (72) at t = 0 (Tool.delay0_min)
    return {
        "model": text(lambda s: s.model),
        "controller": text(lambda s: s.controller.kind),
        "compensator": text(lambda s: s.controller.compensator),
        "gain_basis": text(lambda s: s.controller.gain_basis),
        "delay_min": np.where(np.isnan(fixed), offset_over_rop, fixed),
        "rop_ft_per_hr": rop0 * 60.0,
        "inc0_deg": np.degrees(p[:, L.INC0]),
        "azi0_deg": np.degrees(p[:, L.AZI0]),
        "inc_target_deg": np.degrees(p[:, L.R_INC]),
        "azi_target_deg": np.degrees(p[:, L.R_AZI]),
        "md0_ft": p[:, L.MD0].copy(),
        "tvd0_ft": p[:, L.TVD0].copy(),
        "north0_ft": p[:, L.NORTH0].copy(),
        "east0_ft": p[:, L.EAST0].copy(),
        "kdls_deg_per_100ft": p[:, L.KDLS] * RAD_PER_FT_TO_DEG_PER_100FT,
        "tool_sensor_offset_ft": p[:, L.D_T].copy(),
        "drop_rate_deg_per_100ft": drop_rad_per_ft * RAD_PER_FT_TO_DEG_PER_100FT,
        "turn_rate_deg_per_100ft": turn_rad_per_ft * RAD_PER_FT_TO_DEG_PER_100FT,
        "kpi": p[:, L.KPI].copy(),
        "kii_per_min": p[:, L.KII].copy(),
        "kpa": p[:, L.KPA].copy(),
        "kia_per_min": p[:, L.KIA].copy(),
        "saturate": p[:, L.SAT] != 0.0,
        "antiwindup": text(lambda s: s.controller.antiwindup),
        "servo_ta_s": p[:, L.TA_S].copy(),
        "servo_kp_per_s": p[:, L.KP_S].copy(),
        "servo_kvp": p[:, L.KVP].copy(),
        "servo_kvi_per_s": p[:, L.KVI_S].copy(),
        "servo_cycle_s": p[:, L.CYCLE_S].copy(),
        "duration_min": number(lambda s: s.solver.duration_min),
        "step_min": number(lambda s: s.solver.step_min),
        "record_every_min": number(lambda s: s.solver.record_every_min),
    }


def margin_inputs(pk: Packed, groups: list[Group], group_of: np.ndarray,
                  drop_rad_per_ft: np.ndarray) -> dict[str, np.ndarray]:
    """The arguments of :func:`drillctl.stability.run_margins.attitude_margin_columns` for a
    batch, from its kernel arrays: each run's gains, gain basis and compensator (its group),
    K_dls, the ROP and delay at t = 0 (eq 72), the initial inclination and the base drop
    rate ``drop_rad_per_ft``."""
    p = pk.params
    rop0 = pk.rop_ft_per_min[:, 0]
    fixed = p[:, L.DELAY]

    def flag(get):
        return np.array([get(g.scenario.controller) for g in groups], dtype=bool)[group_of]

    return {
        "kpi": p[:, L.KPI], "kii_per_min": p[:, L.KII],
        "kpa": p[:, L.KPA], "kia_per_min": p[:, L.KIA],
        "per_a": flag(lambda c: c.gain_basis == "per-a"),
        "azimuth_compensated": flag(lambda c: c.compensator != "none"),
        "kdls_rad_per_ft": p[:, L.KDLS], "rop_ft_per_min": rop0,
        "inc_rad": p[:, L.INC0],
        "delay_min": np.where(np.isnan(fixed), p[:, L.D_T] / rop0, fixed),
        "drop_rate_rad_per_ft": drop_rad_per_ft,
    }
