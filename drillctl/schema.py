"""Every stored column of the run database: name, Arrow type, unit, role.

One declaration read by the study worker (which builds the rows), the store (units in the
Parquet field metadata), the CLI (``drillctl runs show`` defaults) and the report (which
columns are a study's own design parameters).  Three datasets:

* :data:`RUNS`: one row per run (``runs/``);
* :data:`TIMESERIES`: long format, one row per recorded time of a kept run (``timeseries/``);
* :data:`STABILITY`: one row per analysis and verdict of a study (``stability/``).

Roles (:data:`ROLES`)
---------------------
``index``
    Identity of a run and its place in the design (``run_id``, ``point_index``, ...).
``parameter``
    The resolved scenario of the run, in fixed units: stored for *every* run of every
    study, whether the study varies it or not, so every part of every study has exactly
    the columns of :data:`RUNS` and a reader of the whole ``runs/`` dataset
    (``pd.read_parquet("data/db/runs")``) sees the same columns, types and units in every
    part.  Every key a study can sweep or sample is one of them (:attr:`Column.key`,
    :func:`key_column`): a study's design parameters are read from these columns, in
    their fixed units, never stored a second time under their dotted key.
``metric``, ``margin``
    Simulation metrics (:mod:`drillctl.metrics`) and per-run loop margins.
``status``
    ``status`` (ok, diverged, failed) and its ``message``.
``provenance``
    Seeds and timings.
``signal``
    Time-series signals.
``stability``
    The columns of the stability table.
"""

from __future__ import annotations

from dataclasses import dataclass

import pyarrow as pa

from .metrics import METRIC_UNITS, PLAN_METRIC_UNITS

__all__ = ["Column", "KEY_COLUMNS", "RUNS", "ROLES", "STABILITY", "TIMESERIES",
           "arrow_type", "by_role", "column", "key_column", "runs_units", "units"]

ROLES = ("index", "parameter", "metric", "margin", "status", "provenance", "signal",
         "stability")
_TYPES = {
    "string": pa.string(),
    "large_string": pa.large_string(),
    "int8": pa.int8(),
    "int64": pa.int64(),
    "float64": pa.float64(),
    "bool": pa.bool_(),
}


@dataclass(frozen=True)
class Column:
    """One stored column.

    Attributes
    ----------
    name : str
    dtype : str
        Arrow type name: ``string``, ``large_string``, ``int8``, ``int64``, ``float64``,
        ``bool``.
    unit : str
        Unit of the values (``""``: dimensionless, a count, a flag or text); stored in the
        Parquet field metadata under ``b"unit"``.
    role : str
        One of :data:`ROLES`.
    help : str
        What the column holds.
    key : str
        For a parameter: the dotted scenario key it resolves (``"tool.rop"``), else ``""``.
    """

    name: str
    dtype: str
    unit: str
    role: str
    help: str = ""
    key: str = ""

    @property
    def arrow_type(self) -> pa.DataType:
        return _TYPES[self.dtype]


def arrow_type(dtype: str) -> pa.DataType:
    """The Arrow type of a :attr:`Column.dtype` name."""
    return _TYPES[dtype]


def _c(name, dtype, unit, role, help="", key=""):  # noqa: A002 - numpydoc name
    return Column(name, dtype, unit, role, help, key)


_S, _F, _I, _B = "large_string", "float64", "int64", "bool"

_INDEX = (
    _c("run_id", _S, "", "index", "content hash of the resolved run"),
    _c("point_index", _I, "", "index", "design point: grid_index * n_samples + sample_index"),
    _c("grid_index", _I, "", "index", "grid point of the design (0 without [sweep])"),
    _c("sample_index", _I, "", "index", "Monte Carlo sample (0 without [montecarlo])"),
)

