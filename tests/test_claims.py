"""Claims C1-C6 (docs/paper.md): what holds under physical units, what under the per-a reading.

Each test states the finding and checks it against the measurement (drillctl.claims reads
the runs, time series and analytic checks the reproduce step stored; the thresholds are the
paper's own numbers and the 2 % band of drillctl.metrics).  Independent cross-checks: C3's
verdicts are compared with the exact delay margins of drillctl.stability.attitude, C5's with
the closed-form Hurwitz condition of a cubic.
"""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from drillctl import claims
from drillctl.reproduce import READINGS
from drillctl.stability.kharitonov import (
    PAPER_PARAMETER_INTERVALS,
    kharitonov,
    position_loop_polynomial,
)
from drillctl.stability.routh import routh


@pytest.fixture(scope="module")
def measured(paper_data):
    return {k: f(paper_data) for k, f in claims.CLAIMS.items()}


def test_c1_quasi_bilinear_closer_than_linear(measured):
    c = measured["C1"].reading("physical").measured
    # documented case (30 deg, U = (0.5, 0.5), 600 min): the QB azimuth error is well below
    # the frozen linear model's (a factor > 2 in RMS and in max)
    assert c["qb_rms_rad"] < 0.5 * c["linear_rms_rad"]
    assert c["qb_max_rad"] < 0.5 * c["linear_max_rad"]
    # and over the scanned initial inclinations it holds in the RMS sense every time
    rows = [r for r in c["by_initial_inclination_300min"].values() if "error" not in r]
    assert rows and all(r["qb_closer"] for r in rows)


@pytest.mark.parametrize("reading", READINGS)
def test_c2_qbpi_invariant_pi_not(measured, reading):
    r = measured["C2"].reading(reading)
    assert r.holds, r.summary
    assert r.measured["qbpi"]["spread"] < 1e-9  # the compensator is exact at fixed inclination
    assert r.measured["pi"]["spread"] > 0.1


def test_c3_physical_units_claim_does_not_hold(measured):
    r = measured["C3"].reading("physical")
    assert not r.holds
    pi, qb = r.measured["pi"], r.measured["qbpi"]
    # neither controller is anywhere near the target at 72 min (band: 2 % of 0.015 rad)
    assert qb["azi_error_at_72min_rad"] > 0.015 and qb["inc_error_at_72min_rad"] > 0.003
    assert not (qb["inc_converged"] or qb["azi_converged"])
    # and PI is not destabilised by the delay: delay margins far above 4.5 min
    assert pi["status"] == "ok" and pi["azi_delay_margin_min"] > 2 * 4.5


def test_c3_holds_under_per_a_reading(measured):
    r = measured["C3"].reading("per-a")
    assert r.holds, r.summary
    pi, qb = r.measured["pi"], r.measured["qbpi"]
    assert pi["status"] == "diverged" and pi["azi_oscillations"] >= 1
    assert qb["inc_settling_time_min"] <= 72 and qb["azi_settling_time_min"] <= 72
    # the simulation agrees with the exact delay margins: PI < tau < QBPI
    assert pi["azi_delay_margin_min"] < 4.5 < qb["azi_delay_margin_min"]
    # the price of that reading: a curvature demand far beyond K_dls (saturation off)
    assert pi["max_duty"] > 1.0


def test_c4_hfm_physical_far_from_target(measured):
    r = measured["C4"].reading("physical")
    assert not r.holds
    assert r.measured["tail_error_pct_of_step"] > 100


def test_c4_hfm_per_a_limit_cycle_near_target(measured):
    """Per-a: the HFM reaches the targets but stays in a limit cycle of a few % of the step
    (duty quantised by eqs 11-13), so not within the 2 % band."""
    r = measured["C4"].reading("per-a")
    assert not r.holds
    assert 2.0 < r.measured["tail_error_pct_of_step"] < 15.0


def _cubic_hurwitz(a3, a2, a1, a0):
    """Closed-form Hurwitz condition of a cubic (all coefficients positive, a2 a1 > a3 a0)."""
    return min(a3, a2, a1, a0) > 0 and a2 * a1 > a3 * a0


def _roots_stable(coeffs):
    """Independent verdict from the roots (numpy.roots, companion-matrix eigenvalues)."""
    return bool(np.max(np.real(np.roots(coeffs))) < 0.0)


