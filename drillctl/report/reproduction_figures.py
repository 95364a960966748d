"""The figures of the paper reproduction report, one set per claim C1-C6.

The figures draw what the reproduce step stored (:func:`drillctl.reproduce.read_paper_data`):
the paper studies' time series and the analytic checks of :mod:`drillctl.checks` in the
stability dataset; nothing here simulates or analyses:

* C1: azimuth of the nonlinear, linear and quasi-bilinear models (eqs 2-3, 4-5, 8) for
  ``paper-fig3-openloop`` and their difference from the nonlinear model;
* C2: the step-normalised azimuth response at the five inclinations pi/2 ... pi/18, PI and
  QBPI side by side, both readings;
* C3: inclination and azimuth errors of Table 3 (first 400 min), both readings, with the
  72 min mark, the 2 % band of :mod:`drillctl.metrics` and the exact delay margins;
* C4: the HFM (Table 4) errors over 180 min, both readings, and a zoom on the last 30 min;
* C5: Kharitonov tables and the Hurwitz margin a2 a1 - a3 a0 of the position loop (eq 37)
  over the 16 vertices of the parameter box and for the Kharitonov polynomials;
* C6: the eigenvalues of eq (71) for the Table 3 gains under both readings, and a random
  sample of positive parameters (normalised eigenvalues).

Angles in the figures are in radians, as in the paper's figures and in ``measured``.

:func:`claim_figures` gives the figures of one claim's section, and the tables that come
from the same computations (the Kharitonov tables of C5, the eigenvalues of C6).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from ..checks import flags, scalars, select, vector
from ..claims import INVARIANCE_INCS_RAD, INVARIANCE_LABELS, normalised_azimuth
from ..metrics import BAND_FRACTION
from ..models.openloop import MODEL_NAMES
from ..reproduce import READINGS
from ..run_status import OK
from .figures import CONTROLLER_COLORS, CONTROLLER_LABELS, new_figure
from .html import Plot, Table
from .reproduction_verdicts import HOLDS, NOT_HOLDS, READING_TITLES, unit_of_key

__all__ = ["claim_figures"]

#: Colours of the three open-loop models of Fig 3 (not controllers).
MODEL_COLORS = {"nonlinear": "black", "linear": "#009E73", "quasi-bilinear": "#CC79A7"}
#: The azimuth / inclination step of the paper's closed-loop studies [rad].
STEP_RAD = 0.015
C3_WINDOW_MIN = 400.0
C3_DEADLINE_MIN = 72.0
C4_DEADLINE_MIN = 180.0
C4_TAIL_MIN = 30.0


def _band(ax, b: float) -> None:
    ax.axhspan(-b, b, color="0.55", alpha=0.25, lw=0, label=f"2 % band (±{b:.1e} rad)")
    ax.axhline(0.0, color="0.3", lw=0.6)


# ----------------------------------------------------------------------------- C1


def _fig_c1(claim, data) -> list[Plot]:
    ck = data.checks
    case = scalars(ck, "openloop_fig3")
    t = vector(ck, "openloop_response", "nonlinear", "t_min", loop="azimuth")
    azi = {n: vector(ck, "openloop_response", n, loop="azimuth") for n in MODEL_NAMES}
    inc = {n: vector(ck, "openloop_response", n, loop="inclination") for n in MODEL_NAMES}
    rms = {"linear": case["linear_rms_rad"], "quasi-bilinear": case["qb_rms_rad"]}
    fig, axes = new_figure(1, 3, width_in=13.0, height_in=3.8)
    ax_azi, ax_inc, ax_d = axes[0]
    for name in MODEL_NAMES:
        ax_azi.plot(t, azi[name], color=MODEL_COLORS[name], lw=1.6,
                    ls="-" if name == "nonlinear" else "--", label=name)
        ax_inc.plot(t, inc[name], color=MODEL_COLORS[name], lw=1.6,
                    ls="-" if name == "nonlinear" else "--", label=name)
    for name in MODEL_NAMES[1:]:
        ax_d.plot(t, azi[name] - azi["nonlinear"], color=MODEL_COLORS[name], lw=1.6,
                  label=f"{name} (RMS {rms[name]:.3g} rad)")
    ax_d.axhline(0.0, color="black", lw=0.8)
    for ax, title, ylab in ((ax_azi, "Azimuth", "azimuth θ_azi [rad]"),
                            (ax_inc, "Inclination", "inclination θ_inc [rad]"),
                            (ax_d, "Azimuth difference from the nonlinear model",
                             "θ_azi,model − θ_azi,nonlinear [rad]")):
        ax.set_title(title)
        ax.set_xlabel("time [min]")
        ax.set_ylabel(ylab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Fig 3 reproduction (open loop): θ_inc(0) = {case['inc0_rad']:.3g} rad "
                 f"({math.degrees(case['inc0_rad']):.3g}°), θ_azi(0) = "
                 f"{case['azi0_rad']:.3g} rad, U_inc = {case['u_inc']:g}, "
                 f"U_azi = {case['u_azi']:g}, a = {case['plant_gain_per_min']:.4g} rad/min")
    return [Plot(fig, caption="C1: the three models of Fig 3 under constant virtual controls "
                              "(left, middle) and the azimuth error of the linear and "
                              "quasi-bilinear models relative to the nonlinear one (right).")]


# ----------------------------------------------------------------------------- C2


def _fig_c2(claim, data) -> list[Plot]:
    readings = [r.reading for r in claim.readings]
    fig, axes = new_figure(len(readings), 2, width_in=12.0, height_in=3.6 * len(readings),
                           sharey="row")
    widths = np.linspace(3.2, 1.0, len(INVARIANCE_INCS_RAD))
    styles = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)))
    for row, basis in enumerate(readings):
        spreads = claim.reading(basis).measured
        for col, kind in enumerate(("pi", "qbpi")):
            d = normalised_azimuth(data, basis, kind)
            ax = axes[row, col]
            for i, lab in enumerate(INVARIANCE_LABELS):
                ax.plot(d.index, d[i], color=CONTROLLER_COLORS[kind], lw=widths[i],
                        ls=styles[i], alpha=0.9, label=f"θ_inc = {lab}")
            ax.axhline(1.0, color="0.3", lw=0.7, ls=":")
            ax.set_title(f"{CONTROLLER_LABELS[kind]}, {READING_TITLES[basis]} — spread "
                         f"{spreads[kind]['spread']:.2g} of the step",
                         color=CONTROLLER_COLORS[kind])
            ax.set_xlabel("time [min]")
            ax.set_ylabel("Δθ_azi / 0.015 rad [-]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="x-small", loc="lower right", ncols=1)
    fig.suptitle("Figs 12-13 reproduction: azimuth response to a 0.015 rad step at five "
                 "operating inclinations (QBPI curves coincide)")
    return [Plot(fig, caption="C2: step-normalised azimuth response; left PI, right QBPI; top "
                              "physical units (6000 min), bottom per-a reading (200 min). The "
                              "five QBPI curves lie on top of each other.")]


# ----------------------------------------------------------------------------- C3


def _fig_c3(claim, data) -> list[Plot]:
    study = data["paper-table3-lfm"]
    readings = [r.reading for r in claim.readings]
    band = BAND_FRACTION * STEP_RAD
    fig, axes = new_figure(len(readings), 2, width_in=12.5, height_in=3.9 * len(readings))
    for row, basis in enumerate(readings):
        m = claim.reading(basis).measured
        runs = {k: study.run(controller=k, gain_basis=basis) for k in ("pi", "qbpi")}
        tau = float(runs["qbpi"]["delay_min"])
        ts = {k: study.series(r) for k, r in runs.items()}
        ts = {k: v[v["t_min"] <= C3_WINDOW_MIN] for k, v in ts.items()}
        for col, ch in enumerate(("inclination", "azimuth")):
            ax = axes[row, col]
            short = "inc" if ch == "inclination" else "azi"
            errs = {k: v[f"{short}_error_rad"].to_numpy(float) for k, v in ts.items()}
            for k, e in errs.items():
                lab = CONTROLLER_LABELS[k] + (" (diverges)" if m[k]["status"] != OK else "")
                ax.plot(ts[k]["t_min"], e, color=CONTROLLER_COLORS[k],
                        lw=3.2 if k == "pi" else 1.4,
                        label=lab, zorder=2 if k == "pi" else 3)
            _band(ax, band)
            ax.axvline(C3_DEADLINE_MIN, color="black", ls="--", lw=1.0, label="72 min")
            # clip a diverging PI to the QBPI's scale so the converging response stays legible
            qb = np.nanmax(np.abs(errs["qbpi"]))
            lim = 1.25 * max(qb, np.nanmax(np.abs(errs["pi"])) if m["pi"]["status"] == OK
                             else qb)
            ax.set_ylim(-lim, lim)
            ax.set_xlim(0.0, C3_WINDOW_MIN)
            ax.set_title(f"{ch.capitalize()} error, {READING_TITLES[basis]}")
            ax.set_xlabel("time [min]")
            ax.set_ylabel(f"r_{short} − θ_{short} [rad]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="x-small", loc="upper right")
            ax.text(0.02, 0.04,
                    f"delay margin ({ch}): PI {m['pi'][f'{short}_delay_margin_min']:.3g} min, "
                    f"QBPI {m['qbpi'][f'{short}_delay_margin_min']:.3g} min;  τ = {tau:.3g} min",
                    transform=ax.transAxes, fontsize="small",
                    bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.7"})
    fig.suptitle("Figs 14-16 reproduction (Table 3, 15°/15° = 0.262/0.262 rad, τ = 4.5 min, "
                 "V_tr = 0.5°/100 ft, V_dr = 1°/100 ft)")
    return [Plot(fig, caption="C3: attitude errors of PI and QBPI; top physical units, bottom "
                              "per-a reading. Dashed: the paper's 72 min; grey: the 2 % band "
                              "(3e-4 rad). A diverging PI leaves the axes, which are scaled to "
                              "the QBPI response. The inclination loop (eq 67) is the same for "
                              "both controllers: where the curves coincide, the wide PI line "
                              "shows under the QBPI one until the PI run diverges.")]


# ----------------------------------------------------------------------------- C4


def _fig_c4(claim, data) -> list[Plot]:
    study = data["paper-table4-hfm"]
    readings = [r.reading for r in claim.readings]
    band = BAND_FRACTION * STEP_RAD
    color = CONTROLLER_COLORS["qbpi"]
    fig, axes = new_figure(len(readings), 2, width_in=12.5, height_in=3.8 * len(readings))
    for row, basis in enumerate(readings):
        ts = study.series(study.run(controller="qbpi", gain_basis=basis))
        t = ts["t_min"].to_numpy(float)
        e = {"inclination": ts["inc_error_rad"].to_numpy(float),
             "azimuth": ts["azi_error_rad"].to_numpy(float)}
        for col in (0, 1):
            ax = axes[row, col]
            for (ch, err), ls in zip(e.items(), ("-", "--"), strict=True):
                ax.plot(t, err, color=color, ls=ls, lw=1.5 if ls == "-" else 1.3,
                        label=f"QBPI {ch} error")
            _band(ax, band)
            ax.set_xlabel("time [min]")
            ax.set_ylabel("r − θ [rad]")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.axvline(C4_DEADLINE_MIN, color="black", ls="--", lw=1.0, label="180 min")
                ax.axvspan(C4_DEADLINE_MIN - C4_TAIL_MIN, C4_DEADLINE_MIN, color="#FFE9A8",
                           alpha=0.6, lw=0, label="zoomed at right")
                ax.set_title(f"HFM errors, {READING_TITLES[basis]}")
            else:
                tail = t >= t[-1] - C4_TAIL_MIN
                ax.set_xlim(t[-1] - C4_TAIL_MIN, t[-1])
                lim = 1.3 * max(band, *(np.nanmax(np.abs(v[tail])) for v in e.values()))
                ax.set_ylim(-lim, lim)
                ax.set_title(f"Last {C4_TAIL_MIN:g} min (zoom), {READING_TITLES[basis]}")
            ax.legend(fontsize="x-small", loc="upper right")
    fig.suptitle("Figs 18-19 reproduction: QBPI with the drilling cycle and toolface servo "
                 "(HFM, Table 4, 70°/70° = 1.222/1.222 rad, τ = 4.5 min)")
    return [Plot(fig, caption="C4: HFM attitude errors (solid inclination, dashed azimuth); top "
                              "physical units, bottom per-a reading; right: the last 30 min "
                              "with the 2 % band (3e-4 rad), where the per-a limit cycle "
                              "shows.")]


# ----------------------------------------------------------------------------- C5


def _coef_names(n: int) -> list[str]:
    return [f"a{n - 1 - i}" for i in range(n)]


def _polynomials(ck, loop: str, bounds: str) -> dict[str, np.ndarray]:
    """Kharitonov polynomial name -> coefficients (highest power first), in stored order."""
    rows = select(ck, "kharitonov_polynomial", loop=loop, bounds=bounds)
    return {p: vector(ck, "kharitonov_polynomial", p, loop=loop, bounds=bounds)
            for p in dict.fromkeys(rows["item"])}


def _tables_c5(ck) -> list[Table]:
    iv = select(ck, "servo_interval")
    tabs = [Table(pd.DataFrame([{"parameter": k, "lower": lo, "upper": hi,
                                 "unit": unit_of_key(k) or "-"}
                                for k, lo, hi in zip(iv["item"], iv["lower"], iv["upper"],
                                                     strict=True)]).astype(object),
                  caption="Servo parameter intervals (Sections 4.1-4.2)",
                  table_id="c5-intervals")]
    for loop in ("velocity", "position"):
        b = {w: select(ck, "coefficient_bounds", loop=loop, bounds=w).sort_values("position")
             for w in ("printed", "derived")}
        names = _coef_names(len(b["derived"]))
        rows = [{"coefficient": c,
                 "printed lower": b["printed"]["lower"].iloc[j],
                 "printed upper": b["printed"]["upper"].iloc[j],
                 "derived lower": b["derived"]["lower"].iloc[j],
                 "derived upper": b["derived"]["upper"].iloc[j]}
                for j, c in enumerate(names)]
        eq = "eqs 26-31" if loop == "velocity" else "eqs 44-51"
        tabs.append(Table(pd.DataFrame(rows).astype(object),
                          caption=f"{loop.capitalize()} loop: coefficient bounds printed "
                                  f"in the paper vs derived from the intervals ({eq})",
                          table_id=f"c5-bounds-{loop}"))
        rows = []
        for which in ("printed", "derived"):
            routh = select(ck, "routh", loop=loop, bounds=which).set_index("item")
            for p, poly in _polynomials(ck, loop, which).items():
                first = vector(ck, "routh_first_column", p, loop=loop, bounds=which)
                row = {"bounds": which, "polynomial": p}
                row.update({c: float(v) for c, v in zip(names, poly, strict=True)})
                row["Routh first column"] = ", ".join(f"{v:.4g}" for v in first)
                row["RHP roots"] = int(routh.loc[p, "value"])
                row["Hurwitz"] = HOLDS if routh.loc[p, "verdict"] == "stable" else NOT_HOLDS
                rows.append(row)
        tabs.append(Table(pd.DataFrame(rows).astype(object),
                          caption=f"{loop.capitalize()} loop: Kharitonov polynomials "
                                  f"(highest power first) and Routh tests",
                          table_id=f"c5-kharitonov-{loop}"))
    rows = []
    for loop in ("velocity", "position"):
        b = scalars(ck, "parameter_box", loop=loop)
        worst = scalars(ck, "parameter_box_worst_point", loop=loop)
        rows.append({"loop": loop, "vertices": int(b["n_vertices"]),
                     "edge points": int(b["n_edge_points"]),
                     "interior points": int(b["n_interior"]),
                     "max real part [1/s]": b["max_real_part_per_s"],
                     "worst point": ", ".join(f"{k} = {v:.4g}" for k, v in worst.items()),
                     "box stable": HOLDS if flags(ck, "parameter_box", loop=loop)["stable"]
                     else NOT_HOLDS})
    tabs.append(Table(pd.DataFrame(rows).astype(object),
                      caption="The parameter box itself (beyond the paper)", table_id="c5-box"))
    return tabs


def _fig_c5(ck) -> list[Plot]:
    vertices = select(ck, "hurwitz_margin_vertex", loop="position").sort_values("position")
    margin = vertices["value"].to_numpy(float)
    fig, axes = new_figure(1, 2, width_in=13.0, height_in=4.2,
                           gridspec_kw={"width_ratios": (3, 1.3)})
    ax = axes[0, 0]
    colors = np.where(margin > 0, "#0072B2", "#CC0000")
    ax.bar(np.arange(len(margin)), margin, color=colors)
    ax.set_xticks(np.arange(len(margin)), list(vertices["item"]), fontsize="small")
    ax.set_xlabel("vertex: T_a, k_vp, k_vi, k_p at lower (−) / upper (+) bound")
    ax.set_ylabel("a2 a1 − a3 a0 [1/s³]")
    ax.set_title(f"Position loop (eq 37) at the 16 box vertices: smallest margin "
                 f"{margin.min():.3g}")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.grid(alpha=0.3, axis="y")
    ax2 = axes[0, 1]
    labels, vals, cols = [], [], []
    for which, c in (("printed", "#999999"), ("derived", "#444444")):
        for p, poly in _polynomials(ck, "position", which).items():
            labels.append(f"{p}\n{which}")
            v = poly[1] * poly[2] - poly[0] * poly[3]
            vals.append(v)
            cols.append(c if v > 0 else "#CC0000")
    ax2.bar(np.arange(len(vals)), vals, color=cols)
    ax2.set_xticks(np.arange(len(vals)), labels, fontsize="x-small")
    ax2.axhline(0.0, color="black", lw=0.8)
    ax2.set_ylabel("a2 a1 − a3 a0 [1/s³]")
    ax2.set_title("Kharitonov polynomials (red: not Hurwitz)", fontsize="medium")
    ax2.grid(alpha=0.3, axis="y")
    fig.suptitle("Hurwitz condition of the cubic a3 s³ + a2 s² + a1 s + a0 (all a_i > 0 and "
                 "a2 a1 > a3 a0)")
    return [Plot(fig, caption="C5: the position loop's Hurwitz margin over the box vertices "
                              "(left) and for the four Kharitonov polynomials of the printed and "
                              "the derived coefficient bounds (right). Positive: stable.")]


# ----------------------------------------------------------------------------- C6


def _fig_c6(claim, data) -> tuple[list[Plot], list[Table]]:
    ck = data.checks
    fig, axes = new_figure(1, 3, width_in=13.5, height_in=4.0)
    rows = []
    color = CONTROLLER_COLORS["qbpi"]
    for ax, basis in zip(axes[0][:2], READINGS, strict=True):
        a_per_min = scalars(ck, "eq71_eigenvalues", reading=basis)["a_per_min"]
        re = vector(ck, "eq71_eigenvalues", "eigenvalue", reading=basis)
        im = vector(ck, "eq71_eigenvalues", "eigenvalue", "value_im", reading=basis)
        ax.scatter(re, im, color=color, s=50, zorder=3, label="eigenvalues of A (eq 71)")
        ax.axvline(0.0, color="black", lw=0.8)
        ax.axhline(0.0, color="0.5", lw=0.6)
        lim = 1.25 * max(np.max(np.abs(re)), np.max(np.abs(im)))
        ax.set_xlim(-lim, 0.3 * lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel("Re λ [1/min]")
        ax.set_ylabel("Im λ [1/min]")
        ax.set_title(f"Table 3 gains, {READING_TITLES[basis]} (a = {a_per_min:.4g} /min)",
                     fontsize="medium")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper left")
        zeta = -re / np.hypot(re, im)
        ax.text(0.97, 0.5, "Re λ = " + ", ".join(f"{v:.3g}" for v in sorted(set(re))) +
                f" /min\nζ = {zeta.min():.2g} … {zeta.max():.2g}", transform=ax.transAxes,
                fontsize="small", ha="right", va="center",
                bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.7"})
        for j, (x, y) in enumerate(zip(re, im, strict=True)):
            rows.append({"reading": READING_TITLES[basis], "a [1/min]": a_per_min,
                         "eigenvalue": j + 1, "Re [1/min]": x, "Im [1/min]": y})
    m = claim.reading("physical").measured
    pts_re = vector(ck, "eq71_random_sample", "scaled_eigenvalue")
    pts_im = vector(ck, "eq71_random_sample", "scaled_eigenvalue", "value_im")
    ax = axes[0, 2]
    th = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8)
    ax.scatter(pts_re, pts_im, s=6, color=color, alpha=0.5)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(-1.1, 1.1)
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlabel("Re λ / max|λ| [-]")
    ax.set_ylabel("Im λ / max|λ| [-]")
    ax.set_title(f"{m['random_samples']} random positive sets in 10⁻⁴…10²\n"
                 f"max Re λ/|λ| = {m['random_max_relative_real_part']:.2g}", fontsize="medium")
    ax.grid(alpha=0.3)
    fig.suptitle("Eq (71): eigenvalues of the delay-free QBPI loop")
    tab = Table(pd.DataFrame(rows).astype(object),
                caption="Eigenvalues of eq (71) for the Table 3 gains", table_id="c6-eigen")
    return [Plot(fig, caption="C6: eigenvalues for the Table 3 gains under both readings (left, "
                              "middle; the per-a reading multiplies a by 1/(a·1 min)), and of "
                              "the random sample of the claim, each set scaled by its largest "
                              "|λ| (right). All lie in the open left half plane; the points on the "
                              "imaginary axis are lightly damped, not unstable (max Re λ/|λ| "
                              "< 0).")], [tab]


def _section_c5(claim, data) -> tuple[list[Plot], list[Table]]:
    return _fig_c5(data.checks), _tables_c5(data.checks)


def _figures_only(build: Callable) -> Callable:
    return lambda claim, data: (build(claim, data), [])


#: Figures and tables of each claim's section: claim id -> (claim, data) -> (figures, tables).
_FIGURES: dict[str, Callable] = {
    "C1": _figures_only(_fig_c1), "C2": _figures_only(_fig_c2),
    "C3": _figures_only(_fig_c3), "C4": _figures_only(_fig_c4),
    "C5": _section_c5, "C6": _fig_c6,
}


def claim_figures(claim, data) -> tuple[list[Plot], list[Table]]:
    """The figures of one claim's section, and the tables drawn from the same stored data.

    Parameters
    ----------
    claim : drillctl.claims.Claim
        A measured claim; its id (C1-C6) picks the figures (:data:`_FIGURES`), another id
        gets none.
    data : drillctl.reproduce.PaperData
        What the reproduce step stored (runs, time series, analytic checks).

    Returns
    -------
    figures : list of Plot
    tables : list of Table
        Tables to show after the claim's measured values: the servo intervals, coefficient
        bounds, Kharitonov polynomials and box of C5, the eigenvalues of C6; empty otherwise.
    """
    build = _FIGURES.get(claim.id)
    return build(claim, data) if build is not None else ([], [])
