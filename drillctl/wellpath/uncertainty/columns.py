"""Per-station uncertainty columns of a listed well path (``drillctl plan`` with
``[survey.error_model]``).

Every listed depth is taken as a survey station (the first as the tie-in, zero
uncertainty): choose the listing step equal to the survey interval.  Columns, all [n]
unless said:

=============================  =========================================================
``sigma_north_ft``, ``sigma_east_ft``, ``sigma_tvd_ft``   1 sigma, square roots of the
                               covariance's diagonal
``cov_nev_ft2``                [n, 3, 3] covariance, (north, east, vertical down)
``semi_axes_ft``               [n, 3] 1-sigma ellipsoid semi-axes, longest first
``semi_axis_directions_nev``   [n, 3, 3] their unit vectors (rows) in (north, east, vertical)
``semi_axis_directions_hla``   [n, 3, 3] the same in (high side, lateral, along hole)
``sigma_high_side_ft``, ``sigma_lateral_ft``, ``sigma_along_hole_ft``   1 sigma in the
                               borehole frame
=============================  =========================================================
"""

from __future__ import annotations

import numpy as np

from .ellipsoid import hla_rotation, semi_axes, sigmas, to_hla
from .propagation import ErrorModel, station_covariance

#: The scalar columns, in the order ``drillctl plan`` lists them.
SIGMA_COLUMNS = ("sigma_north_ft", "sigma_east_ft", "sigma_tvd_ft", "sigma_high_side_ft",
                 "sigma_lateral_ft", "sigma_along_hole_ft")


def uncertainty_columns(em: ErrorModel, md_ft, inc_rad, azi_rad, tvd_ft
                        ) -> dict[str, np.ndarray]:
    """The columns of the module docstring at stations (MD [ft], inc, azi [rad], TVD [ft])."""
    inc = np.asarray(inc_rad, dtype=float)
    azi = np.asarray(azi_rad, dtype=float)
    cov = station_covariance(em, md_ft, inc, azi, tvd_ft)
    s_nev = sigmas(cov)
    s_hla = sigmas(to_hla(cov, inc, azi))
    lengths, dirs = semi_axes(cov)
    rot = hla_rotation(inc, azi)
    return {
        "sigma_north_ft": s_nev[:, 0],
        "sigma_east_ft": s_nev[:, 1],
        "sigma_tvd_ft": s_nev[:, 2],
        "sigma_high_side_ft": s_hla[:, 0],
        "sigma_lateral_ft": s_hla[:, 1],
        "sigma_along_hole_ft": s_hla[:, 2],
        "cov_nev_ft2": cov,
        "semi_axes_ft": lengths,
        "semi_axis_directions_nev": dirs,
        "semi_axis_directions_hla": np.einsum("kij,kaj->kai", rot, dirs),
    }


def plan_listing(plan, step_ft: float, em: ErrorModel | None) -> dict[str, np.ndarray]:
    """``drillctl plan``'s columns: the plan every ``step_ft``
    (:func:`drillctl.wellpath.plan.resample`) and, with an error model, the uncertainty
    columns at those depths."""
    from ..plan import resample

    cols = resample(plan, step_ft)
    if em is not None:
        cols.update(uncertainty_columns(em, cols["md_ft"], np.radians(cols["inc_deg"]),
                                        np.radians(cols["azi_deg"]), cols["tvd_ft"]))
    return cols
