"""Position guidance: the attitude reference that steers the bit back onto the plan.

``[plan] guidance = "attitude"`` (the default) reads the reference off the plan: its
inclination and azimuth at the bit's measured depth plus ``look_ahead``.  An offset from
the plan, once made, is never steered back.  ``guidance = "position"`` is 3-D
line-of-sight (LOS) guidance (Breivik, M. and Fossen, T. I., "Principles of guidance-based
path following in 2D and 3D", Proc. 44th IEEE CDC-ECC, 2005; Fossen, T. I., *Handbook of
Marine Craft Hydrodynamics and Motion Control*, Wiley, 2011, ch. 10): the bit is a vehicle
moving along its axis at V_rop, steered towards a point ahead on the plan from the position
the controller knows.

The law (internal units: ft, rad; vectors in (TVD, north, east), TVD down)
------------------------------------------------------------------------
1. **Known position** x^.  With ``[survey]``: minimum curvature (:mod:`.mincurve`) over the
   *measured* stations up to the latest one taken (from the run's start point, with the
   initial attitude before the first station), projected straight to the bit along the
   latest measured direction t_k:

       x^ = P_k + (MD_bit - MD_k) t_k                                            (G1)

   Without ``[survey]``: the position the sensor (d_t behind the bit) has measured, the
   integral of the measured direction up to the sensor's depth, projected the same way
   over d_t along the measured direction t_m:

       x^ = x_s + d_t t_m,    x_s = integral of t_m dMD up to MD_bit - d_t            (G2)

   (the measurement being the attitude the bit had where the sensor is, x_s is the bit's
   own position at the time it was there: the kernels read it from their position history).
2. **Closest point.**  s* = the plan MD of the point of the plan nearest to x^, searched
   from the bit's MD (the previous s*): the fixed point of s <- s + (x^ - P(s)) . t(s),
   which converges as fast as |e| kappa (offset times the plan's curvature) is small.  The
   plan continues straight beyond its last station (and before its first).
3. **Cross-track offsets** in the toolface frame at s*: the tangent t = (cos I, sin I cos A,
   sin I sin A), the high side h = dt/dI = (-sin I, cos I cos A, cos I sin A) and the right
   r = (dt/dA) / sin I = (0, -sin A, cos A) (U_inc acts along h, U_azi along r):

       e_hs = (x^ - P(s*)) . h,        e_rt = (x^ - P(s*)) . r                     (G3)

4. **Commanded direction**, Delta the convergence length (``[plan] convergence_length``):

       v = Delta t(s* + L) - e_hs h - e_rt r,      r_inc, r_azi = (inc, azi) of v     (G4)

   L the look-ahead.  The correction angle atan(|e| / Delta), |e| = hypot(e_hs, e_rt), is
   capped at ``max_intercept`` psi_max by scaling the correction (e_hs h + e_rt r) so that
   its angle is psi_max:  the curvature the guidance asks for stays bounded when the bit is
   far off (beyond |e| = Delta tan psi_max it closes at sin psi_max per ft of hole).
5. **Linearised** (small offsets, L = 0):

       r_inc = inc_p - e_hs / Delta,     r_azi = azi_p - e_rt / (Delta sin inc_p)      (G5)

   With perfect attitude tracking de/ds = -e / Delta: the offset decays as exp(-s / Delta)
   along the hole.

Loop analysis (depth domain, per channel, s the Laplace variable in 1/ft, d the sensor
offset): the plant theta = (K_dls / s) u, the controller u = C(s) (r - e^{-ds} theta), the
guidance r = -(1 / Delta) e^{-ds} (1/s + d) theta, so

    L(s) = C(s) (K_dls / s) e^{-ds} [1 + (d + 1/s) / Delta]                         (G6)

(:func:`loop_factor` is the bracket).  Delta should be several times the attitude loop's
closed-loop length constant V / omega (omega its bandwidth [1/min]): the guidance's 1/s
term then acts below the attitude loop's crossover and costs little phase margin; a
shorter Delta returns faster and asks for more curvature, up to the tool's K_dls (the
controller's saturation) and the intercept cap.

This module is the law in plain Python/numpy for tests and analysis; the kernels run its
compiled form, :mod:`drillctl.kernels.guidance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import mincurve as mc
from .plan import WellPlan, plan_at

#: Closest-point iteration: stop when the step is below this [ft], or after MAX_ITER.
S_TOL_FT = 1e-10
MAX_ITER = 60


@dataclass(frozen=True)
class LosReference:
    """The line-of-sight law at one known position.

    Attributes
    ----------
    inc_rad, azi_rad : float
        The attitude reference (G4); the azimuth on the branch of the plan's azimuth at
        s* + L.
    s_star_ft : float
        Plan MD of the closest point (step 2).
    e_hs_ft, e_rt_ft : float
        Cross-track offsets (G3).
    intercept_rad : float
        The correction angle applied, atan(|e| / Delta) capped at psi_max.
    """

    inc_rad: float
    azi_rad: float
    s_star_ft: float
    e_hs_ft: float
    e_rt_ft: float
    intercept_rad: float


def frame(inc_rad: float, azi_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The toolface frame (t, h, r) of an attitude (step 3), each [3] in (TVD, N, E)."""
    si, ci, sa, ca = math.sin(inc_rad), math.cos(inc_rad), math.sin(azi_rad), math.cos(azi_rad)
    return (np.array([ci, si * ca, si * sa]), np.array([-si, ci * ca, ci * sa]),
            np.array([0.0, -sa, ca]))


