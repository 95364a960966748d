"""Array layout shared by the batch kernels, :mod:`drillctl.packing` (which fills it) and
:mod:`drillctl.simulate` (which reads the records); :func:`n_records` counts a fixed-interval
record grid.

A batch of ``n`` runs is passed as

``params``  float64 [n, N_PARAMS]
    one row per run, columns below (internal units: min, rad, ft; servo in s).
``rop_t_min``, ``rop_ft_per_min``  float64 [n, K]; ``rop_n`` int64 [n]
    piecewise-constant rate of penetration: segment k starts at ``rop_t_min[i, k]``
    (``rop_t_min[i, 0] == 0``); only the first ``rop_n[i]`` segments are used.
``dist_t_min``, ``dist_alpha_rad_per_ft``, ``dist_vtr_rad_per_ft``  float64 [n, M];
``dist_n`` int64 [n]
    piecewise-constant formation: drop-rate constant alpha (V_dr = alpha sin(inc)) and
    turn-rate bias V_tr from ``dist_t_min[i, m]`` on (first entry at t = 0).
``plan_md_ft``, ``plan_inc_rad``, ``plan_azi_rad``  float64 [P, Q]; ``plan_geom`` float64
[P, Q, N_GEOM]; ``plan_n`` int64 [P]
    well plans tabulated (:func:`drillctl.wellpath.plan.table`, its geometry
    :func:`drillctl.wellpath.plan.table_geometry`): row ``params[i, PLAN]`` (if >= 0) is
    run i's plan, its first ``plan_n`` entries used.  With ``GUIDANCE`` attitude the
    reference is the linear interpolation of the table at the bit's measured depth plus
    ``LOOK_AHEAD`` (constant beyond the table's ends), the azimuth plus ``PLAN_AZI_SHIFT``;
    with position guidance it is the line-of-sight law of :mod:`drillctl.kernels.guidance`
    on the plan's geometry.  A batch without a plan passes one dummy row (P = 1) and
    PLAN = -1 everywhere.
``survey``  float64 [n, S, 4]; ``survey_n`` int64 [n]
    MWD survey stations of run i (the first ``survey_n[i]``; 0: continuous measurement):
    columns SV_TAKE (time the sensor reaches the station [min]), SV_MEAS (time the bit was
    at the station's depth [min]), SV_DINC, SV_DAZI (measurement error: bias + noise [rad]).

Outputs
``rec``  float64 [n, n_rec, N_SIGNALS]
    the time series at every ``rec_every`` steps, t = 0 included; signal columns below.
``status``  int64 [n]
    STATUS_OK or STATUS_DIVERGED (state non-finite or |error| above ERR_BOUND).
``sat_steps``  int64 [n]
    number of steps where the curvature demand was saturated (or would have been).
"""

import math

# --- params columns -------------------------------------------------------------------
INC0 = 0  # initial inclination [rad]
AZI0 = 1  # initial azimuth [rad]
R_INC = 2  # inclination target [rad]
R_AZI = 3  # azimuth target [rad]
KDLS = 4  # K_dls [rad/ft]
D_T = 5  # sensor offset d_t [ft]
DELAY = 6  # fixed delay [min]; NaN: depth-based delay from D_T and the ROP schedule
KPI = 7  # [-]
KII = 8  # [1/min]
KPA = 9  # [-]
KIA = 10  # [1/min]
GAIN_SCALE = 11  # multiplies both controller outputs (1, or 1/(a_ref*1 min) for per-a)
COMP = 12  # COMP_NONE | COMP_QB | COMP_EXACT
SAT = 13  # 1.0: clip U_dls at K_dls
AW = 14  # 1.0: conditional-integration anti-windup
ERR_BOUND = 15  # divergence bound on |error| [rad]
TA_S = 16  # servo actuator lag [s]
KP_S = 17  # servo position gain [1/s]
KVP = 18  # servo velocity proportional gain [-]
KVI_S = 19  # servo velocity integral gain [1/s]
CYCLE_S = 20  # drilling cycle [s]
NUTATE_S = 21  # nutation rate demand [rad/s]
U_INC_OL = 22  # openloop virtual control U_inc [-]
U_AZI_OL = 23  # openloop virtual control U_azi [-]
CYCLE_MODE = 24  # HFM: CYCLE_FIXED (period fixed) | CYCLE_DRIFT (bias length kept)
MD0 = 25  # measured depth of the bit at t = 0 [ft]
TVD0 = 26  # true vertical depth at t = 0 [ft] (down)
NORTH0 = 27  # north at t = 0 [ft]
EAST0 = 28  # east at t = 0 [ft]
DEPTH_DOMAIN = 29  # 1.0: integrators over drilled length (KII, KIA in 1/ft), 0.0: over time
SMITH = 30  # 0.0 none, 1.0 Smith predictor, 2.0 filtered Smith predictor (LFM only)
SMITH_KDLS = 31  # the predictor model's K_dls [rad/ft]
SMITH_DELAY_SCALE = 32  # the predictor model's delay / the true delay [-]
PLAN = 33  # row of the plan tables the run follows; -1: none (constant R_INC, R_AZI)
LOOK_AHEAD = 34  # plan: the reference is read this far ahead of the bit [ft]
PLAN_AZI_SHIFT = 35  # plan: added to the table's azimuth (a multiple of 2 pi) [rad]
EVENTS = 36  # 1.0: exact events (step = "auto"): the LFM steps onto or locates them
GUIDANCE = 37  # plan: GUIDE_ATTITUDE | GUIDE_POSITION
CONV_LEN = 38  # position guidance: convergence length Delta [ft]
MAX_INTERCEPT = 39  # position guidance: largest correction angle atan(|e| / Delta) [rad]
UNTIL_MD = 40  # the run ends when the bit reaches this measured depth [ft]; NaN: no end depth
N_PARAMS = 41

