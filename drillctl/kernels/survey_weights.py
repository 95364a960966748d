"""Weighting functions of the ISCWSA MWD survey error terms, written once for numpy and numba.

An error source of magnitude sigma changes the measured depth, inclination and azimuth of a
survey station by sigma times its weighting function (Williamson, H. S., "Accuracy
Prediction for Directional Measurement While Drilling", SPE 67616, SPE Drilling &
Completion 15(4), 2000, appendix A; the OWSG/ISCWSA MWD Rev5 term list, ISCWSA error model
revision 5, 2020).  :func:`term_weight` returns, for one weighting function,

    (w_md, w_inc, w_azi * sin(inc))

The azimuth weight comes multiplied by sin(inc): the position change that an azimuth error
makes is (dMD / 2) sin(inc) (-sin A, cos A, 0) dA, so ``w_azi * sin(inc)`` is what moves a
station, and it stays finite at a vertical station where w_azi itself (XYM3, XYM4,
ABXY-TI2: 1/sin(inc), cot(inc)) does not.  This is the limit the standard takes for
vertical stations, without a separate branch.

The function is plain Python over ``np.*`` calls: the library calls it with arrays of
stations (:mod:`drillctl.wellpath.uncertainty`), :mod:`drillctl.kernels.survey_errors`
compiles it with numba for one station at a time.  It imports nothing of drillctl, nor
numba (so that ``drillctl plan`` does not pay numba's import).

Units (SI, as the model's magnitudes): ``md_m``, ``tvd_m``, ``course_m`` in metres, angles
in radians, ``gravity`` in m/s^2, ``b_total`` in nT.  Symbols: I inclination, A true
azimuth, Am magnetic azimuth (A - declination), theta the magnetic dip, G gravity, B the
total field.
"""

from __future__ import annotations

import numpy as np

# Weighting-function ids (the kernels take them as integers).  Each comment gives the
# (w_md, w_inc, w_azi) of the source.
DREF = 0        # (1, 0, 0)                                  depth reference
DSF = 1         # (MD, 0, 0)                                 depth scale factor
DST = 2         # (MD TVD, 0, 0)                             depth stretch
ABXY_TI1 = 3    # (0, -cos I / G, cos I tan theta sin Am / G)
ABXY_TI2 = 4    # (0, 0, (cot I - tan theta cos Am) / G)
ABZ = 5         # (0, -sin I / G, sin I tan theta sin Am / G)
ASXY_TI1 = 6    # (0, sin I cos I / sqrt 2, -sin I cos I tan theta sin Am / sqrt 2)
ASXY_TI2 = 7    # (0, sin I cos I / 2, -sin I cos I tan theta sin Am / 2)
ASXY_TI3 = 8    # (0, 0, (sin I tan theta cos Am - cos I) / 2)
ASZ = 9         # (0, -sin I cos I, sin I cos I tan theta sin Am)
MBXY_TI1 = 10   # (0, 0, -cos I sin Am / (B cos theta))
MBXY_TI2 = 11   # (0, 0, cos Am / (B cos theta))
MBZ = 12        # (0, 0, -sin I sin Am / (B cos theta))
MSXY_TI1 = 13   # (0, 0, sin I sin Am (tan theta cos I + sin I cos Am) / sqrt 2)
MSXY_TI2 = 14   # (0, 0, sin Am (tan theta sin I cos I - cos^2 I cos Am - cos Am) / 2)
MSXY_TI3 = 15   # (0, 0, (cos I cos^2 Am - cos I sin^2 Am - tan theta sin I cos Am) / 2)
MSZ = 16        # (0, 0, -(sin I cos Am + tan theta cos I) sin I sin Am)
AZ = 17         # (0, 0, 1)                                  declination
DBH = 18        # (0, 0, 1 / (B cos theta))                  declination from B_h
AMIL = 19       # (0, 0, sin I sin Am / (B cos theta))       axial interference
SAG = 20        # (0, sin I, 0)
SAGE = 21       # (0, sin^(1/4) I, 0)                        Rev5 sag
XYM1 = 22       # (0, |sin I|, 0)
XYM2 = 23       # (0, 0, -1)
XYM3 = 24       # (0, |cos I| cos A, -|cos I| sin A / sin I)
XYM4 = 25       # (0, |cos I| sin A, |cos I| cos A / sin I)
XYM3E = 26      # XYM3 times max(1, sqrt(10 m / course))     Rev5
XYM4E = 27      # XYM4 times max(1, sqrt(10 m / course))     Rev5

