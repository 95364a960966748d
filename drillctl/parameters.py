"""Every study parameter, declared once: :data:`PARAMS`.

A :class:`Param` is everything drillctl knows of one key of a scenario file:

* **the file**: its dotted TOML key, kind (a :data:`drillctl.units.KINDS` name, or ``float``,
  ``int``, ``bool``, ``str``, ``enum``, ``list``, ``table``), the unit the scenario keeps its
  magnitude in, its choices, default, :class:`Bounds` and help;
* **the scenario**: the attribute of :class:`~drillctl.scenario.Scenario` that holds it
  (``attr``, a dotted path such as ``"tool.kdls_rad_per_ft"``);
* **the kernels**: the column of the kernels' ``params`` array it fills (``slot``, a
  :mod:`drillctl.kernels.layout` constant; the kernels import nothing of the package, so
  the layout keeps its constants and this table refers to them) and, for a name or a flag,
  the number the kernels take for each value (``codes``);
* **the design**: whether a ``[sweep]``/``[montecarlo]`` may vary it as a column of floats
  (``"continuous"``), per combination of values (``"discrete"``), or not at all (``""``);
* **the store**: its columns of the runs table (:class:`Stored`: name, Arrow type, unit,
  help, nullability), converted from the scenario's unit by
  :func:`drillctl.constants.factor`.

Who reads it: :mod:`drillctl.spec.fields` (the keys, kinds and units of a file),
:mod:`drillctl.spec.sections` (defaults and bounds), :mod:`drillctl.scenario` (the defaults
of its dataclasses and the names of the choices), :mod:`drillctl.packing` (slots and codes),
:mod:`drillctl.study.columns` (which keys are continuous columns, how they land in the kernel
arrays and back in a scenario, the stored parameter columns) and :mod:`drillctl.schema`
(:data:`~drillctl.schema.PARAMETERS`).  ``docs/parameters.md`` says how to add one.

Kept free of the rest of the package (and of pint): the study workers import it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .kernels import layout as L

__all__ = ["ANTIWINDUP", "Bounds", "COMPENSATORS", "CONTROLLER_KINDS", "CYCLE_MODES",
           "DEFAULT_COMPENSATOR", "DEFAULT_MAX_INTERCEPT_DEG", "DERIVED_SLOTS", "DOMAINS",
           "ERROR_MODELS", "Field", "GAIN_BASES", "GUIDANCES",
           "MIN_INC_DEG", "MODELS", "PARAMS", "PREDICTORS", "Param", "REQUIRED", "STORED",
           "Stored", "attr_of", "default", "entries", "param", "section", "value_columns"]

MODELS = ("lfm", "hfm", "openloop")
CONTROLLER_KINDS = ("pi", "qbpi")
COMPENSATORS = ("none", "quasi-bilinear", "exact")
ANTIWINDUP = ("none", "conditional")
GAIN_BASES = ("physical", "per-a")
DOMAINS = ("time", "depth")
PREDICTORS = ("none", "smith", "filtered-smith")
CYCLE_MODES = ("fixed", "drift")
#: The ISCWSA survey error models (their terms: drillctl.wellpath.uncertainty.terms.MODELS).
ERROR_MODELS = ("ISCWSA MWD Rev4", "ISCWSA MWD Rev5.11")
#: The laws of ``[plan] guidance`` (:mod:`drillctl.wellpath.guidance`).
GUIDANCES = ("attitude", "position")
#: Default of ``[plan] max_intercept`` with position guidance [deg] (docs/wellpath.md).
DEFAULT_MAX_INTERCEPT_DEG = 10.0
#: Default compensator of each controller kind (paper: PI has none, QBPI eq (60)).
DEFAULT_COMPENSATOR = {"pi": "none", "qbpi": "quasi-bilinear"}
#: Eq (3) has 1/sin(inc): inclinations are kept this far from 0 and 180 deg [deg].
MIN_INC_DEG = 1.0


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a key that has none (the file must give it).
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Bounds:
    """The values a key accepts: ``low <= value`` (``low < value`` when ``low_open``) and
    ``value <= high`` (``value < high`` when ``high_open``); ``message`` (formatted with
    ``value`` and ``deg``, the value in degrees) is the error otherwise."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    message: str = ""
    high_open: bool = False

    def violation(self, value: float) -> str | None:
        """The error message for ``value``, or None when it is inside."""
        low_ok = (self.low is None
                  or (value > self.low if self.low_open else value >= self.low))
        high_ok = (self.high is None
                   or (value < self.high if self.high_open else value <= self.high))
        if low_ok and high_ok:
            return None
        return self.message.format(value=value, deg=math.degrees(value))


POSITIVE = Bounds(0.0, low_open=True, message="expected a positive value")
NON_NEGATIVE = Bounds(0.0, message="expected a non-negative value")
_GAIN = Bounds(0.0, message="expected a non-negative gain")
_SCALE = Bounds(0.0, low_open=True,
                message="expected a positive scale (1: nominal model), got {value!r}")
