"""The paper's analytic checks as rows of the ``stability/`` dataset, and reading them back.

What the paper reproduction (:mod:`drillctl.claims`) shows but is not a study run is computed
once, by ``drillctl reproduce`` (:mod:`drillctl.reproduce`), as rows in the columns of
:data:`drillctl.schema.STABILITY`, and read back from the database for the report:

``openloop_fig3``, ``openloop_response``, ``openloop_by_inclination`` (claim C1)
    The Fig 3 comparison of the nonlinear (eqs 2-3), linear (eqs 4-5) and quasi-bilinear
    (eq 8) models (:func:`drillctl.models.openloop.run_openloop`): the case and the azimuth
    RMS / max differences, the responses on the record grid (``t_min``, ``position``), and
    the same comparison over 300 min from other initial inclinations (``inc0_deg``).
``servo_interval``, ``kharitonov``, ``coefficient_bounds``, ``kharitonov_polynomial``,
``routh``, ``routh_first_column``, ``parameter_box``, ``parameter_box_worst_point``,
``hurwitz_margin_vertex`` (claim C5)
    The servo loops over the intervals of Sections 4.1-4.2 (Tables 1-2): Kharitonov and
    Routh on the printed and the derived coefficient bounds (``bounds``), the parameter box
    itself, and the position loop's Hurwitz margin a2 a1 - a3 a0 (eq 37) at the 16 vertices.
``eq71_eigenvalues``, ``eq71_random_sample`` (claim C6)
    The eigenvalues of eq (71) for the Table 3 gains under each reading (``reading``), and
    a log-uniform random sample of positive (gains, a), each set scaled by its largest
    modulus.

A scalar row has ``position = -1``; a flag is stored as its ``verdict`` (``yes`` / ``no``)
with a NaN value.  :func:`scalars`, :func:`flags` and :func:`vector` read them back.
"""

from __future__ import annotations

import dataclasses as dc
import math
from collections.abc import Iterable, Mapping

import numpy as np
import pandas as pd

from .scenario import Scenario
from .schema import STABILITY

__all__ = ["CHECK_ANALYSES", "OPENLOOP_INCS_DEG", "RANDOM_EQ71",
           "analytic_checks", "check_units", "flags", "scalars", "select", "vector"]

#: Initial inclinations of C1's 300 min comparison [deg] (52.9 deg: the exact x3 rate).
OPENLOOP_INCS_DEG = (10, 30, 52.9, 80, 120, 150)
OPENLOOP_SWEEP_MIN = 300.0
#: C6's random sample: (sets, seed); each of the 5 parameters log-uniform in 1e-4 ... 1e2.
RANDOM_EQ71 = (300, 6)

_KEY_UNITS = {"_per_min": "1/min", "_per_s": "1/s", "_min": "min", "_rad": "rad"}


def _unit(key: str) -> str:
    return next((u for s, u in _KEY_UNITS.items() if key.endswith(s)), "")


def _row(analysis: str, item: str = "", value: float = math.nan, *, unit: str | None = None,
         position: int = -1, **cols) -> dict:
    row = {"analysis": analysis, "item": item, "value": float(value), "position": position,
           "unit": _unit(item) if unit is None else unit}
    row.update(cols)
    return row


def _scalar_rows(analysis: str, values: Mapping[str, object],
                 units: Mapping[str, str] | None = None, **cols) -> list[dict]:
    """One row per entry: a number in ``value`` (unit from ``units``, else from the key's
    suffix), a flag as verdict ``yes`` / ``no``."""
    units = units or {}
    out = []
    for k, v in values.items():
        if isinstance(v, bool | np.bool_):
            out.append(_row(analysis, k, unit="", verdict="yes" if v else "no", **cols))
        else:
            out.append(_row(analysis, k, float(v), unit=units.get(k), **cols))
    return out


# ----------------------------------------------------------------------------- C1


