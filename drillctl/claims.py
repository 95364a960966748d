"""The paper's claims C1-C6 (docs/paper.md, section 5), measured under physical units and under the
normalisation that makes them hold.

Each ``claim_cN(data)`` reads what it needs from the run database, as the reproduce step
stored it (:func:`drillctl.reproduce.read_paper_data`: the paper studies' runs and time
series, and the analytic checks of :mod:`drillctl.checks` in the stability dataset), and
returns a :class:`Claim`: the paper's statement, and per reading what drillctl measured, with
the criterion used and whether the claim holds.  Nothing here simulates.  Two readings of the
attitude gains:

``physical``
    Tables 3/4 literally: plant gain a = V_rop K_dls = 4.654e-3 rad/min at 200 ft/hr and
    8 deg/100ft, integral gains in 1/min.
``per-a``
    the gains per unit of plant gain (``controller.gain_basis = "per-a"``): the loop gain
    a k equals k per minute, the reading under which the paper's figures are consistent
    (docs/paper.md, "The units finding").

Criteria (stated in every result): "converged" is the 2 % settling band of
:mod:`drillctl.metrics` held over the final 10 % of the run; "within T min" means the
settling time is at most T.  Thresholds are the paper's own numbers (72 min, 180 min).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .checks import flags, scalars, select
from .errors import StoreError
from .plain import PlainData
from .reproduce import READINGS, PaperData

__all__ = ["CLAIMS", "HFM_STUDIES", "INVARIANCE_INCS_RAD", "INVARIANCE_LABELS",
           "INVARIANCE_STUDIES", "Claim", "Reading", "all_claims", "invariance_runs",
           "normalised_azimuth"]


@dataclass(frozen=True)
class Reading:
    """What one reading of the parameters gives for a claim."""

    reading: str
    holds: bool
    measured: dict
    summary: str


@dataclass(frozen=True)
class Claim(PlainData):
    """One claim: the paper's statement and what drillctl measured."""

    id: str
    statement: str
    criterion: str
    readings: tuple[Reading, ...]
    notes: tuple[str, ...] = field(default=())

    def reading(self, name: str) -> Reading:
        return next(r for r in self.readings if r.reading == name)


def _minutes(x: float | None) -> str:
    return "not settled" if x is None else f"{x:.3g} min"


def _f(x: float) -> float | None:
    return float(x) if pd.notna(x) and np.isfinite(x) else None


# ------------------------------------------------------------------------------------ C1


def claim_c1(data: PaperData) -> Claim:
    """C1 (Fig 3): the quasi-bilinear azimuth is closer to the nonlinear model than the linear
    one.  Measured on the shipped open-loop study and on other initial inclinations (the
    ``openloop_*`` checks of :mod:`drillctl.checks`)."""
    ck = data.checks
    m = scalars(ck, "openloop_fig3")
    rows = {}
    by = select(ck, "openloop_by_inclination")
    for inc_deg in dict.fromkeys(by["inc0_deg"]):
        case = by[by["inc0_deg"] == inc_deg]
        err = case[case["item"] == "error"]
        if len(err):
            rows[f"{inc_deg:g} deg"] = {"error": str(err["detail"].iloc[0])}
            continue
        v = scalars(case, "openloop_by_inclination")
        rows[f"{inc_deg:g} deg"] = {
            "linear_rms_rad": v["linear_rms_rad"], "qb_rms_rad": v["qb_rms_rad"],
            "qb_closer": flags(case, "openloop_by_inclination")["qb_closer"],
        }
    measured = {
        "case": f"inc0 = {math.degrees(m['inc0_rad']):.3g} deg, azi0 = {m['azi0_rad']:.3g} "
                f"rad, U = ({m['u_inc']:g}, {m['u_azi']:g}), {m['duration_min']:g} min, "
                f"a = {m['plant_gain_per_min']:.4g} rad/min",
        "linear_rms_rad": m["linear_rms_rad"],
        "qb_rms_rad": m["qb_rms_rad"],
        "linear_max_rad": m["linear_max_rad"],
        "qb_max_rad": m["qb_max_rad"],
        "by_initial_inclination_300min": rows,
    }
    holds = flags(ck, "openloop_fig3")["qb_closer"]
    r = Reading(
        "physical", holds, measured,
        f"azimuth RMS difference from the nonlinear model: linear "
        f"{measured['linear_rms_rad']:.3g} rad, quasi-bilinear {measured['qb_rms_rad']:.3g} rad",
    )
    return Claim(
        "C1",
        "The quasi-bilinear azimuth response is closer to the nonlinear model than the linear "
        "one (Fig 3).",
        "RMS over the record grid of the azimuth difference from the nonlinear model",
        (r,),
        ("Open loop: the units finding does not enter (no controller gains); the paper gives "
         "neither the inclination nor the input, the study documents its choice.",),
    )


