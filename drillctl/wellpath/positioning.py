"""Where each run's well is, as surveyed and as drilled: the per-run position results.

For a batch of simulated runs (their records and kernel arrays), :func:`batch_positions`
computes

* with survey stations (:mod:`.surveyed`): the surveyed path, the position error at the
  last station taken (``survey_error_north_ft``, ``..._east_ft``, ``..._tvd_ft``, surveyed
  minus true, at ``last_station_md_ft``), the bit's known position at every record (time
  series ``surveyed_tvd_ft``, ``surveyed_north_ft``, ``surveyed_east_ft``) and, with a plan,
  the plan metrics of the surveyed path (``surveyed_max_plan_distance_ft``, ...: the
  distance of the known position to the plan over the records, DLS and tortuosity of the
  measured stations, as :func:`drillctl.wellpath.metrics.run_metrics` takes them of the
  drilled path);
* with ``[target_zone]`` (:mod:`.target`): whether the true and the surveyed path pass
  through it, their closest approach to its centre and, with the survey's error model, the
  probability the model gives that the true hole passes through it;
* with ``[[offset_wells]]`` (:mod:`.offsets`): the separation factor at every record's
  known bit position (time series ``separation_factor``), its minimum over the run, where
  it occurs and against which offset well, and the true path's smallest centre-to-centre
  distance to an offset well.

The measured stations are the ones the kernel took; until the kernels return them,
:func:`measured_stations` computes them again from the records (the true attitude at each
station by minimum-curvature interpolation between records, then the station's errors as
the kernels apply them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..kernels import layout as L
from ..schema import POSITIONS
from . import mincurve as mc
from .surveyed import SurveyedPath, known_positions, surveyed_path, true_at

#: The per-run columns of :func:`batch_positions`, as :data:`drillctl.schema.POSITIONS`
#: declares them, by type.
FLOAT_COLUMNS = tuple(c.name for c in POSITIONS if c.dtype == "float64")
BOOL_COLUMNS = tuple(c.name for c in POSITIONS if c.dtype == "bool")
TEXT_COLUMNS = tuple(c.name for c in POSITIONS if c.dtype == "large_string")


@dataclass(frozen=True)
class Positioning:
    """What a run's positions are judged against (parts of its scenario).

    Attributes
    ----------
    survey : Survey or None
        Its survey stations' programme and error model.
    target_zone : TargetZone or None
    offset_wells : tuple of OffsetWell
    hole_diameter_ft : float or None
        The run's hole diameter (the separation factor; None: 0).
    """

    survey: object | None = None
    target_zone: object | None = None
    offset_wells: tuple = ()
    hole_diameter_ft: float | None = None

    @classmethod
    def of(cls, scenario) -> Positioning | None:
        """A scenario's positioning (None when it has no survey, zone or offset well)."""
        if (scenario.survey is None and scenario.target_zone is None
                and not scenario.offset_wells):
            return None
        return cls(scenario.survey, scenario.target_zone, scenario.offset_wells,
                   scenario.tool.hole_diameter_ft)

    @property
    def error_model(self):
        return None if self.survey is None else self.survey.error_model


@dataclass(frozen=True)
class PositionResults:
    """:func:`batch_positions` of a batch.

    Attributes
    ----------
    columns : dict of ndarray [n]
        The per-run columns (module docstring; NaN / None where a run has no value).
    surveyed_ft : ndarray [n, m, 3] or None
        The bit's known position (TVD, north, east) at every record (NaN without survey).
    separation_factor : ndarray [n, m] or None
        The separation factor at every record (NaN without offset wells).
    """

    columns: dict
    surveyed_ft: np.ndarray | None
    separation_factor: np.ndarray | None


def depth_at(t_min, rop_t_min, rop_ft_per_min) -> np.ndarray:
    """Hole drilled [ft] by times ``t_min`` under a piecewise-constant ROP (segments from
    ``rop_t_min`` on, the first at 0), as the kernels integrate it."""
    t = np.asarray(t_min, dtype=float)
    start = np.concatenate([[0.0], np.cumsum(np.diff(rop_t_min) * rop_ft_per_min[:-1])])
    k = np.clip(np.searchsorted(rop_t_min, t, side="right") - 1, 0, rop_t_min.size - 1)
    return start[k] + rop_ft_per_min[k] * (t - rop_t_min[k])