GUIDE_ATTITUDE = 0
GUIDE_POSITION = 1

# plan geometry columns (plan_geom [P, Q, N_GEOM]): at each table row, the plan's position,
# its unit tangent t, high-side h = dt/d(inc) and right r = (dt/d(azi)) / sin(inc) vectors,
# all in (TVD, north, east), and the measured depth of the next station after the row
G_TVD, G_NORTH, G_EAST = 0, 1, 2
G_T = 3  # G_T, G_T + 1, G_T + 2
G_H = 6
G_R = 9
G_NEXT_STATION = 12  # [ft]; +inf after the last station
N_GEOM = 13

# survey columns
SV_TAKE, SV_MEAS, SV_DINC, SV_DAZI = range(4)

CYCLE_FIXED = 0
CYCLE_DRIFT = 1

COMP_NONE = 0
COMP_QB = 1
COMP_EXACT = 2

# --- rec signal columns ---------------------------------------------------------------
S_T = 0  # time [min]
S_INC = 1  # inclination [rad]
S_AZI = 2  # azimuth [rad]
S_INC_M = 3  # measured (delayed) inclination [rad]
S_AZI_M = 4  # measured (delayed) azimuth [rad]
S_U_INC = 5  # virtual control U_inc [-] (after saturation)
S_U_AZI = 6  # virtual control U_azi [-] (after compensation and saturation)
S_TF = 7  # toolface angle [rad] (HFM: actual servo angle)
S_DLS = 8  # curvature demand U_dls [rad/ft] (HFM: demanded duty * K_dls)
S_PHASE = 9  # HFM: 0 neutral, 1 bias; LFM: 1
S_MD = 10  # measured depth of the bit [ft]: dMD/dt = V_rop
S_TVD = 11  # true vertical depth [ft]: dTVD/dMD = cos(inc)
S_NORTH = 12  # north [ft]: dN/dMD = sin(inc) cos(azi)
S_EAST = 13  # east [ft]: dE/dMD = sin(inc) sin(azi)
N_SIGNALS = 14

SIGNAL_NAMES = (
    "t_min",
    "inc_rad",
    "azi_rad",
    "inc_meas_rad",
    "azi_meas_rad",
    "u_inc",
    "u_azi",
    "toolface_rad",
    "dls_rad_per_ft",
    "phase",
    "md_ft",
    "tvd_ft",
    "north_ft",
    "east_ft",
)

STATUS_OK = 0
STATUS_DIVERGED = 1


def n_records(duration_min: float, record_every_min: float) -> int:
    """Rows of a run's records at a fixed interval: t = 0, dt, 2 dt, ... up to
    ``duration_min`` inclusive (HFM, open loop; a 1e-9 slack on the ratio absorbs rounding)."""
    return int(math.floor(duration_min / record_every_min + 1e-9)) + 1