#: The resolved scenario of every run (fixed names, types and units in every study).
PARAMETERS: tuple[Column, ...] = (
    _c("model", _S, "", "parameter", "lfm | hfm", "study.model"),
    _c("controller", _S, "", "parameter", "pi | qbpi", "controller.kind"),
    _c("compensator", _S, "", "parameter", "none | quasi-bilinear | exact",
       "controller.compensator"),
    _c("gain_basis", _S, "", "parameter", "physical | per-a", "controller.gain_basis"),
    _c("delay_min", _F, "min", "parameter", "measurement delay at t = 0 (eq 72)", "tool.delay"),
    _c("rop_ft_per_hr", _F, "ft/hr", "parameter", "rate of penetration at t = 0", "tool.rop"),
    _c("inc0_deg", _F, "deg", "parameter", "initial inclination", "initial.inc"),
    _c("azi0_deg", _F, "deg", "parameter", "initial azimuth", "initial.azi"),
    _c("inc_target_deg", _F, "deg", "parameter", "inclination target", "target.inc"),
    _c("azi_target_deg", _F, "deg", "parameter", "azimuth target", "target.azi"),
    _c("md0_ft", _F, "ft", "parameter", "measured depth of the bit at t = 0", "initial.md"),
    _c("tvd0_ft", _F, "ft", "parameter", "true vertical depth at t = 0", "initial.tvd"),
    _c("north0_ft", _F, "ft", "parameter", "north at t = 0", "initial.north"),
    _c("east0_ft", _F, "ft", "parameter", "east at t = 0", "initial.east"),
    _c("kdls_deg_per_100ft", _F, "deg/100ft", "parameter", "curvature capability K_dls",
       "tool.kdls"),
    _c("tool_sensor_offset_ft", _F, "ft", "parameter", "sensor distance behind the bit d_t",
       "tool.sensor_offset"),
    _c("drop_rate_deg_per_100ft", _F, "deg/100ft", "parameter",
       "drop-rate constant alpha at t = 0", "disturbance.drop_rate"),
    _c("turn_rate_deg_per_100ft", _F, "deg/100ft", "parameter", "turn-rate bias at t = 0",
       "disturbance.turn_rate"),
    _c("inc_target_offset_deg", _F, "deg", "parameter",
       "inclination target minus initial inclination", "target.inc_offset"),
    _c("azi_target_offset_deg", _F, "deg", "parameter", "azimuth target minus initial azimuth",
       "target.azi_offset"),
    _c("random_interval_ft", _F, "ft", "parameter",
       "random formation: depth between draws (null: none)", "disturbance.random.interval"),
    _c("random_drop_std_deg_per_100ft", _F, "deg/100ft", "parameter",
       "random formation: std of the drop-rate draws (null: none)",
       "disturbance.random.drop_std"),
    _c("random_turn_std_deg_per_100ft", _F, "deg/100ft", "parameter",
       "random formation: std of the turn-rate draws (null: none)",
       "disturbance.random.turn_std"),
    _c("kpi", _F, "", "parameter", "inclination proportional gain", "controller.kpi"),
    _c("kii_per_min", _F, "1/min", "parameter",
       "inclination integral gain, time domain (null: depth domain)", "controller.kii"),
    _c("kii_per_ft", _F, "1/ft", "parameter",
       "inclination integral gain, depth domain (null: time domain)", "controller.kii"),
    _c("kpa", _F, "", "parameter", "azimuth proportional gain", "controller.kpa"),
    _c("kia_per_min", _F, "1/min", "parameter",
       "azimuth integral gain, time domain (null: depth domain)", "controller.kia"),
    _c("kia_per_ft", _F, "1/ft", "parameter",
       "azimuth integral gain, depth domain (null: time domain)", "controller.kia"),
    _c("saturate", _B, "", "parameter", "U_dls clipped at K_dls", "controller.saturate"),
    _c("antiwindup", _S, "", "parameter", "none | conditional", "controller.antiwindup"),
    _c("domain", _S, "", "parameter", "time | depth: what the integrators integrate over",
       "controller.domain"),
    _c("predictor", _S, "", "parameter", "none | smith | filtered-smith",
       "controller.predictor"),
    _c("predictor_kdls_scale", _F, "", "parameter", "predictor's model K_dls / true K_dls",
       "controller.predictor_kdls_scale"),
    _c("predictor_delay_scale", _F, "", "parameter", "predictor's model delay / true delay",
       "controller.predictor_delay_scale"),
    _c("servo_ta_s", _F, "s", "parameter", "servo actuator lag T_a", "servo.ta"),
    _c("servo_kp_per_s", _F, "1/s", "parameter", "servo position gain k_p", "servo.kp"),
    _c("servo_kvp", _F, "", "parameter", "servo velocity gain k_vp", "servo.kvp"),
    _c("servo_kvi_per_s", _F, "1/s", "parameter", "servo velocity integral gain k_vi",
       "servo.kvi"),
    _c("servo_cycle_s", _F, "s", "parameter", "drilling cycle t_cycle", "servo.cycle"),
    _c("servo_nutate_rate_rad_per_s", _F, "rad/s", "parameter",
       "neutral-phase toolface rate", "servo.nutate_rate"),
    _c("servo_cycle_mode", _S, "", "parameter", "fixed | drift (eqs 11-13)",
       "servo.cycle_mode"),
    _c("survey_interval_ft", _F, "ft", "parameter",
       "hole between MWD survey stations (null: continuous measurement)", "survey.interval"),
    _c("survey_inc_noise_deg", _F, "deg", "parameter",
       "1-sigma inclination error of a station (null: no survey)", "survey.inc_noise"),
    _c("survey_azi_noise_deg", _F, "deg", "parameter",
       "1-sigma azimuth error of a station (null: no survey)", "survey.azi_noise"),
    _c("survey_inc_bias_deg", _F, "deg", "parameter",
       "inclination bias of every station (null: no survey)", "survey.inc_bias"),
    _c("survey_azi_bias_deg", _F, "deg", "parameter",
       "azimuth bias of every station (null: no survey)", "survey.azi_bias"),
    _c("openloop_u_inc", _F, "", "parameter", "open-loop U_inc (Fig 3)", "openloop.u_inc"),
    _c("openloop_u_azi", _F, "", "parameter", "open-loop U_azi (Fig 3)", "openloop.u_azi"),
    _c("duration_min", _F, "min", "parameter", "simulated time", "solver.duration"),
    _c("step_min", _F, "min", "parameter", "integration step", "solver.step"),
    _c("record_every_min", _F, "min", "parameter", "time-series spacing",
       "solver.record_every"),
    _c("tolerance_rad", _F, "rad", "parameter",
       "attitude tolerance of step = \"auto\" (null: a fixed step)", "solver.tolerance"),
    _c("error_bound_rad", _F, "rad", "parameter", "attitude error beyond which a run diverged",
       "solver.error_bound"),
    _c("servo_step_s", _F, "s", "parameter", "HFM toolface-servo step", "solver.servo_step"),
)