_INCLINATION = Bounds(
    math.radians(MIN_INC_DEG), math.radians(180.0 - MIN_INC_DEG),
    message=(f"inclination {{deg:.4g}} deg is outside [{MIN_INC_DEG:g}, "
             f"{180 - MIN_INC_DEG:g}] deg: eq (3) has 1/sin(inc), singular at 0 and 180 deg"))
_LATITUDE = Bounds(-0.5 * math.pi, 0.5 * math.pi,
                   message="{deg:.6g} deg is outside [-90, 90] deg")
_DIP = Bounds(-0.5 * math.pi, 0.5 * math.pi, low_open=True, high_open=True,
              message="{deg:.6g} deg is outside (-90, 90) deg (the horizontal field "
                      "B cos(dip) must not vanish)")
#: ``step = "auto"``: below 1e-10 rad the rounding error of 10^5-10^7 RK4 steps and the
#: reference solver's own accuracy (2e-10 rad) make the promise unverifiable; above
#: 0.1 rad the "error" is as large as the attitude changes the controller is asked to make.
_TOLERANCE = Bounds(1e-10, 0.1, message="expected an angle between 1e-10 rad and 0.1 rad, "
                                        "got {value:g} rad")


@dataclass(frozen=True)
class Field:
    """What a TOML value is: its kind, unit, choices and help (the entries of a list or
    table key, and the keys themselves through :class:`Param`)."""

    kind: str
    help: str
    unit: str | None = None
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Stored:
    """One column of the runs table that stores a parameter.

    Attributes
    ----------
    name : str
    dtype : str
        Arrow type name (:data:`drillctl.schema.ROLES` columns' ``dtype``).
    unit : str
        Unit of the stored values (``""``: dimensionless, text, a flag).
    help : str
    nullable : bool
        Null where the run has no such value (no survey, a fixed step, the other domain).
    derived : bool
        The value is computed from others (:data:`drillctl.study.columns.DERIVED_COLUMNS`),
        not read from the key's slot or attribute.
    since : int
        The database format version that added the column
        (:data:`drillctl.schema.FORMAT_VERSION`; older parts read it as null).
    """

    name: str
    dtype: str
    unit: str
    help: str
    nullable: bool = False
    derived: bool = False
    since: int = 1


@dataclass(frozen=True)
class Param:
    """One key of a scenario file, declared once (module docstring).

    Attributes
    ----------
    key : str
        Dotted TOML key (``"tool.kdls"``, ``"disturbance.random.interval"``).
    kind : str
        A :data:`drillctl.units.KINDS` name, or ``float``, ``int``, ``bool``, ``str``,
        ``enum``, ``list``, ``table``.
    help : str
        What it is, with an example; error messages quote it.
    unit : str or None
        Unit of the magnitude the scenario keeps (its attribute's unit); None for plain kinds.
    choices : tuple of str
        The values of an ``enum``.
    default : object
        The value when the file does not give it, in ``unit`` (:data:`REQUIRED`: none;
        ``None``: absent, e.g. no fixed delay).  Rules that depend on other keys (a
        compensator per controller kind, depth-domain gains) are the section reader's and
        said in ``help``.
    bounds : Bounds or None
        Checked on the value in ``unit`` when the file is read.
    attr : str
        Dotted attribute of the scenario that holds the value ("": none, e.g. a target
        offset, which the spec adds to the initial attitude).
    slot : int or None
        The kernels' ``params`` column it fills (:mod:`drillctl.kernels.layout`).
    codes : mapping or None
        Kernel value of each value of an ``enum`` or ``bool`` with a slot.
    design : {"continuous", "discrete", ""}
        How a design varies it: a float column packed straight into the kernel arrays, one
        resolved scenario per value, or not at all.
    columns : tuple of Stored
        Its columns of the runs table (the integral gains: one per controller domain).
    entries : mapping of str to Field
        The keys of each table of a ``list`` (the ROP schedule's ``{t, rop}``).
    tunable : bool
        A design choice ``drillctl tune`` may choose (``[tune.params]``: the controller's
        gains and continuous settings, the guidance), not a fact of the well.
    """

    key: str
    kind: str
    help: str
    unit: str | None = None
    choices: tuple[str, ...] = ()
    default: Any = REQUIRED
    bounds: Bounds | None = None
    attr: str = ""
    slot: int | None = None
    codes: Mapping[Any, float] | None = None
    design: str = "discrete"
    columns: tuple[Stored, ...] = ()
    entries: Mapping[str, Field] = field(default_factory=dict)
    tunable: bool = False

    @property
    def section(self) -> str:
        return self.key.split(".", 1)[0]

    @property
    def name(self) -> str:
        """The key within its section (``"kdls"``; ``"random.interval"``)."""
        return self.key.split(".", 1)[1]


