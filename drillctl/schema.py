"""Every stored column of the run database: name, Arrow type, unit, role.

One declaration read by the study worker (which builds the rows), the store (units in the
Parquet field metadata), the CLI (``drillctl runs show`` defaults) and the report (which
columns are a study's own design parameters).  Three datasets:

* :data:`RUNS`: one row per run (``runs/``);
* :data:`TIMESERIES`: long format, one row per recorded time of a kept run (``timeseries/``);
* :data:`STABILITY`: one row per analysis and verdict of a study (``stability/``);
* :data:`TUNING`: one row per candidate of a study's tuning (``tunings/``).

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
``acceptance``
    Whether a run meets the study's ``[criteria]`` (:mod:`drillctl.acceptance`).
``status``
    ``status`` (ok, diverged, failed: :mod:`drillctl.run_status`) and its ``message``.
``provenance``
    Seeds and timings.
``signal``
    Time-series signals.
``stability``
    The columns of the stability table.
``tuning``
    The columns of the tunings table (``drillctl tune``).

Format versions
---------------
Every file of a database records the layout it was written in: the integer
:data:`FORMAT_VERSION` under the key ``format_version`` of its Parquet key-value metadata
(and the study record in a ``format_version`` field).  A file without the key was written
before versions were recorded.  The versions:

``0``
    Before the one runs schema (commit 1be9cbe): design parameters stored a second time
    under their dotted key (``tool.rop``), ``study_id`` inside the files, and
    ``kii_per_min``/``kia_per_min`` holding the per-ft gains of depth-domain runs.  Not
    readable as today's columns: such runs parts are superseded (moved to quarantine and
    recomputed by a sweep, :mod:`drillctl.store.heal`).
``1``
    Commits 1be9cbe to f761749: the columns declared here with ``since=1`` and the runs
    column ``sensor_offset_ft``, in that release's order; time-series ``run_id`` a
    ``string``; no ``format_version`` key.
``2``
    The ``format_version`` key in every file and the study record; ``sensor_offset_ft``
    removed (the loops' delay as a length is ``delay_min`` times the ROP); time-series
    ``run_id`` a ``large_string`` like the runs table's; the columns in the order declared
    here (the parameters in the order of :mod:`drillctl.parameters`).
``3``
    The runs columns of the loops as they run, :data:`RUN_MARGINS` (``*_run_*``: surveys
    sampled and held, position guidance, worst along the run), and ``max_duty`` (each run's
    largest recorded curvature demand U_dls / K_dls).  Older parts read them as null: the
    loops as they run depend on the ROP schedule and the plan, which the runs table does not
    hold, so they are not derived, and ``drillctl sweep --fresh`` computes them; the older
    runs table did not keep the demand (their stored time series do, as
    ``dls_deg_per_100ft``).
    The positions of a run (:data:`POSITIONS`: the final MD, the survey's position error at
    the last station, the surveyed path's plan metrics, the target zone, the separation
    factor), the parameter columns of the error-model header, ``draw``, the target zone and
    the hole diameter, and the time series' known position and separation factor, all
    ``since=3`` (older parts read them as null).
    The runs columns ``accepted`` and ``failed_criteria`` (``[criteria]``); an older part
    derives them from its ``status`` (accepted when ok: it had no criteria).  The
    ``tunings`` dataset (:data:`TUNING`, ``drillctl tune``).

The layout evolves additively, and every change is declared here so that a part of any
version since 1 reads as today's (:mod:`drillctl.store.formats`): a column added in version
N is declared with ``since=N`` (older parts read it as null, or as :attr:`Column.derive`
computes it from the columns they store); a column no longer written is listed in
:data:`REMOVED` (dropped from older parts on reading); a column whose type changed is listed
in :data:`RETYPED` (cast on reading).  Any such change bumps :data:`FORMAT_VERSION` by one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from . import run_status
from .kernels import layout as L
from .metrics import METRIC_UNITS, PLAN_METRIC_UNITS
from .parameters import PARAMS, STORED, value_columns

if TYPE_CHECKING:  # pyarrow is imported where a column's type is asked for (arrow_type)
    import pyarrow as pa

__all__ = ["FORMAT_VERSION", "KEY_COLUMNS", "POSITIONS", "REMOVED", "RETYPED", "RUNS", "ROLES",
           "STABILITY", "STUDY_STABILITY", "TABLES", "TIMESERIES", "TUNING", "Column", "Derived",
           "Removed", "Retyped", "arrow_type", "by_role", "column", "key_column", "runs_units",
           "units"]

#: The layout version this drillctl writes (module docstring, "Format versions").
FORMAT_VERSION = 3

ROLES = ("index", "parameter", "metric", "margin", "acceptance", "status", "provenance",
         "signal", "stability", "tuning")
#: Column dtype name -> the pyarrow type factory (called on first use: commands that only
#: read a study file import no pyarrow).
_TYPES = {
    "string": "string",
    "large_string": "large_string",
    "int8": "int8",
    "int64": "int64",
    "float64": "float64",
    "bool": "bool_",
}


@dataclass(frozen=True)
class Derived:
    """How a column added in a later format version is computed, without simulating, for
    the rows of an older part from columns it stores.

    Attributes
    ----------
    inputs : tuple of str
        The stored columns it is computed from (in the older part's layout: a column
        :data:`REMOVED` since may be one of them).
    compute : callable
        ``compute(*arrays) -> array``: pyarrow arrays of ``inputs`` in, the column out
        (``pyarrow.compute`` functions propagate nulls).
    note : str
        The formula, in words and units.
    """

    inputs: tuple[str, ...]
    compute: Callable[..., pa.Array]
    note: str


@dataclass(frozen=True)
class Removed:
    """A column that parts older than ``version`` store and this drillctl no longer does:
    dropped from them on reading (after the columns derived from it are computed)."""

    table: str
    name: str
    version: int
    note: str


@dataclass(frozen=True)
class Retyped:
    """A column whose Arrow type is the declared one from ``version`` on: older parts'
    values are cast to it on reading."""

    table: str
    name: str
    version: int
    note: str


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
    nullable : bool
        Whether a run that was simulated (ok or diverged) may store null here: a parameter
        the run has not (no survey), a metric without a value (no settling, no plan), a
        crossover without crossover.  (A failed run stores null in every column it has no
        value for: its metrics and margins.)
    signal : (int, str) or None
        A time-series column recorded by the kernels: its column of the records
        (:mod:`drillctl.kernels.layout` ``S_*``) and the unit it is recorded in.
    since : int
        The format version that added the column (module docstring, "Format versions").
    derive : Derived or None
        How parts older than ``since`` get it (None: null).
    """

    name: str
    dtype: str
    unit: str
    role: str
    help: str = ""
    key: str = ""
    nullable: bool = False
    signal: tuple[int, str] | None = None
    since: int = 1
    derive: Derived | None = None

    @property
    def arrow_type(self) -> pa.DataType:
        return arrow_type(self.dtype)