_STATUS = (
    _c("status", _S, "", "status", "ok | diverged | failed"),
    _c("message", _S, "", "status", "why a run is not ok"),
)
_PROVENANCE = (
    _c("seed", _I, "", "provenance", "the run's own seed (numpy default_rng)"),
    _c("wall_time_s", _F, "s", "provenance", "worker wall time of the run's batch, per run"),
    _c("kernel_time_s", _F, "s", "provenance", "kernel time of the run's batch, per run"),
)
_METRIC_DTYPES = {"converged": _B, "oscillations": _I}
METRICS: tuple[Column, ...] = tuple(
    _c(f"{ch}_{name}", _METRIC_DTYPES.get(name, _F), unit, "metric",
       f"{'inclination' if ch == 'inc' else 'azimuth'} channel: {name.replace('_', ' ')}")
    for ch in ("inc", "azi") for name, unit in METRIC_UNITS.items()
) + (_c("saturated_share", _F, "", "metric",
        "share of steps (LFM) or cycles (HFM) with a saturated curvature demand"),
     _c("max_duty", _F, "", "metric",
        "largest recorded curvature demand U_dls / K_dls (above 1: more than the tool "
        "delivers, saturation off)"),
     ) + tuple(_c(name, _F, unit, "metric", help) for (name, unit), help in zip(
         PLAN_METRIC_UNITS.items(), (
             "largest 3-D distance from the bit to the plan over the records (null: no plan)",
             "3-D distance from the bit to the plan at the last record (null: no plan)",
             "largest DLS of the drilled path over any 100 ft course (null: no plan)",
             "ISCWSA unwanted curvature of the drilled path, 100 ft courses (null: no plan)",
             "unwanted curvature as a percentage of the plan's own curvature over the "
             "drilled depths (null: no plan)"), strict=True))
