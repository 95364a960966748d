"""Exact margins of a PI attitude loop with a (mismatched) Smith predictor (beyond the paper).

Structure (Smith 1957; for integrating plants Astrom, Hang & Lim 1994): the controller
``C(s) = k_p + k_i / s`` acts on the measurement corrected by a model of the plant,

    e = r - (y_m + x^(t) - x^(t - tau^)),     x^ = P^(s) u,  P^(s) = g^ / s,

while the plant is ``P(s) = g / (s + c)`` (``c``: linearised drop-rate pole, 0 without it)
with the measurement delay ``tau``.  The model part ``P^(s)(1 - e^{-tau^ s})
= g^ (1 - e^{-tau^ s}) / s =: Q(s)`` is an entire function (``Q(0) = g^ tau^``), so the
closed loop is governed by the quasi-polynomial (the characteristic equation
``1 + C P^ (1 - e^{-tau^ s}) + C P e^{-tau s} = 0`` multiplied by ``s (s + c)``)

    F(s) = D(s) + N(s),   D(s) = s (s + c) + (k_p s + k_i)(s + c) Q(s),
                          N(s) = g (k_p s + k_i) e^{-tau s}.

With the nominal model (``g^ = g``, ``tau^ = tau``) and ``c = 0``, ``F(s) = s^2 + g (k_p s +
k_i)``: the delay-free characteristic equation.  ``F`` is of retarded type (its highest
power ``s^2`` carries no delay, the delayed terms are of order 1), so:

Stability (argument principle)
    ``F`` has no zero on the imaginary axis when ``F(jw) != 0`` for all ``w >= 0``, and then
    its number of zeros in the right half-plane is ``Z = 1 - Delta arg F(jw) / pi`` over
    ``w`` from 0 to infinity (Stepan's formula for retarded quasi-polynomials of degree 2;
    ``F(0) = k_i (g + c g^ tau^) > 0``, ``arg F(jw) -> pi`` as ``w -> infinity``).  The
    argument is unwrapped on a grid fine enough that the delayed terms turn by at most
    0.05 rad between points, up to a frequency where ``|s^2|`` exceeds the other terms
    200-fold.
Delay margin (extra delay of the plant, model fixed)
    A root crosses the imaginary axis at ``jw`` for the plant delay ``tau + Delta`` when
    ``D(jw) + N(jw) e^{-j w Delta} = 0``: at a crossover of the effective loop
    ``L_eff = N / D`` (``|N(jw)| = |D(jw)|``), ``Delta = mod(-arg(-D/N), 2 pi) / w``.
    The delay margin is ``tau + min Delta`` over all crossovers (as
    :mod:`drillctl.stability.pi_margins` defines it: the critical total delay), 0 if the
    loop is unstable, inf without crossover.  Since ``F`` is retarded its roots move
    continuously with ``Delta``: the first crossing is the loss of stability.
Phase margin, crossover
    The extra phase lag that brings ``L_eff`` to -1 at a crossover, ``arg(-L_eff(j w_c))``
    wrapped into (0, 2 pi] (``w_c Delta``), the smallest over the crossovers; the crossover
    reported is the one that gives the smallest ``Delta``.
Gain margin (plant gain, model fixed)
    ``D + k N = 0`` on the axis where ``-D/N`` is real and positive: the smallest such
    ``k = |D/N| > 1`` (how much larger the true ``K_dls`` may be than the model's); inf if
    none.  The lower gain margin is the largest such ``k < 1`` (0 if none).  An unstable
    loop has neither margin (nan), nor a phase margin.

Filtered predictor (``filtered=True``; Normey-Rico & Camacho 2002)
    The prediction error passes through ``F_r(s) = (1 + 2 tau^ s) / (1 + tau^ s)``: the
    controller acts on ``x^(t) + F_r (y_m - x^(t - tau^))``.  ``F_r(0) = 1`` and
    ``d/ds (1 - F_r(s) e^{-tau^ s}) = 0`` at ``s = 0``, so the model part
    ``Q(s) = g^ (1 - F_r e^{-tau^ s}) / s`` vanishes at 0 and a constant disturbance leaves
    no offset.  Multiplied by ``(1 + tau^ s)``: ``D = s (s + c)(1 + tau^ s) + (k_p s + k_i)
    (s + c) g^ ((1 + tau^ s) - (1 + 2 tau^ s) e^{-tau^ s}) / s``, ``N = g (1 + 2 tau^ s)
    (k_p s + k_i) e^{-tau s}``: degree 3, still retarded, ``Z = 3/2 - Delta arg F / pi``.
    With the nominal model and ``c = 0`` the characteristic equation is again delay-free,
    ``(1 + tau s)(s^2 + g (k_p s + k_i))``.

Units are the loop's own: s in 1/min and delays in min for a time-domain loop, s in 1/ft
and delays in ft for a depth-domain loop (:mod:`drillctl.stability.depth`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

#: Largest grid (points) of the frequency sweep of one loop.
MAX_GRID = 2_000_000
#: Relative change of ``|D/N|`` allowed within one grid cell when deciding whether a phase
#: crossing there can set the gain margin (the grid resolves the delayed terms' turn to
#: 0.05 rad a cell, so ``|D/N|`` moves by a few per cent at most).
GRID_SLACK = 1.25


@dataclass(frozen=True)
class SmithMargins:
    """Margins of one Smith-predictor loop (units: the loop's own, min or ft).

    Attributes
    ----------
    stable : bool
        No closed-loop root in the closed right half-plane (argument principle).
    rhp_roots : int
        Number of roots in the right half-plane.
    delay_margin : float
        Critical total plant delay ``tau + Delta`` (model delay fixed); 0 if unstable.
    phase_margin_rad : float
        The smallest extra phase lag at a crossover that destabilises, in (0, 2 pi]; nan if
        unstable.
    crossover : float
        Gain crossover of ``L_eff`` [rad per unit of the loop's variable]; nan without one.
    gain_margin : float
        Smallest plant-gain factor > 1 that destabilises (model fixed); inf if none; nan if
        unstable.
    gain_margin_lower : float
        Largest plant-gain factor < 1 that destabilises; 0 if none; nan if unstable.
    """

    stable: bool
    rhp_roots: int
    delay_margin: float
    phase_margin_rad: float
    crossover: float
    gain_margin: float
    gain_margin_lower: float = 0.0


def _parts(w, g, kp, ki, c, tau, g_model, tau_model, filtered=False):
    """D(jw) and N(jw) of the module docstring (w > 0 or 0)."""
    s = 1j * np.asarray(w, dtype=float)
    safe = np.where(s == 0, 1.0, s)
    pi_ = kp * s + ki
    if filtered:
        # (1 + T s) - (1 + 2 T s) e^{-T s} = -expm1(-T s) + T s (1 - 2 e^{-T s}), over s
        t = tau_model
        e = np.exp(-t * s)
        q = np.where(s == 0, 0.0, g_model * (-np.expm1(-t * s) / safe + t * (1.0 - 2.0 * e)))
        d = s * (s + c) * (1.0 + t * s) + pi_ * (s + c) * q
        n = g * (1.0 + 2.0 * t * s) * pi_ * np.exp(-tau * s)
        return d, n
    q = np.where(s == 0, g_model * tau_model, g_model * -np.expm1(-tau_model * s) / safe)
    d = s * (s + c) + pi_ * (s + c) * q
    n = g * pi_ * np.exp(-tau * s)
    return d, n


def _grid(g, kp, ki, c, tau, g_model, tau_model, filtered=False) -> np.ndarray:
    big = kp * (2.0 * abs(g_model) + abs(g)) + math.sqrt(
        abs(ki) * (2.0 * abs(g_model) + abs(g))) + abs(c)
    if filtered:  # the filter doubles the gains at high frequency and adds the pole 1/tau^
        big = 3.0 * big + 1.0 / tau_model
    w_max = 200.0 * max(big, 1e-12)
    tmax = max(tau, tau_model, 1e-300)
    dw = min(0.05 / tmax, w_max / 4000.0)
    n = int(min(MAX_GRID, math.ceil(w_max / dw) + 1))
    return np.linspace(0.0, w_max, n)


@functools.lru_cache(maxsize=4096)
def smith_margins(g, kp, ki, c, tau, g_model, tau_model, filtered=False) -> SmithMargins:
    """Exact stability and margins of the Smith-predictor PI loop (module docstring);
    memoised (a sweep's two sets of margin columns analyse the same loops).

    Parameters
    ----------
    g : float
        True plant gain [rad per unit control per unit of the loop variable].
    kp, ki : float
        PI gains ([-] and per unit of the loop variable).
    c : float
        Drop-rate pole of the true plant (0: integrating plant).
    tau : float
        True measurement delay (min or ft).
    g_model, tau_model : float
        The predictor model's gain and delay.
    filtered : bool
        The filtered predictor ``F_r(s) = (1 + 2 tau^ s) / (1 + tau^ s)`` (module docstring).

    Returns
    -------
    SmithMargins
    """
    if filtered and not tau_model > 0.0:
        raise ValueError("the filtered predictor needs a positive model delay")
    w = _grid(g, kp, ki, c, tau, g_model, tau_model, filtered)
    d, n = _parts(w, g, kp, ki, c, tau, g_model, tau_model, filtered)
    f = d + n
    phase = np.unwrap(np.angle(f))
    half_degree = 1.5 if filtered else 1.0
    rhp = int(round(half_degree - (phase[-1] - phase[0]) / math.pi))
    stable = rhp == 0 and bool(np.all(np.abs(f) > 0.0))
    args = (g, kp, ki, c, tau, g_model, tau_model, filtered)

    def log_ratio(x):
        dd, nn = _parts(x, *args)
        return math.log(abs(nn)) - math.log(abs(dd))

    wp, dp, np_ = w[1:], d[1:], n[1:]
    lr = np.log(np.abs(np_)) - np.log(np.abs(dp))
    best = (math.inf, math.nan, math.inf)  # (Delta, crossover, phase margin)
    for k in np.nonzero(np.sign(lr[:-1]) != np.sign(lr[1:]))[0]:
        wc = brentq(log_ratio, wp[k], wp[k + 1], xtol=1e-14 * wp[k + 1], rtol=1e-15)
        dd, nn = _parts(wc, *args)
        # the extra lag that brings L_eff to -1, in (0, 2 pi]: w_c times the extra delay
        lag = float(np.angle(-nn / dd)) % (2.0 * math.pi) or 2.0 * math.pi
        delta = lag / wc
        if delta < best[0]:
            best = (delta, wc, best[2])
        best = (best[0], best[1], min(best[2], lag))
    # gain margin: -D/N real positive, i.e. Im(-D/N) changes sign where Re(-D/N) > 0
    ratio = -dp / np_
    im = ratio.imag
    gm = math.inf
    gm_low = 0.0

    def imag_ratio(x):
        dd, nn = _parts(x, *args)
        return float((-dd / nn).imag)

    # every sign change of Im(-D/N) with Re > 0 at an end is a candidate; refined (brentq) only
    # if its cell's |D/N| (within GRID_SLACK) can beat the best found, nearest 1 first
    cells = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:]))
                       & ((ratio.real[:-1] > 0.0) | (ratio.real[1:] > 0.0)))[0]
    mag = np.abs(ratio)
    lo = np.minimum(mag[cells], mag[cells + 1]) / GRID_SLACK
    hi = np.maximum(mag[cells], mag[cells + 1]) * GRID_SLACK
    for k, a, b in sorted(zip(cells, lo, hi, strict=True),
                          key=lambda t: min(abs(math.log(t[1])), abs(math.log(t[2])))):
        if not (a < gm and b > gm_low):
            continue
        wpc = brentq(imag_ratio, wp[k], wp[k + 1], xtol=1e-14 * wp[k + 1], rtol=1e-15)
        dd, nn = _parts(wpc, *args)
        kk = float((-dd / nn).real)
        if kk > 1.0:
            gm = min(gm, kk)
        elif kk > 0.0:
            gm_low = max(gm_low, kk)
    if not stable:
        return SmithMargins(False, rhp, 0.0, math.nan, best[1], math.nan, math.nan)
    return SmithMargins(True, rhp, tau + best[0], best[2], best[1], gm, gm_low)


def steady_offset(model_delay_ft: float, rate_rad_per_ft: float,
                  kdls_scale: float = 1.0) -> float:
    """Steady-state attitude offset [rad] of the plain Smith predictor on the integrating
    attitude plant under a constant disturbance rate [rad of the attitude per ft].

    With ``y = P (u + d) e^{-tau s}``, ``P = g / s``, the model ``Q = g^ (1 - e^{-tau^ s})/s``
    and a PI controller ``C``, the disturbance-to-output transfer is
    ``P e^{-tau s} (1 + C Q) / (1 + C Q + C P e^{-tau s})``, which tends to
    ``Q(0) = g^ tau^`` as ``s -> 0``: a step ``d`` leaves ``y_inf = g^ tau^ d`` (Astrom,
    Hang & Lim 1994).  In the units of eqs (2)-(3) the input disturbance is
    ``d = -rate / K_dls`` and ``g^ tau^ = K^_dls d^_t``, so the attitude settles
    ``(K^_dls / K_dls) d^_t rate`` short of the target (returned negative for a positive
    rate): the model's sensor offset times the disturbance rate per length, the same in
    both domains and at every ROP.  ``rate`` is ``alpha sin(inc)`` for the inclination and
    ``V_tr / sin(inc0)`` for the azimuth (the model is linearised at inc0).  What the
    controller sees (measurement plus prediction) does settle on the target; the true
    attitude does not.
    """
    return -kdls_scale * model_delay_ft * rate_rad_per_ft
