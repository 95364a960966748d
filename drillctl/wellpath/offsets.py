"""Where the bit is relative to the plan: high/low and left/right of it, as a driller reads it.

For a point x (the bit), the nearest point of the plan P(s*) at plan depth s*
(:func:`drillctl.wellpath.metrics.distance_to_plan`: on the arcs between its stations, so a
point beyond the last station is measured from that station) carries the toolface frame
of the plan's direction t = (cos I, sin I cos A, sin I sin A) in (TVD, north, east):

    h = dt/dI            = (-sin I, cos I cos A, cos I sin A)     high side
    r = (dt/dA) / sin I  = (0, -sin A, cos A)                     right (clockwise)

(at I = 0, r is the same formula and h points along the plan's azimuth).  The offsets

    e_hs = (x - P(s*)) . h      positive: the bit is above the plan (on its high side)
    e_rt = (x - P(s*)) . r      positive: right of the plan, looking down the hole

are the components of the offset in the plane normal to the plan: the view of a
travelling cylinder plot, with the plan as its axis.  Their root sum of squares is the
distance to the plan wherever the nearest point lies inside the plan (the offset is then
normal to t); the along-hole remainder ``(x - P(s*)) . t`` (non-zero only beyond an end of
the plan) is returned too.
"""

from __future__ import annotations

import numpy as np

from .metrics import distance_to_plan
from .plan import WellPlan, plan_at

__all__ = ["frame_at", "plan_offsets"]


def frame_at(inc_rad, azi_rad) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit tangent t, high-side h and right r [m, 3] in (TVD, N, E) at attitudes: the
    borehole frame of :func:`drillctl.wellpath.uncertainty.ellipsoid.hla_rotation` (its
    lateral is the right), reordered from (north, east, vertical)."""
    from .uncertainty.ellipsoid import hla_rotation

    rows = hla_rotation(np.atleast_1d(np.asarray(inc_rad, dtype=float)),
                        np.atleast_1d(np.asarray(azi_rad, dtype=float)))[..., [2, 0, 1]]
    return rows[:, 2], rows[:, 0], rows[:, 1]


def plan_offsets(points_ft, plan: WellPlan) -> dict[str, np.ndarray]:
    """High/low and left/right offsets of bit positions ``points_ft`` [m, 3] (TVD, north,
    east) [ft] from the plan ``plan``.

    Returns
    -------
    dict of ndarray [m]
        ``plan_md_ft`` (depth of the nearest plan point s*), ``high_ft`` (e_hs),
        ``right_ft`` (e_rt), ``along_ft`` (the remainder along the plan's tangent), and
        ``distance_ft`` (3-D distance to the plan).
    """
    pts = np.atleast_2d(np.asarray(points_ft, dtype=float))
    dist, s = distance_to_plan(pts, plan)
    inc, azi, pos = plan_at(plan, s)
    t, h, r = frame_at(inc, azi)
    d = pts - pos
    return {"plan_md_ft": s, "high_ft": np.einsum("mk,mk->m", d, h),
            "right_ft": np.einsum("mk,mk->m", d, r), "along_ft": np.einsum("mk,mk->m", d, t),
            "distance_ft": dist}
