"""Margins of the attitude loops as they run, compiled (no GIL): a batch of loops, each
continuous or sampled-and-held, attitude or position-guidance, one column per loop.

Each loop, in its own variable sigma (time [min] or drilled length [ft]), is

    W(s) = G (k_p s + k_i) (g1 s + g0)^[r = 2] / (s^r (s + c)),   r = 1 or 2,

fed back negatively through the measurement: continuous, ``y = theta(sigma - tau)``
(:mod:`.continuous_loop`), or sampled every ``T`` and held from ``tau`` after each sample
(:mod:`.sampled_loop`).  Derivations in :mod:`drillctl.stability.sampled` (the documented
front door).

Only :mod:`numpy`, :mod:`numba` and :mod:`math` are imported here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .continuous_loop import continuous_margins
from .sampled_loop import N_BELOW, N_CAND, WS_SIZE, sampled_margins

# rows of ``out``
DM, DM_LOW, PM, GM, GM_LOW, WC = range(6)
N_OUT = 6
# rows of ``flags``
STABLE0, STABLE = range(2)


@njit(cache=True, nogil=True)
def loop_margins(g, kp, ki, c, g1, g0, r, tau, period, mode, out, flags):
    """Margins of the loops ``W(s) = g (kp s + ki) (g1 s + g0)^[r=2] / (s^r (s + c))`` with the
    measurement delayed by ``tau``, continuous (``period`` 0) or sampled every ``period`` and
    held from ``tau`` after each sample; one column per loop, written into ``out`` and
    ``flags``.

    Parameters
    ----------
    g, kp, ki, c, g1, g0 : ndarray [n]
        Plant gain, PI gains, plant pole, guidance factor ``g1 s + g0`` (used when r = 2), all
        in the loop's own variable (per min or per ft).
    r : ndarray of int64 [n]
        1: attitude loop; 2: with position guidance.
    tau, period : ndarray [n]
        Delay and sampling period (0: continuous), the loop's unit (min or ft).
    mode : ndarray of int64 [n]
        0: the delay margins and verdicts (the other rows nan); 1: everything; 2: the phase
        and gain margins and verdicts (a sampled loop's delay margins nan: they cost most).
    out : ndarray [6, n]
        Rows ``DM`` delay margin: the delay at which a loop stable at ``tau`` loses
        stability as the delay grows (inf if it never does); for a loop unstable at ``tau``
        the largest smaller delay with the loop stable just below it (0 if none);
        ``DM_LOW`` the lower end of the stable delay interval holding ``tau`` (0 if stable
        down to no delay; nan if unstable); ``PM`` phase margin at the delay [rad]; ``GM``
        upper gain margin (inf if none); ``GM_LOW`` lower gain margin (0 if none); ``WC``
        crossover [rad per unit]; PM, GM, GM_LOW and WC nan for a loop unstable at its delay.
    flags : ndarray of bool [2, n]
        Rows ``STABLE0`` (stable without delay; sampled: with the delay 0, sample and hold),
        ``STABLE`` (stable at ``tau``).
    """
    ws = np.empty(WS_SIZE)
    cand = np.empty((N_CAND, 7))
    below = np.empty(N_BELOW)
    num = np.zeros(3)
    for i in range(g.size):
        if g[i] == 0.0 or (kp[i] == 0.0 and ki[i] == 0.0):  # no loop: integrators stay
            res = (0.0, math.nan, math.nan, math.nan, math.nan, math.nan, False, False)
        elif period[i] > 0.0:
            if r[i] == 1:
                num[0] = g[i] * ki[i]
                num[1] = g[i] * kp[i]
                num[2] = 0.0
            else:
                num[0] = g[i] * ki[i] * g0[i]
                num[1] = g[i] * (kp[i] * g0[i] + ki[i] * g1[i])
                num[2] = g[i] * kp[i] * g1[i]
            res = sampled_margins(num, r[i], c[i], tau[i], period[i], mode[i], ws, cand, below)
        else:
            res = continuous_margins(g[i], kp[i], ki[i], c[i], g1[i], g0[i], r[i], tau[i],
                                     mode[i])
        out[DM, i] = res[0]
        out[DM_LOW, i] = res[1]
        out[PM, i] = res[2]
        out[GM, i] = res[3]
        out[GM_LOW, i] = res[4]
        out[WC, i] = res[5]
        flags[STABLE0, i] = res[6]
        flags[STABLE, i] = res[7]