MARGINS: tuple[Column, ...] = tuple(
    _c(f"{ch}_{name}", _F, unit, "margin", f"{loop} loop at the run's operating point")
    for name, unit in (("delay_margin_min", "min"), ("phase_margin_deg", "deg"),
                       ("gain_margin", ""), ("crossover_rad_per_min", "rad/min"))
    for ch, loop in (("inc", "inclination"), ("azi", "azimuth"))
) + (
    _c("loops_stable", _B, "", "margin", "both loops stable with their delay"),
    _c("inc_delay_margin_ft", _F, "ft", "margin", "inclination delay margin as drilled length"),
    _c("azi_delay_margin_ft", _F, "ft", "margin", "azimuth delay margin as drilled length"),
    _c("sensor_offset_ft", _F, "ft", "margin", "the loops' delay as drilled length (tau V_rop)"),
)

#: The runs table, in stored order: index, parameters, provenance seed, status, timings,
#: metrics, margins.  Every runs part of every study has exactly these columns.
RUNS: tuple[Column, ...] = (_INDEX + PARAMETERS + _PROVENANCE[:1] + _STATUS
                            + _PROVENANCE[1:] + METRICS + MARGINS)

TIMESERIES: tuple[Column, ...] = (
    _c("run_id", "string", "", "index", "the run (runs.run_id)"),
    _c("t_min", _F, "min", "signal", "time"),
    _c("inc_rad", _F, "rad", "signal", "inclination"),
    _c("azi_rad", _F, "rad", "signal", "azimuth"),
    _c("inc_meas_rad", _F, "rad", "signal", "measured (delayed) inclination"),
    _c("azi_meas_rad", _F, "rad", "signal", "measured (delayed) azimuth"),
    _c("u_inc", _F, "", "signal", "virtual control U_inc (after saturation)"),
    _c("u_azi", _F, "", "signal", "virtual control U_azi (after compensation, saturation)"),
    _c("toolface_rad", _F, "rad", "signal", "toolface angle (HFM: the servo's)"),
    _c("dls_deg_per_100ft", _F, "deg/100ft", "signal", "curvature demand U_dls"),
    _c("phase", "int8", "0 neutral, 1 bias", "signal", "HFM drilling-cycle phase; LFM: 1"),
    _c("md_ft", _F, "ft", "signal", "measured depth (the ROP schedule's integral)"),
    _c("tvd_ft", _F, "ft", "signal", "true vertical depth"),
    _c("north_ft", _F, "ft", "signal", "north displacement"),
    _c("east_ft", _F, "ft", "signal", "east displacement"),
    _c("inc_target_rad", _F, "rad", "signal", "inclination target (reference)"),
    _c("azi_target_rad", _F, "rad", "signal", "azimuth target (reference)"),
    _c("inc_error_rad", _F, "rad", "signal", "inclination target minus inclination"),
    _c("azi_error_rad", _F, "rad", "signal", "azimuth target minus azimuth"),
    _c("plan_distance_ft", _F, "ft", "signal", "3-D distance from the bit to the plan (NaN: "
       "no plan)"),
)