# ------------------------------------------------------------------------------------ C2

#: The five operating inclinations of Figs 12-13, in the order of the report [rad].
INVARIANCE_INCS_RAD = (math.pi / 2, math.pi / 3, math.pi / 6, math.pi / 9, math.pi / 18)
INVARIANCE_LABELS = ("90 deg = π/2 rad", "60 deg = π/3 rad", "30 deg = π/6 rad",
                     "20 deg = π/9 rad", "10 deg = π/18 rad")
#: The study of Figs 12-13 under each reading.
INVARIANCE_STUDIES = {"physical": "paper-fig12-13-invariance", "per-a": "paper-fig12-13-per-a"}


def invariance_runs(data: PaperData, basis: str, kind: str) -> pd.DataFrame:
    """The runs of C2 for one reading and controller, one per inclination of
    :data:`INVARIANCE_INCS_RAD`, in that order."""
    runs = data[INVARIANCE_STUDIES[basis]].runs
    runs = runs[runs["controller"] == kind].sort_values("inc0_deg", ascending=False)
    inc_rad = np.radians(runs["inc0_deg"].to_numpy(float))
    if (len(inc_rad) != len(INVARIANCE_INCS_RAD)
            or not np.allclose(inc_rad, INVARIANCE_INCS_RAD, rtol=1e-12)):
        raise StoreError(f"{INVARIANCE_STUDIES[basis]}: its {len(inc_rad)} stored {kind} runs "
                         "are not one at each of the five inclinations of Figs 12-13; run "
                         "`drillctl reproduce` again (it sweeps the study into the database)")
    return runs.reset_index(drop=True)


def normalised_azimuth(data: PaperData, basis: str, kind: str) -> pd.DataFrame:
    """(azimuth - initial azimuth) / step of each C2 run: index t_min, one column per
    inclination of :data:`INVARIANCE_INCS_RAD` (NaN where a run stored no record)."""
    study = data[INVARIANCE_STUDIES[basis]]
    runs = invariance_runs(data, basis, kind)
    ts = study.timeseries
    ts = ts[ts["run_id"].isin(runs["run_id"])]
    azi = ts.pivot(index="t_min", columns="run_id", values="azi_rad")[list(runs["run_id"])]
    first = ts[ts["t_min"] == ts["t_min"].min()].iloc[0]
    step = first["azi_target_rad"] - first["azi_rad"]
    out = (azi - first["azi_rad"]) / step
    out.columns = range(len(runs))
    return out


