"""What ``controller.gain_basis`` means: the factor on the controller outputs.

``gain_basis = "physical"`` uses the gains as written (factor 1).  ``"per-a"`` reads them per
unit of plant gain, the second reading of the paper's Table 3 gains (Inyang, I. J. and
Whidborne, J. F., "Quasi-Bilinear Modelling and Control of Directional Drilling"): both
controller outputs are multiplied by ``1 / (a_ref * 1 min)`` with the plant gain
``a_ref = V_rop(0) K_dls`` [rad/min] (eq 7) in the time domain, or by ``1 / (K_dls * 1 ft)``
in the depth domain.  The kernels take the factor as ``GAIN_SCALE``
(:mod:`drillctl.kernels.layout`); the attitude-loop analysis
(:mod:`drillctl.stability.attitude`) uses its time-domain value.
"""

from __future__ import annotations

import numpy as np

from .scenario import Scenario

__all__ = ["gain_scale", "gain_scales"]


def gain_scale(scen: Scenario, domain: str | None = None) -> float:
    """Factor on the controller outputs of a scenario: 1, or for ``gain_basis = "per-a"``
    1/(a_ref * 1 min) (time domain) or 1/(K_dls * 1 ft) (depth domain).

    Parameters
    ----------
    scen : Scenario
    domain : {"time", "depth"}, optional
        The controller domain to take the factor in; defaults to the scenario's.
    """
    c = scen.controller
    depth = (c.domain if domain is None else domain) == "depth"
    return float(gain_scales(c.gain_basis == "per-a", depth,
                             scen.tool.rop_ft_per_min, scen.tool.kdls_rad_per_ft))


def gain_scales(per_a, depth, rop_ft_per_min, kdls_rad_per_ft):
    """:func:`gain_scale` over arrays: where ``per_a``, 1/(a_ref * 1 min) with the plant gain
    a_ref = V_rop(0) K_dls [rad/min] (eq 7), or 1/(K_dls * 1 ft) where ``depth``; else 1."""
    kdls = np.asarray(kdls_rad_per_ft, dtype=float)
    per_time = 1.0 / (np.multiply(rop_ft_per_min, kdls) * 1.0)
    return np.where(per_a, np.where(depth, 1.0 / (kdls * 1.0), per_time), 1.0)
