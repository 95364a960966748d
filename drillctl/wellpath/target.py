"""The target zone: a sphere the well is to pass through, and the chance that it does.

``[target_zone]`` gives the centre, as (``tvd``, ``north``, ``east``) or as the plan's
position at ``md``, and a ``radius``.  A path *passes through* the zone when its closest
approach to the centre (the nearest point of its minimum-curvature arcs,
:func:`drillctl.wellpath.metrics.distance_to_arcs`) is within the radius.

**The probability from the covariance.**  The driller knows the surveyed path; the true
hole is the surveyed one minus the survey error e ~ N(0, C), C the model's covariance at
the surveyed path's closest point s to the centre c (:func:`drillctl.wellpath.uncertainty.
propagation.covariance_along`).  Near there the two holes are parallel to the surveyed
direction t, so the true hole passes through the zone when its offset from c across the
hole, P(s - e - c) with P the projection onto the plane normal to t, is within the radius:

    p = Prob(|d - P e| <= r),   d = P (s - c),   P e ~ N(0, P C P^T)

the probability of a two-dimensional normal in a disc (:func:`disc_probability`).  That is
the chance the model gives each run; over a Monte Carlo its mean is the model's prediction
of the share of runs whose true hole hits the zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .metrics import distance_to_arcs

#: The normal's support taken, in standard deviations (its mass beyond: 2e-32).
_SUPPORT_SIGMA = 12.0


@dataclass(frozen=True)
class TargetZone:
    """``[target_zone]`` (internal units, ft).

    Attributes
    ----------
    tvd_ft, north_ft, east_ft : float
        The centre (with ``md_ft``: the plan's position there).
    radius_ft : float
        Radius of the zone (> 0).
    md_ft : float or None
        The plan's measured depth the centre was given by (None: given as a position).
    """

    tvd_ft: float
    north_ft: float
    east_ft: float
    radius_ft: float
    md_ft: float | None = None

    @property
    def centre_ft(self) -> np.ndarray:
        """(TVD, north, east) [ft]."""
        return np.array([self.tvd_ft, self.north_ft, self.east_ft])


def closest_approach(zone: TargetZone, md_ft, inc_rad, azi_rad, pos_ft
                     ) -> tuple[float, float]:
    """(distance [ft], measured depth [ft]) of a path's nearest point to the zone's centre.

    The path is stations (``md_ft`` increasing, attitudes, positions (TVD, N, E)) joined by
    minimum-curvature arcs; NaN for a path of fewer than two stations.
    """
    md = np.asarray(md_ft, dtype=float)
    if md.size < 2:
        return math.nan, math.nan
    d, near = distance_to_arcs(zone.centre_ft[None, :], md, inc_rad, azi_rad, pos_ft)
    return float(d[0]), float(near[0])


def disc_probability(mean, cov, radius: float) -> float:
    """Probability that x ~ N(mean, cov) in the plane lies within ``radius`` of the origin.

    Parameters
    ----------
    mean : array_like [2]
    cov : array_like [2, 2]
        Positive semi-definite.
    radius : float
        > 0.

    Notes
    -----
    In the covariance's principal axes (standard deviations s1 >= s2, mean (m1, m2)),

        p = int_{-r}^{r} phi((x - m1) / s1) / s1 [Phi((h - m2) / s2) - Phi((-h - m2) / s2)] dx,
        h = sqrt(r^2 - x^2),

    with x = r sin(u) (so that h = r cos(u) has no square-root end point), over the part of
    [-r, r] where the first normal has mass (12 s1 about m1), by adaptive quadrature
    (:func:`scipy.integrate.quad`, breaking at the x where h = |m2|, about which the bracket
    is steepest for a small s2).  A vanishing s2 makes the bracket an indicator and the
    integral a difference of two normal integrals; a vanishing s1 too, a point's test.
    """
    from scipy.integrate import quad  # scipy where a probability is asked for: the spec
    from scipy.special import ndtr  # reads this module's TargetZone without it

    mu = np.asarray(mean, dtype=float)
    vals, vecs = np.linalg.eigh(np.asarray(cov, dtype=float))
    vals = np.maximum(vals, 0.0)
    s1, s2 = math.sqrt(vals[1]), math.sqrt(vals[0])
    m1, m2 = float(vecs[:, 1] @ mu), float(vecs[:, 0] @ mu)
    r = float(radius)
    if s2 == 0.0:  # along one axis only: inside where |x| <= sqrt(r^2 - m2^2)
        if abs(m2) > r:
            return 0.0
        h = math.sqrt(r * r - m2 * m2)
        if s1 == 0.0:
            return 1.0 if abs(m1) <= h else 0.0
        return float(ndtr((h - m1) / s1) - ndtr((-h - m1) / s1))
    lo, hi = max(-r, m1 - _SUPPORT_SIGMA * s1), min(r, m1 + _SUPPORT_SIGMA * s1)
    if lo >= hi:
        return 0.0
    u_lo, u_hi = math.asin(lo / r), math.asin(hi / r)
    norm = 1.0 / (s1 * math.sqrt(2.0 * math.pi))

    def f(u: float) -> float:
        x, h = r * math.sin(u), r * math.cos(u)
        across = ndtr((h - m2) / s2) - ndtr((-h - m2) / s2)
        return norm * math.exp(-0.5 * ((x - m1) / s1) ** 2) * across * h

    breaks = []
    if abs(m2) < r:
        uc = math.acos(abs(m2) / r)
        breaks = [u for u in (-uc, uc) if u_lo < u < u_hi]
    p, _ = quad(f, u_lo, u_hi, points=breaks or None, epsabs=1e-13, epsrel=1e-11,
                limit=200)
    return float(min(1.0, max(0.0, p)))


def hit_probability(zone: TargetZone, point_ft, direction, cov_nev_ft2) -> float:
    """The chance the true hole passes through the zone (module docstring).

    Parameters
    ----------
    point_ft : array_like [3]
        The surveyed path's point nearest the centre, (TVD, north, east).
    direction : array_like [3]
        The surveyed path's unit direction there, (TVD, north, east).
    cov_nev_ft2 : array_like [3, 3]
        The survey error's covariance there, (north, east, vertical).
    """
    t = np.asarray(direction, dtype=float)
    t = t / np.linalg.norm(t)
    # two unit vectors across the hole, in (TVD, N, E)
    helper = np.array([1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(t, helper)
    a /= np.linalg.norm(a)
    b = np.cross(t, a)
    basis = np.stack([a, b])                       # [2, 3] in (TVD, N, E)
    to_nev = basis[:, [1, 2, 0]]                   # the same vectors in (N, E, V)
    d = basis @ (np.asarray(point_ft, dtype=float) - zone.centre_ft)
    c2 = to_nev @ np.asarray(cov_nev_ft2, dtype=float) @ to_nev.T
    return disc_probability(d, c2, zone.radius_ft)