def claim_c2(data: PaperData) -> Claim:
    """C2 (Figs 12-13): QBPI azimuth step responses are the same at every operating
    inclination, PI's are not.  Spread = max over the records and inclinations of the
    difference of the normalised azimuth response from the one at 90 deg; per inclination
    (``by_inclination``) each controller's azimuth settling time and status."""
    readings = []
    for basis in READINGS:
        out: dict = {}
        cases: dict = {label: {} for label in INVARIANCE_LABELS}
        for kind in ("pi", "qbpi"):
            runs = invariance_runs(data, basis, kind)
            d = normalised_azimuth(data, basis, kind).to_numpy(float)
            out[kind] = {"spread": float(np.nanmax(np.abs(d - d[:, :1])))}
            for label, settle, status in zip(INVARIANCE_LABELS, runs["azi_settling_time_min"],
                                             runs["status"], strict=True):
                cases[label][f"{kind}_azi_settling_time_min"] = _f(settle)
                cases[label][f"{kind}_status"] = str(status)
        out["by_inclination"] = cases
        dur = float(runs["duration_min"].iloc[0])
        holds = out["qbpi"]["spread"] < 1e-6 and out["pi"]["spread"] > 0.05
        readings.append(Reading(
            basis, holds, out,
            f"normalised azimuth response spread over the five inclinations: QBPI "
            f"{out['qbpi']['spread']:.2g}, PI {out['pi']['spread']:.2g} (duration {dur:g} min)",
        ))
    return Claim(
        "C2",
        "QBPI azimuth responses to a 0.015 rad step are invariant over operating inclinations "
        "pi/2 ... pi/18; PI's are not (Figs 12-13).",
        "spread < 1e-6 (QBPI) and > 0.05 (PI) of the step-normalised azimuth response",
        tuple(readings),
    )


# ------------------------------------------------------------------------------------ C3


def _at(ts: pd.DataFrame, column: str, t_min: float) -> float | None:
    """|column| at the record t_min (None: no record there, e.g. after a divergence)."""
    hit = ts[np.isclose(ts["t_min"], t_min, rtol=0, atol=1e-9)]
    return _f(abs(float(hit[column].iloc[0]))) if len(hit) else None


def claim_c3(data: PaperData) -> Claim:
    """C3 (Figs 14-16): Table 3 with tau = 4.5 min: PI oscillates and does not converge; QBPI
    converges, errors -> 0 within 72 min."""
    study = data["paper-table3-lfm"]
    readings = []
    for basis in READINGS:
        out = {}
        for k in ("pi", "qbpi"):
            run = study.run(controller=k, gain_basis=basis)
            ts = study.series(run)
            out[k] = {
                "status": str(run["status"]),
                "inc_settling_time_min": _f(run["inc_settling_time_min"]),
                "azi_settling_time_min": _f(run["azi_settling_time_min"]),
                "inc_converged": bool(run["inc_converged"]),
                "azi_converged": bool(run["azi_converged"]),
                "azi_oscillations": int(run["azi_oscillations"]),
                "inc_error_at_72min_rad": _at(ts, "inc_error_rad", 72.0),
                "azi_error_at_72min_rad": _at(ts, "azi_error_rad", 72.0),
                "azi_delay_margin_min": _f(run["azi_delay_margin_min"]),
                "inc_delay_margin_min": _f(run["inc_delay_margin_min"]),
                "max_duty": _f(float(np.nanmax(ts["dls_deg_per_100ft"]))
                               / float(run["kdls_deg_per_100ft"])),
            }
        tau = float(run["delay_min"])
        pi, qb = out["pi"], out["qbpi"]
        qb_ok = (qb["inc_converged"] and qb["azi_converged"]
                 and max(qb["inc_settling_time_min"] or math.inf,
                         qb["azi_settling_time_min"] or math.inf) <= 72.0)
        pi_bad = not (pi["inc_converged"] and pi["azi_converged"]) and pi["azi_oscillations"] > 0
        readings.append(Reading(
            basis, bool(qb_ok and pi_bad), out,
            f"QBPI settling time {_minutes(qb['inc_settling_time_min'])} / "
            f"{_minutes(qb['azi_settling_time_min'])} (inc/azi), PI: {pi['status']}, "
            f"{pi['azi_oscillations']} azimuth oscillations; "
            f"azimuth delay margins PI {pi['azi_delay_margin_min']:.3g} min, QBPI "
            f"{qb['azi_delay_margin_min']:.3g} min vs tau = {tau:.3g} min",
        ))
    return Claim(
        "C3",
        "With tau = 4.5 min, V_tr = 0.5 deg/100ft, V_dr = 1 deg/100ft at 15/15 deg, PI "
        "oscillates and does not converge; QBPI converges, errors -> 0 within 72 min "
        "(Figs 14-16).",
        "QBPI: both channels converged (2 % band) with settling <= 72 min; PI: not converged "
        "and oscillating",
        tuple(readings),
        ("Saturation is off, as in the paper: max_duty is each run's largest curvature "
         "demand U_dls / K_dls, above 1 where it asks more than the tool delivers (the "
         "verdicts say so).",),
    )


