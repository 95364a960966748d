"""Independent tight-tolerance reference of the closed-loop LFM with its events.

Not a test file: an importable helper (``from reference_events import reference_events``).
It uses none of drillctl's kernels, packing or step rule; of drillctl it uses the well
plan's minimum-curvature geometry (:func:`drillctl.wellpath.plan.plan_at`, tested against
closed forms in ``test_wellpath_mincurve.py``), the survey noise draws
(:func:`drillctl.wellpath.survey.draw`: input data) and the eq (61) compensator
(:func:`drillctl.models.kinematic.qb_x3`).

The closed loop (paper eqs 2-3, 56-61, read as docs/paper.md; the spec the LFM kernel
implements): states inc, azi, zi, za and the position (TVD, north, east);

* the measurement: the attitude the bit had where the sensor is (``tool.delay`` fixed, or
  depth(t) - depth(t_m) = d_t of the ROP schedule), the initial attitude before the run;
  with ``[survey]`` the latest station taken (station j at drilled depth j * interval,
  taken when the bit is d_t deeper, the attitude at the station's depth plus its drawn
  errors), the initial attitude before the first;
* the reference: the target, or with a plan the plan's attitude at the bit's MD plus the
  look-ahead (``guidance = "attitude"``), or the line-of-sight law written out below in
  plain numpy (``"position"``);
* e = r - m; U_inc = g (k_pi e_inc + k_ii zi), U~_azi = g (k_pa e_azi + k_ia za), the
  compensator (none, quasi-bilinear U~/x3, exact U~ sin(m_inc)); duty = |U|; with
  ``saturate`` and duty > 1 both divided by duty;
* inc' = V (K_dls U_inc - alpha sin inc), azi' = V / sin(inc) (K_dls U_azi - V_tr);
  zi' = e_inc (time domain) or V e_inc (depth domain), za' alike; with conditional
  anti-windup, while clipped, an integrator whose error has its control's sign is held;
* TVD' = V cos inc, N' = V sin inc cos azi, E' = V sin inc sin azi.

Method: the run is cut at every known breakpoint (t = 0, ROP and formation changes, station
take times, the bit's depth plus the look-ahead passing a plan station; the images of 0 and
of the schedule changes under the delay), and into pieces no longer than the smallest
delay so that every delayed read falls into a finished piece.  In a piece the discrete mode
(clip, the two holds) is frozen and its switches are located by ``solve_ivp``'s event
detection (terminal events on duty^2 - 1 and e U), where the mode changes and the
integration restarts.  scipy DOP853, rtol 1e-11, atol 1e-13: smooth pieces, so the
integrator keeps its order (about 1e-10 rad, as :mod:`reference`).
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp

from drillctl.models.kinematic import qb_x3

RTOL = 1e-11
ATOL = 1e-13
#: Hysteresis of the switching functions (duty^2 - 1, e U; both O(0.1-1)): a switch is
#: taken 1e-13 past its root, which moves it by 1e-13 over the function's rate (about
#: 1e-10 min for rates of 1e-3 /min): an attitude error below 1e-12 rad.
HYST = 1e-13


class _Rop:
    """A piecewise-constant ROP schedule: depth drilled at t, and its inverse."""

    def __init__(self, sched):
        self.t = [float(t) for t, _ in sched]
        self.v = [float(v) for _, v in sched]
        self.d = [0.0]
        for k in range(1, len(self.t)):
            self.d.append(self.d[-1] + self.v[k - 1] * (self.t[k] - self.t[k - 1]))

    def seg(self, t):
        return max(0, bisect.bisect_right(self.t, t) - 1)

    def depth(self, t):
        k = self.seg(t)
        return self.d[k] + self.v[k] * (t - self.t[k])

    def time(self, depth):
        k = max(0, bisect.bisect_right(self.d, depth) - 1)
        return self.t[k] + (depth - self.d[k]) / self.v[k]


def _stations(scen, rop, t_end):
    """(t_take, t_meas, inc error, azi error) of each station the sensor reaches."""
    from drillctl.wellpath.survey import draw

    sv, d_t = scen.survey, scen.tool.sensor_offset_ft
    total = rop.depth(t_end)
    n = int(math.floor((total - d_t) / sv.interval_ft * (1.0 + 1e-12))) + 1 if total >= d_t \
        else 0
    d_inc, d_azi = draw(sv, scen.seed, max(n, 0))
    out = []
    for j in range(max(n, 0)):
        dep = j * sv.interval_ft
        take = rop.time(dep + d_t)
        meas = take - scen.tool.delay_min if scen.tool.delay_min is not None else rop.time(dep)
        out.append((take, meas, float(d_inc[j]), float(d_azi[j])))
    return out


def reference_events(scen, t_eval_min, formation=None, los=None):
    """Integrate the closed loop of ``scen`` with its events, to tight tolerance.

    Parameters
    ----------
    scen : drillctl.scenario.Scenario
        No Smith predictor.
    t_eval_min : array_like (n,)
        Sorted output times [min], >= 0.
    formation : list of (t_min, alpha_rad_per_ft, vtr_rad_per_ft), optional
        Piecewise-constant formation; default: the scenario's values and ``steps``.
    los : callable, optional
        ``los(x_hat [3], bit_md_ft) -> (r_inc, r_azi)``: the position-guidance law (a plan
        with ``guidance = "position"`` needs it; see ``test_guidance.py``).  With surveys
        x_hat is given by ``known_position`` below; continuously, the sensor's position
        projected over d_t.

    Returns
    -------
    dict with ``t_min``, ``inc_rad``, ``azi_rad``, ``tvd_ft``, ``north_ft``, ``east_ft``,
    ``md_ft``, ``u_inc``, ``u_azi`` (after saturation), ``inc_meas_rad``, ``azi_meas_rad``
    (ndarray (n,)) and ``switches`` (the located mode switches, a list of times).
    """
    tool, dist, c = scen.tool, scen.disturbance, scen.controller
    if c.predictor != "none":
        raise ValueError("reference_events has no Smith predictor")
    rop = _Rop(tool.rop_schedule)
    if formation is None:
        formation = [(0.0, dist.drop_rate_rad_per_ft, dist.turn_rate_rad_per_ft)]
        formation += [(s.t_min, s.drop_rate_rad_per_ft, s.turn_rate_rad_per_ft)
                      for s in dist.steps]
    formation = sorted(formation)
    f_t = [f[0] for f in formation]
    t_eval = np.asarray(t_eval_min, dtype=float)
    t_end = float(t_eval[-1])
    kdls = tool.kdls_rad_per_ft
    depth_domain = c.domain == "depth"
    if c.gain_basis == "per-a":
        g = 1.0 / kdls if depth_domain else 1.0 / (rop.v[0] * kdls)
    else:
        g = 1.0
    kii = c.kii_per_ft if depth_domain else c.kii_per_min
    kia = c.kia_per_ft if depth_domain else c.kia_per_min
    inc0, azi0 = scen.initial.inc_rad, scen.initial.azi_rad
    md0 = scen.start.md_ft
    x0 = np.array([scen.start.tvd_ft, scen.start.north_ft, scen.start.east_ft])
    plan = scen.plan
    guidance = plan.guidance if plan is not None else "target"
    if guidance == "position" and los is None:
        raise ValueError("position guidance needs the law (los)")

    d_t = tool.sensor_offset_ft
    if tool.delay_min is not None:
        tau_min = float(tool.delay_min)

        def t_sensor(t):
            return t - tool.delay_min

        def image(b):
            return b + tool.delay_min
    else:
        tau_min = d_t / max(rop.v)

        def t_sensor(t):
            dep = rop.depth(t) - d_t
            return rop.time(dep) if dep > 0.0 else dep / rop.v[0]

        def image(b):
            return rop.time(rop.depth(b) + d_t)

    stations = _stations(scen, rop, t_end) if scen.survey is not None else []
    takes = [s[0] for s in stations]

    # the plan reference's azimuth branch (the run's initial azimuth)
    if plan is not None:
        from drillctl.wellpath.plan import plan_at, reference_attitude

        _, a_ref = reference_attitude(plan, [md0])
        shift = 2.0 * math.pi * round((azi0 - float(a_ref[0])) / (2.0 * math.pi))

    # breakpoints
    changes = {0.0} | set(rop.t) | set(f_t)
    cuts = set(takes)
    for b in changes:
        while b <= t_end:
            cuts.add(b)
            if tau_min <= 0.0 or scen.survey is not None:
                break
            b = image(b)
    if guidance == "attitude":
        for st in plan.md_ft:
            dep = st - plan.look_ahead_ft - md0
            if 0.0 < dep < rop.depth(t_end):
                cuts.add(rop.time(dep))
    cuts = sorted(x for x in cuts if 0.0 <= x < t_end) + [t_end]
    grid = [0.0]
    step = tau_min if tau_min > 0.0 and scen.survey is None else math.inf
    for a, b in zip(cuts, cuts[1:], strict=False):
        n = max(1, math.ceil((b - a) / step - 1e-9)) if math.isfinite(step) else 1
        grid += list(np.linspace(a, b, n + 1)[1:])

    y0 = np.array([inc0, azi0, 0.0, 0.0, *x0])
    starts, sols = [], []

    def state(t):
        if t <= 0.0 or not starts:
            return y0
        k = bisect.bisect_left(starts, t) - 1
        return sols[max(k, 0)](t)

    piece = {"station": -1}  # the station in force over the piece being integrated

    def measured(t):
        if scen.survey is not None:
            k = piece["station"]
            if k < 0:
                return inc0, azi0
            s = stations[k]
            m = state(s[1])
            return m[0] + s[2], m[1] + s[3]
        if tau_min <= 0.0:
            return None
        m = state(t_sensor(t)) if t_sensor(t) > 0.0 else y0
        return m[0], m[1]

    def known_position(t, y):
        """The position the controller knows: minimum curvature over the measured stations
        projected straight to the bit (surveys), or the sensor's position projected over
        d_t along the measured direction (continuous; without a delay the bit's own, y)."""
        md_bit = md0 + rop.depth(t)
        if scen.survey is not None:
            k = piece["station"]
            pos, md, tv = x0.copy(), md0, _dir(inc0, azi0)
            for j in range(k + 1):
                s = stations[j]
                m = state(s[1])
                t2 = _dir(m[0] + s[2], m[1] + s[3])
                md2 = md0 + j * scen.survey.interval_ft
                pos = pos + _mincurve_step(md2 - md, tv, t2)
                md, tv = md2, t2
            return pos + (md_bit - md) * tv
        if tau_min <= 0.0:
            return np.asarray(y[4:7], dtype=float)
        ts = t_sensor(t)
        if ts <= 0.0:  # the hole behind the start: straight along the initial direction
            return x0 + (md_bit - md0) * _dir(inc0, azi0)
        m = state(ts)
        return m[4:7] + d_t * _dir(m[0], m[1])

    def reference(t, y):
        if guidance == "target":
            return scen.target.inc_rad, scen.target.azi_rad
        md_bit = md0 + rop.depth(t)
        if guidance == "attitude":
            inc, azi, _ = plan_at(plan, [md_bit + plan.look_ahead_ft])
            return float(inc[0]), float(azi[0]) + shift
        ri, ra = los(known_position(t, y), md_bit)
        return ri, ra + shift

    def controls(t, y):
        m = measured(t)
        mi, ma = (y[0], y[1]) if m is None else m
        ri, ra = reference(t, y)
        e_i, e_a = ri - mi, ra - ma
        u_i = g * (c.kpi * e_i + kii * y[2])
        ut = g * (c.kpa * e_a + kia * y[3])
        if c.compensator == "none":
            u_a = ut
        elif c.compensator == "quasi-bilinear":
            u_a = ut / qb_x3(mi, inc0)
        else:
            u_a = ut * math.sin(mi)
        return u_i, u_a, e_i, e_a

    def values_code(t, y):
        u_i, u_a, e_i, e_a = controls(t, y)
        duty2 = u_i * u_i + u_a * u_a
        clip = c.saturate and duty2 > 1.0
        aw = c.antiwindup == "conditional"
        return (1 if clip else 0) + (2 if clip and aw and e_i * u_i > 0.0 else 0) + \
            (4 if clip and aw and e_a * u_a > 0.0 else 0)

    def rhs(t, y, code, v, alpha, vtr):
        u_i, u_a, e_i, e_a = controls(t, y)
        if code & 1:
            d = math.hypot(u_i, u_a)
            u_i, u_a = u_i / d, u_a / d
        q = v if depth_domain else 1.0
        s = math.sin(y[0])
        return np.array([v * (kdls * u_i - alpha * s), v / s * (kdls * u_a - vtr),
                         0.0 if code & 2 else e_i * q, 0.0 if code & 4 else e_a * q,
                         v * math.cos(y[0]), v * s * math.cos(y[1]), v * s * math.sin(y[1])])

    def events(code):
        evs = []
        if not c.saturate:
            return evs, []
        which = []

        # a hysteresis of HYST on each switching function: at a located switch the function
        # is zero and, in a mode that holds it there (clipped with both integrators held
        # and the measurement held: the demand is constant), its rounding would fire the
        # event again at once; the switch time moves by HYST over the function's rate
        sgn = 1.0 if code & 1 else -1.0

        def clip_fn(t, y, sgn=sgn):
            u_i, u_a, _, _ = controls(t, y)
            return u_i * u_i + u_a * u_a - 1.0 + sgn * HYST

        clip_fn.terminal = True
        clip_fn.direction = -1.0 if code & 1 else 1.0
        evs.append(clip_fn)
        which.append(1)
        if c.antiwindup == "conditional" and code & 1:
            for bit, k in ((2, 2), (4, 3)):
                def hold_fn(t, y, k=k, sgn=1.0 if code & bit else -1.0):
                    u_i, u_a, e_i, e_a = controls(t, y)
                    return (e_i * u_i if k == 2 else e_a * u_a) + sgn * HYST

                hold_fn.terminal = True
                hold_fn.direction = -1.0 if code & bit else 1.0
                evs.append(hold_fn)
                which.append(bit)
        return evs, which

    kw = dict(method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
    y = y0
    switches = []
    piece["station"] = bisect.bisect_right(takes, 0.0) - 1
    code = values_code(0.0, y)
    for a, b in zip(grid, grid[1:], strict=False):
        tm = 0.5 * (a + b)
        v = rop.v[rop.seg(tm)]
        kf = max(0, bisect.bisect_right(f_t, tm) - 1)
        alpha, vtr = formation[kf][1], formation[kf][2]
        piece["station"] = bisect.bisect_right(takes, tm) - 1
        t = a
        if a > 0.0:
            code = values_code(a, y)  # after a known event the values decide
        while t < b:
            evs, which = events(code)
            sol = solve_ivp(lambda tt, yy, code=code, v=v, al=alpha, vt=vtr:
                            rhs(tt, yy, code, v, al, vt), (t, b), y, events=evs, **kw)
            if not sol.success:
                raise RuntimeError(f"reference integration failed: {sol.message}")
            starts.append(t)
            sols.append(sol.sol)
            y = sol.y[:, -1]
            if sol.status == 1:  # a switch: flip it (clip on: the holds from the values)
                k = next(i for i, te in enumerate(sol.t_events) if te.size)
                te = float(sol.t_events[k][0])
                y = sol.y_events[k][0]
                bit = which[k]
                code ^= bit
                if bit == 1:  # clipped from te on: the holds from e U > 0 there
                    u_i, u_a, e_i, e_a = controls(te, y)
                    aw = c.antiwindup == "conditional"
                    code = (1 + (2 if aw and e_i * u_i > 0.0 else 0)
                            + (4 if aw and e_a * u_a > 0.0 else 0)) if code & 1 else 0
                switches.append(te)
                if te <= t + 1e-12 * max(1.0, b - a):
                    raise RuntimeError(f"chattering switches at t = {te} min")
                t = te
            else:
                t = b
    x = np.array([state(tt) for tt in t_eval])
    u = np.empty((t_eval.size, 2))
    meas = np.empty((t_eval.size, 2))
    for n, (tt, yy) in enumerate(zip(t_eval, x, strict=True)):
        piece["station"] = bisect.bisect_right(takes, tt) - 1
        u_i, u_a, _, _ = controls(tt, yy)
        d = math.hypot(u_i, u_a)
        u[n] = (u_i / d, u_a / d) if c.saturate and d > 1.0 else (u_i, u_a)
        m = measured(tt)
        meas[n] = (yy[0], yy[1]) if m is None else m
    return {"t_min": t_eval.copy(), "inc_rad": x[:, 0], "azi_rad": x[:, 1],
            "u_inc": u[:, 0], "u_azi": u[:, 1], "inc_meas_rad": meas[:, 0],
            "azi_meas_rad": meas[:, 1],
            "tvd_ft": x[:, 4], "north_ft": x[:, 5], "east_ft": x[:, 6],
            "md_ft": np.array([md0 + rop.depth(tt) for tt in t_eval]), "switches": switches}


def _dir(inc, azi):
    return np.array([math.cos(inc), math.sin(inc) * math.cos(azi),
                     math.sin(inc) * math.sin(azi)])


def _mincurve_step(dmd, t1, t2):
    """Minimum-curvature position increment over a course dmd from direction t1 to t2."""
    beta = 2.0 * math.asin(min(1.0, np.linalg.norm(t2 - t1) / 2.0))
    rf = 1.0 + beta * beta / 12.0 if beta < 1e-4 else 2.0 / beta * math.tan(beta / 2.0)
    return 0.5 * dmd * rf * (t1 + t2)