def measured_stations(true_md_ft, true_tvd_ft, inc_rad, azi_rad, d_inc_rad, d_azi_rad,
                      draws=None):
    """The measured (MD [ft], inclination, azimuth) of a run's stations [S] from their true
    values: the drawn ISCWSA terms (``draws``: (weight_ids [W], values [S, W], field), or
    None) turn the direction and move the depth
    (:func:`drillctl.kernels.survey_errors.measured_station`, station 0 the exact tie-in),
    then the additive noise and bias of ``[survey]`` (``d_inc_rad``, ``d_azi_rad``) are
    added, as the kernels' stations apply them."""
    md = np.array(true_md_ft, dtype=float)
    inc = np.array(inc_rad, dtype=float)
    azi = np.array(azi_rad, dtype=float)
    if draws is not None and md.size > 1:
        from ..kernels.survey_errors import measured_stations as compiled

        ids, values, field = draws
        md, inc, azi = compiled(md, np.asarray(true_tvd_ft, dtype=float), inc, azi,
                                np.ascontiguousarray(ids), np.ascontiguousarray(values),
                                np.ascontiguousarray(field))
    return md, inc + np.asarray(d_inc_rad), azi + np.asarray(d_azi_rad)


def batch_positions(t_min, rec, packed, positioning: Sequence, plans: Sequence,
                    measured=None) -> PositionResults:
    """The position results of a batch (module docstring).

    Parameters
    ----------
    t_min : ndarray [m]
        Record times.
    rec : ndarray [n, m, layout.N_SIGNALS]
        The kernels' records.
    packed : drillctl.packing.Packed
        The batch's kernel arrays (survey stations, ROP schedules, drawn errors).
    positioning : sequence of Positioning or None [n]
    plans : sequence of WellPlan or None [n]
    measured : ndarray [n, S, 3] or None
        The measured (MD, inclination, azimuth) of each run's stations as the kernel took
        them (None: :func:`measured_stations` from the records).
    """
    n, m = rec.shape[0], rec.shape[1]
    cols: dict = {c: np.full(n, np.nan) for c in FLOAT_COLUMNS}
    cols.update({c: np.full(n, None, dtype=object) for c in BOOL_COLUMNS + TEXT_COLUMNS})
    finite = np.isfinite(rec[:, :, L.S_MD]) & np.isfinite(rec[:, :, L.S_T])
    surveyed = sep = None
    if any(p is not None and p.survey is not None for p in positioning):
        surveyed = np.full((n, m, 3), np.nan)
    if any(p is not None and p.offset_wells for p in positioning):
        sep = np.full((n, m), np.nan)
    for i, pos in enumerate(positioning):
        if pos is None or finite[i].sum() < 2:
            continue
        ok = finite[i]
        run = _Run(t_min[ok], rec[i, ok], ok)
        if pos.target_zone is not None:
            _zone_true(cols, i, pos.target_zone, run)
        if pos.offset_wells:
            from .offset_wells import closest_distance

            cols["min_offset_distance_ft"][i] = closest_distance(run.pos, pos.offset_wells)
        if pos.survey is None or packed.survey_n[i] == 0:
            continue
        path = _path(packed, i, run, None if measured is None else measured[i])
        if path is None:
            continue
        known = known_positions(run.t, run.md, path, run.md[0], run.pos[0], run.inc[0],
                                run.azi[0])
        surveyed[i, ok] = known.pos_ft
        err = path.error_ft[-1]
        cols["last_station_md_ft"][i] = path.true_md_ft[-1]
        cols["survey_error_tvd_ft"][i], cols["survey_error_north_ft"][i], \
            cols["survey_error_east_ft"][i] = err
        if plans[i] is not None:
            _surveyed_plan_metrics(cols, i, plans[i], path, known)
        arcs = _surveyed_arcs(path, known)
        em = pos.error_model
        if pos.target_zone is not None:
            _zone_surveyed(cols, i, pos.target_zone, arcs, path, em)
        if pos.offset_wells and em is not None:
            sep[i, ok] = _separation(cols, i, pos, path, known, run)
    return PositionResults(cols, surveyed, sep)


@dataclass(frozen=True)
class _Run:
    """A run's finite records: times, bit MD, position (TVD, N, E), attitude."""

    t: np.ndarray
    rec: np.ndarray
    rows: np.ndarray

    @property
    def md(self) -> np.ndarray:
        return self.rec[:, L.S_MD]

    @property
    def pos(self) -> np.ndarray:
        return self.rec[:, L.S_TVD:L.S_EAST + 1]

    @property
    def inc(self) -> np.ndarray:
        return self.rec[:, L.S_INC]

    @property
    def azi(self) -> np.ndarray:
        return self.rec[:, L.S_AZI]