_S, _F, _B = "large_string", "float64", "bool"


def _p(key, kind, help, unit=None, **kw):  # noqa: A002 - the attribute's name
    return Param(key, kind, help, unit, **kw)


def _col(name, dtype, unit, help, **kw):  # noqa: A002 - the attribute's name
    return (Stored(name, dtype, unit, help, **kw),)


def _enum(key, help, choices, default, attr, column, column_help, **kw):  # noqa: A002
    return Param(key, "enum", help, None, choices, default, attr=attr,
                 columns=_col(column, _S, "", column_help), **kw)


#: Every parameter, in the order of a scenario file (sections, then keys).
PARAMS: dict[str, Param] = {p.key: p for p in (
    # [study]
    _p("study.name", "str", "study name (used as study_id in the database)",
       default=None, attr="name", design=""),  # None: the file's name without .toml
    _enum("study.model", "simulation model", MODELS, "lfm", "model", "model",
          "lfm | hfm | openloop"),
    _p("study.seed", "int", "root seed of every random draw (0 is a seed)", default=0,
       bounds=Bounds(0, message="expected a non-negative integer, got {value}"), attr="seed",
       design=""),
    _p("study.description", "str", "free text", default="", design=""),
    # [solver]
    _p("solver.duration", "time", "simulated time, e.g. \"400 min\"", "min", default=400.0,
       bounds=POSITIVE, attr="solver.duration_min",
       columns=_col("duration_min", _F, "min", "simulated time")),
    _p("solver.step", "time", "integration step, e.g. \"0.01 min\", or \"auto\" (LFM)", "min",
       default=0.01, bounds=POSITIVE, attr="solver.step_min",
       columns=_col("step_min", _F, "min", "integration step")),
    _p("solver.tolerance", "angle", "global attitude error of step = \"auto\", e.g. "
       "\"1e-6 rad\"", "rad", default=None, bounds=_TOLERANCE, attr="solver.tolerance_rad",
       columns=_col("tolerance_rad", _F, "rad",
                    "attitude tolerance of step = \"auto\" (null: a fixed step)",
                    nullable=True)),
    _p("solver.record_every", "time", "time-series decimation, e.g. \"0.5 min\"", "min",
       default=0.5, bounds=POSITIVE, attr="solver.record_every_min",
       columns=_col("record_every_min", _F, "min", "time-series spacing")),
    _p("solver.error_bound", "angle", "attitude error beyond which a run is diverged", "rad",
       default=1.0, bounds=POSITIVE, attr="solver.error_bound_rad", slot=L.ERR_BOUND,
       columns=_col("error_bound_rad", _F, "rad",
                    "attitude error beyond which a run diverged")),
    _p("solver.until_md", "length", "the run ends when the bit reaches this measured depth, "
       "e.g. \"4000 ft\" (solver.duration stays a time cap; default: none)", "ft",
       default=None, bounds=POSITIVE, attr="solver.until_md_ft", slot=L.UNTIL_MD,
       columns=_col("until_md_ft", _F, "ft",
                    "measured depth at which the run ends (null: at its duration)",
                    nullable=True, since=3)),
    _p("solver.servo_step", "time", "HFM toolface-servo step, e.g. \"1 ms\"", "s",
       default=1e-3, bounds=POSITIVE, attr="solver.servo_step_s",
       columns=_col("servo_step_s", _F, "s", "HFM toolface-servo step")),
    # [tool]
    _p("tool.kdls", "curvature", "open-loop curvature capability K_dls, e.g. \"8 deg/100ft\"",
       "rad/ft", bounds=POSITIVE, attr="tool.kdls_rad_per_ft", slot=L.KDLS,
       design="continuous",
       columns=_col("kdls_deg_per_100ft", _F, "deg/100ft", "curvature capability K_dls")),
    _p("tool.rop", "speed", "rate of penetration, or a schedule [{t, rop}, ...]", "ft/min",
       bounds=POSITIVE, attr="tool.rop_ft_per_min", design="continuous",
       entries={"t": Field("time", "segment start", "min"),
                "rop": Field("speed", "ROP from t on", "ft/min")},
       columns=_col("rop_ft_per_hr", _F, "ft/hr", "rate of penetration at t = 0",
                    derived=True)),
    _p("tool.sensor_offset", "length", "D&I sensor distance behind the bit d_t", "ft",
       default=0.0, bounds=NON_NEGATIVE, attr="tool.sensor_offset_ft", slot=L.D_T,
       design="continuous",
       columns=_col("tool_sensor_offset_ft", _F, "ft", "sensor distance behind the bit d_t")),
    _p("tool.delay", "time", "fixed measurement delay (default: sensor_offset / rop, eq 72)",
       "min", default=None, bounds=NON_NEGATIVE, attr="tool.delay_min", slot=L.DELAY,
       design="continuous",
       columns=_col("delay_min", _F, "min", "measurement delay at t = 0 (eq 72)",
                    derived=True)),
    _p("tool.hole_diameter", "length", "diameter of the hole drilled, e.g. \"8.5 in\" (the "
       "separation factor against [[offset_wells]]; default none: 0)", "ft", default=None,
       bounds=NON_NEGATIVE, attr="tool.hole_diameter_ft", design="",
       columns=_col("hole_diameter_in", _F, "in", "diameter of the hole drilled (null: not "
                    "given)", nullable=True, since=3)),
    # [initial]
    _p("initial.inc", "angle", "initial inclination", "rad", bounds=_INCLINATION,
       attr="initial.inc_rad", slot=L.INC0, design="continuous",
       columns=_col("inc0_deg", _F, "deg", "initial inclination")),
    _p("initial.azi", "angle", "initial azimuth", "rad", attr="initial.azi_rad",
       slot=L.AZI0, design="continuous",
       columns=_col("azi0_deg", _F, "deg", "initial azimuth")),
    _p("initial.md", "length", "measured depth of the bit at t = 0 (default 0 ft)", "ft",
       default=0.0, bounds=NON_NEGATIVE, attr="start.md_ft", slot=L.MD0, design="continuous",
       columns=_col("md0_ft", _F, "ft", "measured depth of the bit at t = 0")),
    _p("initial.tvd", "length", "true vertical depth at t = 0 (default 0 ft)", "ft",
       default=0.0, attr="start.tvd_ft", slot=L.TVD0, design="continuous",
       columns=_col("tvd0_ft", _F, "ft", "true vertical depth at t = 0")),
    _p("initial.north", "length", "north at t = 0 (default 0 ft)", "ft", default=0.0,
       attr="start.north_ft", slot=L.NORTH0, design="continuous",
       columns=_col("north0_ft", _F, "ft", "north at t = 0")),
    _p("initial.east", "length", "east at t = 0 (default 0 ft)", "ft", default=0.0,
       attr="start.east_ft", slot=L.EAST0, design="continuous",
       columns=_col("east0_ft", _F, "ft", "east at t = 0")),
    # [target]
    _p("target.inc", "angle", "absolute inclination target", "rad", default=None,
       bounds=_INCLINATION, attr="target.inc_rad", slot=L.R_INC, design="continuous",
       columns=_col("inc_target_deg", _F, "deg", "inclination target")),
    _p("target.azi", "angle", "absolute azimuth target", "rad", default=None,
       attr="target.azi_rad", slot=L.R_AZI, design="continuous",
       columns=_col("azi_target_deg", _F, "deg", "azimuth target")),
    _p("target.inc_offset", "angle", "inclination target relative to initial", "rad",
       default=0.0, design="continuous",
       columns=_col("inc_target_offset_deg", _F, "deg",
                    "inclination target minus initial inclination", derived=True)),
    _p("target.azi_offset", "angle", "azimuth target relative to initial", "rad",
       default=0.0, design="continuous",
       columns=_col("azi_target_offset_deg", _F, "deg", "azimuth target minus initial azimuth",
                    derived=True)),
    # [disturbance]
    _p("disturbance.drop_rate", "curvature", "alpha in V_dr = alpha sin(inc), e.g. "
       "\"1 deg/100ft\"", "rad/ft", default=0.0, attr="disturbance.drop_rate_rad_per_ft",
       design="continuous",
       columns=_col("drop_rate_deg_per_100ft", _F, "deg/100ft",
                    "drop-rate constant alpha at t = 0", derived=True)),
    _p("disturbance.turn_rate", "curvature", "turn-rate bias V_tr, e.g. \"0.5 deg/100ft\"",
       "rad/ft", default=0.0, attr="disturbance.turn_rate_rad_per_ft", design="continuous",
       columns=_col("turn_rate_deg_per_100ft", _F, "deg/100ft", "turn-rate bias at t = 0",
                    derived=True)),
    _p("disturbance.steps", "list", "formation changes [{t, drop_rate, turn_rate}, ...]",
       default=(), design="",
       entries={"t": Field("time", "time of the change", "min"),
                "drop_rate": Field("curvature", "drop rate from t on", "rad/ft"),
                "turn_rate": Field("curvature", "turn rate from t on", "rad/ft")}),
    _p("disturbance.random", "table", "random formation {interval, drop_std, turn_std}",
       default=None, design=""),
    _p("disturbance.random.interval", "length", "depth between new draws, e.g. \"30 ft\"",
       "ft", bounds=POSITIVE, attr="disturbance.random.interval_ft",
       columns=_col("random_interval_ft", _F, "ft",
                    "random formation: depth between draws (null: none)", nullable=True)),
    _p("disturbance.random.drop_std", "curvature", "std of the drop-rate draws", "rad/ft",
       default=0.0, bounds=NON_NEGATIVE, attr="disturbance.random.drop_std_rad_per_ft",
       columns=_col("random_drop_std_deg_per_100ft", _F, "deg/100ft",
                    "random formation: std of the drop-rate draws (null: none)",
                    nullable=True)),
    _p("disturbance.random.turn_std", "curvature", "std of the turn-rate draws", "rad/ft",
       default=0.0, bounds=NON_NEGATIVE, attr="disturbance.random.turn_std_rad_per_ft",
       columns=_col("random_turn_std_deg_per_100ft", _F, "deg/100ft",
                    "random formation: std of the turn-rate draws (null: none)",
                    nullable=True)),
    # [controller]
    _enum("controller.kind", "attitude controller", CONTROLLER_KINDS, "qbpi",
          "controller.kind", "controller", "pi | qbpi"),
    _enum("controller.compensator", "azimuth compensator", COMPENSATORS,
          DEFAULT_COMPENSATOR["qbpi"], "controller.compensator", "compensator",
          "none | quasi-bilinear | exact", slot=L.COMP,
          codes={"none": L.COMP_NONE, "quasi-bilinear": L.COMP_QB, "exact": L.COMP_EXACT}),
    _p("controller.kpi", "float", "inclination proportional gain [-]", default=0.15,
       bounds=_GAIN, attr="controller.kpi", tunable=True, slot=L.KPI, design="continuous",
       columns=_col("kpi", _F, "", "inclination proportional gain")),
    _p("controller.kii", "rate", "inclination integral gain, e.g. \"0.01 /min\" (domain = "
       "\"depth\": per length, e.g. \"0.07 /ft\")", "1/min", default=0.01, bounds=_GAIN,
       attr="controller.kii_internal", tunable=True, slot=L.KII,
       columns=(Stored("kii_per_min", _F, "1/min",
                       "inclination integral gain, time domain (null: depth domain)",
                       nullable=True, derived=True),
                Stored("kii_per_ft", _F, "1/ft",
                       "inclination integral gain, depth domain (null: time domain)",
                       nullable=True, derived=True))),
    _p("controller.kpa", "float", "azimuth proportional gain [-]", default=0.13,
       bounds=_GAIN, attr="controller.kpa", tunable=True, slot=L.KPA, design="continuous",
       columns=_col("kpa", _F, "", "azimuth proportional gain")),
    _p("controller.kia", "rate", "azimuth integral gain, e.g. \"0.01 /min\" (domain = "
       "\"depth\": per length, e.g. \"0.07 /ft\")", "1/min", default=0.01, bounds=_GAIN,
       attr="controller.kia_internal", tunable=True, slot=L.KIA,
       columns=(Stored("kia_per_min", _F, "1/min",
                       "azimuth integral gain, time domain (null: depth domain)",
                       nullable=True, derived=True),
                Stored("kia_per_ft", _F, "1/ft",
                       "azimuth integral gain, depth domain (null: time domain)",
                       nullable=True, derived=True))),
    _p("controller.saturate", "bool", "clip U_dls at K_dls", default=False,
       attr="controller.saturate", slot=L.SAT, codes={False: 0.0, True: 1.0},
       columns=_col("saturate", _B, "", "U_dls clipped at K_dls")),
    _enum("controller.antiwindup", "integrator anti-windup", ANTIWINDUP, "none",
          "controller.antiwindup", "antiwindup", "none | conditional", slot=L.AW,
          codes={"none": 0.0, "conditional": 1.0}),
    _enum("controller.gain_basis", "physical gains, or gains per unit of a", GAIN_BASES,
          "physical", "controller.gain_basis", "gain_basis", "physical | per-a"),
    _enum("controller.domain", "integrate over time or over drilled length", DOMAINS,
          "time", "controller.domain", "domain",
          "time | depth: what the integrators integrate over", slot=L.DEPTH_DOMAIN,
          codes={"time": 0.0, "depth": 1.0}),
    _enum("controller.predictor", "Smith predictor for the sensor delay", PREDICTORS, "none",
          "controller.predictor", "predictor", "none | smith | filtered-smith", slot=L.SMITH,
          codes={"none": 0.0, "smith": 1.0, "filtered-smith": 2.0}),
    _p("controller.predictor_kdls_scale", "float", "model K_dls / true K_dls (> 0)",
       default=1.0, bounds=_SCALE, attr="controller.predictor_kdls_scale", tunable=True,
       design="continuous",
       columns=_col("predictor_kdls_scale", _F, "", "predictor's model K_dls / true K_dls")),
    _p("controller.predictor_delay_scale", "float", "model delay / true delay (> 0)",
       default=1.0, bounds=_SCALE, attr="controller.predictor_delay_scale", tunable=True,
       slot=L.SMITH_DELAY_SCALE, design="continuous",
       columns=_col("predictor_delay_scale", _F, "", "predictor's model delay / true delay")),
    # [servo]
    _p("servo.ta", "time", "actuator lag T_a, e.g. \"0.05 s\"", "s", default=0.05,
       bounds=POSITIVE, attr="servo.ta_s", slot=L.TA_S, design="continuous",
       columns=_col("servo_ta_s", _F, "s", "servo actuator lag T_a")),
    _p("servo.kp", "rate", "position-loop gain k_p, e.g. \"1 /s\"", "1/s", default=1.0,
       bounds=POSITIVE, attr="servo.kp_per_s", slot=L.KP_S, design="continuous",
       columns=_col("servo_kp_per_s", _F, "1/s", "servo position gain k_p")),
    _p("servo.kvp", "float", "velocity-loop proportional gain k_vp [-]", default=0.5,
       bounds=POSITIVE, attr="servo.kvp", slot=L.KVP, design="continuous",
       columns=_col("servo_kvp", _F, "", "servo velocity gain k_vp")),
    _p("servo.kvi", "rate", "velocity-loop integral gain k_vi, e.g. \"6 /s\"", "1/s",
       default=6.0, bounds=POSITIVE, attr="servo.kvi_per_s", slot=L.KVI_S,
       design="continuous",
       columns=_col("servo_kvi_per_s", _F, "1/s", "servo velocity integral gain k_vi")),
    _p("servo.cycle", "time", "drilling cycle t_cycle, e.g. \"10 s\"", "s", default=10.0,
       bounds=POSITIVE, attr="servo.cycle_s", slot=L.CYCLE_S, design="continuous",
       columns=_col("servo_cycle_s", _F, "s", "drilling cycle t_cycle")),
    _p("servo.nutate_rate", "angular_rate", "neutral-phase toolface rate", "rad/s",
       default=2.0 * math.pi, bounds=POSITIVE, attr="servo.nutate_rate_rad_per_s",
       slot=L.NUTATE_S, design="continuous",
       columns=_col("servo_nutate_rate_rad_per_s", _F, "rad/s",
                    "neutral-phase toolface rate")),
    _enum("servo.cycle_mode", "how Delta t_neutral is absorbed (eqs 11-13)", CYCLE_MODES,
          "fixed", "servo.cycle_mode", "servo_cycle_mode", "fixed | drift (eqs 11-13)",
          slot=L.CYCLE_MODE, codes={"fixed": L.CYCLE_FIXED, "drift": L.CYCLE_DRIFT}),
    # [survey]
    _p("survey.interval", "length", "hole between MWD survey stations, e.g. \"90 ft\" "
       "(default: continuous measurement)", "ft", bounds=POSITIVE, attr="survey.interval_ft",
       columns=_col("survey_interval_ft", _F, "ft",
                    "hole between MWD survey stations (null: continuous measurement)",
                    nullable=True)),
    _p("survey.inc_noise", "angle", "1-sigma inclination error of a station", "rad",
       default=0.0, bounds=NON_NEGATIVE, attr="survey.inc_noise_rad",
       columns=_col("survey_inc_noise_deg", _F, "deg",
                    "1-sigma inclination error of a station (null: no survey)", nullable=True)),
    _p("survey.azi_noise", "angle", "1-sigma azimuth error of a station", "rad", default=0.0,
       bounds=NON_NEGATIVE, attr="survey.azi_noise_rad",
       columns=_col("survey_azi_noise_deg", _F, "deg",
                    "1-sigma azimuth error of a station (null: no survey)", nullable=True)),
    _p("survey.inc_bias", "angle", "constant inclination error of every station", "rad",
       default=0.0, attr="survey.inc_bias_rad",
       columns=_col("survey_inc_bias_deg", _F, "deg",
                    "inclination bias of every station (null: no survey)", nullable=True)),
    _p("survey.azi_bias", "angle", "constant azimuth error of every station", "rad",
       default=0.0, attr="survey.azi_bias_rad",
       columns=_col("survey_azi_bias_deg", _F, "deg",
                    "azimuth bias of every station (null: no survey)", nullable=True)),
    _p("survey.error_model", "table", "ISCWSA MWD error model and survey header {model, "
       "latitude, b_total, dip, declination, ...}", default=None, design=""),
    _p("survey.error_model.model", "enum", "the ISCWSA error model, one of "
       + ", ".join(map(repr, ERROR_MODELS)), choices=ERROR_MODELS,
       attr="survey.error_model.model", design="",
       columns=_col("survey_error_model", _S, "", "ISCWSA survey error model (null: none)",
                    nullable=True, since=3)),
    _p("survey.error_model.latitude", "angle", "latitude of the well, in [-90, 90] deg, "
       "e.g. \"60 deg\"", "rad", bounds=_LATITUDE, attr="survey.error_model.latitude_rad",
       design="", columns=_col("survey_latitude_deg", _F, "deg",
                               "latitude of the error model's header (null: none)",
                               nullable=True, since=3)),
    _p("survey.error_model.b_total", "magnetic_field", "total magnetic field, e.g. "
       "\"50000 nT\"", "nT", bounds=POSITIVE, attr="survey.error_model.b_total_nT",
       design="", columns=_col("survey_b_total_nT", _F, "nT",
                               "total magnetic field of the header (null: none)",
                               nullable=True, since=3)),
    _p("survey.error_model.dip", "angle", "magnetic dip, in (-90, 90) deg, e.g. \"72 deg\"",
       "rad", bounds=_DIP, attr="survey.error_model.dip_rad", design="",
       columns=_col("survey_dip_deg", _F, "deg", "magnetic dip of the header (null: none)",
                    nullable=True, since=3)),
    _p("survey.error_model.declination", "angle", "magnetic declination (true azimuth = "
       "magnetic azimuth + declination), e.g. \"-4 deg\"", "rad",
       attr="survey.error_model.declination_rad", design="",
       columns=_col("survey_declination_deg", _F, "deg",
                    "magnetic declination of the header (null: none)", nullable=True, since=3)),
    _p("survey.error_model.convergence", "angle", "grid convergence (true azimuth = grid "
       "azimuth + convergence; default 0 deg)", "rad", default=0.0,
       attr="survey.error_model.convergence_rad", design="",
       columns=_col("survey_convergence_deg", _F, "deg",
                    "grid convergence of the header (null: none)", nullable=True, since=3)),
    _p("survey.error_model.gravity", "acceleration", "gravity (default 9.80665 m/s^2)",
       "m/s^2", default=9.80665, bounds=POSITIVE, attr="survey.error_model.gravity_m_per_s2",
       design="", columns=_col("survey_gravity_m_per_s2", _F, "m/s^2",
                               "gravity of the header (null: none)", nullable=True, since=3)),
    _p("survey.error_model.draw", "bool", "draw the model's errors into every run's survey "
       "stations (needs [survey] interval; default false)", default=False,
       attr="survey.draw_errors", design="",
       columns=_col("survey_errors_drawn", _B, "", "the error model's errors drawn into the "
                    "survey stations (null: no survey stations)", nullable=True, since=3)),
    # [plan]: the stations, file, units and tie-in are the plan's own structure
    # (drillctl.wellpath.plan); its settings are declared here
    _p("plan.look_ahead", "length", "the reference is the plan this far ahead of the bit "
       "(default 0 ft)", "ft", default=0.0, bounds=Bounds(0.0, message="expected a "
                                                              "non-negative length"),
       attr="plan.look_ahead_ft", design="", tunable=True),
    # [target_zone]: a centre (tvd, north, east, or the plan's position at md) and a radius
    _p("target_zone.tvd", "length", "TVD of the zone's centre (with north and east; or md)",
       "ft", default=None, attr="target_zone.tvd_ft", design="",
       columns=_col("target_zone_tvd_ft", _F, "ft", "target zone centre: TVD (null: no zone)",
                    nullable=True, since=3)),
    _p("target_zone.north", "length", "north of the zone's centre", "ft", default=None,
       attr="target_zone.north_ft", design="",
       columns=_col("target_zone_north_ft", _F, "ft",
                    "target zone centre: north (null: no zone)", nullable=True, since=3)),
    _p("target_zone.east", "length", "east of the zone's centre", "ft", default=None,
       attr="target_zone.east_ft", design="",
       columns=_col("target_zone_east_ft", _F, "ft",
                    "target zone centre: east (null: no zone)", nullable=True, since=3)),
    _p("target_zone.md", "length", "the centre as the plan's position at this measured depth "
       "(needs [plan]; instead of tvd, north, east)", "ft", default=None, bounds=NON_NEGATIVE,
       attr="target_zone.md_ft", design="",
       columns=_col("target_zone_md_ft", _F, "ft", "target zone centre given as the plan's "
                    "position at this MD (null: given as a position, or no zone)",
                    nullable=True, since=3)),
    _p("target_zone.radius", "length", "radius of the target zone, e.g. \"50 ft\"", "ft",
       bounds=POSITIVE, attr="target_zone.radius_ft", design="",
       columns=_col("target_zone_radius_ft", _F, "ft", "target zone radius (null: no zone)",
                    nullable=True, since=3)),
    # [[offset_wells]]: each entry's stations, file, units and tie-in are a well path's own
    # structure (drillctl.wellpath.plan); its settings are declared here
    _p("offset_wells.name", "str", "name of the offset well (default: \"offset N\")",
       default=None, design=""),
    _p("offset_wells.hole_diameter", "length", "its hole diameter, e.g. \"8.5 in\" (default "
       "none: 0)", "ft", default=None, bounds=NON_NEGATIVE, design=""),
    _p("offset_wells.error_model", "table", "its ISCWSA error model, the keys of "
       "[survey.error_model] but draw (default: the run's)", default=None, design=""),
    _p("plan.guidance", "enum", "how the attitude reference is made: \"attitude\" (the "
       "plan's attitude at the bit + look_ahead) or \"position\" (line-of-sight guidance "
       "back onto the plan from the measured position)", choices=GUIDANCES,
       default="attitude", attr="plan.guidance",
       columns=_col("guidance", _S, "", "attitude | position (null: no plan)",
                    nullable=True, since=3)),
    _p("plan.convergence_length", "length", "position guidance: the length Delta over which "
       "an offset from the plan is taken back, e.g. \"300 ft\" (unused by attitude "
       "guidance)", "ft", default=None,
       bounds=Bounds(0.0, low_open=True, message="expected a positive length, got "
                                                  "{value:g} ft"),
       attr="plan.convergence_length_ft",
       columns=_col("convergence_length_ft", _F, "ft",
                    "position guidance's convergence length (null: attitude guidance)",
                    nullable=True, since=3)),
    _p("plan.max_intercept", "angle", "position guidance: the largest correction angle "
       f"atan(offset / Delta) (default {DEFAULT_MAX_INTERCEPT_DEG:g} deg)", "rad",
       default=None, bounds=Bounds(0.0, math.pi / 2, low_open=True,
                                   message="expected an angle in (0, 90] deg, got "
                                           "{deg:.4g} deg"),
       attr="plan.max_intercept_rad",
       columns=_col("max_intercept_deg", _F, "deg",
                    "position guidance's largest correction angle (null: attitude guidance)",
                    nullable=True, since=3)),
    # [openloop]
    _p("openloop.u_inc", "float", "constant virtual control U_inc [-] (Fig 3)", default=0.5,
       attr="openloop.u_inc", slot=L.U_INC_OL, design="continuous",
       columns=_col("openloop_u_inc", _F, "", "open-loop U_inc (Fig 3)")),
    _p("openloop.u_azi", "float", "constant virtual control U_azi [-] (Fig 3)", default=0.5,
       attr="openloop.u_azi", slot=L.U_AZI_OL, design="continuous",
       columns=_col("openloop_u_azi", _F, "", "open-loop U_azi (Fig 3)")),
)}

