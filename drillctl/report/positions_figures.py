"""Figures of where the well is: uncertainty ellipses, true vs surveyed paths, the survey's
position error at the last station against the model, the separation factor over depth.

* :func:`uncertainty_figure`: vertical section (VS vs TVD, TVD down) and plan view (east vs
  north) at true scale, the reference path (the plan, or the first drawn run's hole
  without one) with the error model's uncertainty ellipses at ``k`` sigma at stations along
  it, the target zone (a sphere: a circle of its radius in both views), and the true
  (solid) and surveyed (dotted) paths of a few runs;
* :func:`error_spread_figure`: surveyed minus true at the last station of every run (east
  vs north; along the section vs TVD) with the model's ellipse at ``k`` sigma, and the
  share of the runs inside their own ellipse (the model's covariance at each run's last
  station) beside the share a normal puts there, 1 - exp(-k^2 / 2);
* :func:`separation_figure`: the ISCWSA separation factor at the bit's known position over
  measured depth, with the rule's limit 1.

An ellipse in a view is the k-sigma contour of the position's marginal normal in that
view's plane: the 2 x 2 covariance J C J^T of the view's two coordinates
(:func:`view_covariance`; the ellipsoid's shadow, not its section).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from . import figures as F

__all__ = ["ELLIPSE_K", "ellipse_points", "error_spread_figure", "inside_share",
           "separation_figure", "uncertainty_figure", "view_covariance"]

#: The ellipses are drawn at this many standard deviations (2D coverage 1 - exp(-k^2/2):
#: 86.5 % at k = 2).
ELLIPSE_K = 2.0
#: At most this many ellipses along the reference path.
MAX_ELLIPSES = 12
REFERENCE_COLOR = "black"
ZONE_COLOR = "#009E73"


def view_covariance(cov_nev_ft2, view: str, vs_azi_rad: float = 0.0) -> np.ndarray:
    """The 2 x 2 covariance [..., 2, 2] of a view's (x, y) from the north-east-vertical one.

    ``view = "plan"``: (east, north); ``"section"``: (vertical section along
    ``vs_azi_rad``, VS = N cos(a) + E sin(a); TVD)."""
    c, s = math.cos(vs_azi_rad), math.sin(vs_azi_rad)
    j = {"plan": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
         "section": np.array([[c, s, 0.0], [0.0, 0.0, 1.0]])}[view]
    return j @ np.asarray(cov_nev_ft2, dtype=float) @ j.T


def ellipse_points(cov2, k: float = ELLIPSE_K, n: int = 73) -> np.ndarray:
    """Points [n, 2] of the ellipse x^T C^-1 x = k^2 of a 2 x 2 covariance C (closed: the
    last point is the first)."""
    vals, vecs = np.linalg.eigh(np.asarray(cov2, dtype=float))
    a = np.linspace(0.0, 2.0 * math.pi, n)
    unit = np.stack([np.cos(a), np.sin(a)], axis=1)
    return k * (unit * np.sqrt(np.clip(vals, 0.0, None))) @ vecs.T


def inside_share(errors2, cov2, k: float = ELLIPSE_K) -> float:
    """Share of the points [n, 2] inside the k-sigma ellipse of ``cov2`` ([2, 2], or one
    per point [n, 2, 2])."""
    e = np.asarray(errors2, dtype=float)
    inv = np.broadcast_to(np.linalg.inv(cov2), (len(e), 2, 2))
    q = np.einsum("ni,nij,nj->n", e, inv, e)
    return float(np.mean(q <= k * k))


def _views(vs_azi_rad: float):
    vs_deg = math.degrees(vs_azi_rad) % 360.0
    return (("section", "vs_ft", "tvd_ft", f"vertical section along {vs_deg:.0f}° [ft]",
             "TVD [ft]", "Vertical section"),
            ("plan", "east_ft", "north_ft", "east [ft]", "north [ft]", "Plan view"))


def uncertainty_figure(reference: dict, cov_nev_ft2, vs_azi_rad: float, tracks: dict,
                       zone=None, k: float = ELLIPSE_K, title: str = "") -> Figure:
    """Ellipses along the reference path, the target zone, true vs surveyed runs.

    Parameters
    ----------
    reference : dict
        ``md_ft, tvd_ft, north_ft, east_ft`` [m] of the reference path's stations (the
        covariance's).
    cov_nev_ft2 : ndarray [m, 3, 3]
        The model's covariance at those stations (ft^2, north-east-vertical).
    vs_azi_rad : float
        Azimuth of the vertical section.
    tracks : dict
        run label -> (controller kind, dict of ``tvd_ft, north_ft, east_ft`` and
        ``surveyed_tvd_ft, surveyed_north_ft, surveyed_east_ft`` arrays): true and surveyed
        (known) positions of the runs drawn.
    zone : TargetZone or None
    k : float
        Standard deviations of the ellipses.
    """
    fig, axes = F.new_figure(1, 2, width_in=11.5, height_in=5.6)
    m = len(reference["md_ft"])
    picks = np.unique(np.linspace(0, m - 1, min(m, MAX_ELLIPSES)).round().astype(int))
    picks = picks[picks > 0]  # the tie-in has no uncertainty
    ref = {**reference, "vs_ft": _vs(reference, vs_azi_rad)}
    for ax, (view, x, y, xl, yl, name) in zip(axes[0], _views(vs_azi_rad), strict=True):
        ax.plot(ref[x], ref[y], color=REFERENCE_COLOR, lw=1.2, ls="--", gid="reference",
                zorder=4)
        for j in picks:
            pts = ellipse_points(view_covariance(cov_nev_ft2[j], view, vs_azi_rad), k)
            ax.plot(ref[x][j] + pts[:, 0], ref[y][j] + pts[:, 1], color="0.35", lw=0.8,
                    gid=f"ellipse-{view}-{j}", zorder=3)
        for i, (label, (kind, tr)) in enumerate(tracks.items()):
            c = F.controller_color(kind)
            true = {**tr, "vs_ft": _vs(tr, vs_azi_rad)}
            known = {"tvd_ft": tr["surveyed_tvd_ft"], "north_ft": tr["surveyed_north_ft"],
                     "east_ft": tr["surveyed_east_ft"]}
            known["vs_ft"] = _vs(known, vs_azi_rad)
            ax.plot(true[x], true[y], color=c, lw=1.4, ls="-", gid=f"true-{i}",
                    label=f"{label}: true")
            ax.plot(known[x], known[y], color=c, lw=1.4, ls=":", gid=f"surveyed-{i}",
                    label=f"{label}: surveyed")
        if zone is not None:
            centre = {"tvd_ft": zone.tvd_ft, "north_ft": zone.north_ft,
                      "east_ft": zone.east_ft}
            centre["vs_ft"] = float(_vs(centre, vs_azi_rad))
            ax.add_patch(Circle((centre[x], centre[y]), zone.radius_ft, fill=False,
                                color=ZONE_COLOR, lw=1.6, gid="target-zone", zorder=5))
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(name, fontsize="medium")
        ax.grid(alpha=0.3)
    axes[0, 0].invert_yaxis()
    extra = [Line2D([], [], color=REFERENCE_COLOR, lw=1.2, ls="--", label="reference path"),
             Line2D([], [], color="0.35", lw=0.8, label=f"{k:g}-sigma ellipses")]
    if zone is not None:
        extra.append(Line2D([], [], color=ZONE_COLOR, lw=1.6, label="target zone"))
    return _finish(fig, axes[0, 0], extra, title)


def _finish(fig: Figure, ax, extra: list[Line2D], title: str) -> Figure:
    """The legend of ``ax``'s labelled lines and ``extra`` below the panels, the title."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles + extra, labels + [h.get_label() for h in extra],
               loc="outside lower center", fontsize="small", ncols=3, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def _vs(pos: dict, azi: float):
    return (np.asarray(pos["north_ft"], float) * math.cos(azi)
            + np.asarray(pos["east_ft"], float) * math.sin(azi))


