"""Kharitonov's theorem for interval polynomials, and the toolface-servo loops (Section 4).

Theorem 4.1 of the paper [Kharitonov, 1978]: the interval polynomial of eq (14),
``P(s) = a_0 + a_1 s + ... + a_n s^n`` with ``a_i in [l_i, u_i]`` and ``0 not in [l_n, u_n]``,
is Hurwitz for every coefficient choice if and only if the four Kharitonov polynomials of
eqs (15)-(18) are Hurwitz.  Their lower (l) / upper (u) pattern, in ascending powers and
repeating with period four, is

=====  ===================
P1     l, l, u, u, l, l, ...
P2     u, u, l, l, u, u, ...
P3     l, u, u, l, l, u, ...
P4     u, l, l, u, u, l, ...
=====  ===================

(the extracted eq (16) is garbled; the paper's printed P1-P4 in eqs (32)-(35) and (52)-(55)
follow exactly these patterns).

Toolface servo (docs/paper.md 3.8): velocity loop, characteristic polynomial eq (20)
``T_a s^2 + (1 + k_vp) s + k_vi``, coefficient bounds eqs (26)-(31); position loop, eq (37)
``T_a s^3 + (1 + k_vp) s^2 + (k_vi + k_vp k_p) s + k_vi k_p``, bounds eqs (44)-(51).  All
servo parameters are in seconds, as the paper gives them (``ta_s``, ``kvi_per_s``,
``kp_per_s``; ``kvp`` is dimensionless).

The position-loop coefficients share parameters, so Kharitonov over the coefficient box is
sufficient but not necessary for the parameter box: :mod:`.servo_box` checks the parameter
box itself and measures how conservative Kharitonov is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..plain import PlainData
from .routh import RouthResult, routh

#: Lower/upper pattern of the four Kharitonov polynomials, ascending powers, period 4.
KHARITONOV_PATTERNS: dict[str, str] = {"P1": "lluu", "P2": "uull", "P3": "luul", "P4": "ullu"}

#: Servo parameter names of the velocity loop (eq 20) and the position loop (eq 37).
VELOCITY_PARAMS = ("ta_s", "kvp", "kvi_per_s")
POSITION_PARAMS = ("ta_s", "kvp", "kvi_per_s", "kp_per_s")

#: The paper's parameter intervals (Sections 4.1-4.2).
PAPER_PARAMETER_INTERVALS: dict[str, tuple[float, float]] = {
    "ta_s": (0.5, 3.0),
    "kvp": (0.25, 0.7),
    "kvi_per_s": (3.0, 6.0),
    "kp_per_s": (0.2, 0.42),
}

#: Coefficient bounds exactly as the paper prints them, highest power first:
#: velocity loop (a2, a1, a0), Section 4.1; position loop (a3, a2, a1, a0), Section 4.2.
PAPER_PRINTED_BOUNDS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "velocity": ((0.5, 1.25, 3.0), (3.0, 1.7, 6.0)),
    "position": ((0.5, 1.25, 3.05, 0.6), (3.0, 1.7, 6.294, 1.26)),
}


# --------------------------------------------------------------------------------------
# Kharitonov's theorem
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class KharitonovResult(PlainData):
    """The four Kharitonov polynomials of an interval polynomial and their Routh tests.

    Attributes
    ----------
    lower, upper : ndarray, shape (n + 1,)
        Coefficient bounds, highest power first.
    polynomials : dict of str to ndarray
        ``"P1"`` .. ``"P4"`` (eqs 15-18), highest power first.
    routh : dict of str to RouthResult
    robustly_stable : bool
        All four Hurwitz (Theorem 4.1), i.e. every polynomial of the box is Hurwitz.
    """

    lower: np.ndarray
    upper: np.ndarray
    polynomials: dict[str, np.ndarray]
    routh: dict[str, RouthResult]
    robustly_stable: bool


def _check_bounds(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    lo = np.atleast_1d(np.asarray(lower, dtype=float))
    hi = np.atleast_1d(np.asarray(upper, dtype=float))
    if lo.shape != hi.shape or lo.ndim != 1 or lo.size < 2:
        raise ValueError("lower and upper must be 1-D of the same length >= 2")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("coefficient bounds must be finite")
    if np.any(lo > hi):
        raise ValueError("every lower bound must not exceed its upper bound")
    if lo[0] <= 0.0 <= hi[0]:
        raise ValueError("the leading coefficient interval must not contain zero (Theorem 4.1)")
    return lo, hi


def kharitonov_polynomials(lower, upper) -> dict[str, np.ndarray]:
    """The four Kharitonov polynomials, eqs (15)-(18).

    Parameters
    ----------
    lower, upper : array_like, shape (n + 1,)
        Coefficient bounds, highest power first (``[a_n, ..., a_0]``).

    Returns
    -------
    dict of str to ndarray
        ``"P1"`` .. ``"P4"``, each highest power first.
    """
    lo, hi = _check_bounds(lower, upper)
    n = lo.size - 1
    out = {}
    for name, pattern in KHARITONOV_PATTERNS.items():
        ascending = np.array(
            [lo[n - i] if pattern[i % 4] == "l" else hi[n - i] for i in range(n + 1)]
        )
        out[name] = ascending[::-1].copy()
    return out


def kharitonov(lower, upper) -> KharitonovResult:
    """Kharitonov's theorem (Theorem 4.1): Routh test of the four polynomials.

    Parameters
    ----------
    lower, upper : array_like, shape (n + 1,)
        Coefficient bounds of eq (14), highest power first; the leading interval must not
        contain zero.

    Returns
    -------
    KharitonovResult
    """
    lo, hi = _check_bounds(lower, upper)
    polys = kharitonov_polynomials(lo, hi)
    tests = {k: routh(p) for k, p in polys.items()}
    return KharitonovResult(
        lower=lo,
        upper=hi,
        polynomials=polys,
        routh=tests,
        robustly_stable=all(r.hurwitz for r in tests.values()),
    )


# --------------------------------------------------------------------------------------
# Toolface-servo loops
# --------------------------------------------------------------------------------------
def velocity_loop_polynomial(ta_s, kvp, kvi_per_s) -> np.ndarray:
    """Characteristic polynomial of the servo velocity loop, eq (20).

    ``T_a s^2 + (1 + k_vp) s + k_vi`` (s in 1/s).  Broadcasts: arrays of shape (m,) give
    shape (m, 3); highest power first.
    """
    ta, kvp, kvi = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (ta_s, kvp, kvi_per_s))
    )
    return np.stack([ta, 1.0 + kvp, kvi], axis=-1)


def position_loop_polynomial(ta_s, kvp, kvi_per_s, kp_per_s) -> np.ndarray:
    """Characteristic polynomial of the servo position loop, eq (37).

    ``T_a s^3 + (1 + k_vp) s^2 + (k_vi + k_vp k_p) s + k_vi k_p``.  Broadcasts like
    :func:`velocity_loop_polynomial`; shape (..., 4), highest power first.
    """
    ta, kvp, kvi, kp = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (ta_s, kvp, kvi_per_s, kp_per_s))
    )
    return np.stack([ta, 1.0 + kvp, kvi + kvp * kp, kvi * kp], axis=-1)


def parameter_interval(
    intervals: Mapping[str, tuple[float, float]], name: str
) -> tuple[float, float]:
    """The interval ``intervals[name]`` as floats, checked positive (eqs 25, 43)."""
    lo, hi = (float(v) for v in intervals[name])
    if not (0.0 < lo <= hi):
        raise ValueError(f"{name}: need 0 < lower <= upper (eqs 25, 43), got ({lo}, {hi})")
    return lo, hi


def velocity_loop_bounds(intervals: Mapping[str, tuple[float, float]]):
    """Coefficient bounds of the velocity loop from parameter intervals, eqs (26)-(31).

    Parameters
    ----------
    intervals : mapping
        ``{"ta_s": (lo, hi), "kvp": (lo, hi), "kvi_per_s": (lo, hi)}``, all positive (eq 25).

    Returns
    -------
    lower, upper : ndarray, shape (3,)
        ``(a2, a1, a0)`` bounds, highest power first.
    """
    ta, kvp, kvi = (parameter_interval(intervals, k) for k in VELOCITY_PARAMS)
    lower = np.array([ta[0], 1.0 + kvp[0], kvi[0]])
    upper = np.array([ta[1], 1.0 + kvp[1], kvi[1]])
    return lower, upper


def position_loop_bounds(intervals: Mapping[str, tuple[float, float]]):
    """Coefficient bounds of the position loop from parameter intervals, eqs (44)-(51).

    Exact interval bounds because all parameters are positive (eq 43):
    ``a1 in [kvi_lo + kvp_lo kp_lo, kvi_hi + kvp_hi kp_hi]``,
    ``a0 in [kvi_lo kp_lo, kvi_hi kp_hi]``.

    Returns
    -------
    lower, upper : ndarray, shape (4,)
        ``(a3, a2, a1, a0)`` bounds, highest power first.
    """
    ta, kvp, kvi, kp = (parameter_interval(intervals, k) for k in POSITION_PARAMS)
    lower = np.array([ta[0], 1.0 + kvp[0], kvi[0] + kvp[0] * kp[0], kvi[0] * kp[0]])
    upper = np.array([ta[1], 1.0 + kvp[1], kvi[1] + kvp[1] * kp[1], kvi[1] * kp[1]])
    return lower, upper


LOOPS: dict[str, tuple[tuple[str, ...], Callable, Callable]] = {
    "velocity": (VELOCITY_PARAMS, velocity_loop_polynomial, velocity_loop_bounds),
    "position": (POSITION_PARAMS, position_loop_polynomial, position_loop_bounds),
}


def servo_loop(name: str):
    """(parameter names, polynomial function, bounds function) of a servo loop, :data:`LOOPS`."""
    try:
        return LOOPS[name]
    except KeyError:
        raise ValueError(f"unknown servo loop {name!r}; valid: {sorted(LOOPS)}") from None
