"""Time responses of a study's runs: attitude with its target, error, control, servo.

The figure is picked by what the study is:

* a small grid (every controller has fewer than :data:`SMALL_GRID_RUNS` runs) gets one curve
  per run, every run (diverged ones too, up to their divergence), with a legend naming the
  parameters the run differs in;
* a larger study (Monte Carlo, a wide grid) gets the median and 5-95 % band per controller
  over its ok runs (at most :data:`MAX_ENVELOPE_RUNS` per controller, a fixed seeded subset
  spread over the design: :meth:`~drillctl.report.context.ReportContext.sample`).

Rows of the figure: inclination and azimuth with their targets; the errors r - theta; the
control, the duty ``|U| = sqrt(U_inc^2 + U_azi^2)`` (U_dls / K_dls, eqs 2-3) and the
toolface ``atan2(U_azi, U_inc)``; for the HFM the toolface servo: its angle as stored and its
difference from the demanded toolface.  Angles in degrees (the database stores radians).

The target of each run is the well plan's attitude at the bit's recorded measured depth
(plus the plan's look-ahead) when the study follows a plan; else it is read from the time
series or the runs table when they carry it (``inc_target_rad`` / ``azi_target_rad``),
else taken from the study's definition (:mod:`drillctl.report.definition`), else estimated
from the final approach.

A plan study's responses are drawn over measured depth, not time: its reference is a
function of depth, the same for every run whatever its ROP, so runs at different ROPs line
up where the plan turns (over time, their references are smeared).  Its envelopes are taken
on a common depth grid every :data:`MD_GRID_FT` (each run's last record at or above each
depth), down to the depth at least half of a controller's runs reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..analysis import controller_order, converged_mask
from ..run_status import OK
from .context import MAX_DRAWN_RUNS, ReportContext
from .definition import StudyDefinition
from .figures import controller_color, new_figure
from .labels import controller_words, key_words, value_text

__all__ = ["MAX_ENVELOPE_RUNS", "MD_GRID_FT", "MIN_SHARE", "SMALL_GRID_RUNS", "Responses",
           "landmark_lines", "read_responses", "response_figure", "run_labels"]

#: A study whose every controller has fewer runs than this is drawn run by run.
SMALL_GRID_RUNS = 20
#: At most this many ok runs per controller go into the 5-95 % envelopes.
MAX_ENVELOPE_RUNS = MAX_DRAWN_RUNS
#: Spacing [ft] of the common depth grid of a plan study's envelopes.
MD_GRID_FT = 10.0
#: Depths that fewer than this share of a controller's runs reach are not drawn as a band.
MIN_SHARE = 0.5
#: Column names of a stored target (time series first, then the runs table).
TARGET_COLUMNS = {"inc": ("inc_target_rad", "target_inc_rad"),
                  "azi": ("azi_target_rad", "target_azi_rad")}
_CMAPS = {"pi": "Blues", "qbpi": "Oranges"}
_STYLES = ("-", "--", "-.", ":")


@dataclass(frozen=True)
class Responses:
    """Time series of the runs to draw, in degrees, with targets and controls.

    Attributes
    ----------
    frame : DataFrame
        Long format: ``run_id, controller, t_min, inc_deg, azi_deg, r_inc_deg, r_azi_deg,
        e_inc_deg, e_azi_deg, duty, tf_demand_deg`` and, for the HFM, ``tf_servo_deg`` and
        ``tf_servo_err_deg``.
    per_run : bool
        One curve per run (small grid) or envelopes.
    labels : dict
        run_id -> legend label (per-run figures), in drawing order.
    diverged : set of str
        Run ids whose status is not ok.
    hfm : bool
        The runs carry the toolface servo.
    text : str
        What is drawn and where the targets come from.
    plan : bool
        The reference is a well plan's attitude at the bit's depth (not a fixed target);
        the frame's ``x`` is then the measured depth [ft], else the time [min].
    reference : DataFrame or None
        A plan study's reference over the depths drawn: ``x, r_inc_deg, r_azi_deg``.
    landmarks : list
        The plan's landmarks (:func:`drillctl.wellpath.landmarks.landmarks`) in the depths
        drawn.
    """

    frame: pd.DataFrame
    per_run: bool
    labels: dict
    diverged: frozenset
    hfm: bool
    text: str
    plan: bool = False
    reference: pd.DataFrame | None = None
    landmarks: tuple = ()

    @property
    def x_label(self) -> str:
        return "measured depth [ft]" if self.plan else "time [min]"


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return (a + 180.0) % 360.0 - 180.0


def run_labels(runs: pd.DataFrame, defn: StudyDefinition) -> dict[str, str]:
    """Legend label of each run: its controller and the parameters it differs in."""
    unit = {p.key: p.unit for p in defn.parameters}
    keys = [p.key for p in defn.parameters if p.key != "controller.kind" and p.key in runs]
    keys = [k for k in keys if runs[k].nunique(dropna=False) > 1]
    out = {}
    for row in runs.to_dict("records"):
        parts = [f"{key_words(k)} {value_text(row[k], unit.get(k, ''))}" for k in keys]
        ctl = controller_words(row["controller"])
        lab = ctl + (": " + ", ".join(parts) if parts else "")
        if str(row["status"]) != OK:
            lab += f" ({row['status']})"
        out[str(row["run_id"])] = lab
    return out


def _targets(ts: pd.DataFrame, runs: pd.DataFrame, defn: StudyDefinition) -> str:
    """Add r_inc / r_azi [rad] to ``ts`` in place; return where they came from."""
    if defn.plan is not None and "md_ft" in ts:
        from ..wellpath.plan import reference_attitude

        ts["r_inc"], ts["r_azi"] = reference_attitude(defn.plan, ts["md_ft"].to_numpy(float))
        ahead = defn.plan.look_ahead_ft
        return ("the well plan: its inclination and azimuth at the bit's recorded measured "
                "depth" + (f" plus the look-ahead of {ahead:g} ft" if ahead else ""))
    for src, name in ((ts, "time series"), (runs, "runs table")):
        cols = [next((c for c in TARGET_COLUMNS[ch] if c in src.columns), None)
                for ch in ("inc", "azi")]
        if all(cols):
            if src is ts:
                ts["r_inc"], ts["r_azi"] = ts[cols[0]], ts[cols[1]]
            else:
                m = runs.set_index("run_id")
                ts["r_inc"] = ts["run_id"].map(m[cols[0]])
                ts["r_azi"] = ts["run_id"].map(m[cols[1]])
            return f"the target stored in the {name}"
    if defn.target_inc_rad is not None:
        ts["r_inc"] = ts["run_id"].map(dict(zip(runs["run_id"], defn.target_inc_rad,
                                                strict=True)))
        ts["r_azi"] = ts["run_id"].map(dict(zip(runs["run_id"], defn.target_azi_rad,
                                                strict=True)))
        return "the target of each run's scenario (from the study's spec)"
    conv = runs[converged_mask(runs)]["run_id"]
    last = ts.sort_values("t_min").groupby("run_id").tail(1)
    last = last[last["run_id"].isin(conv)] if len(conv) else last
    ts["r_inc"] = float(last["inc_rad"].median())
    ts["r_azi"] = float(last["azi_rad"].median())
    return ("the final approach (median final attitude of the converged runs), since the "
            "spec could not be read")


def _on_depth_grid(f: pd.DataFrame, value_cols: list[str]) -> pd.DataFrame:
    """Each run's records on a common depth grid every MD_GRID_FT (the last record at or
    above each depth; angles are not interpolated across their wrap), cut where fewer than
    MIN_SHARE of a controller's runs reach."""
    lo = np.ceil(f["x"].min() / MD_GRID_FT) * MD_GRID_FT
    hi = np.floor(f["x"].max() / MD_GRID_FT) * MD_GRID_FT
    grid = np.arange(lo, hi + MD_GRID_FT / 2, MD_GRID_FT)
    parts = []
    for rid, sub in f.groupby("run_id", sort=False):
        md = sub["x"].to_numpy(float)
        inside = (grid >= md[0]) & (grid <= md[-1])
        at = np.clip(np.searchsorted(md, grid[inside], side="right") - 1, 0, md.size - 1)
        part = pd.DataFrame({"run_id": rid, "controller": sub["controller"].iloc[0],
                             "x": grid[inside]})
        for c in value_cols:
            part[c] = sub[c].to_numpy()[at]
        parts.append(part)
    out = pd.concat(parts, ignore_index=True)
    reach = out.groupby(["controller", "x"])["run_id"].nunique()
    n = out.groupby("controller")["run_id"].nunique()
    keep = reach >= MIN_SHARE * n.reindex(reach.index.get_level_values(0)).to_numpy()
    kept = set(reach.index[keep.to_numpy()])
    return out[[k in kept for k in zip(out["controller"], out["x"], strict=True)]]


