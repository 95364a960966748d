"""A well plan: stations joined by minimum curvature, read from ``[plan]``.

``[plan]`` gives the stations inline or in a CSV file, never both::

    [plan]
    stations = [
      { md = "0 ft",    inc = "0 deg",  azi = "75 deg" },
      { md = "1500 ft", inc = "0 deg",  azi = "75 deg" },   # kick-off point
      { md = "2500 ft", inc = "35 deg", azi = "75 deg" },   # 3.5 deg/100ft build
    ]
    tie_in = { md = "0 ft", tvd = "0 ft", north = "0 ft", east = "0 ft" }   # optional
    look_ahead = "50 ft"                                                     # optional

or ``file = "plan.csv"`` (relative to the TOML file) with ``units = { md = "ft", inc = "deg",
azi = "deg" }``: the CSV has a header row naming the columns ``md``, ``inc``, ``azi`` (other
columns are ignored) and one station per row, plain numbers in the units that ``units``
states for each column (every column's unit is required: a length unit for ``md``, an angle
unit for ``inc`` and ``azi``).

Between stations the plan is the minimum-curvature arc (:mod:`.mincurve`).  The tie-in puts
the plan in space: the plan's position at ``tie_in.md`` (default the first station's depth)
is (``tvd``, ``north``, ``east``) (default 0 ft each).  ``look_ahead`` (default 0 ft) is
how far ahead of the bit the attitude reference is read (:func:`reference_attitude`).
Beyond its last station the plan continues straight along the last station's direction.

Every problem is a :class:`~drillctl.errors.SpecError` naming the file, the station
(``plan.stations[i].key``, with its line) or the CSV line and column.
"""

from __future__ import annotations

import csv
import difflib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SpecError
from ..hash_omit import HASH_OMIT
from ..kernels import layout as L
from ..parameters import default, section
from ..units import parse_quantity
from . import mincurve as mc

#: Keys of ``[plan]``: its structure, read here, and its settings (``look_ahead``), declared
#: in :mod:`drillctl.parameters` and read by :func:`drillctl.spec.sections.read_plan`.
STRUCTURE_KEYS = ("stations", "file", "units", "tie_in")
PLAN_KEYS = STRUCTURE_KEYS + tuple(section("plan"))
STATION_KEYS = ("md", "inc", "azi")
TIE_IN_KEYS = ("md", "tvd", "north", "east")
_KIND = {"md": "length", "inc": "angle", "azi": "angle"}
_UNIT_EXAMPLE = {"md": '"ft" or "m"', "inc": '"deg" or "rad"', "azi": '"deg" or "rad"'}

#: Columns of :func:`resample` (and of ``drillctl plan``).
RESAMPLE_COLUMNS = ("md_ft", "inc_deg", "azi_deg", "tvd_ft", "north_ft", "east_ft",
                    "dls_deg_per_100ft")