def test_c5_box_stable_but_paper_proof_fails(measured):
    """C5 as measured, checked against what drillctl's own Kharitonov and Routh code give on
    the paper's intervals, each verdict compared with two independent ones (the cubic's
    closed-form Hurwitz condition and numpy.roots).

    - the claim's derived bounds are eqs (44)-(51) evaluated by hand on the paper's
      intervals (all products of positive intervals: lower*lower, upper*upper);
    - drillctl's Kharitonov P4 on them (pattern u l l u in ascending powers) is the
      polynomial written out by hand, and drillctl's Routh test calls it unstable, as do the
      closed form and its roots: the paper's proof fails;
    - every vertex of the parameter box (position loop, eq 37) is stable by drillctl's Routh
      test, the closed form and numpy.roots alike, and the claim's sampled box maximum of the
      real parts is no smaller than the vertices' (the box contains them) and negative."""
    r = measured["C5"].reading("physical")
    pos, vel = r.measured["position"], r.measured["velocity"]
    assert r.holds and pos["box_stable"] and vel["box_stable"]
    assert pos["kharitonov_printed_bounds"] and not pos["kharitonov_derived_bounds"]
    assert vel["kharitonov_derived_bounds"]

    (ta0, ta1), (vp0, vp1), (vi0, vi1), (kp0, kp1) = (
        PAPER_PARAMETER_INTERVALS[k] for k in ("ta_s", "kvp", "kvi_per_s", "kp_per_s"))
    lower = [ta0, 1 + vp0, vi0 + vp0 * kp0, vi0 * kp0]
    upper = [ta1, 1 + vp1, vi1 + vp1 * kp1, vi1 * kp1]
    assert pos["derived_lower"] == pytest.approx(lower, rel=1e-15)
    assert pos["derived_upper"] == pytest.approx(upper, rel=1e-15)
    assert upper[-1] == pytest.approx(6.0 * 0.42)  # the a0 max the paper misprints as 1.26

    res = kharitonov(lower, upper)
    p4 = [upper[0], lower[1], lower[2], upper[3]]  # a3 a2 a1 a0 = u l l u, from a0 upward
    np.testing.assert_array_equal(res.polynomials["P4"], p4)
    assert not routh(p4).hurwitz
    assert not _cubic_hurwitz(*p4) and not _roots_stable(p4)
    assert res.robustly_stable is False
    for name, poly in res.polynomials.items():  # every verdict of the four agrees
        assert res.routh[name].hurwitz == _cubic_hurwitz(*poly) == _roots_stable(poly), name

    worst = -np.inf
    for ta, vp, vi, kp in product((ta0, ta1), (vp0, vp1), (vi0, vi1), (kp0, kp1)):
        poly = position_loop_polynomial(ta, vp, vi, kp)
        np.testing.assert_array_equal(poly, [ta, 1 + vp, vi + vp * kp, vi * kp])
        assert routh(poly).hurwitz and _cubic_hurwitz(*poly) and _roots_stable(poly)
        worst = max(worst, float(np.max(np.real(np.roots(poly)))))
    # the sampled box includes the vertices: its maximum is at least theirs (to roundoff)
    assert worst - 1e-12 <= pos["box_max_real_part_per_s"] < 0.0


@pytest.mark.parametrize("reading", READINGS)
def test_c6_eq71_stable(measured, reading):
    r = measured["C6"].reading(reading)
    assert r.holds and r.measured["random_max_relative_real_part"] < 0
    assert r.measured["max_real_part_per_min"] < 0


def test_c4_drift_cycle_reading_removes_the_quantisation(measured):
    """servo.cycle_mode = "drift" (bias phase keeps duty x t_cycle, cycle starts drift): the
    per-a limit cycle shrinks by more than 3x and the azimuth converges; physical units stay
    far from the target whatever the cycle reading."""
    per_a = measured["C4"].reading("per-a").measured
    assert per_a["drift_cycle_tail_error_pct_of_step"] < per_a["tail_error_pct_of_step"] / 3
    assert per_a["drift_cycle_azi_converged"]
    phys = measured["C4"].reading("physical").measured
    assert phys["drift_cycle_tail_error_pct_of_step"] > 100
