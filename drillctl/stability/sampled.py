"""Margins of an attitude loop as it runs: sampled and held at survey stations, or measured
continuously, with or without position guidance; vectorised over a batch (beyond the paper).

Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling and Control of Directional
Drilling", analyse the attitude loops with a continuous measurement.  A drilled well is
steered from MWD survey stations: the controller sees a new attitude once every interval
(e.g. 90 ft, one stand) and holds it until the next.  This module gives the exact margins of
that loop, and of the loop closed through position guidance (line-of-sight guidance,
Breivik & Fossen 2005, linearised as in ``docs/stability.md``).

The loop
--------
Per channel, in the loop's own variable sigma (time [min] in the time domain, drilled length
[ft] in the depth domain), with a negative feedback of the measurement y:

    theta' = G u - c theta,   u = C(s) e,   C(s) = k_p + k_i / s,   e = r - y,

and, with position guidance, the reference from the known position p^ (a convergence length
Delta): ``r = -p^ / Delta``, ``p^ = v int y + beta_d y`` (``v = V_rop`` in the time domain,
1 in the depth domain; ``beta_d`` the projection length: the sensor offset ``d_t``, plus half
a survey interval with surveys, see below).  So ``e = -W'(s) y`` with the loop

    W(s) = G (k_p s + k_i) (g1 s + g0)^[guidance] / (s^r (s + c)),
    r = 1 (attitude) or 2 (guidance),  g1 = 1 + beta_d / Delta,  g0 = v / Delta.

Measurement
    Continuous: ``y(sigma) = theta(sigma - tau)``.  Surveys: ``theta`` is sampled every
    ``T`` (the station interval: ``Delta_s`` ft, or ``Delta_s / V_rop`` min) and each sample
    is held from ``tau`` after it until the next one is taken (``tau``: the sensor offset
    ``d_t``, or ``d_t / V_rop`` min, or a fixed delay).
Known position with surveys
    Minimum curvature over the measured stations, linearised (the trapezoid
    ``P_k = P_{k-1} + Delta_s (y_{k-1} + y_k) / 2``), projected to the bit along the latest
    measured direction over ``MD_bit - MD_k``.  Between takes ``p^`` grows at ``v y``; at a
    take it jumps by ``(Delta_s / 2 + d_t)`` times the jump of ``y``.  Hence
    ``p^ = v int y + (Delta_s / 2 + d_t) y`` exactly: ``beta_d = d_t + Delta_s / 2``.

Sampled-loop margins (modified z-transform)
-------------------------------------------
Write ``tau = (l - mu) T`` with ``l = ceil(tau / T)``, ``mu`` in [0, 1).  The held
measurement is a staircase of the samples ``theta_k = theta(k T)`` shifted by ``tau``, and
``W`` is linear and time-invariant, so at the sampling instants

    theta_k = - sum_i h(k T - i T - tau) theta_i,   h(sigma) = f(sigma) - f(sigma - T),

``f`` the step response of ``W`` (a held pulse is a step minus a delayed step).  The loop
at the sampling instants is therefore the discrete loop (Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, 3rd ed., 1998, ch. 4: the modified z-transform)

    L_d(z) = z^-l (1 - z^-1) F_mu(z),   F_mu(z) = sum_{m >= 0} f((m + mu) T) z^-m,

exact, with no approximation of the hold or of the delay: it is the loop that runs.  Its
denominator in ``w = 1/z`` is ``A(w) = (1 - w)^r (1 - e^{-cT} w)`` (the poles of ``W``
sampled) and its numerator ``B(w; mu) = A(w) H(w)`` truncated to degree ``r + 1``, with
``H(w) = sum_m h((m + mu) T) w^m`` (exact: for ``m >= 1`` the pulse is over and ``h``
is a free response of ``A``'s modes).  The step response uses the functions
``phi_k(x) = sum_j x^j / (j + k)!`` (``1 / (s^k (s + c))`` has the impulse response
``sigma^k phi_k(-c sigma)``), free of cancellation as ``c -> 0``.  The closed loop is stable
iff the polynomial ``z^l A^(z) + B^(z)`` (``A^, B^`` the reversed ``A, B``) has all roots
inside the unit circle (Schur-Cohn).

Definitions (sampled loop, at its delay ``tau``)
    *Gain margin*: the factors ``k`` on the loop gain (``W -> k W``, e.g. a K_dls ``k``
    times the nominal one) at which a closed-loop eigenvalue reaches the unit circle are
    ``k = 1 / |L_d(e^{j theta})|`` at the phase crossings ``arg L_d = pi (mod 2 pi)``,
    theta in (0, pi]; the loop stays stable for ``k`` in (lower, upper) with ``upper``
    the smallest such factor above 1 (the gain margin, inf if none) and ``lower`` the
    largest below 1 (0 if none: the gain may drop to zero).  Position guidance makes the
    loop conditionally stable (a triple integrator), so a lower gain margin above 0 is
    expected there.
    *Phase margin*: at a crossover ``|L_d(e^{j theta_c})| = 1``, the extra phase lag that
    brings ``L_d`` to -1, ``arg L_d(e^{j theta_c}) + pi`` wrapped into (0, 2 pi]; the
    smallest over the crossovers, with its crossover frequency ``theta_c / T`` [rad/min or
    rad/ft].  (Wrapped into (0, 2 pi], not (-pi, pi]: a stable loop whose crossover lies in
    the right half plane tolerates more than pi of lag, not a negative amount.)
    *Delay margin*: the delay ``tau*`` at which a loop stable at its delay loses stability
    as the delay grows, the rest of the loop fixed (for a guidance loop the projection
    length ``beta_d`` stays the configured one); inf if it never does.  A sampled loop can
    also be unstable with a *shorter* delay (a loop tuned near the hold's limit: the hold of
    one sample over a whole period is the worst case), so the lower end of the stable
    interval is given too (:attr:`LoopMarginArrays.delay_margin_lower`).  For a loop
    unstable at its delay ``tau*`` is the upper end of the nearest stable interval below
    its delay (0 if none), so that ``tau* - tau < 0`` says by how much the delay is too
    long.  How: a root on the unit circle at ``e^{j theta}`` needs ``|A| = |B(mu)|``
    there (a polynomial in ``y = 1 - cos theta`` of degree ``r + 1``: the crossovers at
    that ``mu``) and ``l theta = arg(-B / A) (mod 2 pi)``.  The crossovers are followed
    over a grid of ``mu`` (:data:`drillctl.kernels.sampled_loop.MU_GRID` cells); where
    ``lambda(mu) = arg(-B/A) / theta`` (or its next turn) passes an integer ``l`` the
    ``mu`` is solved (Illinois steps): a touch at the delay ``(l - mu) T``.  A real root
    leaves through ``z = -1`` where ``A(-1) + (-1)^l B(-1; mu) = 0`` (a high-gain loop).
    ``lambda(mu + 1) = lambda(mu) + 1``: as the delay grows continuously the roots move
    continuously (at an integer delay a root at z = 0 appears), so stability changes only
    at these touches; the intervals between them are classified by Schur-Cohn.
Continuous loop
    The same definitions on ``W(j w) e^{-j w tau}``: one crossover (``|W|`` falls strictly
    with w for these loops), ``tau* = (arg W(j w_c) + pi, wrapped into (0, 2 pi]) / w_c``,
    every crossing of the imaginary axis at it destabilising (so the loop is stable exactly
    for delays below ``tau*``, and only if stable without delay, by Routh on a quadratic or
    a cubic); phase margin ``arg W(j w_c) + pi - w_c tau``, wrapped the same way; gain
    margins at the first phase crossing above ``w_c`` (upper) and the last below (lower),
    found on the phase's monotone pieces (its stationary points: a cubic in ``w^2``).
    For the attitude loop (r = 1) the delay margin is that of
    :mod:`drillctl.stability.pi_margins` (the continuous-loop per-run columns); the phase
    margin here includes the delay.

Numerical scope: the crossovers are followed over ``MU_GRID`` cells of ``mu`` and the phase
crossings of a sampled loop over ``THETA_CELLS (l + r + 3)`` cells of theta in (0, pi]
(:mod:`drillctl.kernels.sampled_loop`); a pair of crossings closer than a cell (the phase
grazing a level) can be missed, as in any scan.  Tested against an independent brute
force (the monodromy matrix of the hybrid loop by ``scipy.linalg.expm``, its spectral radius
bisected in the delay and in the gain) and a fine-step simulation of the linear loop
(``tests/test_sampled_margins.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..plain import PlainData

#: Fields of :class:`LoopMarginArrays` with their units (``U``: the loop's own unit of
#: sigma, min or ft).
LOOP_MARGIN_FIELDS = {
    "delay_margin": "U",
    "delay_margin_lower": "U",
    "phase_margin_rad": "rad",
    "gain_margin": "",
    "gain_margin_lower": "",
    "crossover_rad_per_unit": "rad/U",
    "stable_without_delay": "",
    "stable": "",
}


@dataclass(frozen=True)
class LoopMarginArrays(PlainData):
    """Margins of a batch of loops (arrays [n]; units: the loop's own, min or ft).

    Attributes
    ----------
    delay_margin : ndarray
        For a loop stable at its delay: the delay at which it loses stability as the delay
        grows (the rest of the loop fixed; inf if it never does).  For a loop unstable at
        its delay: the largest smaller delay with the loop stable just below it (0 if none):
        the margin minus the delay is then negative.
    delay_margin_lower : ndarray
        The lower end of the stable delay interval that holds the loop's delay (0 if the
        loop is stable down to no delay; nan if unstable).  A sampled loop can be unstable
        with a short delay and stable with a longer one (the hold then averages two
        samples): a lower limit above 0 says so.
    phase_margin_rad : ndarray
        At the loop's delay, at the crossover; nan if the loop is unstable, inf without
        crossover.
    gain_margin, gain_margin_lower : ndarray
        The loop stays stable for gain factors in (lower, upper); upper inf and lower 0 if
        unbounded; both nan if the loop is unstable.
    crossover_rad_per_unit : ndarray
        Crossover frequency of the phase margin [rad/min or rad/ft]; nan if none or unstable.
    stable_without_delay : ndarray of bool
        Stable with the delay 0 (sampled: sample and hold at once).
    stable : ndarray of bool
        Stable with its delay (sampled: Schur-Cohn on the closed loop).
    """

    delay_margin: np.ndarray
    delay_margin_lower: np.ndarray
    phase_margin_rad: np.ndarray
    gain_margin: np.ndarray
    gain_margin_lower: np.ndarray
    crossover_rad_per_unit: np.ndarray
    stable_without_delay: np.ndarray
    stable: np.ndarray


def loop_margins(g, kp, ki, c=0.0, *, delay=0.0, period=0.0, guidance_g1=None,
                 guidance_g0=None, mode=1) -> LoopMarginArrays:
    """Margins of the loops ``W(s)`` of the module docstring, continuous or sampled.

    Parameters
    ----------
    g : array_like [n]
        Plant gain G (rad per unit control per unit of sigma).
    kp, ki : array_like [n]
        PI gains ([-], per unit of sigma).
    c : array_like [n]
        Plant pole (linearised drop rate; 0: integrating plant) [1/unit].
    delay : array_like [n]
        Delay tau >= 0 [unit].
    period : array_like [n]
        Sampling period T > 0, or 0 for a continuous measurement [unit].
    guidance_g1, guidance_g0 : array_like [n], optional
        Position guidance ``g1 s + g0`` (``g1 = 1 + beta_d / Delta``, ``g0 = v / Delta``,
        module docstring); nan or omitted: no guidance.
    mode : array_like of int [n]
        1 (default): everything; 0: the delay margins and verdicts only (the rest nan);
        2: the phase and gain margins, crossover and verdicts only (a sampled loop's delay
        margins nan).  A sampled loop's delay margins and its gain margins each cost about
        half of mode 1.

    All arguments broadcast against each other.

    Returns
    -------
    LoopMarginArrays

    Raises
    ------
    ValueError
        A non-finite parameter, a negative delay or period.
    """
    from ..kernels.loop_margins import DM, DM_LOW, GM, GM_LOW, N_OUT, PM, STABLE, STABLE0, WC
    from ..kernels.loop_margins import loop_margins as kernel

    g1 = np.nan if guidance_g1 is None else guidance_g1
    g0 = np.nan if guidance_g0 is None else guidance_g0
    arrs = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (
        g, kp, ki, c, delay, period, g1, g0, mode)))
    shape = arrs[0].shape
    g, kp, ki, c, tau, per, g1, g0, mode = (np.ascontiguousarray(a.ravel()) for a in arrs)
    mode = mode.astype(np.int64)
    if not all(np.all(np.isfinite(v)) for v in (g, kp, ki, c, tau, per)):
        raise ValueError("loop parameters must be finite")
    if np.any(tau < 0.0) or np.any(per < 0.0):
        raise ValueError("delay and period must be >= 0")
    guided = np.isfinite(g1) & np.isfinite(g0)
    r = np.where(guided, 2, 1).astype(np.int64)
    g1 = np.where(guided, g1, 1.0)
    g0 = np.where(guided, g0, 0.0)
    out = np.empty((N_OUT, g.size))
    flags = np.empty((2, g.size), dtype=bool)
    kernel(g, kp, ki, c, g1, g0, r, tau, per, mode, out, flags)

    def shaped(a):
        return a.reshape(shape)

    return LoopMarginArrays(
        delay_margin=shaped(out[DM]), delay_margin_lower=shaped(out[DM_LOW]),
        phase_margin_rad=shaped(out[PM]),
        gain_margin=shaped(out[GM]), gain_margin_lower=shaped(out[GM_LOW]),
        crossover_rad_per_unit=shaped(out[WC]),
        stable_without_delay=shaped(flags[STABLE0]), stable=shaped(flags[STABLE]))
