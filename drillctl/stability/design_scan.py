"""``drillctl stability`` as the study runs: the loops of its base scenario as they run, and
the worst margins over every point of its design, which point, and what is not covered.

* :func:`as_run` -- the base scenario's loops (and the other controller kind's, with its
  default compensator) as they run: surveys, position guidance, the Smith predictor, frozen
  along the ROP schedule and the inclinations of the run
  (:mod:`drillctl.stability.design_margins`).
* :func:`scan_design` -- every design point, built the way a sweep builds it (the plan's
  batches packed straight from the design columns), the same margins as the stored
  ``*_run_*`` columns; per controller and loop the least delay headroom and where it is
  (the design point, its design values, the operating point along the run), the smallest
  phase and gain margins and the largest lower gain margin, how many points are stable.
* :func:`coverage_warnings` -- what the linear analysis leaves out of what the study runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..plain import PlainData
from ..scenario import CONTROLLER_KINDS, DEFAULT_COMPENSATOR, Scenario
from .design_margins import MIN_INC_RAD, DesignMargins, design_margins

#: Words for the tokens of :attr:`~drillctl.stability.design_margins.DesignMargins.method`.
METHOD_WORDS = {
    "continuous": "continuous measurement",
    "sampled": "surveys, sampled and held",
    "smith": "Smith predictor",
    "filtered-smith": "filtered Smith predictor",
    "guidance": "position guidance",
    "frozen-rop": "frozen at each ROP segment",
}


def method_words(method: str) -> str:
    """``sampled+guidance`` -> ``surveys, sampled and held; position guidance``."""
    return "; ".join(METHOD_WORDS.get(t, t) for t in method.split("+"))


@dataclass(frozen=True)
class LoopAsRun(PlainData):
    """One loop of one controller as it runs (scalars; units in the names).

    ``delay_margin_*`` and ``delay_headroom_*`` at the binding operating point
    (``at_inc_deg``, ``at_rop_ft_per_hr``); phase and gain margins the worst over the run;
    nan (JSON null) where the loop is unstable.
    """

    controller: str
    loop: str
    method: str
    delay_margin_min: float
    delay_margin_ft: float
    delay_headroom_min: float
    delay_headroom_ft: float
    delay_margin_lower_ft: float
    phase_margin_deg: float
    gain_margin: float
    gain_margin_lower: float
    crossover_rad_per_min: float
    at_inc_deg: float
    at_rop_ft_per_hr: float
    stable: bool

    PLAIN_PROPERTIES = ("verdict",)

    @property
    def verdict(self) -> str:
        return "stable" if self.stable else "unstable"


def _loops_of(m: DesignMargins, i: int, controller: str) -> list[LoopAsRun]:
    out = []
    for loop, a in (("inclination", m.inclination), ("azimuth", m.azimuth)):
        out.append(LoopAsRun(
            controller=controller, loop=loop, method=str(m.method[i]),
            delay_margin_min=float(a.delay_margin_min[i]),
            delay_margin_ft=float(a.delay_margin_ft[i]),
            delay_headroom_min=float(a.delay_headroom_min[i]),
            delay_headroom_ft=float(a.delay_headroom_ft[i]),
            delay_margin_lower_ft=float(a.delay_margin_lower_ft[i]),
            phase_margin_deg=float(a.phase_margin_deg[i]),
            gain_margin=float(a.gain_margin[i]),
            gain_margin_lower=float(a.gain_margin_lower[i]),
            crossover_rad_per_min=float(a.crossover_rad_per_min[i]),
            at_inc_deg=float(np.degrees(a.inc_rad[i])),
            at_rop_ft_per_hr=float(60.0 * a.rop_ft_per_min[i]),
            stable=bool(a.stable[i])))
    return out


def controller_label(scen: Scenario) -> str:
    c = scen.controller
    return f"{c.kind}/{c.compensator}"


def as_run(scenario: Scenario, include_drop_rate: bool = False) -> tuple[LoopAsRun, ...]:
    """Both loops of the scenario's controller, then of the other kind (its default
    compensator, same gains), as they run (module docstring)."""
    from .operating import points_from_scenarios

    own = scenario.controller.kind
    scens = [scenario] + [
        replace(scenario, controller=replace(scenario.controller, kind=k,
                                             compensator=DEFAULT_COMPENSATOR[k]))
        for k in CONTROLLER_KINDS if k != own]
    m = design_margins(points_from_scenarios(scens, include_drop_rate))
    return tuple(r for i, s in enumerate(scens) for r in _loops_of(m, i, controller_label(s)))


@dataclass(frozen=True)
class WorstLoop(PlainData):
    """The worst of one loop of one controller over a study's design.

    Attributes
    ----------
    controller, loop : str
    points, stable_points : int
        Design points with this controller, and how many of them are stable throughout.
    delay_headroom_ft, delay_headroom_min, delay_margin_ft, delay_margin_min : float
        At the design point with the least headroom (in ft where the delay follows the
        sensor offset, in min for a fixed delay).
    point_index : int
        That design point (``point_index`` of the runs table).
    design : dict
        Its design values (key -> value with the study's unit).
    at_inc_deg, at_rop_ft_per_hr : float
        The operating point along its run where the headroom is least.
    method : str
    phase_margin_deg, gain_margin, gain_margin_lower : float
        The smallest phase margin and upper gain margin and the largest lower gain margin
        over the stable design points (nan if none is stable).
    phase_margin_point, gain_margin_point, gain_margin_lower_point : int
        Where (-1 if nowhere).
    """

    controller: str
    loop: str
    points: int
    stable_points: int
    delay_headroom_ft: float
    delay_headroom_min: float
    delay_margin_ft: float
    delay_margin_min: float
    point_index: int
    design: dict
    at_inc_deg: float
    at_rop_ft_per_hr: float
    method: str
    phase_margin_deg: float
    phase_margin_point: int
    gain_margin: float
    gain_margin_point: int
    gain_margin_lower: float
    gain_margin_lower_point: int


@dataclass(frozen=True)
class DesignScan(PlainData):
    """:func:`scan_design`'s result: ``worst`` per controller and loop, ``warnings``."""

    study: str
    points: int
    worst: tuple[WorstLoop, ...]
    warnings: tuple[str, ...]


def _pick(values, idx, pick_min: bool):
    """(value, index into ``idx``) of the min (or max) of ``values`` ignoring nan."""
    v = np.where(np.isnan(values), np.inf if pick_min else -np.inf, values)
    if v.size == 0 or not np.any(np.isfinite(values)):
        return math.nan, -1
    k = int(np.argmin(v) if pick_min else np.argmax(v))
    return float(values[k]), int(idx[k])


def _design_values(design, rows, i: int) -> dict:
    out = {}
    for p in design.parameters if design is not None else ():
        v = rows.values[p.key][i]
        out[p.key] = f"{v:.6g} {p.unit}" if p.unit and p.numeric else str(v)
    return out


def scan_design(study, chunk: int = 4096) -> DesignScan:
    """Margins of the loops as they run at every design point of ``study`` (a
    :class:`drillctl.study.plan.Study`); repeated grid points counted once."""
    from ..study.columns import packed_batches
    from ..study.plan import make_plan
    from .run_margins import batch_points

    warnings = coverage_warnings(study)
    if study.scenario.model == "openloop":
        return DesignScan(study.name, len(study), (), warnings)
    plan = make_plan(study)
    lowest_inc = math.inf
    acc: dict[tuple[str, str], dict[str, list]] = {}
    keys = ("head_ft", "head_min", "dm_ft", "dm_min", "fixed", "point", "inc", "rop", "pm",
            "gm", "gm_low", "stable", "method")
    for b, groups, pk, drop, _ in packed_batches(plan, chunk):
        pts = batch_points(pk, [g.scenario for g in groups], b.group_of, drop,
                           study.stability.include_drop_rate)
        m = design_margins(pts)
        lowest_inc = min(lowest_inc, float(np.nanmin(pts.inc_rad)))
        label = np.array([controller_label(g.scenario) for g in groups])[b.group_of]
        for loop, a in (("inclination", m.inclination), ("azimuth", m.azimuth)):
            for lab in np.unique(label):
                sel = np.flatnonzero(label == lab)
                d = acc.setdefault((str(lab), loop), {k: [] for k in keys})
                d["head_ft"].append(a.delay_headroom_ft[sel])
                d["head_min"].append(a.delay_headroom_min[sel])
                d["dm_ft"].append(a.delay_margin_ft[sel])
                d["dm_min"].append(a.delay_margin_min[sel])
                d["fixed"].append(np.isfinite(pts.delay_min[sel]))
                d["point"].append(b.rows.index[sel])
                d["inc"].append(np.degrees(a.inc_rad[sel]))
                d["rop"].append(60.0 * a.rop_ft_per_min[sel])
                d["pm"].append(a.phase_margin_deg[sel])
                d["gm"].append(a.gain_margin[sel])
                d["gm_low"].append(a.gain_margin_lower[sel])
                d["stable"].append(a.stable[sel])
                d["method"].append(m.method[sel])
    worst = []
    for (lab, loop), d in acc.items():
        cat = {k: np.concatenate(v) for k, v in d.items()}
        key = np.where(cat["fixed"], cat["head_min"], cat["head_ft"])
        k = int(np.argmin(np.where(np.isnan(key), np.inf, key)))
        point = int(cat["point"][k])
        pm, pm_at = _pick(cat["pm"], cat["point"], True)
        gm, gm_at = _pick(cat["gm"], cat["point"], True)
        gl, gl_at = _pick(cat["gm_low"], cat["point"], False)
        worst.append(WorstLoop(
            controller=lab, loop=loop, points=int(cat["point"].size),
            stable_points=int(np.count_nonzero(cat["stable"])),
            delay_headroom_ft=float(cat["head_ft"][k]),
            delay_headroom_min=float(cat["head_min"][k]),
            delay_margin_ft=float(cat["dm_ft"][k]), delay_margin_min=float(cat["dm_min"][k]),
            point_index=point, design=_point_values(study, plan, point),
            at_inc_deg=float(cat["inc"][k]), at_rop_ft_per_hr=float(cat["rop"][k]),
            method=str(cat["method"][k]),
            phase_margin_deg=pm, phase_margin_point=pm_at, gain_margin=gm,
            gain_margin_point=gm_at, gain_margin_lower=gl, gain_margin_lower_point=gl_at))
    if lowest_inc < math.radians(NEAR_VERTICAL_DEG):
        low = max(lowest_inc, MIN_INC_RAD)
        warnings += (f"operating inclinations down to {math.degrees(lowest_inc):.3g} deg: "
                     "towards vertical the azimuth plant gain grows as 1/sin(inc) (eq 3; "
                     f"{1.0 / math.sin(low):.3g} times the plant gain here) and the "
                     "linearisation holds only for azimuth deviations far below the "
                     "inclination",)
    return DesignScan(study.name, len(study), tuple(worst), warnings)


#: Below this operating inclination [deg] `drillctl stability` warns (eq 3's 1/sin(inc)).
NEAR_VERTICAL_DEG = 1.0


def _point_values(study, plan, point: int) -> dict:
    """The design values of one design point."""
    rows = plan.rows(point, point + 1)
    return _design_values(study.design, rows, 0)


def _scenarios_of(study) -> Sequence[Scenario]:
    """The distinct resolved groups of a study (one scenario per combination of discrete
    design levels), or its scenario."""
    from ..study.plan import make_plan

    if study.scenario.model == "openloop":
        return [study.scenario]
    return [g.scenario for g in make_plan(study).groups]


def coverage_warnings(study) -> tuple[str, ...]:
    """What the linear analysis of the loops as they run does not cover of what ``study``
    runs: saturation, the HFM's drilling cycle, ROP schedules in the time domain, formation
    changes along the hole (:func:`scan_design` adds a near-vertical operating
    inclination)."""
    scens = _scenarios_of(study)
    keys = {p.key for p in study.design.parameters} if study.design is not None else set()
    out = []
    if any(s.model == "openloop" for s in scens):
        out.append("study.model = openloop: no loop is closed, no margins")
        return tuple(out)
    if any(s.controller.saturate for s in scens):
        out.append("controller.saturate: the analysis is linear; a run whose curvature demand "
                   "saturates (U_dls clipped at K_dls, anti-windup switching) leaves the "
                   "loop the margins describe")
    if any(s.model == "hfm" for s in scens):
        out.append("study.model = hfm: the drilling cycle (the controller sampled once a "
                   "cycle, the toolface servo) is not in the loop analysed; its margins are "
                   "the low-fidelity model's")
    if any(len(s.tool.rop_schedule) > 1 and (s.controller.domain == "time"
                                             or s.tool.delay_min is not None) for s in scens):
        out.append("ROP schedule with a time-domain controller (or a fixed delay): each "
                   "segment's loop is analysed as if its ROP held (the worst segment), not "
                   "the switching between them")
    if any(s.disturbance.steps or s.disturbance.random is not None for s in scens) \
            or "disturbance.drop_rate" in keys and study.stability.include_drop_rate:
        out.append("formation changes along the hole (steps, random formation): the "
                   "drop-rate pole is analysed at each run's base drop rate"
                   if study.stability.include_drop_rate else
                   "formation changes along the hole (steps, random formation) act as "
                   "disturbances; the linear margins do not depend on them ([stability] "
                   "include_drop_rate = false: no drop-rate pole)")
    if any(s.survey is not None and s.tool.delay_min is not None for s in scens):
        out.append("tool.delay with [survey]: the station is taken at the sensor offset and "
                   "measures the attitude one fixed delay earlier; analysed as a sample held "
                   "from that delay")
    return tuple(out)
