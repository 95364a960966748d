"""The separation factor along a path against offset wells, and the covariance between and
beyond survey stations.

References: the ISCWSA standard set of well paths for evaluating clearance scenarios
(revision 4, 2017; the reference well and its offset well 01, 100 m to the east: the
published separation factors, as in tests/test_wellpath_separation.py), a brute-force
search for the nearest offset point, and the linearised position error of a projected
point worked out term by term from the compiled station.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_wellpath_separation import STANDARD_SET, reference_well

from drillctl.kernels import survey_errors as kse
from drillctl.wellpath import mincurve as mc
from drillctl.wellpath.offset_wells import (
    OffsetWell,
    closest_distance,
    offset_covariance,
    separation_along,
)
from drillctl.wellpath.plan import WellPlan, plan_at, resample
from drillctl.wellpath.uncertainty import draws
from drillctl.wellpath.uncertainty.propagation import (
    ErrorModel,
    covariance_along,
    station_covariance,
)
from drillctl.wellpath.uncertainty.separation import separation_factor

FT = 0.3048
STANDARD_EM = ErrorModel("ISCWSA MWD Rev4", math.radians(60.0), 50000.0, math.radians(70.0),
                         0.0, 0.0, 9.80665, slot_allowance=True)
HEADER = ErrorModel("ISCWSA MWD Rev5.11", math.radians(58.0), 51000.0, math.radians(71.0),
                    math.radians(2.5), math.radians(-0.8), 9.8156)


def well_01() -> OffsetWell:
    md_ft, inc, azi, _ = reference_well()
    path = WellPlan(tuple(md_ft), tuple(inc), tuple(azi), 0.0, (0.0, 0.0, 100.0 / FT))
    return OffsetWell("01", path, STANDARD_EM, 2 * 0.3048 / FT)


def test_standard_set_well_01_separation_along_the_reference_well():
    """The nearest point of well 01 to each reference station is its own station 100 m
    east, with the same covariance: the published separation factors to 0.1 %.  (Well 01's
    path is minimum curvature over its listed stations, the reference points the plan's
    own arcs: where a course spans a change of the plan's curvature they differ by up to
    7e-5 m, hence 1e-6 on the distance.)"""
    md_ft, inc, azi, pos = reference_well()
    cov = station_covariance(STANDARD_EM, md_ft, inc, azi, pos[:, 0])
    sep = separation_along(pos, cov, 0.4572 / FT, (well_01(),))
    np.testing.assert_allclose(sep.distance_ft * FT, 100.0, rtol=1e-6)
    assert set(sep.offset.tolist()) == {0}
    for md_m, (*_, ref_sf) in STANDARD_SET.items():
        k = int(np.argmin(np.abs(md_ft * FT - md_m)))
        assert sep.factor[k] == pytest.approx(ref_sf, rel=1e-3), md_m
    assert closest_distance(pos, (well_01(),)) * FT == pytest.approx(100.0, rel=1e-6)


def test_the_nearest_offset_point_is_the_brute_force_one():
    """Reference points beside a building offset well: the separation factor of each is
    that of the offset's nearest point found by a scan of its path (every 1 ft, then every
    0.01 ft about the best; covariance interpolated there).  The scan's point lies up to
    0.005 ft from the true nearest one: the distance is stationary there (1e-9 relative),
    the centre line turns by up to 0.005 ft / D (7e-5 rad at the nearest of these points,
    72 ft), so the factor's n^T C n agrees to 1e-4 relative."""
    off = OffsetWell("B", WellPlan((0.0, 1000.0, 3000.0, 5000.0),
                                   tuple(map(math.radians, (0.0, 0.0, 50.0, 60.0))),
                                   tuple(map(math.radians, (0.0, 0.0, 40.0, 70.0)))),
                     HEADER, 0.5)
    pts = np.array([[900.0, 40.0, -60.0], [2600.0, 500.0, 560.0], [3900.0, 900.0, 1700.0]])
    cov = np.stack([np.diag([4.0, 9.0, 1.0]) * (1 + k) for k in range(3)])
    sep = separation_along(pts, cov, 0.35, (off,))
    coarse = np.arange(0.0, 5000.0, 1.0)
    _, _, coarse_path = plan_at(off.path, coarse)
    for k, p in enumerate(pts):
        near = coarse[int(np.argmin(np.linalg.norm(coarse_path - p, axis=1)))]
        q = np.arange(near - 2.0, near + 2.0, 0.01)  # the scan near the coarse minimum
        _, _, path = plan_at(off.path, q)
        j = int(np.argmin(np.linalg.norm(path - p, axis=1)))
        want = separation_factor(p[[1, 2, 0]], cov[k], path[j, [1, 2, 0]],
                                 offset_covariance(off, [q[j]])[0], 0.35, 0.25)
        assert sep.factor[k] == pytest.approx(want, rel=1e-4)
        assert sep.distance_ft[k] == pytest.approx(np.linalg.norm(path[j] - p), rel=1e-9)


