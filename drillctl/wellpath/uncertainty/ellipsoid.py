"""Summaries of a position covariance: 1-sigma values, the error ellipsoid, the borehole
frame.

The high-side / lateral / along-hole frame (HLA) of a station with inclination I and
azimuth A has, in (north, east, vertical),

    high side   h = (cos I cos A, cos I sin A, -sin I)
    lateral     l = (-sin A, cos A, 0)
    along hole  t = (sin I cos A, sin I sin A, cos I)

and ``cov_hla = R cov_nev R^T`` with R's rows h, l, t.  The ellipsoid's semi-axes at one
sigma are the square roots of the covariance's eigenvalues (frame-independent), along its
eigenvectors.
"""

from __future__ import annotations

import numpy as np


def sigmas(cov) -> np.ndarray:
    """1-sigma values [..., 3]: square roots of the diagonal of ``cov`` [..., 3, 3]."""
    return np.sqrt(np.maximum(np.einsum("...ii->...i", np.asarray(cov, dtype=float)), 0.0))


def hla_rotation(inc_rad, azi_rad) -> np.ndarray:
    """Rows h, l, t [..., 3, 3] of the borehole frame in (north, east, vertical)."""
    inc = np.asarray(inc_rad, dtype=float)
    azi = np.asarray(azi_rad, dtype=float)
    si, ci, sa, ca = np.sin(inc), np.cos(inc), np.sin(azi), np.cos(azi)
    h = np.stack([ci * ca, ci * sa, -si], axis=-1)
    lat = np.stack([-sa, ca, np.zeros_like(inc)], axis=-1)
    t = np.stack([si * ca, si * sa, ci], axis=-1)
    return np.stack([h, lat, t], axis=-2)


def to_hla(cov_nev, inc_rad, azi_rad) -> np.ndarray:
    """Covariance [..., 3, 3] in the high-side / lateral / along-hole frame."""
    r = hla_rotation(inc_rad, azi_rad)
    return r @ np.asarray(cov_nev, dtype=float) @ np.swapaxes(r, -1, -2)


def semi_axes(cov) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma semi-axes of the error ellipsoid, longest first.

    Returns
    -------
    lengths : ndarray [..., 3]
        Semi-axis lengths (the unit of ``cov``'s square root), descending.
    directions : ndarray [..., 3, 3]
        ``directions[..., j, :]`` is the unit vector of semi-axis j in ``cov``'s frame
        (sign arbitrary).
    """
    vals, vecs = np.linalg.eigh(np.asarray(cov, dtype=float))
    order = np.argsort(vals, axis=-1)[..., ::-1]
    vals = np.take_along_axis(vals, order, axis=-1)
    vecs = np.take_along_axis(vecs, order[..., None, :], axis=-1)
    return np.sqrt(np.maximum(vals, 0.0)), np.swapaxes(vecs, -1, -2)