#: Kernel slots that no key fills directly, and what they derive from
#: (:func:`drillctl.packing.derived_slots`, :func:`drillctl.packing.pack`).
DERIVED_SLOTS: dict[int, str] = {
    L.GAIN_SCALE: "controller.gain_basis with the ROP at t = 0 and K_dls (drillctl.gains)",
    L.SMITH_KDLS: "tool.kdls times controller.predictor_kdls_scale",
    L.PLAN: "the row of the batch's plan tables the run follows ([plan])",
    L.LOOK_AHEAD: "plan.look_ahead of the run's plan (0 without one)",
    L.PLAN_AZI_SHIFT: "the plan azimuth's branch nearest the run's initial azimuth",
    L.GUIDANCE: "plan.guidance of the run's plan (attitude without one)",
    L.CONV_LEN: "plan.convergence_length of the run's plan (position guidance)",
    L.MAX_INTERCEPT: "plan.max_intercept of the run's plan (position guidance)",
    L.EVENTS: "1 with step = \"auto\" (solver.tolerance): exact events in the kernel",
}

#: (param, stored column) of every stored parameter column, in stored order.
STORED: tuple[tuple[Param, Stored], ...] = tuple(
    (p, c) for p in PARAMS.values() for c in p.columns)


def param(key: str) -> Param:
    """The declaration of a dotted key (KeyError for an undeclared one)."""
    return PARAMS[key]