def arrow_type(dtype: str) -> pa.DataType:
    """The Arrow type of a :attr:`Column.dtype` name."""
    import pyarrow as pa

    return getattr(pa, _TYPES[dtype])()


def _c(name, dtype, unit, role, help="", key="", **kw):  # noqa: A002 - numpydoc name
    return Column(name, dtype, unit, role, help, key, **kw)


def _null(name, dtype, unit, role, help=""):  # noqa: A002 - numpydoc name
    return Column(name, dtype, unit, role, help, nullable=True)


def _since(version: int, columns: tuple[Column, ...]) -> tuple[Column, ...]:
    """``columns`` declared as added in format ``version``."""
    return tuple(replace(c, since=version) for c in columns)


_S, _F, _I, _B = "large_string", "float64", "int64", "bool"

_INDEX = (
    _c("run_id", _S, "", "index", "content hash of the resolved run"),
    _c("point_index", _I, "", "index", "design point: grid_index * n_samples + sample_index"),
    _c("grid_index", _I, "", "index", "grid point of the design (0 without [sweep])"),
    _c("sample_index", _I, "", "index", "Monte Carlo sample (0 without [montecarlo])"),
)

#: The resolved scenario of every run (fixed names, types and units in every study): the
#: stored columns of the parameters declared in :mod:`drillctl.parameters`, in their order.
PARAMETERS: tuple[Column, ...] = tuple(
    Column(c.name, c.dtype, c.unit, "parameter", c.help, p.key, c.nullable, since=c.since)
    for p, c in STORED)

