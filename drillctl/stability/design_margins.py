"""Margins of the attitude loops as they run, at design points: arrays in, arrays out.

The front door for a sweep's per-run columns, for ``drillctl stability`` over a study's
design, and for a search over gains: :func:`design_margins` takes a :class:`DesignPoints`
(one entry per design point: controller, tool, ROP schedule, inclinations along the run,
sensor offset, survey interval, guidance, predictor) and returns a :class:`DesignMargins`
(both loops' delay margins in minutes and feet, the headroom over the actual delay, phase and
gain margins, the verdict, and where along the run the delay headroom is smallest).

What is analysed (``docs/stability.md``, "The loop as it runs")
    Each loop is linearised at *frozen operating points*: every ROP segment the run drills
    in (``rop_ft_per_min``, columns) times every operating inclination along it
    (``inc_rad``, columns).  At each point the loop is the exact loop of
    :mod:`drillctl.stability.sampled` (surveys: sampled and held; position guidance: the
    guidance loop) or of :mod:`drillctl.stability.smith` (a Smith predictor).  The run's
    delay margin and headroom are those of its *binding* point: the point with the smallest
    headroom ``delay margin - delay`` in the unit of the delay's own parameter (ft when the
    delay follows the sensor offset, eq 72: the critical sensor offset over the run; min for
    a fixed ``tool.delay``: the critical delay); the phase margin and the upper gain margin
    are the smallest over the points, the lower gain margin the largest; the verdict is
    stable only if every point is stable.  A depth-domain
    loop with the delay following the ROP does not depend on the ROP at all (exact under a
    schedule); a time-domain loop under a ROP schedule is periodic in no variable, and the
    frozen-ROP worst case is an engineering estimate, not a guarantee (switching between
    stable loops can destabilise).
Loop gains at an operating point (inclination ``i``, ROP ``V``)
    ``G_inc = V K_dls k`` (time) or ``K_dls k`` (depth), ``k`` the gain scale on the
    controller outputs (:mod:`drillctl.gains`); azimuth ``G_azi = G_inc x`` with
    ``x = 1 / sin i`` (no compensator, eq 58), ``1`` (exact compensator) or
    ``1 / (sin i x3(i))``, ``x3(i) = 1 / sin i0 - (pi/2)(sin i - sin i0)`` (the
    quasi-bilinear compensator at its operating point ``i0``, eq 61 as read in
    ``docs/paper.md``); drop-rate pole ``V alpha cos i`` (time) or ``alpha cos i`` (depth)
    in the inclination loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..kernels import layout as L
from ..plain import PlainData
from ..schema import RUN_MARGINS
from .sampled import loop_margins

#: Smallest operating inclination analysed [rad] (the azimuth loop of eq 3 is singular at 0).
MIN_INC_RAD = 1e-3

#: Predictor codes of :attr:`DesignPoints.predictor` (those of the kernels' ``SMITH`` column).
PREDICTORS = {0: "none", 1: "smith", 2: "filtered-smith"}


@dataclass(frozen=True)
class DesignPoints:
    """Attitude loops of ``n`` design points (arrays [n] unless stated; internal units).

    Attributes
    ----------
    depth_domain : bool
        Integrators over drilled length (gains ``kii``, ``kia`` per ft) instead of time.
    compensator : int
        ``layout.COMP_NONE``, ``COMP_QB`` (quasi-bilinear) or ``COMP_EXACT``.
    kpi, kii, kpa, kia : float
        PI gains; ``kii``, ``kia`` [1/min] (time) or [1/ft] (depth).
    gain_scale : float
        Factor on the controller outputs (1, or the per-a factor of :mod:`drillctl.gains`).
    kdls_rad_per_ft : float
        Tool build rate K_dls [rad/ft].
    rop_ft_per_min : float [n, K]
        The ROP of each segment the run drills in [ft/min] (nan: no segment).
    inc_rad : float [n, J]
        Operating inclinations along the run [rad] (nan: none).
    inc0_rad : float
        The quasi-bilinear compensator's operating point (initial inclination) [rad].
    sensor_offset_ft : float
        d_t [ft].
    delay_min : float
        Fixed measurement delay [min]; nan: the delay follows the ROP (eq 72).
    survey_interval_ft : float
        Hole between survey stations [ft]; nan: continuous measurement.
    drop_rate_rad_per_ft : float
        Drop-rate constant alpha put into the inclination loop as a pole [rad/ft] (0: none).
    convergence_length_ft : float
        Position guidance's convergence length Delta [ft]; nan: attitude reference.
    predictor : int
        0 none, 1 Smith, 2 filtered Smith (:data:`PREDICTORS`).
    predictor_kdls_scale, predictor_delay_scale : float
        The predictor model's K_dls and delay over the true ones.
    """

    depth_domain: np.ndarray
    compensator: np.ndarray
    kpi: np.ndarray
    kii: np.ndarray
    kpa: np.ndarray
    kia: np.ndarray
    gain_scale: np.ndarray
    kdls_rad_per_ft: np.ndarray
    rop_ft_per_min: np.ndarray
    inc_rad: np.ndarray
    inc0_rad: np.ndarray
    sensor_offset_ft: np.ndarray
    delay_min: np.ndarray
    survey_interval_ft: np.ndarray
    drop_rate_rad_per_ft: np.ndarray
    convergence_length_ft: np.ndarray
    predictor: np.ndarray
    predictor_kdls_scale: np.ndarray
    predictor_delay_scale: np.ndarray

    @classmethod
    def of(cls, **values) -> DesignPoints:
        """Points from arrays or scalars, broadcast to a common ``n`` (``rop_ft_per_min`` and
        ``inc_rad`` may be [n] or [n, K]); omitted optional fields take their neutral value
        (no fixed delay, no survey, no drop-rate pole, no guidance, no predictor)."""
        defaults = {"delay_min": np.nan, "survey_interval_ft": np.nan,
                    "drop_rate_rad_per_ft": 0.0, "convergence_length_ft": np.nan,
                    "predictor": 0, "predictor_kdls_scale": 1.0, "predictor_delay_scale": 1.0,
                    "compensator": L.COMP_NONE, "gain_scale": 1.0, "depth_domain": False,
                    "sensor_offset_ft": 0.0}
        vals = {**defaults, **values}
        missing = [f.name for f in fields(cls) if f.name not in vals]
        if missing:
            raise TypeError(f"DesignPoints.of: missing {', '.join(missing)}")
        two = {"rop_ft_per_min", "inc_rad"}
        arrays = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in vals.items()}
        for k in two:
            if arrays[k].ndim == 1:
                arrays[k] = arrays[k][:, None]
        n = max([arrays[k].shape[0] for k in two]
                + [arrays[k].size for k in arrays if k not in two])
        out = {}
        for k, v in arrays.items():
            if k in two:
                out[k] = np.ascontiguousarray(np.broadcast_to(v, (n, v.shape[1])))
            else:
                out[k] = np.ascontiguousarray(np.broadcast_to(v.ravel(), (n,)))
        for k in ("depth_domain",):
            out[k] = out[k].astype(bool)
        for k in ("compensator", "predictor"):
            out[k] = out[k].astype(np.int64)
        return cls(**out)

    def __len__(self) -> int:
        return int(self.kpi.size)


@dataclass(frozen=True)
class LoopAtDesign(PlainData):
    """One loop's margins at ``n`` design points (arrays [n]) over their frozen operating
    points (module docstring).

    Attributes
    ----------
    delay_margin_min, delay_margin_ft : ndarray
        At the binding point: the delay at which the loop, stable at its delay, loses
        stability as the delay grows (:class:`~drillctl.stability.sampled.LoopMarginArrays`),
        in min and as drilled length at that point's ROP; inf if it never does.
    delay_headroom_min, delay_headroom_ft : ndarray
        Delay margin minus the loop's delay (negative: unstable).
    delay_margin_lower_ft : ndarray
        The lower end of the stable delay interval [ft] (0: stable down to no delay).
    phase_margin_deg : ndarray
        At the delay, the smallest over the points (nan if unstable).
    gain_margin, gain_margin_lower : ndarray
        Stable at every point for K_dls factors in (lower, upper): the smallest upper and
        the largest lower gain margin over the points (nan if unstable).
    crossover_rad_per_min : ndarray
        Where the smallest phase margin is read.
    stable : ndarray of bool
        Stable at every operating point.
    inc_rad, rop_ft_per_min : ndarray
        The binding operating point (of the delay headroom).
    """

    delay_margin_min: np.ndarray
    delay_margin_ft: np.ndarray
    delay_headroom_min: np.ndarray
    delay_headroom_ft: np.ndarray
    delay_margin_lower_ft: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin: np.ndarray
    gain_margin_lower: np.ndarray
    crossover_rad_per_min: np.ndarray
    stable: np.ndarray
    inc_rad: np.ndarray
    rop_ft_per_min: np.ndarray


@dataclass(frozen=True)
class DesignMargins(PlainData):
    """Both attitude loops at ``n`` design points (:func:`design_margins`).

    Attributes
    ----------
    inclination, azimuth : LoopAtDesign
    loops_stable : ndarray of bool [n]
    method : ndarray of str [n]
        What was analysed (:func:`method_names`): ``continuous`` or ``sampled`` (surveys), or
        ``smith`` / ``filtered-smith``; ``+guidance`` with position guidance;
        ``+frozen-rop`` where the loop changes with the ROP over several segments.
    """

    inclination: LoopAtDesign
    azimuth: LoopAtDesign
    loops_stable: np.ndarray
    method: np.ndarray

    def columns(self) -> dict[str, np.ndarray]:
        """The runs-table columns of :data:`RUN_MARGIN_COLUMNS`."""
        out = {}
        for ch, m in (("inc", self.inclination), ("azi", self.azimuth)):
            out[f"{ch}_run_delay_margin_min"] = m.delay_margin_min
            out[f"{ch}_run_delay_margin_ft"] = m.delay_margin_ft
            out[f"{ch}_run_delay_headroom_min"] = m.delay_headroom_min
            out[f"{ch}_run_delay_headroom_ft"] = m.delay_headroom_ft
            out[f"{ch}_run_phase_margin_deg"] = m.phase_margin_deg
            out[f"{ch}_run_gain_margin"] = m.gain_margin
            out[f"{ch}_run_gain_margin_lower"] = m.gain_margin_lower
        out["azi_run_margin_inc_deg"] = np.degrees(self.azimuth.inc_rad)
        out["run_margin_rop_ft_per_hr"] = 60.0 * np.where(
            self.inclination.delay_headroom_min <= self.azimuth.delay_headroom_min,
            self.inclination.rop_ft_per_min, self.azimuth.rop_ft_per_min)
        out["run_loops_stable"] = self.loops_stable
        out["run_margin_method"] = self.method
        return out


#: Per-run columns of the loops as they run (units): :data:`drillctl.schema.RUN_MARGINS`,
#: beside the continuous-loop columns of
#: :data:`drillctl.stability.run_margins.MARGIN_COLUMNS`.
RUN_MARGIN_COLUMNS = {c.name: c.unit for c in RUN_MARGINS}


def method_names(p: DesignPoints) -> np.ndarray:
    """The :attr:`DesignMargins.method` of each point."""
    n = len(p)
    sampled = np.isfinite(p.survey_interval_ft)
    base = np.where(sampled, "sampled", "continuous").astype(object)
    pred = p.predictor
    base = np.where(pred == 1, "smith", np.where(pred == 2, "filtered-smith", base))
    guided = np.isfinite(p.convergence_length_ft)
    segments = np.isfinite(p.rop_ft_per_min).sum(axis=1)
    rop_bound = (~p.depth_domain) | np.isfinite(p.delay_min)
    frozen = rop_bound & (segments > 1)
    out = np.empty(n, dtype=object)
    for i in range(n):
        out[i] = base[i] + ("+guidance" if guided[i] else "") + (
            "+frozen-rop" if frozen[i] else "")
    return out


def _expand(p: DesignPoints):
    """Every frozen operating point: (run index, ROP, inclination, first inclination of its
    run) arrays [m]."""
    rop, inc = p.rop_ft_per_min, p.inc_rad
    n, k = rop.shape
    j = inc.shape[1]
    ok = np.isfinite(rop)[:, :, None] & np.isfinite(inc)[:, None, :]
    run = np.broadcast_to(np.arange(n)[:, None, None], (n, k, j))[ok]
    v = np.broadcast_to(rop[:, :, None], (n, k, j))[ok]
    i = np.broadcast_to(inc[:, None, :], (n, k, j))[ok]
    first_inc = np.cumsum(np.isfinite(inc), axis=1) == 1
    first = np.broadcast_to(first_inc[:, None, :], (n, k, j))[ok]
    if np.unique(run).size < n:
        missing = np.setdiff1d(np.arange(n), run)
        raise ValueError(f"design point {int(missing[0])}: no ROP segment or no inclination")
    return run, v, np.clip(i, MIN_INC_RAD, math.pi - MIN_INC_RAD), first


def _loops(p: DesignPoints, run, v, inc):
    """Both loops at the frozen points, in each loop's own unit: dict of arrays [m]."""
    depth = p.depth_domain[run]
    kdls = p.kdls_rad_per_ft[run]
    g = np.where(depth, 1.0, v) * kdls * p.gain_scale[run]
    s = np.sin(inc)
    comp = p.compensator[run]
    s0 = np.sin(p.inc0_rad[run])
    x3 = 1.0 / s0 - 0.5 * math.pi * (s - s0)
    factor = np.where(comp == L.COMP_EXACT, 1.0,
                      np.where(comp == L.COMP_QB, 1.0 / (s * x3), 1.0 / s))
    c = np.where(depth, 1.0, v) * p.drop_rate_rad_per_ft[run] * np.cos(inc)
    d = p.sensor_offset_ft[run]
    fixed = p.delay_min[run]
    tau = np.where(np.isnan(fixed), np.where(depth, d, d / v),
                   np.where(depth, v * fixed, fixed))
    interval = p.survey_interval_ft[run]
    sampled = np.isfinite(interval)
    period = np.where(sampled, np.where(depth, interval, interval / v), 0.0)
    delta = p.convergence_length_ft[run]
    beta = d + np.where(sampled, 0.5 * interval, 0.0)
    g1 = 1.0 + beta / delta  # nan without guidance
    g0 = np.where(depth, 1.0, v) / delta
    return {"depth": depth, "v": v, "inc": inc, "tau": tau, "period": period, "g1": g1,
            "g0": g0, "g_inc": g, "g_azi": g * factor, "c": c,
            "kpi": p.kpi[run], "kii": p.kii[run], "kpa": p.kpa[run], "kia": p.kia[run]}