@dataclass(frozen=True)
class WellPlan:
    """Stations of a plan (internal units: ft, rad), its tie-in, look-ahead and guidance.

    Attributes
    ----------
    md_ft, inc_rad, azi_rad : tuple of float
        Stations, measured depth strictly increasing.
    tie_md_ft : float
        Measured depth of the tie-in point.
    tie_pos_ft : (float, float, float)
        (TVD, north, east) of the plan at ``tie_md_ft``.
    look_ahead_ft : float
        Distance ahead of the bit at which the reference attitude is read.
    guidance : {"attitude", "position"}
        How the attitude reference is made (:mod:`drillctl.wellpath.guidance`):
        ``attitude``, the plan's attitude at the bit's depth + look-ahead; ``position``,
        3-D line-of-sight guidance from the position the controller knows.
    convergence_length_ft : float or None
        Position guidance: the convergence length Delta [ft] (None with attitude guidance).
    max_intercept_rad : float or None
        Position guidance: the largest correction angle atan(|e| / Delta) [rad]
        (None with attitude guidance).

    The guidance fields are left out of the run id at their attitude-guidance values
    (``"attitude"``, None): a plan without them keeps the id it had before they existed.
    """

    md_ft: tuple[float, ...]
    inc_rad: tuple[float, ...]
    azi_rad: tuple[float, ...]
    tie_md_ft: float = math.nan
    tie_pos_ft: tuple[float, float, float] = (0.0, 0.0, 0.0)
    look_ahead_ft: float = default("plan.look_ahead")
    guidance: str = field(default="attitude", metadata={HASH_OMIT: "attitude"})
    convergence_length_ft: float | None = field(default=None, metadata={HASH_OMIT: None})
    max_intercept_rad: float | None = field(default=None, metadata={HASH_OMIT: None})

    @cached_property
    def stations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(md_ft [n], inc_rad [n], azi_rad [n], pos_ft [n, 3]) as arrays, tie-in applied."""
        md = np.array(self.md_ft)
        inc = np.array(self.inc_rad)
        azi = np.array(self.azi_rad)
        pos, _ = mc.positions(md, inc, azi)
        tie_md = md[0] if math.isnan(self.tie_md_ft) else self.tie_md_ft
        _, _, at_tie = mc.interpolate(np.array([tie_md]), md, inc, azi, pos)
        pos += np.asarray(self.tie_pos_ft) - at_tie[0]
        return md, inc, azi, pos

    @property
    def start_md_ft(self) -> float:
        return self.md_ft[0]

    @property
    def end_md_ft(self) -> float:
        return self.md_ft[-1]


def plan_at(plan: WellPlan, md_ft) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's inclination, azimuth [rad] and position (TVD, N, E) [ft] at depths.

    Parameters
    ----------
    md_ft : array_like [m]
        Measured depths.  Before the first station the plan is extended straight back along
        the first station's direction, beyond the last straight ahead along the last's.

    Returns
    -------
    inc_rad, azi_rad : ndarray [m]
    pos_ft : ndarray [m, 3]
    """
    md, inc, azi, pos = plan.stations
    q = np.atleast_1d(np.asarray(md_ft, dtype=float))
    inc_q, azi_q, pos_q = mc.interpolate(q, md, inc, azi, pos)
    for end in (0, -1):
        past = q < md[0] if end == 0 else q > md[-1]
        if past.any():
            t = mc.direction(inc[end], azi[end])
            pos_q[past] = pos[end] + (q[past] - md[end])[:, None] * t
    return inc_q, azi_q, pos_q


def reference_attitude(plan: WellPlan, bit_md_ft) -> tuple[np.ndarray, np.ndarray]:
    """Attitude reference [rad] for a bit at ``bit_md_ft``: the plan at bit + look-ahead."""
    inc, azi, _ = plan_at(plan, np.asarray(bit_md_ft, dtype=float) + plan.look_ahead_ft)
    return inc, azi


#: Spacing [ft] of the plan table the kernels interpolate (:func:`table`).
TABLE_SPACING_FT = 1.0


