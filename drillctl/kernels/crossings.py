"""Phase crossovers of a delayed loop ``L(jw) e^{-j w tau}``, compiled (no GIL).

The gain margin of a loop with a measurement delay is read at its phase crossovers: the
frequencies where the unwrapped phase of ``L(jw) e^{-j w tau}`` equals ``-(2k+1) pi``.  A
delay makes them many (the phase falls by ``w tau``), hundreds over the frequency range a
study's loops are searched on, and every run of a sweep needs them for both attitude loops,
so the scan and the refinement run here, compiled and without the GIL (the threads of a
study run them side by side).

Algorithm (:func:`phase_crossings`): evaluate ``L(jw) e^{-j w tau}`` on a log grid,
with sub-steps wherever the delay alone would turn the phase by more than pi/2 between
grid points (a long delay at high frequency), unwrap its phase step by step (each step adds
the angle of ``h_i / h_{i-1}``, in ``(-pi, pi]``), and bracket every step across which the
band index ``floor((phase + pi) / 2 pi)`` changes; each bracket is refined by bisection on
``phase_i + arg(h(w) / h_i) - target`` to ``xtol + rtol |w|``.  An interval whose ends do
not differ in sign (a numerical touch of the level) holds no crossing.

Only :mod:`numpy`, :mod:`numba` and :mod:`math` are imported here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True, inline="always")
def _polyval(p: np.ndarray, s: complex) -> complex:
    acc = 0j
    for c in p:
        acc = acc * s + c
    return acc


@njit(cache=True, nogil=True, inline="always")
def _response(num: np.ndarray, den: np.ndarray, delay: float, w: float) -> complex:
    s = 1j * w
    return _polyval(num, s) / _polyval(den, s) * complex(math.cos(w * delay),
                                                         -math.sin(w * delay))


@njit(cache=True, nogil=True)
def phase_crossings(nums: np.ndarray, dens: np.ndarray, delays: np.ndarray,
                    w_lo: np.ndarray, w_hi: np.ndarray, n_grid: int, xtol: float,
                    rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Phase crossovers of several loops ``num/den (jw) e^{-j w delay}`` in one call.

    One call for all the loops of a batch of runs: the threads of a study hand the GIL
    back and forth once per batch, not once per loop.

    Parameters
    ----------
    nums, dens : ndarray [n_loops, k]
        Polynomials in ``s`` [1/min], highest power first, one row per loop, padded with
        leading zeros to a common length (they do not change the value).
    delays : ndarray [n_loops]
        Delay tau of each loop [min].
    w_lo, w_hi : ndarray [n_loops]
        Ends of each loop's log-spaced search grid [rad/min].
    n_grid : int
        Grid points per loop (``np.logspace(log10 w_lo, log10 w_hi, n_grid)``), fine enough
        that the phase of ``num/den`` changes by much less than pi between neighbours (the
        delay's share is sub-stepped here).
    xtol, rtol : float
        Bisection stops when the bracket is narrower than ``xtol + rtol |w|``.

    Returns
    -------
    crossings : ndarray
        The crossover frequencies of all loops [rad/min], loop after loop, each ascending.
    counts : ndarray of int64 [n_loops]
        How many belong to each loop.
    """
    n_loops = nums.shape[0]
    out = np.empty(64)
    counts = np.zeros(n_loops, dtype=np.int64)
    k = 0
    for lp in range(n_loops):
        num, den, delay = nums[lp], dens[lp], delays[lp]
        a_exp, b_exp = math.log10(w_lo[lp]), math.log10(w_hi[lp])
        step = (b_exp - a_exp) / (n_grid - 1)
        w_prev = 10.0 ** a_exp
        h_prev = _response(num, den, delay, w_prev)
        phase_prev = math.atan2(h_prev.imag, h_prev.real)
        level_prev = math.floor((phase_prev + math.pi) / TWO_PI)
        grid_prev = w_prev
        for i in range(1, n_grid):
            grid_i = 10.0 ** (b_exp if i == n_grid - 1 else a_exp + i * step)
            # sub-steps keep the delay's share of a step's phase change below pi/2
            n_sub = max(1, math.ceil(delay * (grid_i - grid_prev) / (0.5 * math.pi)))
            for j in range(1, n_sub + 1):
                w_j = grid_i if j == n_sub else grid_prev + (grid_i - grid_prev) * j / n_sub
                h = _response(num, den, delay, w_j)
                r = h / h_prev
                phase = phase_prev + math.atan2(r.imag, r.real)
                level = math.floor((phase + math.pi) / TWO_PI)
                if level != level_prev:
                    if k == out.size:
                        out = np.concatenate((out, np.empty(out.size)))
                    out[k] = _refine(num, den, delay, w_prev, w_j, h_prev, phase_prev, phase,
                                     TWO_PI * max(level, level_prev) - math.pi, xtol, rtol)
                    if not math.isnan(out[k]):
                        k += 1
                        counts[lp] += 1
                h_prev, phase_prev, level_prev, w_prev = h, phase, level, w_j
            grid_prev = grid_i
    return out[:k], counts


@njit(cache=True, nogil=True)
def _refine(num: np.ndarray, den: np.ndarray, delay: float, a: float, b: float,
            h_a: complex, phase_a: float, phase_b: float, target: float, xtol: float,
            rtol: float) -> float:
    """The crossing of ``target`` in ``[a, b]`` by bisection on the phase continued from
    ``a`` (``nan`` if the ends do not differ in sign: a numerical touch, no crossing)."""
    fa = phase_a - target
    fb = phase_b - target
    if fa == 0.0:
        return a
    if fa * fb > 0.0 or fb == 0.0:
        return math.nan
    while b - a > xtol + rtol * abs(a):
        m = 0.5 * (a + b)
        rm = _response(num, den, delay, m) / h_a
        fm = phase_a + math.atan2(rm.imag, rm.real) - target
        if fm == 0.0:
            return m
        if (fm > 0.0) == (fa > 0.0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)