_STATUS = (
    _c("status", _S, "", "status", " | ".join(run_status.STATUSES)),
    _c("message", _S, "", "status", "why a run is not ok"),
)
_PROVENANCE = (
    _c("seed", _I, "", "provenance", "the run's own seed (numpy default_rng)"),
    _c("wall_time_s", _F, "s", "provenance", "worker wall time of the run's batch, per run"),
    _c("kernel_time_s", _F, "s", "provenance", "kernel time of the run's batch, per run"),
)
_METRIC_DTYPES = {"converged": _B, "oscillations": _I}
#: Metrics without a value for some runs (drillctl.metrics: never settles, a zero step, 90 %
#: never reached).
_METRIC_NULLABLE = frozenset({"settling_time_min", "overshoot_pct", "rise_time_min"})
METRICS: tuple[Column, ...] = tuple(
    _c(f"{ch}_{name}", _METRIC_DTYPES.get(name, _F), unit, "metric",
       f"{'inclination' if ch == 'inc' else 'azimuth'} channel: {name.replace('_', ' ')}",
       nullable=name in _METRIC_NULLABLE)
    for ch in ("inc", "azi") for name, unit in METRIC_UNITS.items()
) + (_c("saturated_share", _F, "", "metric",
        "share of steps (LFM) or cycles (HFM) with a saturated curvature demand"),
     _c("max_duty", _F, "", "metric",
        "largest recorded curvature demand U_dls / K_dls (above 1: more than the tool "
        "delivers, saturation off; null: a part of format 2 or older)", since=3),
     ) + tuple(_null(name, _F, unit, "metric", help) for (name, unit), help in zip(
         PLAN_METRIC_UNITS.items(), (
             "largest 3-D distance from the bit to the plan over the records (null: no plan)",
             "3-D distance from the bit to the plan at the last record (null: no plan)",
             "largest DLS of the drilled path over any 100 ft course (null: no plan)",
             "ISCWSA unwanted curvature of the drilled path, 100 ft courses (null: no plan)",
             "unwanted curvature as a percentage of the plan's own curvature over the "
             "drilled depths (null: no plan)"), strict=True)) + (
    _c("final_md_ft", _F, "ft", "metric", "measured depth of the bit at the run's last "
       "record (solver.until_md when it got there; null: diverged at once)", nullable=True,
       since=3),
)
#: Where the well is, as surveyed and as drilled (:mod:`drillctl.wellpath.positioning`):
#: null where the run has no survey stations, target zone or offset well.
POSITIONS: tuple[Column, ...] = _since(3, (
    _null("last_station_md_ft", _F, "ft", "metric",
          "true measured depth of the last survey station taken (null: no survey)"),
    _null("survey_error_north_ft", _F, "ft", "metric",
          "surveyed minus true position at the last station: north (null: no survey)"),
    _null("survey_error_east_ft", _F, "ft", "metric",
          "surveyed minus true position at the last station: east (null: no survey)"),
    _null("survey_error_tvd_ft", _F, "ft", "metric",
          "surveyed minus true position at the last station: TVD (null: no survey)"),
) + tuple(_null(f"surveyed_{name}", _F, unit, "metric", f"surveyed path: {help}")
          for (name, unit), help in zip(PLAN_METRIC_UNITS.items(), (
              "largest distance from the bit's known position to the plan over the records "
              "(null: no plan or no survey)",
              "distance from the bit's known position to the plan at the last record (null: "
              "no plan or no survey)",
              "largest DLS of the measured stations over any 100 ft course (null: no plan or "
              "no survey)",
              "ISCWSA unwanted curvature of the measured stations, 100 ft courses (null: no "
              "plan or no survey)",
              "unwanted curvature as a percentage of the plan's own over the surveyed depths "
              "(null: no plan or no survey)"), strict=True)) + (
    _null("target_zone_hit", _B, "", "metric",
          "the true path passes within the target zone's radius (null: no zone)"),
    _null("target_zone_distance_ft", _F, "ft", "metric",
          "closest approach of the true path to the target zone's centre (null: no zone)"),
    _null("target_zone_hit_surveyed", _B, "", "metric",
          "the surveyed path passes within the target zone's radius (null: no zone or no "
          "survey)"),
    _null("target_zone_surveyed_distance_ft", _F, "ft", "metric",
          "closest approach of the surveyed path to the target zone's centre (null: no zone "
          "or no survey)"),
    _null("target_zone_probability", _F, "", "metric",
          "probability from the survey error model that the true hole passes through the "
          "zone, given the surveyed path (null: no zone or no error model)"),
    _null("min_separation_factor", _F, "", "metric",
          "smallest ISCWSA separation factor against the offset wells over the records "
          "(null: no offset wells)"),
    _null("min_separation_md_ft", _F, "ft", "metric",
          "the bit's measured depth where the separation factor is smallest (null: no "
          "offset wells)"),
    _null("min_separation_offset", _S, "", "metric",
          "the offset well of the smallest separation factor (null: no offset wells)"),
    _null("min_offset_distance_ft", _F, "ft", "metric",
          "smallest centre-to-centre distance of the true path to an offset well (null: no "
          "offset wells)"),
))
MARGINS: tuple[Column, ...] = tuple(
    _c(f"{ch}_{name}", _F, unit, "margin", f"{loop} loop at the run's operating point",
       nullable=name == "crossover_rad_per_min")  # NaN: no gain crossover
    for name, unit in (("delay_margin_min", "min"), ("phase_margin_deg", "deg"),
                       ("gain_margin", ""), ("crossover_rad_per_min", "rad/min"))
    for ch, loop in (("inc", "inclination"), ("azi", "azimuth"))
) + (
    _c("loops_stable", _B, "", "margin", "both loops stable with their delay"),
    _c("inc_delay_margin_ft", _F, "ft", "margin", "inclination delay margin as drilled length"),
    _c("azi_delay_margin_ft", _F, "ft", "margin", "azimuth delay margin as drilled length"),
)
#: The loops as they run (drillctl.stability.design_margins): surveys sampled and held,
#: position guidance, worst over the ROP segments and the inclinations along the run.
RUN_MARGINS: tuple[Column, ...] = tuple(
    _c(f"{ch}_run_{name}", _F, unit, "margin", f"{loop} loop as it runs: {what}", since=3,
       nullable=name in ("phase_margin_deg", "gain_margin", "gain_margin_lower"))
    for ch, loop in (("inc", "inclination"), ("azi", "azimuth"))
    for name, unit, what in (
        ("delay_margin_min", "min", "delay at which it loses stability as the delay grows"),
        ("delay_margin_ft", "ft", "that delay margin as drilled length"),
        ("delay_headroom_min", "min", "delay margin minus the delay (< 0: unstable)"),
        ("delay_headroom_ft", "ft", "delay margin minus the delay, as drilled length"),
        ("phase_margin_deg", "deg", "phase margin at its delay (null: unstable)"),
        ("gain_margin", "", "K_dls factor above 1 that destabilises (null: unstable)"),
        ("gain_margin_lower", "", "K_dls factor below 1 that destabilises (0: none)"))
) + (
    _c("azi_run_margin_inc_deg", _F, "deg", "margin",
       "operating inclination of the azimuth loop's smallest headroom along the run", since=3),
    _c("run_margin_rop_ft_per_hr", _F, "ft/hr", "margin",
       "ROP segment of the smaller of the two loops' headrooms", since=3),
    _c("run_loops_stable", _B, "", "margin",
       "both loops as they run stable at every ROP segment and inclination along the run",
       since=3),
    _c("run_margin_method", _S, "", "margin",
       "continuous | sampled | smith | filtered-smith, +guidance, +frozen-rop", since=3),
)