def error_spread_figure(errors_nev_ft, kinds, cov_nev_ft2, vs_azi_rad: float,
                        k: float = ELLIPSE_K, title: str = "") -> Figure:
    """Surveyed minus true at the last station of each run against the model's ellipse.

    Parameters
    ----------
    errors_nev_ft : ndarray [n, 3]
        Each run's (north, east, vertical) survey error [ft].
    kinds : sequence of str [n]
        Each run's controller kind (the points' colour).
    cov_nev_ft2 : ndarray [n, 3, 3]
        The model's covariance of each run's drawn errors at its last station: the share
        inside counts each run against its own ellipse; the ellipse drawn is the median
        run's (by the covariance's trace).
    """
    fig, axes = F.new_figure(1, 2, width_in=11.0, height_in=5.2)
    e = np.asarray(errors_nev_ft, dtype=float)
    kinds = np.asarray(kinds, dtype=object)
    views = (("plan", e[:, [1, 0]], "east error [ft]", "north error [ft]", "Plan view"),
             ("section", np.stack([_vs({"north_ft": e[:, 0], "east_ft": e[:, 1]},
                                       vs_azi_rad), e[:, 2]], axis=1),
              "error along the section [ft]", "TVD error [ft]", "Vertical section"))
    want = 1.0 - math.exp(-0.5 * k * k)
    cov = np.asarray(cov_nev_ft2, dtype=float)
    tr = np.trace(cov, axis1=1, axis2=2)
    median = int(np.argsort(tr)[(len(tr) - 1) // 2])
    for ax, (view, pts, xl, yl, name) in zip(axes[0], views, strict=True):
        cov2 = view_covariance(cov, view, vs_azi_rad)
        for kind in dict.fromkeys(kinds.tolist()):
            sel = kinds == kind
            ax.scatter(pts[sel, 0], pts[sel, 1], s=9, color=F.controller_color(kind),
                       alpha=0.7, label=f"{F.CONTROLLER_LABELS.get(kind, kind)} "
                       f"(n = {int(sel.sum())})", gid=f"errors-{view}-{kind}")
        ell = ellipse_points(cov2[median], k)
        ax.plot(ell[:, 0], ell[:, 1], color="black", lw=1.2, gid=f"model-ellipse-{view}")
        share = inside_share(pts, cov2, k)
        ax.set_title(f"{name}: {share:.0%} inside their own ellipse ({want:.1%} expected)",
                     fontsize="medium")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[0, 1].invert_yaxis()
    extra = [Line2D([], [], color="black", lw=1.2,
                    label=f"model, {k:g} sigma (the median run's)")]
    return _finish(fig, axes[0, 0], extra, title)


def separation_figure(tracks: dict, title: str = "") -> Figure:
    """Separation factor over measured depth of the runs drawn.

    ``tracks``: run label -> (controller kind, dict of ``md_ft`` and ``separation_factor``
    arrays)."""
    fig, axes = F.new_figure(1, 1, width_in=11.0, height_in=4.2)
    ax = axes[0, 0]
    for i, (label, (kind, tr)) in enumerate(tracks.items()):
        ax.plot(tr["md_ft"], tr["separation_factor"], color=F.controller_color(kind), lw=1.3,
                ls=("-", "--", "-.", ":")[i % 4], label=label, gid=f"separation-{i}")
    ax.axhline(1.0, color="#CC0000", lw=1.0, ls="--", gid="separation-limit",
               label="separation factor 1 (the rule's minimum)")
    ax.set_xlabel("measured depth [ft]")
    ax.set_ylabel("separation factor [-]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    if title:
        fig.suptitle(title)
    return fig