#: Number of weighting functions (ids 0 .. N_WEIGHTS - 1).
N_WEIGHTS = 28

_ROOT2 = np.sqrt(2.0)


def term_weight(wid, md_m, tvd_m, inc, azi_true, azi_mag, course_m, gravity, b_total, dip):
    """Weights (w_md [m per unit], w_inc [rad per unit], w_azi sin(inc) [rad per unit]).

    Parameters
    ----------
    wid : int
        Weighting-function id (module constants).
    md_m, tvd_m : float or ndarray [n]
        Measured and true vertical depth of the station [m].
    inc, azi_true, azi_mag : float or ndarray [n]
        Inclination, true and magnetic azimuth [rad].
    course_m : float or ndarray [n]
        Course length to the station from the previous one [m] (XYM3E, XYM4E).
    gravity : float
        Gravity [m/s^2].
    b_total : float
        Total magnetic field [nT].
    dip : float
        Magnetic dip [rad].

    Returns
    -------
    w_md, w_inc, w_azi_sin : float or ndarray [n]
        Per unit of the term's magnitude (m, rad, nT, m/s^2, 1/m or 1, as the term).
    """
    si = np.sin(inc)
    ci = np.cos(inc)
    zero = 0.0 * inc
    if wid == DREF:
        return zero + 1.0, zero, zero
    if wid == DSF:
        return md_m + zero, zero, zero
    if wid == DST:
        return md_m * tvd_m + zero, zero, zero
    if wid <= ASZ:  # accelerometer terms
        tdip = np.tan(dip)
        sam = np.sin(azi_mag)
        cam = np.cos(azi_mag)
        if wid == ABXY_TI1:
            return zero, -ci / gravity, ci * tdip * sam / gravity * si
        if wid == ABXY_TI2:
            return zero, zero, (ci - tdip * cam * si) / gravity
        if wid == ABZ:
            return zero, -si / gravity, si * tdip * sam / gravity * si
        if wid == ASXY_TI1:
            return zero, si * ci / _ROOT2, -si * ci * tdip * sam / _ROOT2 * si
        if wid == ASXY_TI2:
            return zero, si * ci / 2.0, -si * ci * tdip * sam / 2.0 * si
        if wid == ASXY_TI3:
            return zero, zero, (si * tdip * cam - ci) / 2.0 * si
        return zero, -si * ci, si * ci * tdip * sam * si  # ASZ
    if wid <= AMIL:  # magnetometer and field terms
        tdip = np.tan(dip)
        sam = np.sin(azi_mag)
        cam = np.cos(azi_mag)
        bh = b_total * np.cos(dip)
        if wid == MBXY_TI1:
            w = -ci * sam / bh
        elif wid == MBXY_TI2:
            w = cam / bh
        elif wid == MBZ:
            w = -si * sam / bh
        elif wid == MSXY_TI1:
            w = si * sam * (tdip * ci + si * cam) / _ROOT2
        elif wid == MSXY_TI2:
            w = sam * (tdip * si * ci - ci * ci * cam - cam) / 2.0
        elif wid == MSXY_TI3:
            w = (ci * cam * cam - ci * sam * sam - tdip * si * cam) / 2.0
        elif wid == MSZ:
            w = -(si * cam + tdip * ci) * si * sam
        elif wid == AZ:
            w = zero + 1.0
        elif wid == DBH:
            w = zero + 1.0 / bh
        else:  # AMIL
            w = si * sam / bh
        return zero, zero, w * si
    if wid == SAG:
        return zero, si, zero
    if wid == SAGE:
        return zero, np.abs(si) ** 0.25, zero
    if wid == XYM1:
        return zero, np.abs(si), zero
    if wid == XYM2:
        return zero, zero, -si
    aci = np.abs(ci)
    sa = np.sin(azi_true)
    ca = np.cos(azi_true)
    scale = zero + 1.0
    if wid >= XYM3E:
        scale = np.maximum(1.0, np.sqrt(10.0 / course_m))
    if wid == XYM3 or wid == XYM3E:
        return zero, aci * ca * scale, -aci * sa * scale
    return zero, aci * sa * scale, aci * ca * scale  # XYM4, XYM4E