def table(plan: WellPlan, spacing_ft: float = TABLE_SPACING_FT
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's attitude tabulated for a kernel: depths every ``spacing_ft`` and every
    station, with the exact minimum-curvature attitude there.

    A kernel reads the reference at depth q by linear interpolation between the two table
    rows around q (constant before the first and beyond the last station, where the plan is
    straight).  The stations are rows, so the interpolation never crosses a change of
    curvature; inside one arc the error is at most ``spacing_ft**2 / 8`` times the largest
    second derivative of inc and azi along it (measured in the tests: below 1e-7 rad at
    1 ft on a plan with a 4 deg/100 ft build and a 3 deg/100 ft turn).

    Returns
    -------
    md_ft, inc_rad, azi_rad : ndarray [m]
        ``azi_rad`` unwrapped along the table (no 2 pi jumps).
    """
    md, _, _, _ = plan.stations
    n = max(1, int(math.ceil((md[-1] - md[0]) / spacing_ft)))
    q = np.union1d(np.linspace(md[0], md[-1], n + 1), md)
    inc_q, azi_q, _ = plan_at(plan, q)
    return q, inc_q, np.unwrap(azi_q)


def table_geometry(plan: WellPlan, md_ft) -> np.ndarray:
    """The plan's geometry at the rows of a table (:func:`table`) for the kernels' position
    guidance: position, unit tangent t, high-side h = dt/d(inc), right r = (dt/d(azi)) /
    sin(inc) and the depth of the next station.

    Parameters
    ----------
    md_ft : array_like [m]
        The table's depths (increasing).

    Returns
    -------
    ndarray [m, layout.N_GEOM]
        Columns ``layout.G_*`` in (TVD, north, east); ``G_NEXT_STATION`` is the measured
        depth of the first station deeper than the row (+inf beyond the last).
    """
    q = np.asarray(md_ft, dtype=float)
    inc, azi, pos = plan_at(plan, q)
    si, ci, sa, ca = np.sin(inc), np.cos(inc), np.sin(azi), np.cos(azi)
    out = np.empty((q.size, L.N_GEOM))
    out[:, L.G_TVD:L.G_EAST + 1] = pos
    out[:, L.G_T:L.G_T + 3] = np.stack([ci, si * ca, si * sa], axis=1)
    out[:, L.G_H:L.G_H + 3] = np.stack([-si, ci * ca, ci * sa], axis=1)
    out[:, L.G_R:L.G_R + 3] = np.stack([np.zeros_like(sa), -sa, ca], axis=1)
    st = np.asarray(plan.md_ft)
    k = np.searchsorted(st, q, side="right")
    out[:, L.G_NEXT_STATION] = np.where(k < st.size, st[np.minimum(k, st.size - 1)], np.inf)
    return out


def resample(plan: WellPlan, step_ft: float) -> dict[str, np.ndarray]:
    """The plan every ``step_ft`` from its first station, its last station included.

    Returns
    -------
    dict
        :data:`RESAMPLE_COLUMNS` -> arrays.  ``dls_deg_per_100ft`` is the dogleg severity of
        the plan course the depth lies in (the course that starts there at a station; the
        last course at the last station): the plan's own curvature at that depth.
    """
    if not step_ft > 0.0:
        raise ValueError("step_ft must be positive")
    md, inc, azi, _ = plan.stations
    n = int(math.floor((md[-1] - md[0]) / step_ft * (1.0 + 1e-12)))
    q = md[0] + step_ft * np.arange(n + 1)
    if md[-1] - q[-1] > 1e-9 * max(1.0, abs(md[-1])):
        q = np.append(q, md[-1])
    else:
        q[-1] = md[-1]
    inc_q, azi_q, pos_q = plan_at(plan, q)
    course = np.clip(np.searchsorted(md, q, side="right") - 1, 0, md.size - 2)
    dls = mc.dls_deg_per_100ft(mc.course_dls(md, inc, azi))[course]
    return {
        "md_ft": q,
        "inc_deg": np.degrees(inc_q),
        "azi_deg": np.degrees(azi_q),
        "tvd_ft": pos_q[:, 0],
        "north_ft": pos_q[:, 1],
        "east_ft": pos_q[:, 2],
        "dls_deg_per_100ft": dls,
    }


def step_option_ft(text: str, option: str = "--step") -> float:
    """A positive length option (e.g. ``--step "30 m"``) in ft; SpecError naming the option."""
    try:
        step = parse_quantity(text, "length")
    except SpecError as exc:
        raise SpecError(exc.message, file=option) from None
    if not step > 0.0:
        raise SpecError(f"expected a positive length, got {text!r}", file=option)
    return step


# --------------------------------------------------------------------------------------
# Reading [plan]

ErrorAt = Callable[[str, str], SpecError]  # (dotted key, message) -> SpecError


def plan_from_raw(body: Mapping[str, Any], error: ErrorAt, toml_name: str,
                  toml_text: str = "", *, key: str = "plan",
                  accepted: tuple[str, ...] = PLAN_KEYS) -> WellPlan:
    """Validate a raw ``[plan]`` table into a :class:`WellPlan`: its stations and tie-in
    (the settings declared in :mod:`drillctl.parameters`, such as ``look_ahead``, are
    accepted and left at their defaults: :func:`drillctl.spec.sections.read_plan` sets them).

    Parameters
    ----------
    body : mapping
        The parsed ``[plan]`` table.
    error : callable
        ``error(dotted_key, message)`` returns the :class:`SpecError` for a key of the TOML
        file (with its file and line).
    toml_name : str
        The TOML file's path: a ``file`` is read relative to its folder, and station errors
        name it.
    toml_text : str
        The TOML text, to find the line of a station.
    key : str
        The table's dotted key in error messages (``"offset_wells[0]"`` for an offset
        well, :mod:`drillctl.wellpath.offset_wells`).
    accepted : tuple of str
        The keys the table may hold.

    Raises
    ------
    SpecError
    """
    for k in body:
        if k not in accepted:
            hint = difflib.get_close_matches(k, accepted, n=1, cutoff=0.5)
            did = f"; did you mean {hint[0]!r}?" if hint else ""
            raise error(f"{key}.{k}", f"unknown key{did} (valid: {', '.join(accepted)})")
    has_st, has_file = "stations" in body, "file" in body
    if has_st and has_file:
        raise error(f"{key}.file", f"give {key}.stations or {key}.file, not both")
    if not (has_st or has_file):
        raise error(key, f"missing {key}.stations (a list of {{md, inc, azi}}) or {key}.file "
                         "(a CSV with columns md, inc, azi)")
    if has_st:
        if "units" in body:
            raise error(f"{key}.units", f"{key}.units states the units of a {key}.file's "
                                        "columns; inline stations carry their units")
        md, inc, azi = _inline_stations(body["stations"], error, toml_name, toml_text,
                                         key)
    else:
        md, inc, azi = _csv_stations(body, error, toml_name, key)
    tie_md, tie_pos = math.nan, (0.0, 0.0, 0.0)
    if "tie_in" in body:
        tie = body["tie_in"]
        if not isinstance(tie, dict):
            raise error(f"{key}.tie_in", "expected a table {md, tvd, north, east}")
        vals = {}
        for k, v in tie.items():
            if k not in TIE_IN_KEYS:
                raise error(f"{key}.tie_in.{k}",
                            f"unknown key (valid: {', '.join(TIE_IN_KEYS)})")
            vals[k] = _quantity(v, "length", error, f"{key}.tie_in.{k}")
        tie_md = vals.get("md", md[0])
        if not md[0] <= tie_md <= md[-1]:
            raise error(f"{key}.tie_in.md", f"{tie_md:g} ft is outside the stations "
                                            f"[{md[0]:g}, {md[-1]:g}] ft")
        tie_pos = (vals.get("tvd", 0.0), vals.get("north", 0.0), vals.get("east", 0.0))
    return WellPlan(tuple(md), tuple(inc), tuple(azi), tie_md, tie_pos)


def _quantity(value: Any, kind: str, error: ErrorAt, key: str) -> float:
    try:
        return parse_quantity(value, kind)
    except SpecError as exc:
        raise error(key, exc.message) from None


def _station_line(text: str, index: int) -> int | None:
    """Best-effort line of station ``index`` of ``stations = [...]`` or ``[[plan.stations]]``."""
    lines = text.splitlines()
    count = -1
    inside = False
    for n, line in enumerate(lines, 1):
        code = line.split("#", 1)[0]
        if re.match(r"^\s*\[\[\s*plan\.stations\s*\]\]", code):
            count += 1
            if count == index:
                return n
            continue
        if re.match(r"^\s*\[\s*[A-Za-z_\"]", code):
            inside = False  # a new [section]
        if re.match(r"^\s*stations\s*=", code):
            inside = True
            code = code.split("=", 1)[1]
        if inside:
            for _ in range(code.count("{")):
                count += 1
                if count == index:
                    return n
    return None


def _inline_stations(raw: Any, error: ErrorAt, toml_name: str, text: str,
                     table: str = "plan"):
    if not isinstance(raw, list):
        raise error(f"{table}.stations", "expected a list of {md, inc, azi} tables")
    rows = []
    for i, st in enumerate(raw):
        key = f"{table}.stations[{i}]"

        def err(k: str, msg: str, key=key, i=i) -> SpecError:
            return SpecError(msg, file=toml_name, key=f"{key}.{k}" if k else key,
                             line=_station_line(text, i))

        if not isinstance(st, dict):
            raise err("", f"expected a table {{md, inc, azi}}, got {st!r}")
        for k in st:
            if k not in STATION_KEYS:
                raise err(k, f"unknown key (valid: {', '.join(STATION_KEYS)})")
        vals = []
        for k in STATION_KEYS:
            if k not in st:
                raise err(k, f"missing; expected a {_KIND[k]} with its unit, e.g. "
                             f"{_example(k)}")
            try:
                vals.append(parse_quantity(st[k], _KIND[k]))
            except SpecError as exc:
                raise err(k, exc.message) from None
        rows.append((vals, err))
    return _check_stations(rows, lambda k, m: error(f"{table}.stations", m))


def _example(k: str) -> str:
    return {"md": '"1500 ft"', "inc": '"30 deg"', "azi": '"75 deg"'}[k]


def _check_stations(rows, error_list):
    """Range and order checks; rows are ([md, inc, azi] internal, err(key, msg))."""
    if len(rows) < 2:
        raise error_list("", f"a plan needs at least two stations, got {len(rows)}")
    for i, (vals, err) in enumerate(rows):
        md, inc, azi = vals
        if not 0.0 <= inc <= math.pi:
            raise err("inc", f"inclination {math.degrees(inc):.6g} deg is outside [0, 180] deg")
        if i > 0:
            prev = rows[i - 1][0]
            if md <= prev[0]:
                raise err("md", f"measured depth {md:.6g} ft does not increase strictly "
                                f"(previous station at {prev[0]:.6g} ft)")
            beta = float(mc.dogleg(prev[1], prev[2], inc, azi))
            if beta > math.pi - 1e-6:
                raise err("inc", "the hole reverses (dogleg of 180 deg from the previous "
                                 "station): no minimum-curvature arc joins them")
    arr = np.array([v for v, _ in rows], dtype=float)
    return arr[:, 0], arr[:, 1], arr[:, 2]


def _csv_stations(body: Mapping, error: ErrorAt, toml_name: str, table: str = "plan"):
    name = body["file"]
    if not isinstance(name, str):
        raise error(f"{table}.file", f"expected a file name (a string), got {name!r}")
    units = body.get("units")
    if units is None:
        raise error(f"{table}.units", f"missing; a {table}.file needs the unit of each "
                                      "column, e.g. units = { md = \"ft\", inc = \"deg\", "
                                      "azi = \"deg\" }")
    if not isinstance(units, dict):
        raise error(f"{table}.units", "expected a table { md = \"ft\", inc = \"deg\", "
                                      "azi = \"deg\" }")
    factor = {}
    for k in units:
        if k not in STATION_KEYS:
            raise error(f"{table}.units.{k}",
                        f"unknown column (valid: {', '.join(STATION_KEYS)})")
    for k in STATION_KEYS:
        if k not in units:
            raise error(f"{table}.units.{k}", f"missing; expected the unit of column {k!r}, "
                                              f"e.g. {_UNIT_EXAMPLE[k]}")
        u = units[k]
        if not isinstance(u, str) or not u.strip() or _starts_with_number(u):
            raise error(f"{table}.units.{k}",
                        f"expected a unit name, e.g. {_UNIT_EXAMPLE[k]}, got {u!r}")
        factor[k] = _quantity(f"1 {u}", _KIND[k], error, f"{table}.units.{k}")
    path = Path(toml_name).parent / name
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            return _read_csv(fh, str(path), factor)
    except FileNotFoundError:
        raise error(f"{table}.file", f"no such file: {path}") from None
    except OSError as exc:
        raise error(f"{table}.file", f"cannot read {path} ({exc.strerror})") from None


def _starts_with_number(u: str) -> bool:
    return bool(re.match(r"^\s*[-+]?(\d|\.\d)", u))


def _read_csv(fh, path: str, factor: dict[str, float]):
    reader = csv.reader(fh)
    header = next(reader, None)
    if header is None:
        raise SpecError("empty file; expected a header row md,inc,azi", file=path, line=1)
    names = [h.strip() for h in header]
    col = {}
    for k in STATION_KEYS:
        if k not in names:
            raise SpecError(f"missing column {k!r} in the header (found: "
                            f"{', '.join(map(repr, names))})", file=path, line=1, key=k)
        col[k] = names.index(k)
    rows = []
    for rec in reader:
        line = reader.line_num
        if not any(c.strip() for c in rec):
            continue  # blank line

        def err(k: str, msg: str, line=line) -> SpecError:
            return SpecError(msg, file=path, line=line, key=k or None)

        vals = []
        for k in STATION_KEYS:
            cell = rec[col[k]].strip() if col[k] < len(rec) else ""
            try:
                v = float(cell)
            except ValueError:
                raise err(k, f"expected a number, got {cell!r}") from None
            if not math.isfinite(v):
                raise err(k, f"expected a finite number, got {cell!r}")
            vals.append(v * factor[k])
        rows.append((vals, err))
    return _check_stations(rows, lambda k, m: SpecError(m, file=path))
