"""The ISCWSA MWD error model against the standard's published examples and welleng.

References
----------
* ISCWSA error-model example 1 (the workbooks "error-model-example-mwdrev4-iscwsa-1" and
  "error-model-example-mwdrev5-iscwsa-1", ISCWSA, for MWD Rev4 and MWD Rev 5.11): a well
  vertical to 1200 m, built at 2 deg/30 m on azimuth 75 deg to 60 deg at 2100 m, held to
  5100 m, built at 3 deg/30 m to 90 deg at 5400 m, held to 8000 m, surveyed every 30 m;
  latitude 60 deg, B = 50000 nT, dip 72 deg, declination -4 deg, G = 9.80665 m/s^2.  The
  totals (NN, EE, VV, NE, NV, EV) [m^2] at 1200, 2100, 5100 and 8000 m MD are typed below
  (Rev4 as published, to 4 decimals; Rev5.11 to 6).  The standard's tolerance is 0.1 %
  relative; for cells published as 0 (or near it) the publication's own rounding is the
  floor (5e-5 m^2 for the 4-decimal table).
* ISCWSA "Standard set of wellpaths for evaluating clearance scenarios", revision 4,
  17 May 2017 (MWD Rev4, latitude 60 deg, B = 50000 nT, dip 70 deg, declination 0): the
  reference well (vertical to 1000 m, built at 2 deg/30 m on azimuth 180 deg to 85 deg at
  2275 m, held to 2775 m, built at 2 deg/30 m to 90 deg at 2850 m; stations at 0, 1 m and
  every 30 m) with its 1-sigma high-side, lateral and along-hole values [m], published to
  4 decimals (tested in test_wellpath_separation.py with well 01's separation factors).
* welleng (PyPI, the ISCWSA MWD models validated against those workbooks): other wells and
  headers, compared in one process at 1e-9 of the station's covariance trace.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from drillctl.wellpath.plan import WellPlan, resample
from drillctl.wellpath.uncertainty import ellipsoid
from drillctl.wellpath.uncertainty.propagation import ErrorModel, station_covariance
from drillctl.wellpath.uncertainty.terms import MODELS

FT = 0.3048  # m per ft

EXAMPLE1_HEADER = dict(latitude_rad=math.radians(60.0), b_total_nT=50000.0,
                       dip_rad=math.radians(72.0), declination_rad=math.radians(-4.0),
                       convergence_rad=0.0, gravity_m_per_s2=9.80665)

# (MD [m], NN, EE, VV, NE, NV, EV [m^2]), published totals of ISCWSA example 1.
EXAMPLE1_TOTALS = {
    "ISCWSA MWD Rev4": (5e-5, [
        (1200, 4.5111, 4.5111, 0.7037, 0.0, 0.0, 0.0),
        (2100, 43.0442, 14.4041, 3.4530, -7.9409, -0.8506, -2.4206),
        (5100, 2102.8867, 217.9769, 116.9514, -538.1731, -23.5877, -60.6667),
        (8000, 8547.7769, 712.6932, 468.1270, -2252.3087, -52.5280, -123.1390),
    ]),
    "ISCWSA MWD Rev5.11": (5e-7, [
        (1200, 1.535153, 1.535153, 0.703684, 0.0, 0.0, 0.0),
        (2100, 34.057544, 9.072825, 4.393471, -6.884565, -0.924590, -2.693895),
        (5100, 2073.174720, 215.949848, 134.511617, -530.174926, -26.064347, -69.894364),
        (8000, 8518.672126, 711.200490, 513.294279, -2244.326777, -58.668593, -146.040263),
    ]),
}


def example1_stations():
    """ISCWSA example 1 surveyed every 30 m (ft, rad), from its plan."""
    md_m = [0.0, 1200.0, 2100.0, 5100.0, 5400.0, 8000.0]
    inc = [0.0, 0.0, 60.0, 60.0, 90.0, 90.0]
    azi = [0.0, 0.0, 75.0, 75.0, 75.0, 75.0]
    plan = WellPlan(tuple(m / FT for m in md_m), tuple(map(math.radians, inc)),
                    tuple(map(math.radians, azi)))
    cols = resample(plan, 30.0 / FT)
    return (cols["md_ft"], np.radians(cols["inc_deg"]), np.radians(cols["azi_deg"]),
            cols["tvd_ft"])


@pytest.mark.parametrize("model", list(EXAMPLE1_TOTALS))
def test_iscwsa_example1_totals(model):
    md_ft, inc, azi, tvd_ft = example1_stations()
    assert md_ft.size == 268  # 0, 30, ..., 7980 m and 8000 m
    cov = station_covariance(ErrorModel(model, **EXAMPLE1_HEADER), md_ft, inc, azi, tvd_ft)
    cov_m2 = cov * FT * FT
    floor, rows = EXAMPLE1_TOTALS[model]
    for md_m, *ref in rows:
        k = int(np.argmin(np.abs(md_ft * FT - md_m)))
        c = cov_m2[k]
        got = np.array([c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[0, 2], c[1, 2]])
        np.testing.assert_allclose(got, ref, rtol=1e-3, atol=floor, err_msg=f"{md_m} m")


def test_covariance_is_symmetric_positive_and_zero_at_the_tie_in():
    md_ft, inc, azi, tvd_ft = example1_stations()
    cov = station_covariance(ErrorModel("ISCWSA MWD Rev5.11", **EXAMPLE1_HEADER),
                             md_ft, inc, azi, tvd_ft)
    np.testing.assert_array_equal(cov[0], 0.0)
    np.testing.assert_array_equal(cov, np.swapaxes(cov, 1, 2))
    assert np.linalg.eigvalsh(cov[1:]).min() > 0.0
    tie = np.diag([4.0, 9.0, 1.0])
    with_tie = station_covariance(ErrorModel("ISCWSA MWD Rev5.11", **EXAMPLE1_HEADER), md_ft,
                                  inc, azi, tvd_ft, tie_in_cov_nev_ft2=tie)
    np.testing.assert_allclose(with_tie - cov, np.broadcast_to(tie, cov.shape),
                               atol=1e-12 * cov.max())


def test_semi_axes_and_hla_frame():
    """Eigen-decomposition reproduces the covariance; the HLA rotation is orthonormal and
    maps the lateral unit of a hole drilled north-east to (0, 1, 0)."""
    md_ft, inc, azi, tvd_ft = example1_stations()
    cov = station_covariance(ErrorModel("ISCWSA MWD Rev4", **EXAMPLE1_HEADER), md_ft, inc,
                             azi, tvd_ft)[1:]
    lengths, dirs = ellipsoid.semi_axes(cov)
    assert np.all(np.diff(lengths, axis=-1) <= 0.0)
    rebuilt = np.einsum("kj,kji,kjl->kil", lengths ** 2, dirs, dirs)
    np.testing.assert_allclose(rebuilt, cov, atol=1e-9 * cov.max())
    r = ellipsoid.hla_rotation(inc[1:], azi[1:])
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-15)
    hla = ellipsoid.to_hla(cov, inc[1:], azi[1:])
    np.testing.assert_allclose(np.trace(hla, axis1=1, axis2=2), np.trace(cov, axis1=1, axis2=2),
                               rtol=1e-12)
    lat = np.array([-math.sin(math.pi / 4), math.cos(math.pi / 4), 0.0])
    np.testing.assert_allclose(ellipsoid.hla_rotation(0.5, math.pi / 4) @ lat, [0, 1, 0],
                               atol=1e-15)


# --- welleng, the oracle, on other wells and headers -------------------------------------

def _random_well(rng, vertical_top: bool):
    n = 90
    md = np.concatenate([[0.0], np.cumsum(rng.uniform(5.0, 40.0, n - 1))])
    inc = np.clip(np.cumsum(rng.normal(0.0, 2.0, n)) + rng.uniform(5.0, 60.0), 0.5, 120.0)
    azi = np.mod(np.cumsum(rng.normal(0.0, 3.0, n)) + rng.uniform(0.0, 360.0), 360.0)
    if vertical_top:
        inc[:15] = 0.0
        inc[15:] = np.minimum(inc[15:], 2.5 * np.arange(1, n - 14))
    return md, inc, azi


def _welleng_cov(model, md_m, inc_deg, azi_deg, header):
    survey = pytest.importorskip("welleng.survey")
    sh = survey.SurveyHeader(
        latitude=header["lat"], b_total=header["b"], dip=header["dip"],
        declination=header["dec"], convergence=header["conv"], G=header["g"],
        azi_reference="grid", deg=True, depth_unit="meters", surface_unit="meters")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = survey.Survey(md=md_m, inc=inc_deg, azi=azi_deg, header=sh, error_model=model,
                          unit="meters", deg=True)
        return np.array(s.err.errors.cov_NEVs)


@pytest.mark.parametrize("model", list(MODELS))
@pytest.mark.parametrize("seed", [1, 2, 3], ids=lambda s: f"well{s}")
def test_against_welleng(model, seed):
    """Random wells (uneven courses 5-40 m, inclinations to 120 deg, one with a vertical
    top section) and random headers (dip, declination, convergence, field, gravity).
    welleng's north is true north: its covariance is turned by the convergence into the
    grid frame before comparing.  The first station differs by convention (welleng seeds
    the surface station with the depth-reference variance; drillctl's tie-in carries
    none) and is left out.  The well with a vertical top has no convergence: at a
    vertical station welleng turns ABXY-TI2S's lateral error by the grid azimuth in its
    true-north frame (a 3e-5 m^2 difference with a 1 deg convergence), drillctl uses the
    station's own frame."""
    rng = np.random.default_rng(seed)
    md, inc, azi = _random_well(rng, vertical_top=seed == 3)
    header = dict(lat=float(rng.uniform(-70, 70)), b=float(rng.uniform(25000, 65000)),
                  dip=float(rng.uniform(-80, 80)), dec=float(rng.uniform(-20, 20)),
                  conv=float(rng.uniform(-3, 3)) if seed != 3 else 0.0,
                  g=float(rng.uniform(9.78, 9.83)))
    ref = _welleng_cov(model, md, inc, azi, header)
    c = math.radians(header["conv"])
    rot = np.array([[math.cos(c), math.sin(c), 0.0], [-math.sin(c), math.cos(c), 0.0],
                    [0.0, 0.0, 1.0]])
    ref = rot @ ref @ rot.T
    em = ErrorModel(model, math.radians(header["lat"]), header["b"], math.radians(header["dip"]),
                    math.radians(header["dec"]), c, header["g"])
    got = station_covariance(em, md / FT, np.radians(inc), np.radians(azi)) * FT * FT
    trace = np.trace(ref, axis1=1, axis2=2)[1:, None, None]
    worst = (np.abs(got[1:] - ref[1:]) / trace).max()
    assert worst <= 1e-9, worst