def landmark_lines(plan, lo_ft: float, hi_ft: float) -> tuple:
    """The plan's landmarks between two depths."""
    from ..wellpath.landmarks import landmarks

    return tuple(lm for lm in landmarks(plan) if lo_ft <= lm.md_ft <= hi_ft)


def read_responses(ctx: ReportContext, subset: pd.Index | None = None) -> Responses | str:
    """The time series to draw, or the reason there is none (a sentence).

    Parameters
    ----------
    ctx : ReportContext
    subset : Index, optional
        Row labels of the runs table to draw (default: all); one curve per run when every
        controller has fewer than :data:`SMALL_GRID_RUNS` of them, else the median and
        5-95 % band of at most :data:`MAX_ENVELOPE_RUNS` ok runs per controller (the
        context's fixed seeded sample).
    """
    defn = ctx.definition
    cols = ["point_index", "model", "inc_converged", "azi_converged", "target_inc_rad",
            "target_azi_rad", *(p.key for p in defn.parameters)]
    runs = ctx.runs(["controller", "status", *cols])
    if subset is not None:
        runs = runs.loc[subset]
    per_controller = runs.groupby("controller").size()
    per_run = bool(len(per_controller)) and int(per_controller.max()) < SMALL_GRID_RUNS
    if per_run:
        sel = ctx.sample(SMALL_GRID_RUNS, ok=False, rows=runs.index, columns=cols)
    else:
        sel = ctx.sample(MAX_ENVELOPE_RUNS, rows=runs.index, columns=cols)
        if not len(sel):
            return "No run with status ok: no envelope to draw."
    ts = ctx.timeseries(sel["run_id"].tolist())
    if ts.empty or "inc_rad" not in ts.columns:
        return "The study stored no time series of these runs ([storage] timeseries)."
    how = _targets(ts, ctx.runs(["run_id", "status", "inc_converged", "azi_converged",
                                 "target_inc_rad", "target_azi_rad"]), defn)
    plan = how.startswith("the well plan")
    deg = np.degrees
    f = pd.DataFrame({"run_id": ts["run_id"].astype(str), "t_min": ts["t_min"]})
    f["x"] = ts["md_ft"].to_numpy(float) if plan else ts["t_min"].to_numpy(float)
    f["controller"] = f["run_id"].map(sel.set_index("run_id")["controller"].astype(str))
    for ch in ("inc", "azi"):
        f[f"{ch}_deg"] = deg(ts[f"{ch}_rad"])
        f[f"r_{ch}_deg"] = deg(ts[f"r_{ch}"])
    f["e_inc_deg"] = deg(ts["r_inc"] - ts["inc_rad"])
    f["e_azi_deg"] = _wrap_deg(deg(ts["r_azi"] - ts["azi_rad"]).to_numpy())
    f["duty"] = np.hypot(ts["u_inc"], ts["u_azi"])
    demand = deg(np.arctan2(ts["u_azi"], ts["u_inc"]))
    f["tf_demand_deg"] = demand
    models = set(runs["model"].astype(str)) if "model" in runs else set()
    hfm = "hfm" in models and "toolface_rad" in ts
    if hfm:
        f["tf_servo_deg"] = _wrap_deg(deg(ts["toolface_rad"]).to_numpy())
        f["tf_servo_err_deg"] = _wrap_deg(f["tf_servo_deg"].to_numpy() - demand.to_numpy())
    kinds = controller_order(sel)
    order = "point_index" if "point_index" in sel else "run_id"
    if per_run:
        rank = {k: i for i, k in enumerate(kinds)}
        sel = sel.assign(_k=sel["controller"].astype(str).map(rank)).sort_values(
            ["_k", order], kind="stable")
        pos = {r: i for i, r in enumerate(sel["run_id"].astype(str))}
        f = f.assign(_pos=f["run_id"].map(pos)).sort_values(["_pos", "t_min"],
                                                            kind="stable")
        f = f.drop(columns="_pos").reset_index(drop=True)
    elif plan:
        f = _on_depth_grid(f, [c for c in f.columns if c.endswith(("_deg", "duty"))])
    labels = run_labels(sel, defn) if per_run else {}
    diverged = frozenset(sel.loc[sel["status"].astype(str) != OK, "run_id"].astype(str))
    n = f["run_id"].nunique()
    reference, marks = None, ()
    if plan and len(f):
        from ..wellpath.plan import reference_attitude

        lo, hi = float(f["x"].min()), float(f["x"].max())
        grid = np.linspace(lo, hi, 400)
        r_inc, r_azi = reference_attitude(defn.plan, grid)
        reference = pd.DataFrame({"x": grid, "r_inc_deg": deg(r_inc),
                                  "r_azi_deg": deg(np.unwrap(r_azi))})
        marks = landmark_lines(defn.plan, lo, hi)
    if per_run:
        text = (f"One curve per run ({n} run(s): every controller has fewer than "
                f"{SMALL_GRID_RUNS} runs, so no median or band is drawn); a diverged run is "
                "drawn until it leaves the solver's error bound, and the axes are scaled to "
                "the runs that stay bounded.")
    else:
        text = (f"Median and 5–95 % band over {n} ok run(s) with stored time series "
                f"(at most {MAX_ENVELOPE_RUNS} per controller, a fixed seeded subset spread "
                "over the design); diverged "
                "runs are left out (counted under Runs by status).")
    if plan:
        text += (f" Over measured depth: the plan's reference is a function of depth, the "
                 f"same for every run whatever its ROP (bands on a grid every "
                 f"{MD_GRID_FT:g} ft, down to where half a controller's runs reach); dotted "
                 "vertical lines mark the plan's landmarks.")
    text += (f" Errors are target minus attitude, with the target from {how}. Control: the "
             "duty |U| = (U_inc² + U_azi²)^½ = U_dls / K_dls and the demanded toolface "
             "atan2(U_azi, U_inc).")
    if hfm:
        text += (" HFM: the toolface servo's angle as recorded and its difference from the "
                 "demanded toolface (sampled every record interval, not every servo step).")
    return Responses(f, per_run, labels, diverged, hfm, text, plan, reference, marks)