def _path(packed, i: int, run: _Run, measured) -> SurveyedPath | None:
    """Run i's stations taken by its last record, measured and surveyed."""
    sv = packed.survey[i, : packed.survey_n[i]]
    taken = sv[:, L.SV_TAKE] <= run.t[-1]
    if not taken.any():
        return None
    sv = sv[taken]
    k = int(packed.rop_n[i])
    true_md = packed.params[i, L.MD0] + depth_at(sv[:, L.SV_MEAS], packed.rop_t_min[i, :k],
                                                 packed.rop_ft_per_min[i, :k])
    inc, azi, pos = true_at(true_md, run.md, run.pos, run.inc, run.azi)
    if measured is not None:
        md_m, inc_m, azi_m = (measured[: sv.shape[0], j] for j in range(3))
    else:
        draws = None
        d = packed.draws
        if d is not None and d.n_weights[i] > 0:
            w = int(d.n_weights[i])
            draws = (d.weight_ids[i, :w], d.values[i, : sv.shape[0], :w], d.field[i])
        md_m, inc_m, azi_m = measured_stations(true_md, pos[:, 0], inc, azi, sv[:, L.SV_DINC],
                                               sv[:, L.SV_DAZI], draws)
    return surveyed_path(sv[:, L.SV_TAKE], true_md, md_m, inc_m, azi_m, pos[0], pos)


@dataclass(frozen=True)
class _Arcs:
    """The surveyed path as stations joined by arcs: the measured stations and, beyond the
    last, the straight projection to the bit's last known position."""

    md: np.ndarray
    inc: np.ndarray
    azi: np.ndarray
    pos: np.ndarray


def _surveyed_arcs(path: SurveyedPath, known) -> _Arcs:
    md, inc, azi, pos = path.md_ft, path.inc_rad, path.azi_rad, path.pos_ft
    end = known.md_ft[-1]
    if known.last[-1] == len(path) - 1 and end > md[-1]:
        md = np.append(md, end)
        inc = np.append(inc, inc[-1])
        azi = np.append(azi, azi[-1])
        pos = np.vstack([pos, known.pos_ft[-1]])
    return _Arcs(md, inc, azi, pos)


def _surveyed_plan_metrics(cols: dict, i: int, plan, path: SurveyedPath, known) -> None:
    """The plan metrics of the surveyed path (module docstring)."""
    from .metrics import curvature_metrics, distance_to_plan

    d, _ = distance_to_plan(known.pos_ft, plan)
    cols["surveyed_max_plan_distance_ft"][i] = d.max()
    cols["surveyed_final_plan_distance_ft"][i] = d[-1]
    if len(path) >= 2:
        (cols["surveyed_max_dls_deg_per_100ft"][i], cols["surveyed_unwanted_curvature_deg"][i],
         cols["surveyed_unwanted_curvature_pct_of_plan"][i]) = curvature_metrics(
            path.md_ft, path.inc_rad, path.azi_rad, plan)


def _zone_true(cols: dict, i: int, zone, run: _Run) -> None:
    from .target import closest_approach

    d, _ = closest_approach(zone, run.md, run.inc, run.azi, run.pos)
    cols["target_zone_distance_ft"][i] = d
    cols["target_zone_hit"][i] = bool(d <= zone.radius_ft)


def _zone_surveyed(cols: dict, i: int, zone, arcs: _Arcs, path: SurveyedPath, em) -> None:
    from .target import closest_approach, hit_probability

    d, md_s = closest_approach(zone, arcs.md, arcs.inc, arcs.azi, arcs.pos)
    if math.isnan(d):
        return
    cols["target_zone_surveyed_distance_ft"][i] = d
    cols["target_zone_hit_surveyed"][i] = bool(d <= zone.radius_ft)
    if em is None:
        return
    from .uncertainty.propagation import covariance_along

    inc_s, azi_s, pos_s = mc.interpolate([md_s], arcs.md, arcs.inc, arcs.azi, arcs.pos)
    cov = covariance_along(em, path.md_ft, path.inc_rad, path.azi_rad, path.tvd_ft, [md_s])
    t = mc.direction(inc_s, azi_s)[0]
    cols["target_zone_probability"][i] = hit_probability(zone, pos_s[0], t, cov[0])


def _separation(cols: dict, i: int, pos: Positioning, path: SurveyedPath, known,
                run: _Run) -> np.ndarray:
    """The separation factor at every record (module docstring); the run's minimum into
    ``cols``."""
    from .offset_wells import separation_along
    from .uncertainty.propagation import covariance_along

    cov = covariance_along(pos.error_model, path.md_ft, path.inc_rad, path.azi_rad,
                           path.tvd_ft, known.md_ft, last=np.maximum(known.last, 0))
    radius = 0.5 * (pos.hole_diameter_ft or 0.0)
    sep = separation_along(known.pos_ft, cov, radius, pos.offset_wells)
    if np.isfinite(sep.factor).any():
        j = int(np.nanargmin(sep.factor))
        cols["min_separation_factor"][i] = sep.factor[j]
        cols["min_separation_md_ft"][i] = run.md[j]
        cols["min_separation_offset"][i] = pos.offset_wells[sep.offset[j]].name
    return sep.factor