def _ok(status: pa.Array) -> pa.Array:
    import pyarrow.compute as pc

    return pc.equal(status, run_status.OK)


def _failed_of_status(status: pa.Array) -> pa.Array:
    import pyarrow.compute as pc

    return pc.if_else(pc.equal(status, run_status.OK), "", "status")


ACCEPTANCE: tuple[Column, ...] = (
    _c("accepted", _B, "", "acceptance", "status ok and every [criteria] met (without "
       "[criteria]: status ok)", since=3,
       derive=Derived(("status",), _ok, "status == 'ok' (no criteria before version 3)")),
    _c("failed_criteria", _S, "", "acceptance", "the criteria the run fails, comma-separated "
       "(status: not ok; empty: accepted)", since=3,
       derive=Derived(("status",), _failed_of_status,
                      "'' when status is ok, else 'status' (no criteria before version 3)")),
)

#: The runs table, in stored order: index, parameters, provenance seed, status, timings,
#: metrics, positions, margins, acceptance.  Every runs part of every study has exactly these
#: columns.
RUNS: tuple[Column, ...] = (_INDEX + PARAMETERS + _PROVENANCE[:1] + _STATUS + _PROVENANCE[1:]
                            + METRICS + POSITIONS + MARGINS + RUN_MARGINS + ACCEPTANCE)

