"""Gain, phase and exact delay margins of a loop with a measurement delay (beyond the paper).

The paper (Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling and Control of
Directional Drilling") leaves stability under measurement delay open.  A loop with the
measurement delayed by ``tau`` (eq 72) is an LTI loop ``L(s) e^{-s tau}``; its characteristic
quasi-polynomial ``1 + L(s) e^{-s tau}`` has a root on the imaginary axis exactly when, at a
gain crossover ``|L(j w_i)| = 1``, ``w_i tau = PM_i (mod 2 pi)`` with
``PM_i = arg L(j w_i) + pi``.  Hence, for a loop that is stable without delay, the exact
delay margin is

    tau* = min_i  PM_i / w_i,    PM_i wrapped into (0, 2 pi],

and the loop with delay ``tau`` is stable iff ``tau < tau*``.

The loop is general here (``num``/``den`` polynomials in s, s in 1/min, highest power
first): gain crossovers from the roots of ``|num(jw)|^2 - |den(jw)|^2``, phase crossovers
of ``L(jw) e^{-j w tau}`` by a compiled log-grid scan (:mod:`drillctl.kernels.crossings`).
The attitude loops built from a scenario are in :mod:`drillctl.stability.attitude`; their
closed form, vectorised over a batch, in :mod:`drillctl.stability.pi_margins` (this module
is its oracle in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..plain import PlainData
from .routh import routh

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------
# General loop L(s) = num(s) / den(s)
# --------------------------------------------------------------------------------------
def _poly_times_mirror(p: np.ndarray) -> np.ndarray:
    # p(s) p(-s), highest power first
    n = len(p) - 1
    mirror = p * (-1.0) ** (n - np.arange(n + 1))
    return np.polymul(p, mirror)


def _trim_leading_zeros(p) -> np.ndarray:
    """A polynomial (highest power first) without its leading zero coefficients
    (``np.trim_zeros(p, "f")``, for the short arrays here without its overhead)."""
    p = np.atleast_1d(np.asarray(p, dtype=float))
    nz = np.flatnonzero(p)
    return p[nz[0]:] if nz.size else p[:0]


def _even_in_s_to_w2(q: np.ndarray) -> np.ndarray:
    # q(s) even in s, highest power first -> polynomial in x = w^2 with s^2 = -x
    q = _trim_leading_zeros(q)
    deg = len(q) - 1
    asc = q[::-1]
    coeffs = [asc[2 * k] * (-1.0) ** k for k in range(deg // 2 + 1)]
    return np.array(coeffs[::-1])


def freqresp(num, den, w_rad_per_min) -> np.ndarray:
    """L(j w) for L = num/den, w [rad/min]."""
    s = 1j * np.asarray(w_rad_per_min, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def gain_crossovers(num, den) -> np.ndarray:
    """All gain crossover frequencies ``|L(j w)| = 1``, w > 0 [rad/min], ascending.

    Roots of ``|num(jw)|^2 - |den(jw)|^2``, a polynomial in ``w^2``, polished by Newton
    steps; a double (tangential) root counts once.
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    q = np.polysub(_poly_times_mirror(num), _poly_times_mirror(den))
    if not np.any(q):
        raise ValueError("|L(jw)| = 1 at every frequency: crossovers undefined")
    px = _even_in_s_to_w2(q)
    if len(px) < 2:
        return np.zeros(0)
    roots = np.roots(px)
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    real = roots[np.abs(roots.imag) <= 1e-7 * scale].real
    real = real[real > 0.0]
    dpx = np.polyder(px)
    out = []
    for x in real:
        for _ in range(3):
            d = np.polyval(dpx, x)
            if d == 0.0:
                break
            step = np.polyval(px, x) / d
            if not np.isfinite(step) or abs(step) > 0.1 * x:
                break
            x -= step
        out.append(math.sqrt(x))
    out = np.sort(np.array(out))
    if out.size > 1:  # a double root may come back as two nearly equal ones
        keep = np.concatenate([[True], np.diff(out) > 1e-9 * out[1:]])
        out = out[keep]
    return out


