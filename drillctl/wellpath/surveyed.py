"""A run's surveyed path: minimum curvature over what its survey stations measured.

A run with ``[survey]`` takes station j when the sensor reaches it (time ``take_j``); the
station measures the attitude the bit had at its depth (time ``meas_j``, true measured depth
D_j = the bit's MD then) with the station's errors: the additive MWD noise and bias of
``[survey]`` and, with ``[survey.error_model] draw = true``, the drawn ISCWSA terms
(:func:`drillctl.kernels.survey_errors.measured_station`: a measured depth D_j + dD_j and a
turned direction).  Station 0 is the run's start (its tie-in: position and depth exact).

The **surveyed path** is minimum curvature over the measured stations from the start point
(:func:`drillctl.wellpath.mincurve.positions`); the **true** path is the kernel's integrated
position, read at the stations' true depths by minimum-curvature interpolation between
records (:func:`true_at`).  Surveyed minus true at the last station taken is the run's
position error.

The **known position of the bit** at a record (what the driller has, the position guidance
of the kernels uses the same definition): the surveyed position of the latest station taken
by then, projected straight along its measured direction over the hole drilled since
(MD_bit - D_j); before the first station is taken, the start point projected along the
initial attitude (:func:`known_positions`).

Positions are (TVD, north, east) [ft] as in :mod:`.mincurve`; angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import mincurve as mc


@dataclass(frozen=True)
class SurveyedPath:
    """The stations a run took and the path they make (arrays over the stations [S]).

    Attributes
    ----------
    take_t_min : ndarray [S]
        When each station was taken.
    true_md_ft : ndarray [S]
        Its true measured depth (the bit's when it was there).
    md_ft, inc_rad, azi_rad : ndarray [S]
        What it measured (measured depth, inclination, azimuth).
    pos_ft : ndarray [S, 3]
        Surveyed positions (TVD, north, east): minimum curvature over the measured stations
        from the start point.
    true_pos_ft : ndarray [S, 3]
        True positions at the stations.
    """

    take_t_min: np.ndarray
    true_md_ft: np.ndarray
    md_ft: np.ndarray
    inc_rad: np.ndarray
    azi_rad: np.ndarray
    pos_ft: np.ndarray
    true_pos_ft: np.ndarray

    def __len__(self) -> int:
        return self.md_ft.size

    @property
    def error_ft(self) -> np.ndarray:
        """Surveyed minus true position [S, 3] (TVD, north, east)."""
        return self.pos_ft - self.true_pos_ft

    @property
    def tvd_ft(self) -> np.ndarray:
        """Surveyed TVD of the stations [S] (the depth-stretch term of the covariance)."""
        return self.pos_ft[:, 0]


def true_at(md_ft, rec_md_ft, rec_pos_ft, rec_inc_rad, rec_azi_rad):
    """The true path's attitude and position at depths, from a run's records.

    The recorded path (bit MD, position and attitude at every record, strictly increasing
    MD) is taken as stations joined by minimum-curvature arcs
    (:func:`drillctl.wellpath.mincurve.interpolate` from the recorded positions): between
    records the error is that of a circular arc against the integrated path over one record
    spacing.

    Returns
    -------
    inc_rad, azi_rad : ndarray [q]
    pos_ft : ndarray [q, 3]
    """
    return mc.interpolate(md_ft, rec_md_ft, rec_inc_rad, rec_azi_rad, rec_pos_ft)


def surveyed_path(take_t_min, true_md_ft, md_ft, inc_rad, azi_rad, start_pos_ft,
                  true_pos_ft) -> SurveyedPath:
    """The :class:`SurveyedPath` of stations (station 0 at the start point)."""
    md = np.asarray(md_ft, dtype=float)
    pos, _ = mc.positions(md, inc_rad, azi_rad, start=tuple(start_pos_ft))
    return SurveyedPath(np.asarray(take_t_min, dtype=float),
                        np.asarray(true_md_ft, dtype=float), md,
                        np.asarray(inc_rad, dtype=float), np.asarray(azi_rad, dtype=float),
                        pos, np.asarray(true_pos_ft, dtype=float))


@dataclass(frozen=True)
class KnownPositions:
    """The bit's known position at every record (module docstring), arrays over records [m].

    Attributes
    ----------
    pos_ft : ndarray [m, 3]
        (TVD, north, east).
    last : ndarray of int [m]
        The latest station taken (-1: none yet, the start point and initial attitude).
    md_ft : ndarray [m]
        The known point's measured depth: the station's measured depth plus the hole drilled
        since (the start depth plus it before the first station).
    inc_rad, azi_rad : ndarray [m]
        The direction it is projected along.
    """

    pos_ft: np.ndarray
    last: np.ndarray
    md_ft: np.ndarray
    inc_rad: np.ndarray
    azi_rad: np.ndarray


def known_positions(t_min, bit_md_ft, path: SurveyedPath, start_md_ft: float,
                    start_pos_ft, inc0_rad: float, azi0_rad: float) -> KnownPositions:
    """The bit's known position at times ``t_min`` [m] with the bit at ``bit_md_ft`` [m]."""
    t = np.asarray(t_min, dtype=float)
    bit = np.asarray(bit_md_ft, dtype=float)
    last = np.searchsorted(path.take_t_min, t, side="right") - 1
    has = last >= 0
    j = np.where(has, last, 0)
    if len(path):
        base = np.where(has[:, None], path.pos_ft[j], np.asarray(start_pos_ft, dtype=float))
        from_md = np.where(has, path.true_md_ft[j], start_md_ft)
        md0 = np.where(has, path.md_ft[j], start_md_ft)
        inc = np.where(has, path.inc_rad[j], inc0_rad)
        azi = np.where(has, path.azi_rad[j], azi0_rad)
    else:
        base = np.broadcast_to(np.asarray(start_pos_ft, dtype=float), (t.size, 3))
        from_md = md0 = np.full(t.size, start_md_ft)
        inc, azi = np.full(t.size, inc0_rad), np.full(t.size, azi0_rad)
    ahead = bit - from_md
    pos = base + ahead[:, None] * mc.direction(inc, azi)
    return KnownPositions(pos, last, md0 + ahead, inc, azi)