# ------------------------------------------------------------------------------------ C4

#: C4's studies: the fixed drilling cycle of eqs (11)-(13), and its drift reading.
HFM_STUDIES = {"fixed": "paper-table4-hfm", "drift": "paper-table4-hfm-drift"}


def _hfm_measure(data: PaperData, cycle: str, basis: str) -> dict:
    study = data[HFM_STUDIES[cycle]]
    run = study.run(controller="qbpi", gain_basis=basis)
    ts = study.series(run)
    t = ts["t_min"].to_numpy(float)
    tail = t >= 0.9 * t[-1]
    e_inc = np.abs(ts["inc_error_rad"].to_numpy(float))
    e_azi = np.abs(ts["azi_error_rad"].to_numpy(float))
    return {
        "status": str(run["status"]),
        "inc_converged": bool(run["inc_converged"]),
        "azi_converged": bool(run["azi_converged"]),
        "inc_settling_time_min": _f(run["inc_settling_time_min"]),
        "azi_settling_time_min": _f(run["azi_settling_time_min"]),
        "inc_final_tail_max_error_rad": float(np.max(e_inc[tail])),
        "azi_final_tail_max_error_rad": float(np.max(e_azi[tail])),
        "tail_error_pct_of_step": 100 * float(max(np.max(e_inc[tail]), np.max(e_azi[tail])))
                                  / 0.015,
    }


def claim_c4(data: PaperData) -> Claim:
    """C4 (Figs 18-19): with the drilling cycle (HFM, Table 4, 70/70 deg) QBPI still converges
    within 180 min."""
    readings = []
    for basis in READINGS:
        out = _hfm_measure(data, "fixed", basis)
        drift = _hfm_measure(data, "drift", basis)
        out.update({f"drift_cycle_{k}": v for k, v in drift.items() if k != "status"})
        holds = out["inc_converged"] and out["azi_converged"]
        readings.append(Reading(
            basis, bool(holds), out,
            f"largest error over the last 18 min: inc {out['inc_final_tail_max_error_rad']:.2g} "
            f"rad, azi {out['azi_final_tail_max_error_rad']:.2g} rad "
            f"({out['tail_error_pct_of_step']:.3g} % of the step)",
        ))
    return Claim(
        "C4",
        "With the drilling cycle (HFM, Table 4, 70/70 deg) QBPI still holds the attitude: errors "
        "-> 0 within 180 min (Figs 18-19).",
        "both channels within the 2 % band over the final 10 % of 180 min",
        tuple(readings),
        ("Eqs (11)-(13) make the neutral phase a whole number of nutation revolutions when the "
         "toolface demand is steady, so with t_cycle = 10 s and 2 pi rad/s the duty takes only "
         "the values 0, 0.1, ..., 1 (docs/hfm.md): the attitude settles into a limit cycle "
         "around the target instead of converging. The other reading of eqs (11)-(13) "
         "(servo.cycle_mode = \"drift\": the bias phase keeps duty x t_cycle and the cycle start "
         "drifts) removes the quantisation: see the drift cycle rows of the measured table.",),
    )


# ------------------------------------------------------------------------------------ C5