def closed_loop_polynomial(num, den) -> np.ndarray:
    """``den + num``: characteristic polynomial of the delay-free unit-feedback loop."""
    return np.polyadd(np.asarray(den, dtype=float), np.asarray(num, dtype=float))


#: Points of the log grid the phase crossovers are searched on, per loop.
PHASE_GRID_POINTS = 20000


def _search_range(wc: np.ndarray) -> tuple[float, float]:
    """The phase-crossover search range: four decades below and three above the highest
    gain crossover (1e-4..1e3 rad/min without one) [rad/min]."""
    w_ref = float(wc.max()) if wc.size else 1.0
    return w_ref * 1e-4, w_ref * 1e3


def _phase_crossovers_many(loops, crossovers, n_grid: int = PHASE_GRID_POINTS):
    """Phase crossovers of several ``(num, den, delay)`` loops with one compiled call."""
    from ..kernels.crossings import phase_crossings

    if not loops:
        return []
    width = max(max(len(n), len(d)) for n, d, _ in loops)
    nums = np.zeros((len(loops), width))
    dens = np.zeros((len(loops), width))
    for i, (num, den, _) in enumerate(loops):  # leading zeros do not change a polynomial
        nums[i, width - len(num):] = num
        dens[i, width - len(den):] = den
    delays = np.array([float(t) for _, _, t in loops])
    # contiguous rows: one compiled signature for any number of loops
    lo, hi = np.ascontiguousarray(np.array([_search_range(wc) for wc in crossovers]).T)
    values, counts = phase_crossings(nums, dens, delays, lo, hi, n_grid, 1e-14, 1e-12)
    return np.split(values, np.cumsum(counts)[:-1])


def phase_crossovers(num, den, delay_min: float, *, n_grid: int = PHASE_GRID_POINTS,
                     crossovers: np.ndarray | None = None) -> np.ndarray:
    """Phase crossovers of ``L(jw) e^{-j w tau}``: unwrapped phase ``= -(2k+1) pi``.

    Searched on a log grid spanning four decades below and three above the gain crossovers
    (or 1e-4..1e3 rad/min without one); every bracketing grid interval is refined by
    bisection to ``xtol + rtol |w|`` with ``xtol = 1e-14``, ``rtol = 1e-12`` rad/min (the
    compiled scan of :func:`drillctl.kernels.crossings.phase_crossings`: a delay gives
    hundreds of crossings).  ``crossovers``: the gain crossovers when the caller has them
    (:func:`gain_crossovers`).  Returns w [rad/min], ascending.
    """
    num, den = _trim_leading_zeros(num), _trim_leading_zeros(den)
    wc = gain_crossovers(num, den) if crossovers is None else crossovers
    return _phase_crossovers_many([(num, den, delay_min)], [wc], n_grid)[0]


@dataclass(frozen=True)
class LoopMargins(PlainData):
    """Margins of one loop ``L(s) e^{-s tau}``.

    Attributes
    ----------
    num, den : tuple of float
        L(s) = num/den, highest power first, s in 1/min.
    delay_min : float
        The delay tau the gain margin and the verdict refer to [min].
    crossovers_rad_per_min : tuple of float
        All gain crossovers of L (delay-free: the delay does not change |L|).
    phase_margins_rad : tuple of float
        ``arg L(j w_i) + pi`` wrapped into (-pi, pi], per crossover (delay-free).
    delay_margins_min : tuple of float
        ``PM_i / w_i`` with ``PM_i`` wrapped into (0, 2 pi], per crossover [min].
    phase_margin_rad : float
        Smallest delay-free phase margin (``inf`` without crossover).
    delay_margin_min : float
        Exact delay margin tau* [min]: 0 if the delay-free loop is unstable, ``inf`` if
        it has no crossover.
    critical_crossover_rad_per_min : float
        The crossover at which tau* is reached (``nan`` without crossover).
    gain_margin : float
        ``1 / |L(j w_pc)|`` at the phase crossover of ``L e^{-j w tau}`` with the smallest
        margin (``inf`` without phase crossover); below 1 means unstable.
    phase_crossover_rad_per_min : float
    stable_without_delay : bool
        Routh test of ``den + num``.
    stable : bool
        With the delay ``delay_min``: ``stable_without_delay and delay_min < tau*``.
    """

    PLAIN_PROPERTIES = ("verdict",)

    num: tuple[float, ...]
    den: tuple[float, ...]
    delay_min: float
    crossovers_rad_per_min: tuple[float, ...]
    phase_margins_rad: tuple[float, ...]
    delay_margins_min: tuple[float, ...]
    phase_margin_rad: float
    delay_margin_min: float
    critical_crossover_rad_per_min: float
    gain_margin: float
    phase_crossover_rad_per_min: float
    stable_without_delay: bool
    stable: bool

    @property
    def verdict(self) -> str:
        """``"stable"`` or ``"unstable"`` with the delay ``delay_min``."""
        return "stable" if self.stable else "unstable"


