"""Independent references for the margins of sampled-and-held loops (tests only).

The hybrid loop is simulated state by state, with nothing of the modified z-transform of
:mod:`drillctl.stability.sampled`:

* continuous states ``theta`` (attitude deviation), ``z`` (the controller's integral of the
  error) and, with position guidance, ``q`` (the integral of the held measurement, so that
  the known position is ``v q + beta_d y``); the error is ``e = -y`` or
  ``e = -g1 y - g0 q``; ``theta' = G (k_p e + k_i z) - c theta``;
* the samples ``theta(k T)`` pass a buffer and are held from ``tau`` after they are taken.

:func:`monodromy` is the exact map of that state over one period (matrix exponentials of
the flow, from ``scipy.linalg.expm``, between the sampling and the hold switching); the loop
is stable iff its spectral radius is below 1.  :func:`critical_delay`,
:func:`lower_delay_limit` and :func:`critical_gain` scan the spectral radius and bisect it
(46 halvings of a scan step: 1.4e-14 of it); :func:`simulate` integrates the same loop with
classical RK4 on a fine grid (no matrix exponential at all).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sl


def _flow_matrices(g, kp, ki, c, g1, g0):
    """(A, B) of the continuous states with the held y as input."""
    if g1 is None:
        a = np.array([[-c, g * ki], [0.0, 0.0]])
        b = np.array([-g * kp, -1.0])
    else:
        a = np.array([[-c, g * ki, -g * kp * g0], [0.0, 0.0, -g0], [0.0, 0.0, 0.0]])
        b = np.array([-g * kp * g1, -g1, 1.0])
    return a, b


def monodromy(g, kp, ki, c, tau, period, g1=None, g0=None) -> np.ndarray:
    """The state map over one period, from just before a sampling instant to just before
    the next: sample (push theta into the buffer), hold the old value for ``tau - m T``,
    take the oldest sample, hold it for the rest of the period (``m = floor(tau / T)``).
    State: continuous states, the held value, ``m`` samples not yet taken."""
    a, b = _flow_matrices(g, kp, ki, c, g1, g0)
    nc = a.shape[0]
    m = int(math.floor(tau / period * (1.0 + 1e-14)))
    d = max(tau - m * period, 0.0)

    def flow(h, nb):
        z = np.zeros((nc + 1, nc + 1))
        z[:nc, :nc] = a
        z[:nc, nc] = b
        f = np.eye(nc + 1 + nb)
        f[:nc + 1, :nc + 1] = sl.expm(z * h)
        return f

    n0 = nc + 1 + m
    push = np.zeros((n0 + 1, n0))
    push[:n0, :n0] = np.eye(n0)
    push[n0, 0] = 1.0
    take = np.zeros((n0, n0 + 1))
    take[:nc, :nc] = np.eye(nc)
    take[nc, nc + 1] = 1.0  # the held value <- the oldest sample
    for i in range(m):
        take[nc + 1 + i, nc + 2 + i] = 1.0
    return flow(period - d, m) @ take @ flow(d, m + 1) @ push


def spectral_radius(*args, **kw) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(monodromy(*args, **kw)))))


def _bisect(f, lo, hi, n=80):
    """The boundary between f < 0 at lo and f >= 0 at hi."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(mid) >= 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def critical_delay(g, kp, ki, c, period, tau, g1=None, g0=None, *, upto, n=24):
    """The delay above ``tau`` at which the loop (stable at ``tau``) loses stability: a scan
    of the spectral radius over ``[tau, upto]`` in ``n`` steps, then bisection."""
    def f(t):
        return spectral_radius(g, kp, ki, c, t, period, g1, g0) - 1.0
    assert f(tau) < 0.0
    ts = np.linspace(tau, upto, n)
    for a, b in zip(ts[:-1], ts[1:], strict=True):
        if f(b) >= 0.0:
            return _bisect(f, a, b, 46)
    return math.inf


def lower_delay_limit(g, kp, ki, c, period, tau, g1=None, g0=None, *, n=16):
    """The lower end of the stable delay interval that holds ``tau`` (0 if the loop is
    stable down to no delay): a scan of [0, tau] downward, then bisection."""
    def f(t):
        return spectral_radius(g, kp, ki, c, t, period, g1, g0) - 1.0
    ts = np.linspace(tau, 0.0, n)
    for a, b in zip(ts[:-1], ts[1:], strict=True):
        if f(b) >= 0.0:  # unstable at b < a: the boundary is in (b, a)
            return _bisect(f, a, b, 46)
    return 0.0


def critical_gain(g, kp, ki, c, period, tau, g1=None, g0=None, *, up=True, kmax=1e3, n=24):
    """The factor on ``g`` at which the loop (stable at 1) loses stability going up (or
    down): a geometric scan to ``kmax`` (or 1/kmax), then bisection; inf (or 0) if none."""
    def f(k):
        return spectral_radius(g * k, kp, ki, c, tau, period, g1, g0) - 1.0
    ks = np.geomspace(1.0, kmax if up else 1.0 / kmax, n)
    for a, b in zip(ks[:-1], ks[1:], strict=True):
        if f(b) >= 0.0:
            return _bisect(f, a, b, 46)
    return math.inf if up else 0.0


def simulate(g, kp, ki, c, tau, period, g1=None, g0=None, *, periods=200, steps=64,
             theta0=1e-3) -> np.ndarray:
    """RK4 on a fine grid (``steps`` per period, sampling and hold switching on the grid:
    ``tau`` must be a multiple of ``period / steps``): ``|theta|`` at every sampling instant
    after a start at ``theta0`` with everything held at 0."""
    a, b = _flow_matrices(g, kp, ki, c, g1, g0)
    h = period / steps
    lag = round(tau / h)
    assert abs(lag * h - tau) <= 1e-9 * max(tau, period)
    x = np.zeros(a.shape[0])
    x[0] = theta0
    buffer = {}  # step index at which a sample is taken -> its value
    held = 0.0
    out = []
    for k in range(periods * steps):
        if k % steps == 0:
            out.append(abs(x[0]))
            buffer[k + lag] = x[0]
        if k in buffer:
            held = buffer.pop(k)

        def rhs(s, y=held):
            return a @ s + b * y
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return np.array(out)
