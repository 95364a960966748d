"""The ISCWSA separation factor between two wells.

Sawaryn, S. J., Wilson, H., Bang, J., et al., "Well-Collision-Avoidance Separation Rule",
SPE Drilling & Completion 34(1), 2019 (SPE 187073): for a point of the reference well and a
point of the offset well, centre-to-centre distance D along the unit vector n,

    SF = (D - R_r - R_o - S_m) / (k sqrt(sigma_S^2 + sigma_pa^2))
    sigma_S^2 = n^T (C_r + C_o) n

with R_r, R_o the hole radii, C_r, C_o the two position covariances (the wells' errors taken
as independent), S_m the surface margin, sigma_pa the project-ahead uncertainty and k the
number of standard deviations.  The rule's defaults: k = 3.5, S_m = 0.3 m, sigma_pa = 0.5 m.
SF < 1 is the rule's minimum allowable separation; SF < 0 means the holes overlap.
"""

from __future__ import annotations

import numpy as np

FT_PER_M = 1.0 / 0.3048

#: The rule's defaults (Sawaryn et al. 2019).
K_SIGMA = 3.5
SURFACE_MARGIN_FT = 0.3 * FT_PER_M
SIGMA_PA_FT = 0.5 * FT_PER_M


def separation_factor(ref_nev_ft, ref_cov_nev_ft2, off_nev_ft, off_cov_nev_ft2,
                      ref_radius_ft, off_radius_ft, *, k: float = K_SIGMA,
                      surface_margin_ft: float = SURFACE_MARGIN_FT,
                      sigma_pa_ft: float = SIGMA_PA_FT) -> np.ndarray:
    """Separation factor of point pairs (module docstring).

    Parameters
    ----------
    ref_nev_ft, off_nev_ft : array_like [..., 3]
        Positions (north, east, vertical) [ft] of the reference and offset points.
    ref_cov_nev_ft2, off_cov_nev_ft2 : array_like [..., 3, 3]
        Their position covariances [ft^2], same frame.
    ref_radius_ft, off_radius_ft : float or array_like [...]
        Hole radii [ft].
    k, surface_margin_ft, sigma_pa_ft : float
        Standard deviations, surface margin [ft], project-ahead uncertainty [ft].

    Returns
    -------
    ndarray [...]
        The separation factor (dimensionless).
    """
    d = np.asarray(off_nev_ft, dtype=float) - np.asarray(ref_nev_ft, dtype=float)
    dist = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(dist[..., None] > 0.0, d / dist[..., None], 0.0)
    cov = np.asarray(ref_cov_nev_ft2, dtype=float) + np.asarray(off_cov_nev_ft2, dtype=float)
    var_s = np.einsum("...i,...ij,...j->...", n, cov, n)
    margin = dist - np.asarray(ref_radius_ft) - np.asarray(off_radius_ft) - surface_margin_ft
    return margin / (k * np.sqrt(var_s + sigma_pa_ft * sigma_pa_ft))