def _sig(name, unit, slot, recorded, help, dtype=_F):  # noqa: A002 - numpydoc name
    return Column(name, dtype, unit, "signal", help, signal=(slot, recorded))


#: The time series of a kept run, one row per record.  ``run_id`` has the runs table's type
#: (``large_string``, as every text column: 64-bit offsets, no 2 GiB limit on one array of
#: a long part).  The columns with a ``signal`` are the kernels' records
#: (:meth:`drillctl.simulate.BatchResult.timeseries_arrays` converts them from the unit
#: recorded); the references, errors and the plan distance are computed beside them.
TIMESERIES: tuple[Column, ...] = (
    _c("run_id", _S, "", "index", "the run (runs.run_id)"),
    _sig("t_min", "min", L.S_T, "min", "time"),
    _sig("inc_rad", "rad", L.S_INC, "rad", "inclination"),
    _sig("azi_rad", "rad", L.S_AZI, "rad", "azimuth"),
    _sig("inc_meas_rad", "rad", L.S_INC_M, "rad", "measured (delayed) inclination"),
    _sig("azi_meas_rad", "rad", L.S_AZI_M, "rad", "measured (delayed) azimuth"),
    _sig("u_inc", "", L.S_U_INC, "", "virtual control U_inc (after saturation)"),
    _sig("u_azi", "", L.S_U_AZI, "", "virtual control U_azi (after compensation, saturation)"),
    _sig("toolface_rad", "rad", L.S_TF, "rad", "toolface angle (HFM: the servo's)"),
    _sig("dls_deg_per_100ft", "deg/100ft", L.S_DLS, "rad/ft", "curvature demand U_dls"),
    _sig("phase", "0 neutral, 1 bias", L.S_PHASE, "0 neutral, 1 bias",
         "HFM drilling-cycle phase; LFM: 1", "int8"),
    _sig("md_ft", "ft", L.S_MD, "ft", "measured depth (the ROP schedule's integral)"),
    _sig("tvd_ft", "ft", L.S_TVD, "ft", "true vertical depth"),
    _sig("north_ft", "ft", L.S_NORTH, "ft", "north displacement"),
    _sig("east_ft", "ft", L.S_EAST, "ft", "east displacement"),
    _c("inc_target_rad", _F, "rad", "signal", "inclination target (reference)"),
    _c("inc_error_rad", _F, "rad", "signal", "inclination target minus inclination"),
    _c("azi_target_rad", _F, "rad", "signal", "azimuth target (reference)"),
    _c("azi_error_rad", _F, "rad", "signal", "azimuth target minus azimuth"),
    _null("plan_distance_ft", _F, "ft", "signal", "3-D distance from the bit to the plan "
          "(NaN: no plan)"),
) + _since(3, (
    _null("surveyed_tvd_ft", _F, "ft", "signal", "the bit's known position (surveyed path "
          "projected to the bit): TVD (NaN: no survey)"),
    _null("surveyed_north_ft", _F, "ft", "signal", "the bit's known position: north (NaN: no "
          "survey)"),
    _null("surveyed_east_ft", _F, "ft", "signal", "the bit's known position: east (NaN: no "
          "survey)"),
    _null("separation_factor", _F, "", "signal", "ISCWSA separation factor of the bit's known "
          "position against the offset wells (NaN: no offset wells)"),
))

