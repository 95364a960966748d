"""An independent simulation of the position-guidance loop, linearised as the project's
guidance contract states it, channel by channel (tests only).

In the loop's own variable sigma (time [min] or drilled length [ft]; ``v`` the ROP in ft/min,
or 1 in the depth domain) with the bit's attitude deviation ``theta`` from the plan and its
cross-track offset ``e`` [ft]:

    theta' = G u - c theta,   e' = v theta,   u = k_p (r - y) + k_i z,   z' = r - y,
    r = -p^ / Delta,

written literally, with nothing of the transfer function of
:mod:`drillctl.stability.sampled`:

* continuous measurement: ``y(sigma) = theta(sigma - tau)``; the known position is the
  integral of the measured direction, projected over the sensor offset ``d``:
  ``p^ = v int y + d y`` (``e(sigma - tau) + d theta(sigma - tau)``, the delayed position
  projected along the delayed direction);
* surveys: station ``k`` at the plan depth ``k Delta_s`` is taken when the bit is ``d``
  further and measures the attitude one delay ``tau`` earlier; the known position is the
  linearised minimum curvature over the measured stations
  (``P_k = P_(k-1) + Delta_s (y_(k-1) + y_k) / 2``) projected straight to the bit along the
  latest measured direction over ``MD_bit - MD_k``; the controller holds the latest station.

Classical RK4 on a fixed grid of ``steps`` per ``unit`` of sigma; the delay is read from
the stored history by linear interpolation (second order, like the step).  Returns the loop's
own state, ``|p^| / Delta + |theta|``, sampled along the run for an envelope test (the true
offset ``e`` can settle off zero: a delay longer than the sensor offset measures a station
before its plan depth, and the known position carries that as a constant bias).
"""

from __future__ import annotations

import numpy as np


def simulate_guidance(g, kp, ki, c, tau, delta, d, *, v=1.0, interval=None, length, h,
                      theta0=1e-3, samples=400) -> np.ndarray:
    """``|p^| / Delta + |theta|`` at ``samples`` points over ``[0, length]`` (the loop's
    unit), after a start with the attitude ``theta0`` off the plan and everything else at 0.

    Parameters
    ----------
    g, kp, ki, c : float
        Plant gain, PI gains, plant pole (the loop's units).
    tau : float
        Measurement delay [loop unit].
    delta : float
        Convergence length Delta [ft].
    d : float
        Sensor offset [ft]: the projection length (and, with surveys, where a station is
        taken: ``d / v`` after the bit passes ``k Delta_s + ...`` in loop units).
    v : float
        ft per loop unit (the ROP in ft/min in the time domain, 1 in the depth domain).
    interval : float or None
        Survey interval [ft]; None: continuous measurement.
    length, h : float
        Run length and step [loop unit]; ``tau`` need not be a multiple of ``h``.
    """
    n = int(round(length / h))
    lag = tau / h
    hist_t = np.zeros(n + 2)  # theta at the grid points
    hist_e = np.zeros(n + 2)  # e / v at the grid points
    theta, e, z = theta0, 0.0, 0.0
    hist_t[0] = theta0
    every = max(1, n // samples)
    out = []
    k_next = 0  # the next survey station
    held = theta0  # before the first station the controller holds the initial attitude
    pos = 0.0  # P_k, the position of the latest station
    md_k = 0.0  # its plan depth [ft]
    prev = None

    def at(arr, i_float):  # linear interpolation in the history; before the start: arr[0]
        if i_float <= 0.0:
            return arr[0]
        i0 = int(i_float)
        f = i_float - i0
        return arr[i0] * (1.0 - f) + arr[i0 + 1] * f

    def rhs(s, th, zz, i_float):
        if interval is None:
            y = at(hist_t, i_float - lag)
            p_hat = v * (at(hist_e, i_float - lag) if i_float - lag > 0.0 else 0.0) + d * y
        else:
            y = held
            p_hat = pos + held * (v * s - md_k) if prev is not None else 0.0
        err = -p_hat / delta - y
        return g * (kp * err + ki * zz) - c * th, v * th, err

    def rhs_position(s):  # the known position p^ at s (after the step that ends there)
        if interval is None:
            i_float = s / h - lag
            y = at(hist_t, i_float)
            return v * (at(hist_e, i_float) if i_float > 0.0 else 0.0) + d * y
        return pos + held * (v * s - md_k) if prev is not None else 0.0

    for i in range(n):
        s0 = i * h
        if interval is not None:  # stations taken by s0 (at most one step late)
            while (k_next * interval + d) / v <= s0 + 1e-12:
                y_k = at(hist_t, ((k_next * interval + d) / v - tau) / h)
                pos = 0.0 if prev is None else pos + 0.5 * interval * (prev + y_k)
                prev = held = y_k
                md_k = k_next * interval
                k_next += 1
        a1, b1, c1 = rhs(s0, theta, z, float(i))
        a2, b2, c2 = rhs(s0 + 0.5 * h, theta + 0.5 * h * a1, z + 0.5 * h * c1, i + 0.5)
        a3, b3, c3 = rhs(s0 + 0.5 * h, theta + 0.5 * h * a2, z + 0.5 * h * c2, i + 0.5)
        a4, b4, c4 = rhs(s0 + h, theta + h * a3, z + h * c3, float(i + 1))
        theta += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        e += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        z += h / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        hist_t[i + 1] = theta
        hist_e[i + 1] = e / v
        if i % every == 0:
            p_now = rhs_position(s0 + h)
            out.append(abs(p_now) / delta + abs(theta))
    return np.array(out)
