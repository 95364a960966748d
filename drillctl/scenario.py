"""Plain data: the frozen dataclasses a scenario is made of.

Everything here is already validated and in drillctl's internal units (minutes,
radians, feet; servo parameters in seconds as the paper gives them).  Change a value
with :func:`dataclasses.replace`.  :mod:`drillctl.spec` is the only producer from TOML.
The defaults and the names of the choices are those declared in :mod:`drillctl.parameters`
(each attribute's key there: ``attr``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # not at run time: drillctl.wellpath.plan reads units (pint)
    from .wellpath.offset_wells import OffsetWell
    from .wellpath.plan import WellPlan
    from .wellpath.survey import Survey
    from .wellpath.target import TargetZone

from .hash_omit import HASH_OMIT  # a field at metadata[HASH_OMIT] is not hashed
from .parameters import (  # noqa: F401 - the choices, re-exported for the readers of a scenario
    ANTIWINDUP,
    COMPENSATORS,
    CONTROLLER_KINDS,
    CYCLE_MODES,
    DEFAULT_COMPENSATOR,
    DOMAINS,
    GAIN_BASES,
    MODELS,
    PREDICTORS,
)
from .parameters import default as _d
from .run_status import OK


@dataclass(frozen=True)
class Solver:
    """Integration settings.

    Attributes
    ----------
    duration_min : float
        Simulated time [min].
    step_min : float
        Fixed integration step [min] (LFM: RK4 step; HFM: attitude step); in an
        :class:`AutoSolver`, the step :mod:`drillctl.stepsize` chose for its tolerance.
    record_every_min : float
        Time-series decimation [min]; a multiple of ``step_min``.
    error_bound_rad : float
        A run whose attitude error exceeds this bound [rad] is marked diverged.
    servo_step_s : float
        HFM only: fixed step of the toolface servo [s].
    until_md_ft : float or None
        The run ends when the bit reaches this measured depth [ft] (``duration_min`` stays
        a cap); None: it ends at ``duration_min``.  Keyword-only; left out of the run id
        when None (runs without it keep the ids they had before it existed).
    tolerance_rad : None
        A fixed step has no tolerance (:class:`AutoSolver` has one).
    """

    duration_min: float = _d("solver.duration")
    step_min: float = _d("solver.step")
    record_every_min: float = _d("solver.record_every")
    error_bound_rad: float = _d("solver.error_bound")
    servo_step_s: float = _d("solver.servo_step")
    until_md_ft: float | None = field(default=None, kw_only=True, metadata={HASH_OMIT: None})

    @property
    def tolerance_rad(self) -> float | None:
        """None: the step is fixed."""
        return None


@dataclass(frozen=True)
class AutoSolver(Solver):
    """Integration settings of ``step = "auto"``: ``step_min`` chosen for a tolerance.

    A subclass rather than one more field of :class:`Solver`, so that a fixed-step run
    hashes to the run id it had before the automatic step existed (the run id hashes the
    solver's fields).

    Attributes
    ----------
    tolerance_rad : float
        The global attitude error [rad] the chosen ``step_min`` keeps below
        (:mod:`drillctl.stepsize`).  Other attributes as :class:`Solver`.  (Its default is
        for code that builds one: a file gives ``step = "auto"`` its tolerance, which has
        none; a field with a value, to stand over :attr:`Solver.tolerance_rad`.)
    rule_version : int
        The version of the step rule and of the kernel's exact events that choose and run
        the step (docs/solver.md); in the run id, so that runs of an older rule are not
        mistaken for runs of this one.  2: events stepped onto or located.
    """

    tolerance_rad: float = 1e-6
    rule_version: int = 2


@dataclass(frozen=True)
class Tool:
    """The directional drilling tool and its sensor.

    Attributes
    ----------
    kdls_rad_per_ft : float
        Open-loop curvature capability K_dls [rad/ft].
    rop_schedule : tuple of (float, float)
        Piecewise-constant rate of penetration: ``(t_start_min, rop_ft_per_min)`` pairs,
        sorted, the first at t = 0.
    sensor_offset_ft : float
        Distance d_t of the D&I sensor behind the bit [ft].
    delay_min : float or None
        Fixed measurement delay [min]; ``None`` means the delay follows the ROP:
        the sensor reads at time t the attitude the bit had where the sensor now is,
        i.e. the t_m with depth(t) - depth(t_m) = d_t, which is eq (72)
        tau = d_t / V_rop for a constant ROP.
    hole_diameter_ft : float or None
        Diameter of the hole drilled [ft] (the separation factor against offset wells);
        None: not given (taken as 0).
    """

    kdls_rad_per_ft: float
    rop_schedule: tuple[tuple[float, float], ...]
    sensor_offset_ft: float = _d("tool.sensor_offset")
    delay_min: float | None = _d("tool.delay")
    hole_diameter_ft: float | None = field(default=_d("tool.hole_diameter"),
                                           metadata={HASH_OMIT: None})

    @property
    def rop_ft_per_min(self) -> float:
        """Initial rate of penetration [ft/min]."""
        return self.rop_schedule[0][1]

    @property
    def plant_gain_per_min(self) -> float:
        """Plant gain a = V_rop * K_dls at t = 0 [rad/min] (eq 7)."""
        return self.rop_ft_per_min * self.kdls_rad_per_ft

    @property
    def delay0_min(self) -> float:
        """Measurement delay at t = 0 [min] (eq 72 unless a fixed delay is given)."""
        if self.delay_min is not None:
            return self.delay_min
        return self.sensor_offset_ft / self.rop_ft_per_min


@dataclass(frozen=True)
class Attitude:
    """An (inclination, azimuth) pair [rad]."""

    inc_rad: float
    azi_rad: float


@dataclass(frozen=True)
class StartPoint:
    """Where the bit is at t = 0 (``[initial] md, tvd, north, east``) [ft].

    The kernels integrate dMD/dt = V_rop, dTVD/dMD = cos(inc), dN/dMD = sin(inc) cos(azi),
    dE/dMD = sin(inc) sin(azi) from here (TVD positive down).
    """

    md_ft: float = _d("initial.md")
    tvd_ft: float = _d("initial.tvd")
    north_ft: float = _d("initial.north")
    east_ft: float = _d("initial.east")


@dataclass(frozen=True)
class FormationStep:
    """A formation change at ``t_min``: drop/turn rates from then on [rad/ft]."""

    t_min: float
    drop_rate_rad_per_ft: float
    turn_rate_rad_per_ft: float


@dataclass(frozen=True)
class RandomFormation:
    """Seeded random formation disturbance.

    Every ``interval_ft`` of drilled depth the drop and turn rates take a new value:
    the current deterministic value plus a zero-mean normal draw with standard
    deviations ``drop_std_rad_per_ft`` and ``turn_std_rad_per_ft``.  The draws come
    from the run's own seed.
    """

    interval_ft: float
    drop_std_rad_per_ft: float
    turn_std_rad_per_ft: float


@dataclass(frozen=True)
class Disturbance:
    """Formation disturbances of eqs (2)-(3).

    Attributes
    ----------
    drop_rate_rad_per_ft : float
        alpha in V_dr = alpha * sin(theta_inc) [rad/ft] (Table 3's V_dr is alpha, paper.md 3.11).
    turn_rate_rad_per_ft : float
        Turn-rate bias V_tr [rad/ft].
    steps : tuple of FormationStep
        Formation changes, sorted by time.
    random : RandomFormation or None
    """

    drop_rate_rad_per_ft: float = _d("disturbance.drop_rate")
    turn_rate_rad_per_ft: float = _d("disturbance.turn_rate")
    steps: tuple[FormationStep, ...] = _d("disturbance.steps")
    random: RandomFormation | None = _d("disturbance.random")


@dataclass(frozen=True)
class Controller:
    """Attitude controller: PI of Panchal et al. or QBPI, eqs (56)-(61).

    Attributes
    ----------
    kind : {"pi", "qbpi"}
    compensator : {"none", "quasi-bilinear", "exact"}
        U_azi = U~_azi (none), U~_azi / x3 (quasi-bilinear, eq 60 read as docs/paper.md 3.4),
        U~_azi * sin(theta_m) (exact).
    kpi, kpa : float
        Proportional gains [-].
    kii_per_min, kia_per_min : float
        Integral gains [1/min].
    saturate : bool
        Clip U_dls at K_dls, keeping the toolface direction.
    antiwindup : {"none", "conditional"}
        ``conditional``: an integrator stops while the demand is saturated and its
        error would drive it further into saturation.
    gain_basis : {"physical", "per-a"}
        ``physical``: the gains act on the plant as written (paper's Table 3 literally).
        ``per-a``: the gains are per unit of plant gain, i.e. the controller output is
        divided by a_ref * 1 min with a_ref = V_rop(0) * K_dls, so the loop gain a*k_p
        equals k_p per minute.  This is the normalisation under which the paper's
        figures hold (docs/paper.md, "The units finding").  In the depth domain ``per-a``
        means gains per unit of the depth-domain plant gain K_dls: the output is divided
        by K_dls * 1 ft, so that the loop gain K_dls * k_p equals k_p per foot.
    domain : {"time", "depth"}
        ``time``: U = k_p e + k_i int e dt (the paper's controllers).  ``depth``: the
        integrators run over drilled length, U = k_p e + k_i int e ds (ds = V_rop dt).
    kii_per_ft, kia_per_ft : float
        Integral gains of the depth domain [1/ft] (0 in the time domain, where
        ``kii_per_min``/``kia_per_min`` are used; those are 0 in the depth domain).
    predictor : {"none", "smith", "filtered-smith"}
        ``smith``: the controller acts on the measurement corrected by the model's
        delay-free prediction, y_m + x^(t) - x^(t - tau^) (Smith 1957).  ``filtered-smith``:
        on x^(t) + F_r (y_m - x^(t - tau^)) with F_r(s) = (1 + 2 tau^ s) / (1 + tau^ s), which
        removes the plain predictor's offset on this integrating plant (docs/depth-and-smith.md).
    predictor_kdls_scale, predictor_delay_scale : float
        The model's K_dls and delay as multiples of the true ones (1: nominal model).
    """

    kind: str = _d("controller.kind")
    compensator: str = _d("controller.compensator")
    kpi: float = _d("controller.kpi")
    kii_per_min: float = _d("controller.kii")
    kpa: float = _d("controller.kpa")
    kia_per_min: float = _d("controller.kia")
    saturate: bool = _d("controller.saturate")
    antiwindup: str = _d("controller.antiwindup")
    gain_basis: str = _d("controller.gain_basis")
    domain: str = _d("controller.domain")
    kii_per_ft: float = 0.0  # the time domain's (the depth domain's: kii_per_min = 0)
    kia_per_ft: float = 0.0
    predictor: str = _d("controller.predictor")
    predictor_kdls_scale: float = _d("controller.predictor_kdls_scale")
    predictor_delay_scale: float = _d("controller.predictor_delay_scale")

    @property
    def kii_internal(self) -> float:
        """Inclination integral gain in the kernel's unit: 1/min (time) or 1/ft (depth)."""
        return self.kii_per_ft if self.domain == "depth" else self.kii_per_min

    @property
    def kia_internal(self) -> float:
        """Azimuth integral gain in the kernel's unit: 1/min (time) or 1/ft (depth)."""
        return self.kia_per_ft if self.domain == "depth" else self.kia_per_min


@dataclass(frozen=True)
class Servo:
    """Toolface servo and drilling cycle (Section 4, Fig 5, Table 4), in seconds.

    Attributes
    ----------
    ta_s : float
        Actuator lag T_a [s]: 1/(T_a s + 1) from command to toolface rate.
    kp_per_s : float
        Position-loop gain k_p [1/s].
    kvp : float
        Velocity-loop proportional gain k_vp [-].
    kvi_per_s : float
        Velocity-loop integral gain k_vi [1/s].
    cycle_s : float
        Drilling-cycle period t_cycle [s].
    nutate_rate_rad_per_s : float
        Neutral-phase toolface rate demand omega_tf [rad/s].
    cycle_mode : {"fixed", "drift"}
        How the neutral-phase correction Delta t_neutral of eqs (11)-(13) is absorbed.
        ``fixed``: cycles start every t_cycle; the neutral phase is shortened by Delta
        t_neutral and the bias phase fills the rest of the cycle (its length, hence the
        duty, is then quantised by the nutation period).  ``drift``: the bias phase keeps
        t_bias = duty t_cycle (eq 10) and the next cycle starts after it, so cycle starts
        drift by Delta t_neutral.
    """

    ta_s: float = _d("servo.ta")
    kp_per_s: float = _d("servo.kp")
    kvp: float = _d("servo.kvp")
    kvi_per_s: float = _d("servo.kvi")
    cycle_s: float = _d("servo.cycle")
    nutate_rate_rad_per_s: float = _d("servo.nutate_rate")
    cycle_mode: str = _d("servo.cycle_mode")


@dataclass(frozen=True)
class OpenLoop:
    """Open-loop model comparison input (paper Fig 3): constant virtual controls."""

    u_inc: float = _d("openloop.u_inc")
    u_azi: float = _d("openloop.u_azi")


@dataclass(frozen=True)
class Scenario:
    """One fully resolved simulation case."""

    name: str
    model: str
    seed: int
    solver: Solver
    tool: Tool
    initial: Attitude
    target: Attitude
    disturbance: Disturbance = field(default_factory=Disturbance)
    controller: Controller = field(default_factory=Controller)
    servo: Servo = field(default_factory=Servo)
    openloop: OpenLoop = field(default_factory=OpenLoop)
    start: StartPoint = field(default_factory=StartPoint)
    #: The well plan the attitude reference follows (``[plan]``); None: ``target``.
    plan: WellPlan | None = None
    #: MWD survey stations and their errors (``[survey]``); None: continuous measurement.
    survey: Survey | None = None
    #: The zone the well is to pass through (``[target_zone]``); None: none.
    target_zone: TargetZone | None = field(default=None, metadata={HASH_OMIT: None})
    #: Wells to keep clear of (``[[offset_wells]]``), each with its error model.
    offset_wells: tuple[OffsetWell, ...] = field(default=(), metadata={HASH_OMIT: ()})


@dataclass(frozen=True)
class Storage:
    """What a study keeps of each run's time series (``[storage]``).

    Attributes
    ----------
    timeseries : {"all", "none", "failed", "every"}
        ``failed`` keeps runs whose status is not ok; ``every`` keeps every N-th design point.
    every : int
        N for ``every``.
    """

    timeseries: str = "all"
    every: int = 1

    def keep(self, point_index: int, status: str) -> bool:
        """Whether the time series of a run is stored."""
        if self.timeseries == "all":
            return True
        if self.timeseries == "none":
            return False
        if self.timeseries == "failed":
            return status != OK
        return point_index % self.every == 0


@dataclass(frozen=True)
class StabilitySpec:
    """What a file asks of the stability analysis (``[stability]``).

    Attributes
    ----------
    servo_intervals : dict or None
        Interval ``(low, high)`` of each servo parameter for the Kharitonov analysis, by
        name (``ta_s``, ``kvp``, ``kvi_per_s``, ``kp_per_s``); None: no servo analysis.
    include_drop_rate : bool
        Add the linearised drop-rate pole to the inclination loop.
    """

    servo_intervals: dict[str, tuple[float, float]] | None = None
    include_drop_rate: bool = False