#: The columns of a study's own stability table (:func:`drillctl.stability.study.
#: study_stability_frame`, written by every sweep); the loop columns are null but on the
#: delay_margin rows.
STUDY_STABILITY: tuple[Column, ...] = (
    _c("analysis", _S, "", "stability", "qbpi_eigenvalues_eq71, delay_margin, kharitonov_..."),
    _c("loop", _S, "", "stability", "attitude, inclination, azimuth, velocity, position"),
    _c("controller", _S, "", "stability", "pi | qbpi | servo"),
    _c("verdict", _S, "", "stability", "stable | unstable | ..."),
    _c("value", _F, "see unit column", "stability", "the analysis' figure"),
    _c("unit", _S, "", "stability", "unit of value"),
    _null("delay_min", _F, "min", "stability", "delay_margin rows: the loop's delay"),
    _null("delay_margin_min", _F, "min", "stability", "delay_margin rows: the delay margin"),
    _null("phase_margin_deg", _F, "deg", "stability", "delay_margin rows: the phase margin"),
    _null("gain_margin", _F, "", "stability", "delay_margin rows: the gain margin"),
    _null("crossover_rad_per_min", _F, "rad/min", "stability",
          "delay_margin rows: the critical crossover frequency"),
    _c("detail", _S, "", "stability", "how the verdict was reached"),
)

STABILITY: tuple[Column, ...] = STUDY_STABILITY + (
    # the rows `drillctl reproduce` adds (drillctl.checks): one row per element of a check
    _c("reading", _S, "", "stability", "physical | per-a: the attitude-gain reading of the "
       "row's analysis (empty: none)"),
    _c("bounds", _S, "", "stability", "printed | derived: the coefficient bounds of a "
       "Kharitonov row (empty: none)"),
    _c("item", _S, "", "stability", "the element a row holds: a measured quantity, model, "
       "servo parameter, Kharitonov polynomial or box vertex"),
    _c("position", _I, "", "stability", "the row's place in its element's vector (a record, "
       "a coefficient, highest power first, an eigenvalue); -1: a scalar"),
    _null("lower", _F, "see unit column", "stability", "interval and coefficient-bound rows: "
          "the lower bound"),
    _null("upper", _F, "see unit column", "stability", "interval and coefficient-bound rows: "
          "the upper bound"),
    _null("value_im", _F, "see unit column", "stability", "eigenvalue rows: the imaginary "
          "part (value: the real part)"),
    _null("t_min", _F, "min", "stability", "open-loop response rows: the record time"),
    _null("inc0_deg", _F, "deg", "stability", "open-loop rows: the case's initial "
          "inclination"),
)

