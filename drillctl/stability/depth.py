"""Attitude-loop margins in feet, of time- and depth-domain loops, with or without a Smith
predictor (beyond the paper).

The sensor offset ``d_t`` is a length and the formation acts per foot drilled, while the
time-domain controllers of Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling and
Control of Directional Drilling" (eqs 56-61) act per minute: their loop (eqs 66-69,
:mod:`drillctl.stability.attitude`) has the plant gain ``a = V_rop K_dls`` and the delay
``tau = d_t / V_rop`` (eq 72), both moving with the ROP.

Time-domain loop
    ``g (k_p s + k_i) / (s (s + c)) e^{-s tau}``, s in 1/min; its delay margin in minutes
    times ``V_rop`` is the delay margin as a length of hole.  It changes with the ROP.
Depth-domain loop
    With the integrators over drilled length (``U = k_p e + k_i int e ds``) and ``s`` the
    Laplace variable over length, eq (2) reads ``d inc / ds = K_dls U - alpha sin inc``:
    the loop is ``g_d (k_p s + k_i) / (s (s + c_d)) e^{-s d_t}`` with
    ``g_d = K_dls k`` (``k`` = 1, or ``1 / (K_dls 1 ft)`` for ``gain_basis = "per-a"``;
    azimuth uncompensated: ``/ sin(inc0)``), ``k_i`` in 1/ft, ``c_d = alpha cos(inc0)``
    [1/ft] and the delay ``d_t`` [ft].  None of it depends on the ROP: its margins in feet
    are invariant to the ROP; in minutes they are the feet divided by ``V_rop`` (and its
    crossover in rad/min the rad/ft times ``V_rop``).
Smith predictor
    The loop's exact margins with a (mismatched) model, :func:`drillctl.stability.smith.
    smith_margins`, in the loop's own units (min or ft); the model gain is
    ``predictor_kdls_scale`` times the true one and its delay ``predictor_delay_scale``
    times the true one.  Gain margin: the plant-gain factor, model fixed.

:func:`scenario_margin_columns` gives every run's columns of
:data:`drillctl.stability.run_margins.MARGIN_COLUMNS`, the feet included
(:func:`loop_margin_row` adds the loop's delay as a length, ``sensor_offset_ft``, which
``drillctl stability`` shows).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..gains import gain_scale
from ..scenario import Scenario
from .pi_margins import pi_loop_margins
from .smith import smith_margins

#: One line for reports: which margin is invariant to the ROP.
ROP_INVARIANCE_NOTE = (
    "depth-domain loops: the delay margin in ft is invariant to the ROP (minutes = ft / "
    "V_rop); time-domain loops: neither is (ft = minutes x V_rop, both move with the ROP)")


def loop_parameters(scen: Scenario, include_drop_rate: bool = False) -> dict:
    """Both attitude loops of a scenario in the loop's own units (time: min; depth: ft).

    Returns
    -------
    dict
        ``g_inc``, ``g_azi``, ``kpi``, ``kii``, ``kpa``, ``kia``, ``c``, ``tau`` (delay),
        ``to_min`` (factor from the loop's delay unit to minutes: 1 or 1 / V_rop) and
        ``rop_ft_per_min``.
    """
    ctl, tool = scen.controller, scen.tool
    rop = tool.rop_ft_per_min
    inc0 = scen.initial.inc_rad
    alpha = scen.disturbance.drop_rate_rad_per_ft if include_drop_rate else 0.0
    depth = ctl.domain == "depth"
    k = gain_scale(scen)  # 1, or per-a: 1/(K_dls 1 ft) in depth, 1/(a 1 min) in time
    if depth:
        g = tool.kdls_rad_per_ft * k
        c = alpha * math.cos(inc0)
        tau = tool.delay0_min * rop  # the sensor offset (or a fixed delay as a length)
        to_min = 1.0 / rop
    else:
        g = tool.plant_gain_per_min * k
        c = rop * alpha * math.cos(inc0)
        tau = tool.delay0_min
        to_min = 1.0
    g_azi = g if ctl.compensator != "none" else g / math.sin(inc0)
    return {"g_inc": g, "g_azi": g_azi, "kpi": ctl.kpi, "kii": ctl.kii_internal,
            "kpa": ctl.kpa, "kia": ctl.kia_internal, "c": c, "tau": tau, "to_min": to_min,
            "rop_ft_per_min": rop}


def _columns(prefix: str, dm, pm, gm, wc, to_min, rop) -> dict:
    """One loop's margin columns from margins in the loop's units."""
    return {
        f"{prefix}_delay_margin_min": dm * to_min,
        f"{prefix}_delay_margin_ft": dm * to_min * rop,
        f"{prefix}_phase_margin_deg": math.degrees(pm),
        f"{prefix}_gain_margin": gm,
        f"{prefix}_crossover_rad_per_min": wc / to_min,
    }


def loop_margin_row(scen: Scenario, include_drop_rate: bool = False) -> dict:
    """Margin columns of one depth-domain or Smith-predictor run (module docstring)."""
    p = loop_parameters(scen, include_drop_rate)
    ctl = scen.controller
    row, stable = {}, True
    for prefix, g, kp, ki, c in (("inc", p["g_inc"], p["kpi"], p["kii"], p["c"]),
                                 ("azi", p["g_azi"], p["kpa"], p["kia"], 0.0)):
        if ctl.predictor != "none" and p["tau"] > 0.0:
            m = smith_margins(g, kp, ki, c, p["tau"], g * ctl.predictor_kdls_scale,
                              p["tau"] * ctl.predictor_delay_scale,
                              filtered=ctl.predictor == "filtered-smith")
            dm, pm, gm, wc, ok = (m.delay_margin, m.phase_margin_rad, m.gain_margin,
                                  m.crossover, m.stable)
        else:
            m = pi_loop_margins(np.array([g]), np.array([kp]), np.array([ki]),
                                np.array([c]), np.array([p["tau"]]))
            dm, pm, gm, wc, ok = (float(m["delay_margin_min"][0]),
                                  float(m["phase_margin_rad"][0]), float(m["gain_margin"][0]),
                                  float(m["crossover_rad_per_min"][0]), bool(m["stable"][0]))
        row.update(_columns(prefix, dm, pm, gm, wc, p["to_min"], p["rop_ft_per_min"]))
        stable = stable and ok
    row["loops_stable"] = stable
    row["sensor_offset_ft"] = p["tau"] * p["to_min"] * p["rop_ft_per_min"]
    return row


def scenario_margin_columns(
    scenarios: Sequence[Scenario], time_columns: dict, include_drop_rate: bool = False
) -> dict:
    """Replace the rows of depth-domain and Smith-predictor runs in ``time_columns`` (the
    time-domain closed form of every run) by :func:`loop_margin_row`."""
    special = [i for i, s in enumerate(scenarios)
               if s.controller.domain == "depth" or s.controller.predictor != "none"]
    for i in special:
        row = loop_margin_row(scenarios[i], include_drop_rate)
        for key in time_columns:
            time_columns[key][i] = row[key]
    return time_columns


def equivalent_in_domain(scen: Scenario, domain: str) -> Scenario:
    """The scenario's controller in ``domain``, equal to it at the scenario's initial ROP
    (``k_i [1/ft] = k_i [1/min] / V_rop``; per-a gains also rescaled so that the loop is the
    same: the time-domain output scale 1/(a 1 min) is 1/(K_dls 1 ft) times 1 ft/(V 1 min))."""
    from dataclasses import replace

    ctl = scen.controller
    if ctl.domain == domain:
        return scen
    v = scen.tool.rop_ft_per_min
    # per-a: g_time = 1/(V K 1 min), g_depth = 1/(K 1 ft): g_time = g_depth / (V [ft/min])
    f = 1.0 / v if ctl.gain_basis == "per-a" else 1.0
    if domain == "depth":
        new = replace(ctl, domain="depth", kpi=ctl.kpi * f, kpa=ctl.kpa * f,
                      kii_per_ft=ctl.kii_per_min / v * f, kia_per_ft=ctl.kia_per_min / v * f,
                      kii_per_min=0.0, kia_per_min=0.0)
    else:
        new = replace(ctl, domain="time", kpi=ctl.kpi / f, kpa=ctl.kpa / f,
                      kii_per_min=ctl.kii_per_ft * v / f, kia_per_min=ctl.kia_per_ft * v / f,
                      kii_per_ft=0.0, kia_per_ft=0.0)
    return replace(scen, controller=new)


def domain_margins(scen: Scenario, include_drop_rate: bool = False) -> dict:
    """Margins in minutes and feet of the scenario's controller in both domains (the other
    domain's controller equal to it at the scenario's ROP), for ``drillctl stability``.

    Returns
    -------
    dict
        ``{"time": row, "depth": row, "note": ROP_INVARIANCE_NOTE}`` with the rows of
        :func:`loop_margin_row`.
    """
    return {d: loop_margin_row(equivalent_in_domain(scen, d), include_drop_rate)
            for d in ("time", "depth")} | {"note": ROP_INVARIANCE_NOTE}