def _unique_margins(g, kp, ki, c, tau, period, g1, g0, mode):
    """:func:`~drillctl.stability.sampled.loop_margins` on the distinct loops only (rows
    sorted by :func:`numpy.lexsort`, equal neighbours computed once)."""
    rows = np.stack([g, kp, ki, c, tau, period, np.nan_to_num(g1, nan=-1.0),
                     np.nan_to_num(g0, nan=-1.0)])
    order = np.lexsort(rows[::-1])
    srt = rows[:, order]
    new = np.ones(order.size, dtype=bool)
    new[1:] = np.any(srt[:, 1:] != srt[:, :-1], axis=0)
    uniq = srt[:, new]
    inv = np.empty(order.size, dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    g1u = np.where(uniq[6] == -1.0, np.nan, uniq[6])
    g0u = np.where(uniq[7] == -1.0, np.nan, uniq[7])
    m = loop_margins(uniq[0], uniq[1], uniq[2], uniq[3], delay=uniq[4], period=uniq[5],
                     guidance_g1=g1u, guidance_g0=g0u, mode=mode)
    return {f.name: getattr(m, f.name)[inv] for f in fields(m)}


def _smith_margins(lp, ch, sel, p: DesignPoints, run, mode):
    """Margins of the Smith-predictor points ``sel`` (continuous only) as
    :func:`_unique_margins` gives them, by :func:`drillctl.stability.smith.smith_margins`."""
    from .smith import smith_margins

    g = lp[f"g_{ch}"][sel]
    kp = lp[f"kp{ch[0]}"][sel]
    ki = lp[f"ki{ch[0]}"][sel]
    c = lp["c"][sel] if ch == "inc" else np.zeros(sel.size)
    tau = lp["tau"][sel]
    r = run[sel]
    # the model: K^ = scale K at the model's linearisation point (azimuth: 1/sin of the
    # initial inclination, so the model-to-plant gain ratio moves with the inclination)
    ratio = p.predictor_kdls_scale[r]
    if ch == "azi":
        ratio = ratio * np.sin(lp["inc"][sel]) / np.sin(p.inc0_rad[r])
    filt = p.predictor[r] == 2
    tau_m = tau * p.predictor_delay_scale[r]
    out = {k: np.full(sel.size, np.nan) for k in (
        "delay_margin", "delay_margin_lower", "phase_margin_rad", "gain_margin",
        "gain_margin_lower", "crossover_rad_per_unit")}
    out["stable"] = np.zeros(sel.size, dtype=bool)
    out["stable_without_delay"] = np.zeros(sel.size, dtype=bool)
    cache: dict = {}
    for q in range(sel.size):
        key = (g[q], kp[q], ki[q], c[q], tau[q], ratio[q], tau_m[q], bool(filt[q]))
        if key not in cache:
            cache[key] = smith_margins(g[q], kp[q], ki[q], c[q], tau[q], g[q] * ratio[q],
                                       tau_m[q], filtered=bool(filt[q]))
        m = cache[key]
        out["stable"][q] = m.stable
        out["delay_margin"][q] = m.delay_margin
        out["delay_margin_lower"][q] = 0.0 if m.stable else np.nan
        if m.stable and mode != 0:
            out["phase_margin_rad"][q] = m.phase_margin_rad
            out["gain_margin"][q] = m.gain_margin
            out["gain_margin_lower"][q] = m.gain_margin_lower
            out["crossover_rad_per_unit"][q] = m.crossover
    return out


def _margins_at(lp, ch, p, run, pts, mode):
    """Margins of loop ``ch`` at the frozen points ``pts`` (indices into ``lp``)."""
    keys = {"inc": ("g_inc", "kpi", "kii"), "azi": ("g_azi", "kpa", "kia")}[ch]
    sub = {k: v[pts] for k, v in lp.items()}
    c = sub["c"] if ch == "inc" else np.zeros(pts.size)
    # a predictor with no delay to predict leaves the loop as it is (its model part is 0)
    smith = (p.predictor[run[pts]] != 0) & (sub["tau"] > 0.0)
    res = _unique_margins(sub[keys[0]], sub[keys[1]], sub[keys[2]], c, sub["tau"],
                          sub["period"], sub["g1"], sub["g0"], mode)
    if smith.any():
        sm = _smith_margins(sub, ch, np.flatnonzero(smith), p, run[pts], mode)
        for k, v in sm.items():
            res[k] = np.array(res[k], copy=True)
            res[k][smith] = v
    return res


def _first_of_runs(keys, r):
    """Per design point (in run order), the index of its frozen point with the smallest
    ``keys`` (``r``: each frozen point's design point)."""
    order = np.lexsort((keys, r))
    head = np.ones(r.size, dtype=bool)
    head[1:] = r[order][1:] != r[order][:-1]
    return order[head]


def _loop_at_design(lp, ch, p: DesignPoints, run, first) -> LoopAtDesign:
    n = len(p)
    # the inclination loop depends on the inclination only through the drop-rate pole
    pts = np.flatnonzero(first | (p.drop_rate_rad_per_ft[run] != 0.0)) if ch == "inc" \
        else np.arange(run.size)
    res = _margins_at(lp, ch, p, run, pts, mode=1)
    r = run[pts]
    v = lp["v"][pts]
    dep = lp["depth"][pts]
    to_min = np.where(dep, 1.0 / v, 1.0)
    to_ft = np.where(dep, 1.0, v)
    dm = res["delay_margin"]
    head = dm - lp["tau"][pts]
    # the binding point: the smallest headroom in the unit of the delay's own parameter,
    # feet when the delay follows the sensor offset (eq 72), minutes for a fixed delay
    fixed = np.isfinite(p.delay_min[r])
    b = _first_of_runs(np.where(fixed, head * to_min, head * to_ft), r)

    def worst(values, ufunc, start):
        out = np.full(n, start, dtype=np.asarray(values).dtype)
        ufunc.at(out, r, values)
        return out

    stable = worst(res["stable"], np.logical_and, True)
    pm = np.where(np.isnan(res["phase_margin_rad"]), np.inf, res["phase_margin_rad"])
    at_pm = _first_of_runs(pm, r)  # the smallest phase margin, and its crossover
    gm = worst(np.where(np.isnan(res["gain_margin"]), 0.0, res["gain_margin"]), np.minimum,
               np.inf)
    gm_low = worst(np.where(np.isnan(res["gain_margin_lower"]), np.inf,
                            res["gain_margin_lower"]), np.maximum, 0.0)
    bad = ~stable
    return LoopAtDesign(
        delay_margin_min=(dm * to_min)[b],
        delay_margin_ft=(dm * to_ft)[b],
        delay_headroom_min=(head * to_min)[b],
        delay_headroom_ft=(head * to_ft)[b],
        delay_margin_lower_ft=(res["delay_margin_lower"] * to_ft)[b],
        phase_margin_deg=np.where(bad, np.nan, np.degrees(pm[at_pm])),
        gain_margin=np.where(bad, np.nan, gm),
        gain_margin_lower=np.where(bad, np.nan, gm_low),
        crossover_rad_per_min=np.where(bad, np.nan,
                                       (res["crossover_rad_per_unit"] / to_min)[at_pm]),
        stable=stable,
        inc_rad=lp["inc"][pts][b],
        rop_ft_per_min=v[b],
    )


def design_margins(points: DesignPoints) -> DesignMargins:
    """Margins of both attitude loops, as they run, at every design point.

    Parameters
    ----------
    points : DesignPoints

    Returns
    -------
    DesignMargins
        Arrays [n], one entry per design point (module docstring for what is analysed).
    """
    run, v, inc, first = _expand(points)
    lp = _loops(points, run, v, inc)
    incl = _loop_at_design(lp, "inc", points, run, first)
    azi = _loop_at_design(lp, "azi", points, run, first)
    return DesignMargins(inclination=incl, azimuth=azi,
                         loops_stable=incl.stable & azi.stable, method=method_names(points))