STABILITY: tuple[Column, ...] = (
    _c("analysis", _S, "", "stability", "qbpi_eigenvalues_eq71, delay_margin, kharitonov_..."),
    _c("loop", _S, "", "stability", "attitude, inclination, azimuth, velocity, position"),
    _c("controller", _S, "", "stability", "pi | qbpi | servo"),
    _c("verdict", _S, "", "stability", "stable | unstable | ..."),
    _c("value", _F, "see unit column", "stability", "the analysis' figure"),
    _c("unit", _S, "", "stability", "unit of value"),
    _c("delay_min", _F, "min", "stability", "delay_margin rows: the loop's delay"),
    _c("delay_margin_min", _F, "min", "stability", "delay_margin rows: the delay margin"),
    _c("phase_margin_deg", _F, "deg", "stability", "delay_margin rows: the phase margin"),
    _c("gain_margin", _F, "", "stability", "delay_margin rows: the gain margin"),
    _c("crossover_rad_per_min", _F, "rad/min", "stability",
       "delay_margin rows: the critical crossover frequency"),
    _c("detail", _S, "", "stability", "how the verdict was reached"),
    # the rows `drillctl reproduce` adds (drillctl.checks): one row per element of a check
    _c("reading", _S, "", "stability", "physical | per-a: the attitude-gain reading of the "
       "row's analysis (empty: none)"),
    _c("bounds", _S, "", "stability", "printed | derived: the coefficient bounds of a "
       "Kharitonov row (empty: none)"),
    _c("item", _S, "", "stability", "the element a row holds: a measured quantity, model, "
       "servo parameter, Kharitonov polynomial or box vertex"),
    _c("position", _I, "", "stability", "the row's place in its element's vector (a record, "
       "a coefficient, highest power first, an eigenvalue); -1: a scalar"),
    _c("lower", _F, "see unit column", "stability", "interval and coefficient-bound rows: "
       "the lower bound"),
    _c("upper", _F, "see unit column", "stability", "interval and coefficient-bound rows: "
       "the upper bound"),
    _c("value_im", _F, "see unit column", "stability", "eigenvalue rows: the imaginary part "
       "(value: the real part)"),
    _c("t_min", _F, "min", "stability", "open-loop response rows: the record time"),
    _c("inc0_deg", _F, "deg", "stability", "open-loop rows: the case's initial inclination"),
)

_BY_NAME = {c.name: c for c in RUNS}


def column(name: str) -> Column:
    """The declared runs column ``name`` (KeyError for an unknown name)."""
    return _BY_NAME[name]


def by_role(role: str, table: tuple[Column, ...] = RUNS) -> tuple[Column, ...]:
    """The columns of ``table`` with the given role."""
    if role not in ROLES:
        raise ValueError(f"unknown role {role!r}; expected one of {', '.join(ROLES)}")
    return tuple(c for c in table if c.role == role)


#: Scenario key -> the parameter columns that hold it: one column, or for the integral
#: gains one per controller domain (``kii_per_min`` in the time domain, ``kii_per_ft`` in
#: the depth domain; the other one is null).
KEY_COLUMNS: dict[str, tuple[Column, ...]] = {}
for _col in PARAMETERS:
    KEY_COLUMNS.setdefault(_col.key, ())
    KEY_COLUMNS[_col.key] += (_col,)
del _col


def key_column(key: str, unit: str | None = None) -> Column:
    """The parameter column of a dotted scenario key (``"tool.rop"`` -> ``rop_ft_per_hr``).

    ``unit`` (the study's unit for the key) picks among the columns of a key stored per
    controller domain: the one of the same dimension (``"1/ft"`` -> ``kii_per_ft``).

    Raises
    ------
    KeyError
        For a key no column holds.
    """
    cols = KEY_COLUMNS[key]
    if len(cols) > 1 and unit:
        import pint

        from .units import unit_factor

        for c in cols:
            try:
                unit_factor(unit, c.unit)
            except pint.DimensionalityError:
                continue
            return c
    return cols[0]


def units(table: tuple[Column, ...]) -> dict[str, str]:
    """Column name -> unit of a table's declared columns."""
    return {c.name: c.unit for c in table}


def runs_units() -> dict[str, str]:
    """Units of the runs columns and of the time series (what a study's batches store)."""
    out = {c.name: c.unit for c in RUNS}
    out.update((c.name, c.unit) for c in TIMESERIES if c.name != "run_id")
    return out