def path_stations():
    plan = WellPlan((1000.0, 1500.0, 2500.0, 4000.0),
                    tuple(map(math.radians, (5.0, 5.0, 40.0, 40.0))),
                    tuple(map(math.radians, (30.0, 30.0, 30.0, 80.0))))
    cols = resample(plan, 95.0)
    return (cols["md_ft"], np.radians(cols["inc_deg"]), np.radians(cols["azi_deg"]),
            cols["tvd_ft"])


def test_covariance_along_at_stations_between_them_and_from_the_tie_in():
    md, inc, azi, tvd = path_stations()
    cov = station_covariance(HEADER, md, inc, azi, tvd)
    np.testing.assert_array_equal(covariance_along(HEADER, md, inc, azi, tvd, md), cov)
    mid = 0.25 * md[7] + 0.75 * md[8]
    got = covariance_along(HEADER, md, inc, azi, tvd, [mid, md[0] - 5.0])
    np.testing.assert_allclose(got[0], 0.25 * cov[7] + 0.75 * cov[8], rtol=1e-14)
    assert not got[1].any()  # above the tie-in


def test_a_projected_point_is_its_station_plus_the_direction_error():
    """The covariance of a point projected 60 ft beyond station k (``last = k``) is the
    square of every term's position error there: for each systematic term, the surveyed
    position of the projected point moved by the term at 1e-3 of its sigma (stations from
    the compiled station, minimum curvature, then straight ahead along the measured
    direction) is 1e-3 of the model's error vector, to the second-order part and the
    balanced-tangential linearisation of minimum curvature (measured: 2e-4 to 7e-4 of the
    term's variance, 2.8e-3 for ABXY-TI2S, whose azimuth error at the 5 deg stations turns
    the direction most; tolerance 4e-3).  The random terms are squared station by station
    (their sum is checked against the whole covariance)."""
    md, inc, azi, tvd = path_stations()
    em = ErrorModel("ISCWSA MWD Rev4", *(getattr(HEADER, f) for f in (
        "latitude_rad", "b_total_nT", "dip_rad", "declination_rad", "convergence_rad",
        "gravity_m_per_s2")))
    terms = draws.measurement_terms(em)
    ids, field = draws.kernel_arrays(em)
    k, ahead = 20, 60.0
    true_tip = mc.positions(md[: k + 1], inc[: k + 1], azi[: k + 1])[0][-1] \
        + ahead * mc.direction(inc[k], azi[k])
    total = np.zeros((3, 3))
    for j, term in enumerate(terms):
        one = covariance_along(em, md, inc, azi, tvd, [md[k] + ahead], last=[k],
                               terms=[term])[0]
        total += one
        if term.correlated:
            values = np.zeros((md.size, ids.size))
            values[:, j] = 1e-3 * term.magnitude
            m, i, a = kse.measured_stations(md, tvd, inc, azi, ids, values, field)
            tip = mc.positions(m[: k + 1], i[: k + 1], a[: k + 1])[0][-1] \
                + ahead * mc.direction(i[k], a[k])
            e = (tip - true_tip)[[1, 2, 0]] / 1e-3  # (N, E, V) per sigma
            scale = math.sqrt(np.trace(one))
            assert scale > 1e-3, term.code
            np.testing.assert_allclose(np.outer(e, e), one, atol=4e-3 * scale * scale,
                                       err_msg=term.code)
    np.testing.assert_allclose(covariance_along(em, md, inc, azi, tvd, [md[k] + ahead],
                                                last=[k])[0], total, rtol=1e-12)
