"""Well-path metrics: distance to the plan, maximum DLS over a course length, tortuosity.

Distance to the plan
    The plan is a chain of circular arcs (minimum curvature between stations).  The nearest
    point of one arc to a point P is found in closed form: in the arc's frame (origin at the
    arc's start p_1, axes t_1, the in-plane normal n towards the centre, and the out-of-plane
    rest), with x = (P - p_1).t_1, y = (P - p_1).n, w the out-of-plane distance and curvature
    k = beta / dMD, the point of the full circle nearest to P is at arc length

        s* = atan2(k x, 1 - k y) / k          (s* = x on a straight course, k = 0)

    at in-plane distance |rho - R| = |k (x^2 + y^2) - 2 y| / (1 + k rho) with
    k rho = hypot(k x, 1 - k y) (a form without the cancellation of rho - R for large R).
    If 0 <= s* <= dMD that is the nearest point of the arc, at distance sqrt(delta^2 + w^2);
    otherwise the distance along the circle is monotonic away from s*, and the nearer end
    of the arc is the nearest point.  Beyond its last station the plan goes on straight
    along its last direction t_n (as the attitude reference does), before its first straight
    back along t_1: the ray's nearest point to P is at x = (P - p_n).t_n > 0, at distance
    |P - p_n - x t_n|.  The distance to the plan is the minimum over arcs and the two rays;
    vectorised over points and arcs (chunked).

Maximum DLS over a course length
    The largest dogleg severity of the drilled path measured over a stated course length L:
    max over start depths m of beta(m, m + L) / L, the attitudes read off the path's own
    minimum-curvature interpolation.  L = 100 ft (or 30 m) is the customary survey course.

Tortuosity
    The "unwanted curvature" of the ISCWSA e-book (Jamieson, A. L., *Introduction to Wellbore
    Positioning*, ISCWSA / University of the Highlands and Islands, section 24.2, "Calculating
    tortuosity"): with the path surveyed every course length (DLS_i of course i, length
    dMD_i),

        U = sum_i |DLS_i - DLS_{i-1}| dMD_i          [deg]

    the curvature beyond constant-curvature sections (a planned build, hold or turn adds
    nothing once it is under way).  Reported beside the total curvature sum_i beta_i [deg],
    the absolute tortuosity (total curvature per 100 ft of hole, deg/100 ft), and U as a
    percentage of a reference (design) total curvature when one is given; the e-book calls
    over 100 % of the design curvature tortuous.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..metrics import PLAN_METRIC_UNITS
from . import mincurve as mc
from .plan import WellPlan, plan_at

#: A reference curvature below this [deg] is taken as none (a straight plan's doglegs are
#: rounding, ~1e-12 rad): the percentage is then NaN.
REFERENCE_FLOOR_DEG = 1e-6
_CHUNK = 1 << 20  # points x arcs per block of the distance computation


def distance_to_plan(points_ft, plan: WellPlan) -> tuple[np.ndarray, np.ndarray]:
    """3-D distance from points to the nearest point of the plan, and that point's depth.

    Parameters
    ----------
    points_ft : array_like [m, 3]
        (TVD, north, east) [ft].
    plan : WellPlan

    Returns
    -------
    distance_ft : ndarray [m]
    nearest_md_ft : ndarray [m]
        Measured depth of the plan's nearest point.
    """
    md, inc, azi, pos = plan.stations
    dist, near = distance_to_arcs(points_ft, md, inc, azi, pos)
    # the plan goes on straight beyond its last station (and before its first): the
    # nearest point of each ray, where it is nearer than every arc
    pts = np.atleast_2d(np.asarray(points_ft, dtype=float))
    t = mc.direction(inc[[0, -1]], azi[[0, -1]])
    for end, sign in ((0, -1.0), (-1, 1.0)):
        u = pts - pos[end]
        x = u @ t[end]
        on_ray = sign * x > 0.0
        d = np.linalg.norm(u - x[:, None] * t[end], axis=1)
        better = on_ray & (d < dist)
        dist = np.where(better, d, dist)
        near = np.where(better, md[end] + x, near)
    return dist, near


def distance_to_arcs(points_ft, md_ft, inc_rad, azi_rad, pos_ft):
    """:func:`distance_to_plan` for a chain of minimum-curvature arcs given by its stations."""
    pts = np.atleast_2d(np.asarray(points_ft, dtype=float))
    md = np.asarray(md_ft, dtype=float)
    t = mc.direction(inc_rad, azi_rad)
    pos = np.asarray(pos_ft, dtype=float)
    t1, t2 = t[:-1], t[1:]
    dmd = np.diff(md)
    beta = mc.course_dogleg(t)
    k = beta / dmd
    # in-plane normal towards the centre: (t2 - cos(beta) t1) / sin(beta), written so that
    # small doglegs keep their digits; zero on straight courses (any normal would do)
    sb = np.sin(beta)
    curved = sb > 0.0
    nrm = np.where(curved[:, None],
                   (t2 - t1 + (2.0 * np.sin(0.5 * beta) ** 2)[:, None] * t1)
                   / np.where(curved, sb, 1.0)[:, None], 0.0)
    n_arc = md.size - 1
    rows = max(1, _CHUNK // max(n_arc, 1))
    dist = np.empty(pts.shape[0])
    near = np.empty(pts.shape[0])
    for a in range(0, pts.shape[0], rows):
        p = pts[a:a + rows]
        u = p[:, None, :] - pos[None, :-1, :]  # [m, arcs, 3]
        x = np.einsum("mak,ak->ma", u, t1)
        y = np.einsum("mak,ak->ma", u, nrm)
        # out of the arc's plane: the rest of u as a vector (|u|^2 - x^2 - y^2 would lose
        # half the digits: 1e-5 ft at 1000 ft)
        perp = u - x[:, :, None] * t1[None] - y[:, :, None] * nrm[None]
        w2 = np.einsum("mak,mak->ma", perp, perp)
        kk = k[None, :]
        kx, ky = kk * x, 1.0 - kk * y
        krho = np.hypot(kx, ky)
        delta = (kk * (x * x + y * y) - 2.0 * y) / (1.0 + krho)
        s_star = np.where(kk > 0.0, np.arctan2(kx, ky) / np.where(kk > 0.0, kk, 1.0), x)
        inside = (s_star >= 0.0) & (s_star <= dmd[None, :])
        d_in = np.sqrt(delta * delta + w2)
        d1 = np.linalg.norm(u, axis=2)
        d2 = np.linalg.norm(p[:, None, :] - pos[None, 1:, :], axis=2)
        d_arc = np.where(inside, d_in, np.minimum(d1, d2))
        s_arc = np.where(inside, s_star, np.where(d1 <= d2, 0.0, dmd[None, :]))
        j = np.argmin(d_arc, axis=1)
        r = np.arange(p.shape[0])
        dist[a:a + rows] = d_arc[r, j]
        near[a:a + rows] = md[j] + s_arc[r, j]
    return dist, near


def resample_path(md_ft, inc_rad, azi_rad, step_ft):
    """A path (stations) resampled every ``step_ft`` from its start by minimum curvature.

    Returns (md_ft, inc_rad, azi_rad) at the new stations (the last one at or before the
    path's end).
    """
    md = np.asarray(md_ft, dtype=float)
    pos, _ = mc.positions(md, inc_rad, azi_rad)
    n = int(math.floor((md[-1] - md[0]) / step_ft * (1.0 + 1e-12)))
    q = md[0] + step_ft * np.arange(n + 1)
    inc_q, azi_q, _ = mc.interpolate(q, md, inc_rad, azi_rad, pos)
    return q, inc_q, azi_q


def max_dls_deg_per_100ft(md_ft, inc_rad, azi_rad, course_ft: float = 100.0) -> float:
    """Largest dogleg severity [deg/100 ft] of a path over any course of ``course_ft``.

    Courses start at every station with at least ``course_ft`` of path after it; their end
    attitude is interpolated (minimum curvature).  A path shorter than ``course_ft`` gives
    the DLS over its whole length.
    """
    md = np.asarray(md_ft, dtype=float)
    inc = np.asarray(inc_rad, dtype=float)
    azi = np.asarray(azi_rad, dtype=float)
    if md.size < 2:
        return math.nan
    pos, _ = mc.positions(md, inc, azi)
    start = md <= md[-1] - course_ft
    if not start.any():
        beta = mc.dogleg(inc[0], azi[0], inc[-1], azi[-1])
        return float(mc.dls_deg_per_100ft(beta / (md[-1] - md[0])))
    i_e, a_e, _ = mc.interpolate(md[start] + course_ft, md, inc, azi, pos)
    beta = mc.dogleg(inc[start], azi[start], i_e, a_e)
    return float(mc.dls_deg_per_100ft(np.max(beta) / course_ft))


@dataclass(frozen=True)
class Tortuosity:
    """Tortuosity of a path surveyed every course length (see the module docstring).

    Attributes
    ----------
    unwanted_curvature_deg : float
        U = sum |DLS_i - DLS_{i-1}| dMD_i (ISCWSA e-book, section 24.2).
    total_curvature_deg : float
        Sum of the course doglegs.
    absolute_deg_per_100ft : float
        Total curvature per 100 ft of the surveyed length.
    percent_of_reference : float
        100 U / reference total curvature (NaN without a reference, or one below
        :data:`REFERENCE_FLOOR_DEG`).
    """

    unwanted_curvature_deg: float
    total_curvature_deg: float
    absolute_deg_per_100ft: float
    percent_of_reference: float


def tortuosity(md_ft, inc_rad, azi_rad, course_ft: float = 100.0,
               reference_curvature_deg: float = math.nan, *,
               resample: bool = True) -> Tortuosity:
    """Unwanted curvature and absolute tortuosity of a path (ISCWSA e-book, section 24.2).

    Parameters
    ----------
    md_ft, inc_rad, azi_rad : array_like [n]
        The path's stations (e.g. a run's record, dense).
    course_ft : float
        Survey course length the path is resampled at (the measure depends on it: the
        e-book works on survey stations; 100 ft is a common survey course).
    reference_curvature_deg : float
        Design total curvature over the same depths (e.g. the plan's), for the percentage.
    resample : bool
        False: use the stations as given (they already are the surveys).
    """
    if resample:
        md, inc, azi = resample_path(md_ft, inc_rad, azi_rad, course_ft)
    else:
        md, inc, azi = (np.asarray(v, dtype=float) for v in (md_ft, inc_rad, azi_rad))
    if md.size < 2:
        return Tortuosity(math.nan, math.nan, math.nan, math.nan)
    beta_deg = np.degrees(mc.course_dogleg(mc.direction(inc, azi)))
    dmd = np.diff(md)
    dls = beta_deg / dmd  # deg/ft
    unwanted = float(np.sum(np.abs(np.diff(dls)) * dmd[1:]))
    total = float(np.sum(beta_deg))
    ref = reference_curvature_deg
    pct = 100.0 * unwanted / ref if ref > REFERENCE_FLOOR_DEG else math.nan
    return Tortuosity(unwanted, total, 100.0 * total / float(md[-1] - md[0]), pct)


#: Course length [ft] of the per-run DLS and tortuosity metrics.
RUN_COURSE_FT = 100.0
#: Per-run well-path metrics (runs table) and their units.
RUN_METRIC_UNITS = PLAN_METRIC_UNITS


def run_metrics(md_ft, pos_ft, inc_rad, azi_rad, plans: Sequence[WellPlan | None]
                ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Well-path metrics of a batch from its records, and the distance to the plan.

    Parameters
    ----------
    md_ft, inc_rad, azi_rad : ndarray [n, m]
        Recorded measured depth and attitude of every run (NaN after a divergence).
    pos_ft : ndarray [n, m, 3]
        Recorded (TVD, north, east).
    plans : sequence of WellPlan or None [n]
        The plan each run follows (None: none).

    Returns
    -------
    metrics : dict of ndarray [n]
        :data:`RUN_METRIC_UNITS`: the largest and the final 3-D distance from the bit to the
        nearest point of the plan over the records; the largest DLS of the drilled path over
        any ``RUN_COURSE_FT`` course; the ISCWSA unwanted curvature of the path surveyed
        every ``RUN_COURSE_FT`` and as a percentage of the plan's total curvature over the
        same depths.  NaN for a run without a plan.  Resolution: the records (a plan
        distance peak between two records is missed by at most the bit's offset growth over
        one record spacing).
    distance_ft : ndarray [n, m]
        Distance to the plan at every record (NaN without a plan or after a divergence).
    """
    n, m = md_ft.shape
    out = {k: np.full(n, np.nan) for k in RUN_METRIC_UNITS}
    dist = np.full((n, m), np.nan)
    for i in range(n):
        plan = plans[i]
        if plan is None:
            continue
        ok = np.isfinite(md_ft[i]) & np.isfinite(pos_ft[i]).all(axis=1)
        if ok.sum() < 2:
            continue
        d, _ = distance_to_plan(pos_ft[i, ok], plan)
        dist[i, ok] = d
        out["max_plan_distance_ft"][i] = d.max()
        out["final_plan_distance_ft"][i] = d[-1]
        (out["max_dls_deg_per_100ft"][i], out["unwanted_curvature_deg"][i],
         out["unwanted_curvature_pct_of_plan"][i]) = curvature_metrics(
            md_ft[i, ok], inc_rad[i, ok], azi_rad[i, ok], plan)
    return out, dist


def curvature_metrics(md_ft, inc_rad, azi_rad, plan: WellPlan) -> tuple[float, float, float]:
    """(largest DLS [deg/100 ft] over any ``RUN_COURSE_FT`` course, ISCWSA unwanted
    curvature [deg] of the path surveyed every ``RUN_COURSE_FT``, and that as a percentage
    of the plan's total curvature over the same depths) of a path's stations [n]."""
    md = np.asarray(md_ft, dtype=float)
    max_dls = max_dls_deg_per_100ft(md, inc_rad, azi_rad, RUN_COURSE_FT)
    q = np.linspace(md[0], md[-1], max(2, int(md[-1] - md[0]) + 1))
    p_inc, p_azi, _ = plan_at(plan, q)
    ref = tortuosity(q, p_inc, p_azi, RUN_COURSE_FT).total_curvature_deg
    tort = tortuosity(md, inc_rad, azi_rad, RUN_COURSE_FT, ref)
    return max_dls, tort.unwanted_curvature_deg, tort.percent_of_reference