def _openloop_rows(base: Scenario) -> list[dict]:
    from .models.openloop import MODEL_NAMES, run_openloop

    res = run_openloop(base)
    rows = _scalar_rows("openloop_fig3", {
        "inc0_rad": res.inc0_rad, "azi0_rad": res.azi0_rad, "u_inc": res.u_inc,
        "u_azi": res.u_azi, "duration_min": float(res.t_min[-1]),
        "plant_gain_per_min": res.plant_gain_per_min,
        "linear_rms_rad": res.azi_rms_diff_rad["linear"],
        "qb_rms_rad": res.azi_rms_diff_rad["quasi-bilinear"],
        "linear_max_rad": res.azi_max_diff_rad["linear"],
        "qb_max_rad": res.azi_max_diff_rad["quasi-bilinear"],
        "qb_closer": bool(res.qb_closer)},
        {"plant_gain_per_min": "rad/min"}, loop="openloop")  # a = V_rop K_dls
    for name in MODEL_NAMES:
        for loop, series in (("inclination", res.inc_rad[name]), ("azimuth", res.azi_rad[name])):
            rows += [_row("openloop_response", name, v, unit="rad", position=k, loop=loop,
                          t_min=float(t))
                     for k, (t, v) in enumerate(zip(res.t_min, series, strict=True))]
    for inc_deg in OPENLOOP_INCS_DEG:
        s = dc.replace(base, initial=dc.replace(base.initial, inc_rad=math.radians(inc_deg)),
                       solver=dc.replace(base.solver, duration_min=OPENLOOP_SWEEP_MIN))
        try:
            r = run_openloop(s)
        except Exception as exc:  # noqa: BLE001 - a path into the singularity is a result
            rows.append(_row("openloop_by_inclination", "error", unit="", loop="openloop",
                             inc0_deg=float(inc_deg), detail=str(exc)))
            continue
        rows += _scalar_rows("openloop_by_inclination", {
            "linear_rms_rad": r.azi_rms_diff_rad["linear"],
            "qb_rms_rad": r.azi_rms_diff_rad["quasi-bilinear"],
            "qb_closer": bool(r.qb_closer)}, loop="openloop", inc0_deg=float(inc_deg))
    return rows


# ----------------------------------------------------------------------------- C5


def _kharitonov_rows(loop: str, which: str, kh) -> list[dict]:
    common = {"loop": loop, "controller": "servo", "bounds": which}
    rows = [_row("kharitonov", "robustly_stable", unit="",
                 verdict="yes" if kh.robustly_stable else "no", **common)]
    rows += [_row("coefficient_bounds", f"a{kh.lower.size - 1 - j}", unit="", position=j,
                  lower=float(lo), upper=float(hi), **common)
             for j, (lo, hi) in enumerate(zip(kh.lower, kh.upper, strict=True))]
    for name, poly in kh.polynomials.items():
        rt = kh.routh[name]
        rows += [_row("kharitonov_polynomial", name, c, unit="", position=j, **common)
                 for j, c in enumerate(poly)]
        rows += [_row("routh_first_column", name, c, unit="", position=j, **common)
                 for j, c in enumerate(rt.first_column)]
        rows.append(_row("routh", name, int(rt.n_rhp), unit="", verdict="stable"
                         if rt.n_rhp == 0 and rt.n_imag == 0 else "unstable", **common))
    return rows


def _servo_rows() -> list[dict]:
    from .stability.analysis import servo_interval_report
    from .stability.kharitonov import PAPER_PARAMETER_INTERVALS, position_loop_polynomial

    rep = servo_interval_report(PAPER_PARAMETER_INTERVALS)
    rows = [_row("servo_interval", k, unit={"ta_s": "s", "kvp": ""}.get(k, "1/s"),
                 loop="servo", controller="servo", lower=float(lo), upper=float(hi))
            for k, (lo, hi) in rep.intervals.items()]
    for loop in (rep.velocity, rep.position):
        rows += _kharitonov_rows(loop.loop, "printed", loop.kharitonov_printed)
        rows += _kharitonov_rows(loop.loop, "derived", loop.kharitonov)
        b, c = loop.box, loop.conservatism
        rows += _scalar_rows("parameter_box", {
            "stable": bool(b.stable), "max_real_part_per_s": b.max_real_part_per_s,
            "n_vertices": b.n_vertices, "n_edge_points": b.n_edge_points,
            "n_interior": b.n_interior, "kharitonov_scale": c.kharitonov_scale,
            "box_scale": c.box_scale}, loop=loop.loop, controller="servo")
        rows += [_row("parameter_box_worst_point", k, v, unit="", loop=loop.loop,
                      controller="servo") for k, v in b.worst_point.items()]
    names = ("ta_s", "kvp", "kvi_per_s", "kp_per_s")
    box = rep.intervals
    corners = np.array([[box[n][(i >> (3 - j)) & 1] for j, n in enumerate(names)]
                        for i in range(16)])
    polys = position_loop_polynomial(*corners.T)
    margin = polys[:, 1] * polys[:, 2] - polys[:, 0] * polys[:, 3]
    rows += [_row("hurwitz_margin_vertex", "".join("−+"[(i >> (3 - j)) & 1] for j in range(4)),
                  m, unit="1/s^3", position=i, loop="position", controller="servo")
             for i, m in enumerate(margin)]
    return rows


# ----------------------------------------------------------------------------- C6