# ----------------------------------------------------------------------------- figure

_PANELS = (
    (("inc_deg", "r_inc_deg", "Inclination and target", "inclination [deg]"),
     ("azi_deg", "r_azi_deg", "Azimuth and target", "azimuth [deg]")),
    (("e_inc_deg", None, "Inclination error r − θ", "error [deg]"),
     ("e_azi_deg", None, "Azimuth error r − θ", "error [deg]")),
    (("duty", None, "Duty |U| = U_dls / K_dls", "duty [-]"),
     ("tf_demand_deg", None, "Demanded toolface atan2(U_azi, U_inc)", "toolface [deg]")),
)
_SERVO = (("tf_servo_deg", None, "Servo toolface angle (recorded)", "toolface [deg]"),
          ("tf_servo_err_deg", None, "Servo angle − demanded toolface", "difference [deg]"))


def _run_styles(resp: Responses) -> dict[str, tuple[str, object, float]]:
    """Colour (shade of the controller's colour), line style and width of each run: the
    widths shrink along a controller's runs, so curves that coincide (QBPI's invariance
    over inclination) stay visible as nested lines."""
    out = {}
    runs = list(resp.labels)
    ctl = resp.frame.drop_duplicates("run_id").set_index("run_id")["controller"]
    for kind in dict.fromkeys(ctl.reindex(runs).dropna()):
        mine = [r for r in runs if ctl.get(r) == kind]
        cmap = matplotlib.colormaps[_CMAPS[kind]] if kind in _CMAPS else None
        widths = np.linspace(3.4, 1.1, len(mine)) if len(mine) > 1 else [1.6]
        for i, r in enumerate(mine):
            if cmap is None or len(mine) == 1:
                c = controller_color(kind)
            else:
                c = matplotlib.colors.to_hex(cmap(0.95 - 0.5 * i / (len(mine) - 1)))
            out[r] = (c, _STYLES[i % len(_STYLES)], float(widths[i]))
    return out