def closest_point(plan: WellPlan, x_hat, s0_ft: float) -> float:
    """Plan MD s* of the point nearest to ``x_hat`` [ft], iterated from ``s0_ft`` (step 2)."""
    x = np.asarray(x_hat, dtype=float)
    s = float(s0_ft)
    for _ in range(MAX_ITER):
        inc, azi, pos = plan_at(plan, [s])
        t = mc.direction(inc[0], azi[0])
        ds = float((x - pos[0]) @ t)
        s += ds
        if abs(ds) <= S_TOL_FT:
            break
    return s


def los_reference(plan: WellPlan, x_hat, s0_ft: float, convergence_length_ft: float,
                  max_intercept_rad: float, look_ahead_ft: float | None = None
                  ) -> LosReference:
    """The line-of-sight attitude reference (G3)-(G4) for a known position ``x_hat``.

    Parameters
    ----------
    plan : WellPlan
    x_hat : array_like [3]
        Known position (TVD, N, E) [ft] (G1 or G2).
    s0_ft : float
        Where the closest-point search starts (the bit's MD, or the previous s*) [ft].
    convergence_length_ft : float
        Delta > 0 [ft].
    max_intercept_rad : float
        psi_max in (0, pi/2) [rad]; ``math.inf`` or pi/2: no cap.
    look_ahead_ft : float, optional
        L [ft]; default the plan's.
    """
    look = plan.look_ahead_ft if look_ahead_ft is None else look_ahead_ft
    s = closest_point(plan, x_hat, s0_ft)
    inc, azi, pos = plan_at(plan, [s, s + look])
    _, h, r = frame(inc[0], azi[0])
    e = np.asarray(x_hat, dtype=float) - pos[0]
    e_hs, e_rt = float(e @ h), float(e @ r)
    mag = math.hypot(e_hs, e_rt)
    delta = convergence_length_ft
    angle = math.atan2(mag, delta)
    scale = 1.0
    if angle > max_intercept_rad:
        scale = math.tan(max_intercept_rad) * delta / mag
        angle = max_intercept_rad
    t_ahead = mc.direction(inc[1], azi[1])
    v = delta * t_ahead - scale * (e_hs * h + e_rt * r)
    r_inc, r_azi = mc.attitude(v, azi[1])
    r_azi = float(azi[1]) + (float(r_azi) - float(azi[1]) + math.pi) % (2.0 * math.pi) - math.pi
    return LosReference(float(r_inc), r_azi, s, e_hs, e_rt, angle)


def linearised_reference(inc_p_rad: float, azi_p_rad: float, e_hs_ft: float, e_rt_ft: float,
                         convergence_length_ft: float) -> tuple[float, float]:
    """(G5): the reference for small offsets [rad]."""
    d = convergence_length_ft
    return inc_p_rad - e_hs_ft / d, azi_p_rad - e_rt_ft / (d * math.sin(inc_p_rad))


def known_position_surveyed(start_pos_ft, start_md_ft: float, start_inc_rad: float,
                            start_azi_rad: float, station_md_ft, station_inc_rad,
                            station_azi_rad, bit_md_ft: float) -> np.ndarray:
    """(G1): minimum curvature over the measured stations taken (MD increasing, from the
    start), from the start point with the initial attitude, projected to the bit [ft]."""
    pos = np.asarray(start_pos_ft, dtype=float).copy()
    md, t = start_md_ft, mc.direction(start_inc_rad, start_azi_rad)
    for m, i, a in zip(station_md_ft, station_inc_rad, station_azi_rad, strict=True):
        t2 = mc.direction(i, a)
        beta = float(mc.course_dogleg(np.stack([t, t2]))[0])
        rf = 1.0 + beta * beta / 12.0 if beta < 1e-4 else 2.0 / beta * math.tan(0.5 * beta)
        pos = pos + 0.5 * (m - md) * rf * (t + t2)
        md, t = m, t2
    return pos + (bit_md_ft - md) * t


def known_position_continuous(sensor_pos_ft, inc_meas_rad: float, azi_meas_rad: float,
                              sensor_offset_ft: float) -> np.ndarray:
    """(G2): the sensor's position projected over d_t along the measured direction [ft]."""
    return np.asarray(sensor_pos_ft, dtype=float) + sensor_offset_ft * mc.direction(
        inc_meas_rad, azi_meas_rad)


def loop_factor(s_per_ft, convergence_length_ft: float, sensor_offset_ft: float):
    """The guidance's factor 1 + (d + 1/s) / Delta of the loop (G6), s [1/ft] (complex)."""
    s = np.asarray(s_per_ft, dtype=complex)
    return 1.0 + (sensor_offset_ft + 1.0 / s) / convergence_length_ft
