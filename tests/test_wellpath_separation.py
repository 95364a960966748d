"""The ISCWSA separation factor: hand-worked cases, and the ISCWSA standard clearance set.

Reference: ISCWSA "Standard set of wellpaths for evaluating clearance scenarios",
revision 4, 17 May 2017, computed with ISCWSA MWD Rev4 (latitude 60 deg, B = 50000 nT,
dip 70 deg, declination 0, G = 9.80665 m/s^2) and the separation rule of Sawaryn et al.
(SPE Drilling & Completion 2019: k = 3.5, S_m = 0.3 m, sigma_pa = 0.5 m).  Its reference
well is vertical to 1000 m, builds at 2 deg/30 m on azimuth 180 deg to 85 deg at 2275 m,
holds to 2775 m and builds at 2 deg/30 m to 90 deg at 2850 m, with stations at 0, 1 m and
every 30 m; hole radius 0.4572 m.  Its offset well 01 is the same path 100 m to the east
(hole radius 0.3048 m), so the centre-to-centre distance is 100 m at every reference
station and both wells have the same covariance.  Typed below at a few depths: the
reference well's published 1-sigma high-side, lateral and along-hole values [m] (to 4
decimals) and well 01's separation factor.  Tolerance: 0.1 % (the standard's), with the
publication's rounding, 5e-5 m, as the floor of the sigmas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillctl.wellpath.plan import WellPlan, plan_at
from drillctl.wellpath.uncertainty.ellipsoid import sigmas, to_hla
from drillctl.wellpath.uncertainty.propagation import ErrorModel, station_covariance
from drillctl.wellpath.uncertainty.separation import (
    K_SIGMA,
    SIGMA_PA_FT,
    SURFACE_MARGIN_FT,
    separation_factor,
)

FT = 0.3048  # m per ft

# MD [m]: (sigma_H, sigma_L, sigma_A [m] of the reference well, SF of well 01)
STANDARD_SET = {
    30: (0.0537, 0.0537, 0.3504, 55.8949624201536),
    510: (0.9140, 0.9140, 0.4564, 20.3964730901419),
    990: (1.7743, 1.7743, 0.6999, 11.0483627450529),
    1410: (2.2820, 2.6006, 1.3433, 7.61605171638354),
    2130: (2.8109, 6.9210, 3.0063, 2.88433348329092),
    2850: (4.8673, 13.4332, 3.6651, 1.48747748015365),
}


def test_no_uncertainty_is_distance_over_project_ahead():
    sf = separation_factor([0.0, 0.0, 0.0], np.zeros((3, 3)), [0.0, 100.0, 0.0],
                           np.zeros((3, 3)), 1.0, 0.5)
    assert sf == pytest.approx((100.0 - 1.5 - SURFACE_MARGIN_FT) / (K_SIGMA * SIGMA_PA_FT),
                               rel=1e-15)
    assert SURFACE_MARGIN_FT * FT == pytest.approx(0.3, rel=1e-15)
    assert SIGMA_PA_FT * FT == pytest.approx(0.5, rel=1e-15)


def test_only_the_uncertainty_along_the_centre_line_counts():
    """Offset along (3, 4, 0)/5: sigma_S^2 = n^T (C_r + C_o) n by hand."""
    ref = np.array([10.0, 20.0, 1000.0])
    off = ref + np.array([30.0, 40.0, 0.0])  # D = 50 ft
    c_ref = np.diag([4.0, 9.0, 100.0])       # vertical uncertainty is across the line
    c_off = np.array([[1.0, 0.5, 0.0], [0.5, 2.0, 0.0], [0.0, 0.0, 50.0]])
    n = np.array([0.6, 0.8, 0.0])
    var_s = 0.36 * 4 + 0.64 * 9 + (0.36 * 1 + 2 * 0.48 * 0.5 + 0.64 * 2)
    assert var_s == pytest.approx(n @ (c_ref + c_off) @ n, rel=1e-15)
    sf = separation_factor(ref, c_ref, off, c_off, 0.5, 0.25, k=2.0, surface_margin_ft=1.0,
                           sigma_pa_ft=1.5)
    assert sf == pytest.approx((50.0 - 0.75 - 1.0) / (2.0 * math.sqrt(var_s + 2.25)), rel=1e-14)
    # batched over pairs, and negative once the holes overlap
    sfs = separation_factor(np.stack([ref, ref]), np.stack([c_ref, c_ref]),
                            np.stack([off, ref + [0.0, 0.1, 0.0]]), np.stack([c_off, c_off]),
                            0.5, 0.25)
    assert sfs.shape == (2,) and sfs[1] < 0.0


def reference_well():
    md_m = np.concatenate([[0.0, 1.0], np.arange(30.0, 2851.0, 30.0)])
    plan = WellPlan(tuple(m / FT for m in (0.0, 1000.0, 2275.0, 2775.0, 2850.0, 3500.0)),
                    tuple(map(math.radians, (0.0, 0.0, 85.0, 85.0, 90.0, 90.0))),
                    (math.pi,) * 6)
    inc, azi, pos = plan_at(plan, md_m / FT)
    return md_m / FT, inc, azi, pos


def test_iscwsa_standard_set_reference_well_and_well_01():
    md_ft, inc, azi, pos = reference_well()
    em = ErrorModel("ISCWSA MWD Rev4", math.radians(60.0), 50000.0, math.radians(70.0), 0.0,
                    0.0, 9.80665, slot_allowance=True)
    cov = station_covariance(em, md_ft, inc, azi, pos[:, 0])
    s_hla_m = sigmas(to_hla(cov, inc, azi)) * FT
    nev = pos[:, [1, 2, 0]]
    sf = separation_factor(nev, cov, nev + [0.0, 100.0 / FT, 0.0], cov, 0.4572 / FT,
                           0.3048 / FT)
    for md_m, (h, lat, a, ref_sf) in STANDARD_SET.items():
        k = int(np.argmin(np.abs(md_ft * FT - md_m)))
        np.testing.assert_allclose(s_hla_m[k], [h, lat, a], rtol=1e-3, atol=5e-5,
                                   err_msg=f"{md_m} m")
        assert sf[k] == pytest.approx(ref_sf, rel=1e-3), md_m