def loop_margins(num, den, delay_min: float = 0.0) -> LoopMargins:
    """Crossovers, phase margins, the exact delay margin and the gain margin of a loop.

    Parameters
    ----------
    num, den : array_like
        ``L(s) = num(s) / den(s)``, highest power first, s in 1/min; L strictly proper
        (retarded delay system).
    delay_min : float
        Measurement delay tau [min] (eq 72) for the gain margin and the verdict.

    Returns
    -------
    LoopMargins
    """
    return loop_margins_many([(num, den, delay_min)])[0]


def loop_margins_many(loops) -> list[LoopMargins]:
    """:func:`loop_margins` of several ``(num, den, delay_min)`` loops, with their phase
    crossovers found in one compiled call (a batch of a study's runs at once)."""
    prepared = []
    for num, den, delay_min in loops:
        num, den = _trim_leading_zeros(num), _trim_leading_zeros(den)
        if len(num) >= len(den):
            raise ValueError("L(s) must be strictly proper (deg num < deg den)")
        if delay_min < 0.0:
            raise ValueError("delay_min must be >= 0")
        prepared.append((num, den, float(delay_min)))
    crossovers = [gain_crossovers(num, den) for num, den, _ in prepared]
    phase_xs = _phase_crossovers_many(prepared, crossovers)
    return [_loop_margins(num, den, delay_min, wc, wpc)
            for (num, den, delay_min), wc, wpc in zip(prepared, crossovers, phase_xs,
                                                      strict=True)]


def _loop_margins(num: np.ndarray, den: np.ndarray, delay_min: float, wc: np.ndarray,
                  wpc: np.ndarray) -> LoopMargins:
    """The margins of one loop from its gain crossovers ``wc`` and phase crossovers ``wpc``."""
    lw = freqresp(num, den, wc)
    pm = np.angle(-lw)  # arg L + pi wrapped into (-pi, pi]
    pm_pos = np.mod(pm, TWO_PI)
    pm_pos = np.where(pm_pos <= 0.0, TWO_PI, pm_pos)  # (0, 2 pi]
    dm = pm_pos / wc if wc.size else np.zeros(0)
    stable0 = routh(closed_loop_polynomial(num, den)).hurwitz
    if wc.size:
        i = int(np.argmin(dm))
        tau_star = float(dm[i]) if stable0 else 0.0
        w_star = float(wc[i])
        pm_min = float(np.min(pm))
    else:
        tau_star = math.inf if stable0 else 0.0
        w_star = math.nan
        pm_min = math.inf
    if wpc.size:
        gm_all = 1.0 / np.abs(freqresp(num, den, wpc))
        j = int(np.argmin(gm_all))
        gm, w_pc = float(gm_all[j]), float(wpc[j])
    else:
        gm, w_pc = math.inf, math.nan
    return LoopMargins(
        num=tuple(float(v) for v in num),
        den=tuple(float(v) for v in den),
        delay_min=float(delay_min),
        crossovers_rad_per_min=tuple(float(v) for v in wc),
        phase_margins_rad=tuple(float(v) for v in pm),
        delay_margins_min=tuple(float(v) for v in dm),
        phase_margin_rad=pm_min,
        delay_margin_min=tau_star,
        critical_crossover_rad_per_min=w_star,
        gain_margin=gm,
        phase_crossover_rad_per_min=w_pc,
        stable_without_delay=stable0,
        stable=bool(stable0 and delay_min < tau_star),
    )
