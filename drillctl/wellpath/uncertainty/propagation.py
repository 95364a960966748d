"""Position covariance along a surveyed well: the ISCWSA propagation of the error terms.

Stations k = 0 .. n-1 with measured depth D, inclination I and azimuth A; station 0 is the
tie-in (zero error).  The position change of course k (from station k-1 to k) is taken
with the balanced-tangential derivatives the ISCWSA model linearises minimum curvature with
(Williamson, SPE 67616, 2000, eqs (9)-(14)):

    dr_k / dD_k      =  (t_(k-1) + t_k) / 2            dr_(k+1) / dD_k =  -(t_k + t_(k+1)) / 2
    dr_k / dI_k      =  (D_k - D_(k-1)) / 2  h_k       dr_(k+1) / dI_k = (D_(k+1) - D_k) / 2  h_k
    dr_k / dA_k      =  (D_k - D_(k-1)) / 2  sin I_k l_k, and alike for course k+1

with t the unit direction, h = dt/dI = (cos I cos A, cos I sin A, -sin I) the high side and
l = (-sin A, cos A, 0) the lateral unit, all in (north, east, vertical).  A term of
magnitude sigma and weights w_k (:mod:`drillctl.kernels.survey_weights`) moves the
stations by

    e*_k = sigma (dr_k/dp_k) w_k                       (station k the last one surveyed)
    e_k  = sigma (dr_k/dp_k + dr_(k+1)/dp_k) w_k       (station k above the last one)

and the covariance at station K sums over the terms

    systematic, global:  (sum_(k<K) e_k + e*_K) (sum_(k<K) e_k + e*_K)^T
    random:               sum_(k<K) e_k e_k^T + e*_K e*_K^T

(eqs (15)-(18) of SPE 67616).  The Rev5 curvature terms XCLA and XCLH act on the position
of each course directly (random, e_k = e*_k):

    XCLA:  sigma (D_k - D_(k-1)) max(|sin I_k sin dA_k|, tau (D_k - D_(k-1))) l_k
    XCLH:  sigma (D_k - D_(k-1)) max(|dI_k|, tau (D_k - D_(k-1))) h_k

with dI_k, dA_k the change over the course (dA_k wrapped to [-pi, pi]; the azimuth part 0
where station k-1 is vertical) and tau the default tortuosity.

Two conventions of the ISCWSA reference calculations are kept:

* The slot allowance (ISCWSA MWD Rev5, section 4.7.1.1; the Rev 5.11 example workbook):
  on a well surveyed from the surface (first station at MD 0), the first course carries
  station 1's inclination and azimuth error at both of its ends (``dr_1/dI_1`` and
  ``dr_1/dA_1`` count twice); never below a tie-in at MD > 0.  Rev5 models apply it by
  default, Rev4 not (the Rev4 example workbook has none; the ISCWSA standard set of
  clearance well paths, computed with Rev4, has it): ``ErrorModel.slot_allowance``.
* The azimuth of a vertical station (inclination exactly 0) is taken as 0: it is
  undefined there, but the sensor terms' direction at such a station follows it (ABXY-TI1
  acts along the high side), and the reference calculations carry 0.

Everything is computed in SI (the model's magnitudes); the front door
:func:`station_covariance` takes and returns feet.  North is the plan's north (grid north):
the weights see the true azimuth A + convergence, the position derivatives the plan's
azimuth, so the covariance comes out in the plan's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...kernels.survey_weights import term_weight
from .. import mincurve as mc
from .ellipsoid import hla_rotation
from .terms import MODELS, XCL_TORTUOSITY_RAD_PER_M, XCLA, XCLH, Term

M_PER_FT = 0.3048


@dataclass(frozen=True)
class ErrorModel:
    """An ISCWSA error model with its survey header (``[survey.error_model]``).

    Attributes
    ----------
    model : str
        A name of :data:`~drillctl.wellpath.uncertainty.terms.MODELS`.
    latitude_rad : float
        Latitude of the well (the MWD terms do not use it; gyro terms would).
    b_total_nT : float
        Total magnetic field.
    dip_rad : float
        Magnetic dip.
    declination_rad : float
        Magnetic declination (true azimuth = magnetic azimuth + declination).
    convergence_rad : float
        Grid convergence (true azimuth = grid azimuth + convergence); drillctl's azimuths
        are grid azimuths.
    gravity_m_per_s2 : float
        Gravity.
    slot_allowance : bool, optional
        Apply the slot allowance on a surface-rooted well (module docstring); default
        (None): the model's rule, on for Rev5, off for Rev4.
    """

    model: str
    latitude_rad: float
    b_total_nT: float
    dip_rad: float
    declination_rad: float
    convergence_rad: float = 0.0
    gravity_m_per_s2: float = 9.80665
    slot_allowance: bool | None = None

    @property
    def terms(self) -> tuple[Term, ...]:
        return MODELS[self.model]

    @property
    def surface_allowance(self) -> bool:
        """Whether the slot allowance applies (to a well whose first station is at MD 0)."""
        if self.slot_allowance is not None:
            return self.slot_allowance
        return self.model != "ISCWSA MWD Rev4"


@dataclass(frozen=True)
class Stations:
    """Survey stations in SI for the propagation (arrays [n]).

    ``azi_rad`` is the plan's (grid) azimuth; ``tvd_m`` the vertical depth below the depth
    reference.
    """

    md_m: np.ndarray
    inc_rad: np.ndarray
    azi_rad: np.ndarray
    tvd_m: np.ndarray

    @classmethod
    def from_ft(cls, md_ft, inc_rad, azi_rad, tvd_ft=None) -> Stations:
        """Stations from feet; without ``tvd_ft`` the TVD is minimum curvature from 0 at
        the first station."""
        md = np.asarray(md_ft, dtype=float)
        inc = np.asarray(inc_rad, dtype=float)
        azi = np.asarray(azi_rad, dtype=float)
        if tvd_ft is None:
            tvd_ft = mc.positions(md, inc, azi)[0][:, 0]
        return cls(md * M_PER_FT, inc, azi, np.asarray(tvd_ft, dtype=float) * M_PER_FT)


@dataclass(frozen=True)
class TermParts:
    """The pieces of every term's position error at every station [m], north-east-vertical
    (arrays [T, n] and [T, n, 3]; index 0, the tie-in, zero):

    ``depth``  sigma w_md            (the depth error, per station)
    ``angle``  sigma (w_inc h + w_azi sin I l)   (the direction error turned into a
               position change per unit of course length)
    ``e_star`` e*_k: the station as the last one surveyed
    ``e_full`` e_k: the station above the last one surveyed

    The curvature terms (Rev5 XCLA, XCLH) have ``depth`` and ``angle`` zero and their course
    vectors in ``e_star`` = ``e_full``.
    """

    depth: np.ndarray
    angle: np.ndarray
    e_star: np.ndarray
    e_full: np.ndarray


def term_parts(em: ErrorModel, st: Stations, terms=None) -> TermParts:
    """:class:`TermParts` of the terms (default: all of ``em.terms``) at the stations."""
    n = st.md_m.size
    md, inc = st.md_m, st.inc_rad
    azi = np.where(inc == 0.0, 0.0, st.azi_rad)  # module docstring: vertical stations
    azi_true = azi + em.convergence_rad
    azi_mag = azi_true - em.declination_rad
    course = np.diff(md)
    course_at = np.concatenate([course[:1], course])  # course ending at each station
    frame = hla_rotation(inc, azi)
    h, lat, t = frame[:, 0], frame[:, 1], frame[:, 2]
    half_in = np.zeros(n)
    half_in[1:] = 0.5 * course       # (D_k - D_(k-1)) / 2
    half_out = np.zeros(n)
    half_out[:-1] = 0.5 * course     # (D_(k+1) - D_k) / 2
    d_in = np.zeros((n, 3))
    d_in[1:] = 0.5 * (t[:-1] + t[1:])
    d_out = np.zeros((n, 3))
    d_out[:-1] = -0.5 * (t[:-1] + t[1:])
    ia_in = _slot_halves(em, st)
    terms = em.terms if terms is None else tuple(terms)
    depth = np.zeros((len(terms), n))
    angle = np.zeros((len(terms), n, 3))
    e_full = np.zeros((len(terms), n, 3))
    e_star = np.zeros((len(terms), n, 3))
    for j, term in enumerate(terms):
        if term.weight in (XCLA, XCLH):
            e_star[j, 1:] = _curvature_term(term, st, h, lat)
            e_full[j] = e_star[j]
            continue
        w_md, w_inc, w_azs = np.broadcast_arrays(*term_weight(
            term.weight, md, st.tvd_m, inc, azi_true, azi_mag, course_at,
            em.gravity_m_per_s2, em.b_total_nT, em.dip_rad), inc)[:3]
        ia = w_inc[:, None] * h + w_azs[:, None] * lat
        depth[j, 1:] = term.magnitude * w_md[1:]
        angle[j, 1:] = term.magnitude * ia[1:]
        star = d_in * w_md[:, None] + ia_in[:, None] * ia
        full = star + d_out * w_md[:, None] + half_out[:, None] * ia
        e_star[j, 1:] = term.magnitude * star[1:]
        e_full[j, 1:] = term.magnitude * full[1:]
    return TermParts(depth, angle, e_star, e_full)


def _slot_halves(em: ErrorModel, st: Stations) -> np.ndarray:
    """(D_k - D_(k-1)) / 2 of every station [n] (0 at the tie-in), doubled at station 1 by
    the slot allowance of a surface-rooted well (module docstring)."""
    md = st.md_m
    out = np.zeros(md.size)
    out[1:] = 0.5 * np.diff(md)
    if em.surface_allowance and md.size > 1 and md[0] == 0.0:
        out[1] *= 2.0
    return out


def term_vectors(em: ErrorModel, st: Stations, terms=None) -> tuple[np.ndarray, np.ndarray]:
    """Position error vectors of every term at every station [m], north-east-vertical.

    Parameters
    ----------
    terms : sequence of Term, optional
        The terms to take (default: all of ``em.terms``).

    Returns
    -------
    e_full, e_star : ndarray [T, n, 3]
        ``e_k`` (station k above the last one surveyed) and ``e*_k`` (station k the last
        one) of each term at its 1-sigma magnitude; zero at station 0.
    """
    parts = term_parts(em, st, terms)
    return parts.e_full, parts.e_star


def _curvature_term(term: Term, st: Stations, h, lat) -> np.ndarray:
    """XCLA / XCLH position vectors of courses 1 .. n-1 [n-1, 3] (module docstring)."""
    course = np.diff(st.md_m)
    floor = XCL_TORTUOSITY_RAD_PER_M * course
    inc = st.inc_rad
    if term.weight == XCLA:
        d_azi = np.mod(np.diff(st.azi_rad) + math.pi, 2.0 * math.pi) - math.pi
        bend = np.abs(np.sin(inc[1:]) * np.sin(np.abs(d_azi)))
        bend = np.where(inc[:-1] < _VERTICAL_RAD, 0.0, bend)
        unit = lat[1:]
    else:
        bend = np.abs(np.diff(inc))
        unit = h[1:]
    return (term.magnitude * course * np.maximum(bend, floor))[:, None] * unit


#: Below this inclination a station counts as vertical for the XCLA azimuth change
#: (1e-4 deg, the ISCWSA workbooks' limit).
_VERTICAL_RAD = math.radians(1e-4)


def accumulate(terms, e_full: np.ndarray, e_star: np.ndarray) -> np.ndarray:
    """Covariance [n, 3, 3] at every station from the term vectors (module docstring).

    Parameters
    ----------
    terms : sequence of Term [T]
    e_full, e_star : ndarray [T, n, 3]
    """
    corr = np.array([t.correlated for t in terms], dtype=bool)
    cov = np.zeros(e_full.shape[1:] + (3,))
    if corr.any():
        f, s = e_full[corr], e_star[corr]
        above = np.cumsum(f, axis=1) - f          # sum over k < K
        tot = above + s
        cov += np.einsum("tki,tkj->kij", tot, tot)
    if (~corr).any():
        f, s = e_full[~corr], e_star[~corr]
        outer = np.einsum("tki,tkj->kij", f, f)
        cov += np.cumsum(outer, axis=0) - outer + np.einsum("tki,tkj->kij", s, s)
    return cov


def station_covariance(em: ErrorModel, md_ft, inc_rad, azi_rad, tvd_ft=None,
                       tie_in_cov_nev_ft2=None, terms=None) -> np.ndarray:
    """North-east-vertical position covariance [ft^2] at every survey station.

    Parameters
    ----------
    em : ErrorModel
    md_ft, inc_rad, azi_rad : array_like [n]
        Survey stations (MD increasing); the first is the tie-in.
    tvd_ft : array_like [n], optional
        TVD below the depth reference (the depth-stretch term); default minimum curvature
        from 0 at the first station.
    tie_in_cov_nev_ft2 : array_like [3, 3], optional
        Covariance of the tie-in's position (default zero), added at every station.
    terms : sequence of Term, optional
        A subset of ``em.terms`` (default all).

    Returns
    -------
    ndarray [n, 3, 3]
        ``cov[k]`` in (north, east, vertical), vertical positive down.
    """
    st = Stations.from_ft(md_ft, inc_rad, azi_rad, tvd_ft)
    terms = em.terms if terms is None else tuple(terms)
    e_full, e_star = term_vectors(em, st, terms)
    cov = accumulate(terms, e_full, e_star) / (M_PER_FT * M_PER_FT)
    if tie_in_cov_nev_ft2 is not None:
        cov = cov + np.asarray(tie_in_cov_nev_ft2, dtype=float)
    return cov


def covariance_along(em: ErrorModel, md_ft, inc_rad, azi_rad, tvd_ft, q_md_ft, last=None,
                     terms=None) -> np.ndarray:
    """North-east-vertical covariance [ft^2] at measured depths along a surveyed well.

    Parameters
    ----------
    em : ErrorModel
    md_ft, inc_rad, azi_rad, tvd_ft : array_like [n]
        The survey stations (the first the tie-in), as :func:`station_covariance` takes
        them.
    q_md_ft : array_like [m]
        Depths on the well's surveyed path (the stations' measured depths).
    last : array_like of int [m], optional
        For each depth, the last station surveyed when it is asked for (default: the last
        station, n - 1).  A depth beyond its last station is on the straight projection of
        that station's measured direction (the position a driller has for the bit).
    terms : sequence of Term, optional
        A subset of ``em.terms``.

    Returns
    -------
    ndarray [m, 3, 3]

    Notes
    -----
    Before the first station (the tie-in) the covariance is zero.  Between two stations
    surveyed it is interpolated linearly in measured depth between theirs (a convex
    combination: positive semi-definite; the ISCWSA model states the covariance at survey
    stations only).  On the projection a distance l beyond station L the position is
    r_L + l t_L, so every term's error is its error at L as the last station plus l times
    the change of the direction it makes there:

        e_q = e*_L + l sigma (w_inc h_L + w_azi sin I_L l_L)

    propagated as at a station (systematic and global: summed with the stations above
    before squaring; random: squared one by one).
    """
    st = Stations.from_ft(md_ft, inc_rad, azi_rad, tvd_ft)
    terms = em.terms if terms is None else tuple(terms)
    parts = term_parts(em, st, terms)
    cov = accumulate(terms, parts.e_full, parts.e_star)  # [n, 3, 3] m^2
    n = st.md_m.size
    q = np.atleast_1d(np.asarray(q_md_ft, dtype=float)) * M_PER_FT
    last = (np.full(q.size, n - 1) if last is None
            else np.broadcast_to(np.asarray(last, dtype=np.int64), q.shape))
    out = np.zeros((q.size, 3, 3))
    md = st.md_m
    beyond = q > md[last]
    inside = ~beyond & (q > md[0])
    if inside.any():
        k = np.clip(np.searchsorted(md, q[inside], side="left"), 1, n - 1)
        f = (q[inside] - md[k - 1]) / (md[k] - md[k - 1])
        out[inside] = (1.0 - f)[:, None, None] * cov[k - 1] + f[:, None, None] * cov[k]
    if beyond.any():
        out[beyond] = _projected(terms, parts, last[beyond], q[beyond] - md[last[beyond]])
    return out / (M_PER_FT * M_PER_FT)


def _projected(terms, parts: TermParts, last: np.ndarray, ahead_m: np.ndarray) -> np.ndarray:
    """Covariance [m, 3, 3] (m^2) of points ``ahead_m`` beyond stations ``last`` on their
    straight projection (:func:`covariance_along`)."""
    corr = np.array([t.correlated for t in terms], dtype=bool)
    tip = parts.e_star[:, last] + ahead_m[None, :, None] * parts.angle[:, last]  # [T, m, 3]
    cov = np.zeros((last.size, 3, 3))
    if corr.any():
        f = parts.e_full[corr]
        above = (np.cumsum(f, axis=1) - f)[:, last]
        tot = above + tip[corr]
        cov += np.einsum("tki,tkj->kij", tot, tot)
    if (~corr).any():
        f = parts.e_full[~corr]
        outer = np.einsum("tki,tkj->kij", f, f)
        above = (np.cumsum(outer, axis=0) - outer)[last]
        cov += above + np.einsum("tki,tkj->kij", tip[~corr], tip[~corr])
    return cov