def _limits(ax, values: list[np.ndarray]) -> None:
    """Scale the axis to the bounded runs (a diverged run leaves the axes)."""
    v = np.concatenate([x[np.isfinite(x)] for x in values]) if values else np.array([])
    if v.size:
        lo, hi = float(v.min()), float(v.max())
        pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def _draw_landmarks(ax, marks, label: bool) -> None:
    """Dotted vertical lines at the plan's landmarks (labelled in the top panels)."""
    for lm in marks:
        ax.axvline(lm.md_ft, color="0.45", ls=":", lw=1.0, zorder=1)
        if label:
            ax.annotate(lm.short, (lm.md_ft, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -2), textcoords="offset points", ha="left", va="top",
                        fontsize="x-small", color="0.3")


def response_figure(resp: Responses, title: str = "") -> Figure:
    """The response figure of :class:`Responses` (rows: attitude, error, control, and for
    the HFM the servo), over time or, for a plan study, over measured depth with the plan's
    reference and landmarks; legends below the panels so they cover no curve."""
    from matplotlib.lines import Line2D

    panels = _PANELS + ((_SERVO,) if resp.hfm else ())
    fig, axes = new_figure(len(panels), 2, width_in=11.5, height_in=2.6 * len(panels) + 1.2,
                           sharex=True)
    f = resp.frame
    styles = _run_styles(resp) if resp.per_run else {}
    one_ref = resp.reference is not None
    for row, pair in enumerate(panels):
        for col, (y, ref, name, ylab) in enumerate(pair):
            ax = axes[row, col]
            if resp.plan:
                name = name.replace("and target", "and plan reference")
            if resp.per_run:
                bounded = []
                for rid, sub in f.groupby("run_id", sort=False):
                    c, ls, lw = styles.get(rid, ("0.4", "-", 1.5))
                    v = sub[y].to_numpy(dtype=float)
                    ax.plot(sub["x"], v, color=c, ls=ls, lw=lw,
                            label=resp.labels.get(rid, rid), gid=f"{y}|{rid}")
                    if rid not in resp.diverged:
                        bounded.append(v)
                    if ref is not None and not one_ref:
                        ax.plot(sub["x"], sub[ref], color=c, ls=":", lw=1.0, alpha=0.8)
                        bounded.append(sub[ref].to_numpy(dtype=float))
                if resp.diverged and bounded:
                    _limits(ax, bounded)
            else:
                for kind in controller_order(f):
                    sub = f[f["controller"] == kind]
                    _band(ax, sub, y, kind)
                    if ref is not None and not one_ref:
                        med = sub.groupby("x")[ref].median()
                        ax.plot(med.index, med.to_numpy(), color=controller_color(kind),
                                ls=":", lw=1.2)
            if ref is not None and one_ref:
                ax.plot(resp.reference["x"], resp.reference[ref], color="black", ls=":",
                        lw=1.4, zorder=5, gid=f"reference-{ref}")
            _draw_landmarks(ax, resp.landmarks, label=row == 0)
            if y.startswith("e_"):
                ax.axhline(0.0, color="0.4", lw=0.8, ls=":")
            ax.set_title(name, fontsize="medium")
            ax.set_ylabel(ylab)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(resp.x_label)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if resp.per_run or handles:
        what = "plan reference" if resp.plan else "target"
        if one_ref:
            handles = list(handles) + [Line2D([], [], color="black", ls=":", lw=1.4)]
            labels = list(labels) + ["plan reference at the bit's depth + look-ahead "
                                     "(dotted)"]
        else:
            handles = list(handles) + [Line2D([], [], color="0.3", ls=":", lw=1.0)]
            labels = list(labels) + [f"{what} (dotted, in the run's colour)" if resp.per_run
                                     else f"{what} (dotted; median over the runs)"]
        ncols = max(1, f["controller"].nunique()) if resp.per_run else min(3, len(labels))
        fig.legend(handles, labels, loc="outside lower center", fontsize="small",
                   ncols=ncols, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def _band(ax, sub: pd.DataFrame, y: str, kind: str) -> None:
    wide = sub.pivot_table(index="x", columns="run_id", values=y, aggfunc="first")
    v = wide.to_numpy(dtype=float)
    t = wide.index.to_numpy(dtype=float)
    have = np.isfinite(v).any(axis=1)
    q = np.full((3, len(t)), np.nan)
    if have.any():
        q[:, have] = np.nanpercentile(v[have], (5.0, 50.0, 95.0), axis=1)
    c = controller_color(kind)
    lab = controller_words(kind)
    ax.fill_between(t, q[0], q[2], color=c, alpha=0.22, lw=0, label=f"{lab} 5–95 %")
    ax.plot(t, q[1], color=c, lw=1.8, label=f"{lab} median (n = {wide.shape[1]})",
            gid=f"median-{y}-{kind}")