def claim_c5(data: PaperData) -> Claim:
    """C5 (Tables 1-2): servo velocity and position loops robustly stable over the stated
    intervals (the servo checks of :mod:`drillctl.checks`)."""
    ck = data.checks
    out = {}
    for loop in ("velocity", "position"):
        kh = {b: flags(ck, "kharitonov", loop=loop, bounds=b)["robustly_stable"]
              for b in ("printed", "derived")}
        bounds = select(ck, "coefficient_bounds", loop=loop, bounds="derived")
        bounds = bounds.sort_values("position")
        box = scalars(ck, "parameter_box", loop=loop)
        out[loop] = {
            "kharitonov_printed_bounds": kh["printed"],
            "kharitonov_derived_bounds": kh["derived"],
            "derived_lower": [float(x) for x in bounds["lower"]],
            "derived_upper": [float(x) for x in bounds["upper"]],
            "box_stable": flags(ck, "parameter_box", loop=loop)["stable"],
            "box_max_real_part_per_s": box["max_real_part_per_s"],
            "kharitonov_scale": box["kharitonov_scale"],
            "box_scale": box["box_scale"],
        }
    holds = all(v["box_stable"] for v in out.values())
    proof = all(v["kharitonov_derived_bounds"] for v in out.values())
    r = Reading(
        "physical", bool(holds), out,
        f"parameter boxes stable (largest real part: velocity "
        f"{out['velocity']['box_max_real_part_per_s']:.3g} /s, position "
        f"{out['position']['box_max_real_part_per_s']:.3g} /s); Kharitonov on the bounds "
        f"derived from the intervals (eqs 44-51): "
        f"{'passes' if proof else 'FAILS for the position loop'}",
    )
    return Claim(
        "C5",
        "The servo velocity and position loops are robustly stable over the stated intervals "
        "(Tables 1-2, Kharitonov).",
        "Hurwitz over the whole parameter box (vertices, edges, 4096 interior points); "
        "Kharitonov on printed and on derived coefficient bounds",
        (r,),
        ("The paper prints a0 in [0.6, 1.26] for the position loop; eq (51) gives "
         "k_vi_max k_p_max = 6 x 0.42 = 2.52. With 2.52, Kharitonov polynomial P4 is unstable, so "
         "the paper's proof does not go through; the claim itself holds, by a small margin.",),
    )


# ------------------------------------------------------------------------------------ C6


def claim_c6(data: PaperData) -> Claim:
    """C6 (eq 71): the delay-free QBPI loop is exponentially stable for all positive gains
    and a: eigenvalues of A for the Table 3 gains in each reading, and on a log-uniform random
    sample of positive (gains, a) (the eq 71 checks of :mod:`drillctl.checks`)."""
    ck = data.checks
    rnd = scalars(ck, "eq71_random_sample")
    n, worst = int(rnd["samples"]), rnd["max_relative_real_part"]
    readings = []
    for basis in READINGS:
        eig = scalars(ck, "eq71_eigenvalues", reading=basis)
        stable = flags(ck, "eq71_eigenvalues", reading=basis)["exponentially_stable"]
        readings.append(Reading(
            basis, bool(stable and worst < 0),
            {"a_per_min": eig["a_per_min"], "max_real_part_per_min": eig["max_real_part_per_min"],
             "random_samples": n, "random_max_relative_real_part": worst},
            f"Table 3 gains, a = {eig['a_per_min']:.4g} /min: largest Re(lambda) = "
            f"{eig['max_real_part_per_min']:.3g} /min; largest Re(lambda)/|lambda| over {n} "
            f"random positive parameter sets: {worst:.3g}",
        ))
    return Claim(
        "C6",
        "The delay-free QBPI loop (eq 71) is exponentially stable for all positive a and gains.",
        "all eigenvalues of A in the open left half plane",
        tuple(readings),
        ("Analytically: A is block diagonal with blocks whose characteristic polynomials are "
         "s^2 + k_p a s + k_i a, Hurwitz for positive coefficients. With a delay it is not: "
         "see the delay margins of C3.",),
    )


CLAIMS = {"C1": claim_c1, "C2": claim_c2, "C3": claim_c3, "C4": claim_c4, "C5": claim_c5,
          "C6": claim_c6}


def all_claims(data: PaperData) -> list[Claim]:
    """Every claim, from what the reproduce step stored."""
    return [f(data) for f in CLAIMS.values()]
