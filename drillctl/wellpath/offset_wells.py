"""Offset wells and the separation factor along a run: ``[[offset_wells]]``.

Each offset well is a surveyed well path (stations inline or in a CSV file and a tie-in, read
as ``[plan]`` is, :func:`drillctl.wellpath.plan.plan_from_raw`) with its own ISCWSA error
model (its first station is its tie-in, with zero uncertainty)::

    [[offset_wells]]
    name = "A-2"
    stations = [{ md = "0 ft", inc = "0 deg", azi = "0 deg" }, ...]
    tie_in = { md = "0 ft", tvd = "0 ft", north = "120 ft", east = "0 ft" }
    hole_diameter = "8.5 in"
    error_model = { model = "ISCWSA MWD Rev4", latitude = "60 deg", b_total = "50000 nT",
                    dip = "72 deg", declination = "-4 deg" }     # default: the run's own

**The separation factor along a run** (:func:`separation_along`).  At every point of the
run's surveyed path (for a run: the bit's known position at every record,
:func:`drillctl.wellpath.surveyed.known_positions`, with the covariance the run's error model
gives there), the offset's nearest point (closest approach on its minimum-curvature arcs,
:func:`drillctl.wellpath.metrics.distance_to_arcs`) with the offset's covariance there, and
the ISCWSA separation factor of the pair (Sawaryn et al., SPE Drilling & Completion 34(1),
2019, k = 3.5: :func:`drillctl.wellpath.uncertainty.separation.separation_factor`).  The
run's value is the smallest over its points and offset wells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .metrics import distance_to_arcs
from .plan import WellPlan, plan_at
from .uncertainty.propagation import ErrorModel, covariance_along
from .uncertainty.separation import separation_factor

_NEV = [1, 2, 0]  # (TVD, N, E) -> (N, E, V)


@dataclass(frozen=True)
class OffsetWell:
    """One ``[[offset_wells]]`` entry (internal units, ft, rad).

    Attributes
    ----------
    name : str
    path : WellPlan
        Its survey stations and tie-in (``look_ahead`` unused).
    error_model : ErrorModel
    hole_diameter_ft : float or None
        Its hole diameter (None: taken as 0, the rule between hole centres).
    """

    name: str
    path: WellPlan
    error_model: ErrorModel
    hole_diameter_ft: float | None = None

    @property
    def radius_ft(self) -> float:
        return 0.5 * (self.hole_diameter_ft or 0.0)


@lru_cache(maxsize=64)
def _stations(well: OffsetWell):
    md, inc, azi, pos = well.path.stations
    return md, inc, azi, pos


def offset_covariance(well: OffsetWell, md_ft) -> np.ndarray:
    """The offset well's covariance [m, 3, 3] (north, east, vertical) [ft^2] at depths on it
    (:func:`drillctl.wellpath.uncertainty.propagation.covariance_along` over its stations)."""
    md, inc, azi, pos = _stations(well)
    return covariance_along(well.error_model, md, inc, azi, pos[:, 0], md_ft)


@dataclass(frozen=True)
class Separation:
    """The separation factor at the points of a reference path (arrays over points [m]).

    Attributes
    ----------
    factor : ndarray [m]
        The smallest over the offset wells (NaN without offsets).
    offset : ndarray of int [m]
        The offset well it belongs to (index; -1: none).
    distance_ft : ndarray [m]
        Centre-to-centre distance to that offset's nearest point.
    """

    factor: np.ndarray
    offset: np.ndarray
    distance_ft: np.ndarray


def separation_along(points_ft, cov_nev_ft2, radius_ft: float,
                     offsets: tuple[OffsetWell, ...]) -> Separation:
    """The separation factor of reference points against offset wells (module docstring).

    Parameters
    ----------
    points_ft : array_like [m, 3]
        Reference positions (TVD, north, east).
    cov_nev_ft2 : array_like [m, 3, 3]
        Their covariances (north, east, vertical).
    radius_ft : float
        The reference hole's radius.
    offsets : tuple of OffsetWell
    """
    pts = np.atleast_2d(np.asarray(points_ft, dtype=float))
    m = pts.shape[0]
    best = np.full(m, np.nan)
    which = np.full(m, -1, dtype=np.int64)
    dist = np.full(m, np.nan)
    for k, well in enumerate(offsets):
        md, inc, azi, pos = _stations(well)
        d, near = distance_to_arcs(pts, md, inc, azi, pos)
        _, _, off_pos = plan_at(well.path, near)
        sf = separation_factor(pts[:, _NEV], cov_nev_ft2, off_pos[:, _NEV],
                               offset_covariance(well, near), radius_ft, well.radius_ft)
        better = ~(sf >= best)  # NaN best: the first offset
        better &= np.isfinite(sf)
        best = np.where(better, sf, best)
        which = np.where(better, k, which)
        dist = np.where(better, d, dist)
    return Separation(best, which, dist)


def closest_distance(points_ft, offsets: tuple[OffsetWell, ...]) -> float:
    """The smallest centre-to-centre distance [ft] of points (TVD, N, E) to the offset
    wells' paths (NaN without offsets or points)."""
    pts = np.atleast_2d(np.asarray(points_ft, dtype=float))
    out = math.nan
    for well in offsets:
        md, inc, azi, pos = _stations(well)
        if pts.shape[0]:
            d, _ = distance_to_arcs(pts, md, inc, azi, pos)
            out = float(np.nanmin([out, d.min()]))
    return out