def _eq71_rows(scenarios: Mapping[str, Scenario]) -> list[dict]:
    from .stability.analysis import eigen_report, qbpi_eigenvalues

    rows = []
    for reading, s in scenarios.items():
        eig = eigen_report(s)
        common = {"loop": "attitude", "controller": "qbpi", "reading": reading}
        rows += _scalar_rows("eq71_eigenvalues", {
            "a_per_min": eig.a_per_min, "max_real_part_per_min": eig.max_real_part_per_min,
            "exponentially_stable": bool(eig.exponentially_stable)}, **common)
        rows += [_row("eq71_eigenvalues", "eigenvalue", re, unit="1/min", position=j,
                      value_im=im, **common)
                 for j, (re, im) in enumerate(zip(eig.eigenvalues_re, eig.eigenvalues_im,
                                                  strict=True))]
    n, seed = RANDOM_EQ71
    rng = np.random.default_rng(seed)
    worst = -math.inf
    pts = []
    for _ in range(n):
        kpi, kii, kpa, kia, a = 10 ** rng.uniform(-4, 2, size=5)
        ev = qbpi_eigenvalues(kpi, kii, kpa, kia, a)
        worst = max(worst, float(np.max(np.real(ev)) / max(1e-300, np.max(np.abs(ev)))))
        pts.append(ev / np.max(np.abs(ev)))
    common = {"loop": "attitude", "controller": "qbpi"}
    rows += _scalar_rows("eq71_random_sample", {
        "samples": n, "seed": seed, "max_relative_real_part": worst}, **common)
    rows += [_row("eq71_random_sample", "scaled_eigenvalue", z.real, unit="",
                  position=j, value_im=float(z.imag), **common)
             for j, z in enumerate(np.concatenate(pts))]
    return rows


#: The analyses :func:`analytic_checks` writes (the rows ``drillctl reproduce`` replaces).
CHECK_ANALYSES = ("openloop_fig3", "openloop_response", "openloop_by_inclination",
                  "servo_interval", "kharitonov", "coefficient_bounds", "kharitonov_polynomial",
                  "routh", "routh_first_column", "parameter_box", "parameter_box_worst_point",
                  "hurwitz_margin_vertex", "eq71_eigenvalues",
                  "eq71_random_sample")

_COLUMNS = [c.name for c in STABILITY]
_TEXT = {c.name for c in STABILITY if c.dtype in ("string", "large_string")}


def analytic_checks(openloop: Scenario, eq71: Mapping[str, Scenario]) -> pd.DataFrame:
    """Every analytic check of the reproduction as stability rows (module docstring).

    Parameters
    ----------
    openloop : Scenario
        The Fig 3 case (``paper-fig3-openloop``).
    eq71 : mapping of str to Scenario
        Reading name -> the QBPI scenario whose gains and ``a`` eq (71) takes (Table 3).

    Returns
    -------
    DataFrame
        The columns of :data:`drillctl.schema.STABILITY`, text columns ``""`` where a row
        has nothing to say.
    """
    rows = _openloop_rows(openloop) + _servo_rows() + _eq71_rows(eq71)
    df = pd.DataFrame(rows, columns=_COLUMNS)
    for c in _TEXT:
        df[c] = df[c].astype(object).where(df[c].notna(), "").astype(str)
    return df.astype({"position": "int64"})


def check_units() -> dict[str, str]:
    """Column -> unit of the stability columns (what :func:`analytic_checks` fills)."""
    return {c.name: c.unit for c in STABILITY}


# ----------------------------------------------------------------------------- reading


def select(frame: pd.DataFrame, analysis: str, **match) -> pd.DataFrame:
    """The rows of one analysis whose columns equal ``match`` (e.g. ``reading="per-a"``)."""
    keep = frame["analysis"] == analysis
    for k, v in match.items():
        keep &= frame[k] == v
    return frame[keep]


def scalars(frame: pd.DataFrame, analysis: str, items: Iterable[str] | None = None,
            **match) -> dict[str, float]:
    """Item -> value of the scalar rows (``position == -1``) of an analysis."""
    rows = select(frame, analysis, **match)
    rows = rows[rows["position"] == -1]
    out = {str(i): float(v) for i, v in zip(rows["item"], rows["value"], strict=True)}
    return out if items is None else {k: out[k] for k in items}


def flags(frame: pd.DataFrame, analysis: str, **match) -> dict[str, bool]:
    """Item -> flag of the rows of an analysis whose verdict is ``yes`` / ``no``."""
    rows = select(frame, analysis, **match)
    rows = rows[rows["verdict"].isin(("yes", "no"))]
    return {str(i): v == "yes" for i, v in zip(rows["item"], rows["verdict"], strict=True)}


def vector(frame: pd.DataFrame, analysis: str, item: str, column: str = "value",
           **match) -> np.ndarray:
    """The values of one element's vector rows (``position >= 0``), in position order."""
    rows = select(frame, analysis, item=item, **match)
    rows = rows[rows["position"] >= 0].sort_values("position")
    return rows[column].to_numpy(float)