def default(key: str) -> Any:
    """The declared default of a key (the scenario's dataclasses take theirs from here)."""
    return PARAMS[key].default


def section(name: str) -> dict[str, Param]:
    """The keys of a section directly under it (``"tool"`` -> kdls, rop, ...), by name."""
    return {p.name: p for p in PARAMS.values()
            if p.section == name and "." not in p.name}


def entries(key: str) -> dict[str, Field | Param]:
    """The keys inside a list or table key: a list's entries, or the declared keys under a
    table (``"disturbance.random"`` -> interval, drop_std, turn_std), by name."""
    p = PARAMS[key]
    if p.entries:
        return dict(p.entries)
    return {q.key[len(key) + 1:]: q for q in PARAMS.values() if q.key.startswith(key + ".")}


def value_columns(p: Param) -> tuple[Stored, ...]:
    """The columns that keep a tunable key's value in fixed units (the tunings dataset,
    :data:`drillctl.schema.TUNING`): its runs columns, or ``<name>_<unit>`` for a key the
    runs do not store (the look-ahead)."""
    return p.columns or (Stored(f"{p.name}_{p.unit}", _F, p.unit or "", p.help),)


def attr_of(obj: Any, path: str) -> Any:
    """The value at a dotted attribute path (``"survey.interval_ft"``); None where a part
    on the way is None (a scenario without a survey)."""
    for name in path.split("."):
        if obj is None:
            return None
        obj = getattr(obj, name)
    return obj
