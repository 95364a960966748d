"""Open-loop comparison of the three kinematic models (paper Section 3.1, Fig 3; claim C1).

The nonlinear model (eqs 2-3 through the control transform), Panchal's linear model
(eqs 4-5 with 1/sin(inc) frozen at the initial inclination) and the quasi-bilinear model
(eq 8) are driven side by side by the same constant virtual controls
(``Scenario.openloop.u_inc``, ``u_azi``), without disturbances (the paper ignores V_dr
and V_tr in Fig 3).  The inclinations of the three models coincide (eq 4 is exact without
saturation); the azimuths differ only through their approximation of 1/sin(inc).

The paper gives K_dls = 10 deg/100 ft, V_rop = 100 ft/hr and theta_azi = 2.5 rad, but
neither the inclination nor the input.  Both come from the Scenario.  Recommended defaults
for the reproduction (see ``tests/test_models.py`` for the measured figures):

* initial inclination 30 deg, U_inc = U_azi = 0.5 (duty 0.71, unsaturated);
* duration 600 min: with a = V_rop K_dls = 2.909e-3 rad/min the inclination moves by
  a U_inc t = 0.87 rad (30 -> 80 deg), enough for 1/sin(inc) to change by a factor 2.
  Over the 400 min default the effect is visible but smaller (30 -> 63 deg).

Measured at the recommended default (30 deg, U = (0.5, 0.5), 600 min): azimuth RMS
difference from the nonlinear model 0.302 rad (linear) vs 0.113 rad (quasi-bilinear), max
0.604 vs 0.202 rad; over 400 min 0.161 vs 0.069 rad.

What holds in general (derivation in :mod:`drillctl.models.kinematic`; tests in
``tests/test_models.py``).  The figures depend only on the inclination path, since
d azi / d inc = (U_azi / U_inc) x3(inc) in every model:

* the quasi-bilinear x3 error is |1 - (pi/2) sin(inc) sin(inc0)| < 1 times the frozen
  model's at every inclination in (0, pi), so on a path that stays on one side of 90 deg
  the quasi-bilinear azimuth is closer at every instant; the advantage vanishes as
  inc -> 0 and is largest near 90 deg (exact x3 rate at 52.9 and 127.1 deg);
* C1 in the RMS sense held on every unsaturated path scanned (start and end inclination
  on a 1-deg grid over 2..178 deg, uniform time grid), also through 90 deg;
* in the max-difference sense it fails on long paths through 90 deg that end near the
  singular inclinations (e.g. 50 -> 170 deg), where the frozen model's error changes
  sign and partly cancels;
* with saturation on (duty > 1) the nonlinear model's input is clipped while eqs (4)-(5)
  and (8) are not, and C1 can fail (e.g. 80 deg, U = (-1, 1));
* U_inc = 0 is a tie: the three azimuths coincide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError
from ..kernels.layout import n_records
from ..scenario import Scenario
from . import kinematic

#: Model names, in column order.
MODEL_NAMES = ("nonlinear", "linear", "quasi-bilinear")
_RTOL = 1e-10
_ATOL = 1e-12
#: The integration stops (SimulationError) when sin(inc) falls below this.
_SIN_MIN = 1e-3


@dataclass(frozen=True)
class OpenLoopResult:
    """Time series and error figures of the Fig 3 comparison.

    Attributes
    ----------
    t_min : ndarray (n,)
        Record times [min] (the scenario's record grid, t = 0 included).
    inc_rad, azi_rad : dict of str -> ndarray (n,)
        Inclination / azimuth [rad] per model name of :data:`MODEL_NAMES`.
    azi_rms_diff_rad : dict of str -> float
        RMS over the record grid of (azi_model - azi_nonlinear) [rad] for "linear" and
        "quasi-bilinear".
    azi_max_diff_rad : dict of str -> float
        max |azi_model - azi_nonlinear| [rad] for "linear" and "quasi-bilinear".
    inc0_rad, azi0_rad, u_inc, u_azi, plant_gain_per_min : float
        The case: initial attitude [rad], constant virtual controls [-], a at t = 0
        [rad/min].
    saturated : bool
        Whether the nonlinear model's duty was clipped (only with controller.saturate).
    """

    t_min: np.ndarray
    inc_rad: dict
    azi_rad: dict
    azi_rms_diff_rad: dict
    azi_max_diff_rad: dict
    inc0_rad: float
    azi0_rad: float
    u_inc: float
    u_azi: float
    plant_gain_per_min: float
    saturated: bool

    @property
    def qb_closer(self) -> bool:
        """Claim C1 for this case: the quasi-bilinear azimuth RMS difference is smaller."""
        return self.azi_rms_diff_rad["quasi-bilinear"] < self.azi_rms_diff_rad["linear"]

    def to_frame(self):
        """The time series as a pandas DataFrame.

        Columns ``t_min`` and ``inc_<model>_rad``, ``azi_<model>_rad`` per model, with
        ``quasi-bilinear`` spelt ``qb``.
        """
        import pandas as pd

        cols = {"t_min": self.t_min}
        for name in MODEL_NAMES:
            short = "qb" if name == "quasi-bilinear" else name
            cols[f"inc_{short}_rad"] = self.inc_rad[name]
            cols[f"azi_{short}_rad"] = self.azi_rad[name]
        return pd.DataFrame(cols)


def record_grid(duration_min: float, record_every_min: float) -> np.ndarray:
    """Record times 0, dt, 2 dt, ... up to ``duration_min`` inclusive [min]."""
    return np.arange(n_records(duration_min, record_every_min)) * record_every_min


def _rhs(t, y, rop, kdls, u_inc, u_azi, inc0, saturate):
    # y = [inc_nl, azi_nl, inc_lin, azi_lin, x1 .. x5]
    u_dls, u_tf, _ = kinematic.control_transform(u_inc, u_azi, kdls, saturate)
    dinc_nl, dazi_nl = kinematic.nonlinear_rhs(y[0], u_dls, u_tf, rop, 0.0, 0.0)
    a = rop * kdls
    dinc_lin, dazi_lin = kinematic.linear_rhs(u_inc, u_azi, a, inc0)
    dx = kinematic.quasi_bilinear_rhs(y[4:], u_inc, u_azi, a)
    return np.concatenate([[dinc_nl, dazi_nl, dinc_lin, dazi_lin], dx])


def _near_singular(t, y, *args):
    # eq (3) is singular at inc = 0 and pi: stop before the step size collapses
    return np.sin(y[0]) - _SIN_MIN


_near_singular.terminal = True


def run_openloop(scenario: Scenario) -> OpenLoopResult:
    """Integrate the three models of Fig 3 under constant virtual controls.

    Parameters
    ----------
    scenario : Scenario
        Uses ``initial`` (inc0, azi0; the paper: azi0 = 2.5 rad), ``openloop.u_inc`` /
        ``u_azi``, ``tool.kdls_rad_per_ft`` and ``tool.rop_schedule`` (piecewise constant;
        the paper: 100 ft/hr constant), ``controller.saturate`` (clips the nonlinear
        model's duty only; eqs 4-5 and 8 have no saturation) and ``solver.duration_min`` /
        ``record_every_min``.  Disturbances are ignored, as in the paper.  The linear
        model's operating point is the initial inclination.

    Returns
    -------
    OpenLoopResult

    Raises
    ------
    SimulationError
        If the integrator fails (e.g. the inclination reaches 0 where eq 3 is singular).

    Notes
    -----
    scipy ``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12), restarted at every ROP change.
    """
    inc0 = float(scenario.initial.inc_rad)
    azi0 = float(scenario.initial.azi_rad)
    u_inc = float(scenario.openloop.u_inc)
    u_azi = float(scenario.openloop.u_azi)
    kdls = float(scenario.tool.kdls_rad_per_ft)
    saturate = bool(scenario.controller.saturate)
    t_rec = record_grid(scenario.solver.duration_min, scenario.solver.record_every_min)
    t_end = float(t_rec[-1])

    y0 = np.concatenate([[inc0, azi0, inc0, azi0], kinematic.qb_state(inc0, azi0)])
    out = np.empty((t_rec.size, y0.size))
    schedule = list(scenario.tool.rop_schedule)
    out[:] = np.nan
    starts = [s for s, _ in schedule] + [np.inf]
    y = y0
    for k, (t_start, rop) in enumerate(schedule):
        if t_start >= t_end and k > 0:
            break
        t_stop = min(starts[k + 1], t_end)
        sol = solve_ivp(
            _rhs,
            (t_start, t_stop),
            y,
            method="DOP853",
            rtol=_RTOL,
            atol=_ATOL,
            dense_output=True,
            events=_near_singular,
            args=(rop, kdls, u_inc, u_azi, inc0, saturate),
        )
        if not sol.success:
            raise SimulationError(f"open-loop integration failed: {sol.message}")
        if sol.status == 1:
            raise SimulationError(
                f"the inclination reached 0 or pi (sin < {_SIN_MIN:g}) at t = {sol.t[-1]:.4g}"
                " min, where eq (3) is singular; shorten the duration or the input"
            )
        # the state is continuous at an ROP change: a shared end point may be overwritten
        mask = (t_rec >= t_start) & (t_rec <= t_stop)
        out[mask] = sol.sol(t_rec[mask]).T
        y = sol.y[:, -1]
    if not np.isfinite(out).all():
        raise SimulationError("open-loop integration produced non-finite values")

    inc = {"nonlinear": out[:, 0], "linear": out[:, 2], "quasi-bilinear": out[:, 4]}
    azi = {"nonlinear": out[:, 1], "linear": out[:, 3], "quasi-bilinear": out[:, 5]}
    rms = {}
    mx = {}
    for name in MODEL_NAMES[1:]:
        d = azi[name] - azi["nonlinear"]
        rms[name] = float(np.sqrt(np.mean(d**2)))
        mx[name] = float(np.max(np.abs(d)))
    saturated = bool(saturate and np.hypot(u_inc, u_azi) > 1.0)
    return OpenLoopResult(
        t_min=t_rec,
        inc_rad=inc,
        azi_rad=azi,
        azi_rms_diff_rad=rms,
        azi_max_diff_rad=mx,
        inc0_rad=inc0,
        azi0_rad=azi0,
        u_inc=u_inc,
        u_azi=u_azi,
        plant_gain_per_min=scenario.tool.plant_gain_per_min,
        saturated=saturated,
    )
