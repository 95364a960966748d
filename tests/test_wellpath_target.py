"""The target zone: closest approach of a path, the disc probability of a planar normal, the
chance from the covariance.

References: the closed forms of a centred isotropic normal in a disc (Rayleigh:
1 - exp(-r^2 / 2 sigma^2)) and of a degenerate (one-dimensional) normal (a difference of two
normal integrals), scipy's two-dimensional quadrature (dblquad at 1e-11) for the offset
anisotropic case, and hand-worked geometry on straight and circular paths.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from drillctl.wellpath import mincurve as mc
from drillctl.wellpath.target import (
    TargetZone,
    closest_approach,
    disc_probability,
    hit_probability,
)


@pytest.mark.parametrize("r_over_sigma", [0.1, 1.0, 2.5, 6.0])
def test_centred_isotropic_is_rayleigh(r_over_sigma):
    s = 7.0
    got = disc_probability([0.0, 0.0], np.diag([s * s, s * s]), r_over_sigma * s)
    assert got == pytest.approx(-math.expm1(-0.5 * r_over_sigma ** 2), rel=1e-12)


def test_degenerate_normal_is_one_dimensional():
    """sigma_2 = 0: the point moves along one axis only; inside the disc where |x| <=
    sqrt(r^2 - m2^2)."""
    r, m1, m2, s1 = 10.0, 3.0, 6.0, 4.0
    h = math.sqrt(r * r - m2 * m2)
    want = stats.norm.cdf(h, m1, s1) - stats.norm.cdf(-h, m1, s1)
    c = np.diag([s1 * s1, 0.0])
    assert disc_probability([m1, m2], c, r) == pytest.approx(want, rel=1e-12)
    assert disc_probability([0.0, 0.0], np.zeros((2, 2)), r) == 1.0
    assert disc_probability([r + 1e-9, 0.0], np.zeros((2, 2)), r) == 0.0


@pytest.mark.parametrize(("mean", "scale"), [((8.0, -5.0), 1.0), ((40.0, 0.0), 1.0),
                                             ((11.5, 2.0), 0.02), ((6.0, 13.0), 0.002)],
                         ids=["offset", "far", "narrow-at-the-edge", "needle"])
def test_offset_anisotropic_against_scipy_quadrature(mean, scale):
    """A rotated, elongated normal (sigmas 15 and 3 ft, times ``scale``: at 0.002 a spike on
    the disc) in a disc of 12 ft, against dblquad of its density over the part of the disc
    within 10 sigma of the mean (Cartesian: x, then y between the disc's edges)."""
    rot = np.array([[math.cos(0.6), -math.sin(0.6)], [math.sin(0.6), math.cos(0.6)]])
    cov = rot @ np.diag([225.0, 9.0]) @ rot.T * scale * scale
    r, m = 12.0, np.array(mean)
    inv = np.linalg.inv(cov)
    a, b, c = inv[0, 0], inv[0, 1], inv[1, 1]
    norm = 1.0 / (2.0 * math.pi * math.sqrt(np.linalg.det(cov)))

    def pdf(x, y):
        dx, dy = x - m[0], y - m[1]
        return norm * math.exp(-0.5 * (a * dx * dx + 2.0 * b * dx * dy + c * dy * dy))

    w = 10.0 * 15.0 * scale

    def y_lo(x):
        return max(-math.sqrt(max(r * r - x * x, 0.0)), m[1] - w)

    def y_hi(x):
        return min(math.sqrt(max(r * r - x * x, 0.0)), m[1] + w)

    x_lo, x_hi = max(-r, m[0] - w), min(r, m[0] + w)
    want, err = integrate.dblquad(lambda y, x: pdf(x, y) if y_lo(x) < y_hi(x) else 0.0,
                                  x_lo, x_hi, y_lo, y_hi, epsabs=1e-12, epsrel=1e-10)
    assert err < 1e-9
    assert disc_probability(m, cov, r) == pytest.approx(want, rel=1e-8, abs=1e-11)


def test_closest_approach_of_a_straight_hold_and_of_a_circle():
    # a straight hold north at 30 deg inclination; the centre 40 ft off it, across
    md = np.array([0.0, 1000.0])
    inc = np.radians([30.0, 30.0])
    azi = np.zeros(2)
    pos, _ = mc.positions(md, inc, azi)
    t = mc.direction(inc[0], azi[0])
    across = np.array([0.0, 0.0, 1.0])  # east: normal to a hole heading north
    zone = TargetZone(*(pos[0] + 600.0 * t + 40.0 * across), radius_ft=50.0)
    d, at = closest_approach(zone, md, inc, azi, pos)
    assert d == pytest.approx(40.0, rel=1e-12) and at == pytest.approx(600.0, rel=1e-12)
    # a quarter circle of radius R in the vertical plane: the centre of curvature is R away
    radius = 1000.0
    md = np.array([0.0, 0.5 * math.pi * radius])
    inc = np.radians([0.0, 90.0])
    pos, _ = mc.positions(md, inc, np.zeros(2))
    zone = TargetZone(0.0, radius, 0.0, radius_ft=10.0)  # TVD 0, north R: the centre
    d, _ = closest_approach(zone, md, inc, np.zeros(2), pos)
    assert d == pytest.approx(radius, rel=1e-12)


def test_hit_probability_takes_the_covariance_across_the_hole():
    """A horizontal hole heading east through a zone 5 ft north of it: only the north and
    vertical variance count (the along-hole variance, 1e4 ft^2, does not)."""
    zone = TargetZone(1000.0, 5.0, 0.0, radius_ft=8.0)
    point = np.array([1000.0, 0.0, 0.0])        # on the hole, nearest the centre
    east = np.array([0.0, 0.0, 1.0])             # (TVD, N, E)
    cov = np.diag([9.0, 1e4, 4.0])               # (N, E, V)
    got = hit_probability(zone, point, east, cov)
    # across the hole: north (s = 3) and vertical (s = 2); the centre 5 ft north of the hole
    want = disc_probability([5.0, 0.0], np.diag([9.0, 4.0]), 8.0)
    assert got == pytest.approx(want, rel=1e-12)
    assert hit_probability(zone, point, east, np.diag([9.0, 1.0, 4.0])) == \
        pytest.approx(want, rel=1e-12)