#: Tuning columns every candidate fills (the others: null where not tuned or not simulated).
_TUNING_FILLED = frozenset({"candidate", "phase", "delay_margin_ft", "delay_margin_min",
                            "phase_margin_deg", "gain_margin", "stability", "margins_ok",
                            "binding", "worst_point_index", "worst_loop"})

#: The candidates of a tuning (``drillctl tune``), one row each, in the order it made them:
#: the values of the tunable keys in fixed units (null: not tuned), the margins over the
#: whole design and, for the candidates it simulated, the objective.  The objective's unit
#: and the tuning's record (spec, result, requirements) are in the file's metadata
#: (:mod:`drillctl.store.tunings`).
TUNING: tuple[Column, ...] = tuple(dataclasses.replace(
    c, since=3, nullable=c.name not in _TUNING_FILLED) for c in (
    _c("candidate", _I, "", "tuning", "order in which the tuning made the candidate"),
    _c("phase", _S, "", "tuning", "start (the study's own values) | map | closest | global | "
       "refine | tradeoff | slice (the report's feasible-region grid)"),
    *(_c(c.name, c.dtype, c.unit, "tuning", f"{p.key}: {c.help.split(' (null')[0]} (null: "
         "not tuned)") for p in PARAMS.values() if p.tunable for c in value_columns(p)),
    _c("delay_margin_ft", _F, "ft", "tuning", "smallest delay margin tau* V_rop over both "
       "loops of every design point"),
    _c("delay_margin_min", _F, "min", "tuning", "smallest delay margin tau* over both loops "
       "of every design point"),
    _c("phase_margin_deg", _F, "deg", "tuning", "smallest phase margin over both loops of "
       "every design point"),
    _c("gain_margin", _F, "", "tuning", "smallest gain margin over both loops of every "
       "design point"),
    _c("stability", _F, "", "tuning", "smallest 1 - tau/tau* over the loops (-1: a loop "
       "unstable with its delay)"),
    _c("margins_ok", _B, "", "tuning", "every margin requirement holds at every design point"),
    _c("binding", _S, "", "tuning", "the margin requirement (or stability) with the least "
       "slack"),
    _c("worst_point_index", _I, "", "tuning", "the design point where it is tightest"),
    _c("worst_loop", _S, "", "tuning", "inc | azi: the loop where it is tightest"),
    _c("objective", _F, "", "tuning", "the objective's statistic over the design's runs "
       "(null: not simulated; unit in the field metadata)"),
    _c("runs_not_ok", _I, "", "tuning", "runs of the design that diverged or failed (null: "
       "not simulated)"),
    _c("violation", _F, "", "tuning", "how far from feasible (0: every requirement holds and "
       "every run ok; null: not simulated)"),
    _c("feasible", _B, "", "tuning", "violation == 0 (null: not simulated)"),
    _c("level_delay_margin_ft", _F, "ft", "tuning", "trade-off rows: the required delay "
       "margin of the search that made it"),
    _c("level_delay_margin_min", _F, "min", "tuning", "trade-off rows: the required delay "
       "margin of the search that made it"),
))

#: The declared tables by dataset name (the directories of a database).
TABLES: dict[str, tuple[Column, ...]] = {"runs": RUNS, "timeseries": TIMESERIES,
                                         "stability": STABILITY, "tunings": TUNING}
#: Columns no longer written (dropped from older parts on reading).
REMOVED: tuple[Removed, ...] = (
    Removed("runs", "sensor_offset_ft", 2, "the loops' delay as a length (tau V_rop): "
            "delay_min times the ROP"),
)
#: Columns whose type changed (older parts' values cast on reading).
RETYPED: tuple[Retyped, ...] = (
    Retyped("timeseries", "run_id", 2, "one Arrow type with the runs table's run_id"),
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
        from .units import same_dimension

        for c in cols:
            if same_dimension(unit, c.unit):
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
