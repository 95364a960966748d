"""Units: parsing of quantities with an expected dimension, without a unit registry to build.

Drilling notation is accepted: ``"8 deg/100ft"`` means 8 degrees per 100 feet
(pint alone would read it as ``8 deg / 100 * ft``), ``"°"`` is a degree.
Values are converted to drillctl's internal unit system (see :mod:`drillctl`):
minutes, radians, feet.

Two readers give the same numbers:

* **The table** (:data:`_DEFINED`, :data:`_NAMES`): the units drillctl's studies use (feet,
  metres, inches, yards, miles, seconds to days, radians, degrees, turns, pi, percent),
  each defined as pint's default definitions (``default_en.txt``) define it -- a scale and a
  reference unit -- and read by pint's own rules: the expression evaluated left to right
  with its magnitudes multiplied as written, the conversion factor taken from the root
  units of source over target with equal scales cancelled (pint's
  ``PlainRegistry._get_root_units``).  So a value comes out bit for bit as pint gives it
  (``tests/test_units.py`` compares them), and no registry is built: reading a unit costs
  microseconds, importing this module nothing beyond the standard library.
* **pint itself**, for everything else: a unit name not in the table, an expression beyond
  products, ratios and integer powers, and every error (so that a wrong unit or dimension
  gets pint's message, as before).  Its registry is built on first use (half a second to
  two seconds, the cost every command paid at start-up before).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

from .errors import SpecError

_PER_N_UNIT = re.compile(r"/\s*([0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)\s*([A-Za-z_]+)")

#: Internal unit of each kind of quantity, and an example a user can copy.
KINDS: dict[str, tuple[str, str]] = {
    "angle": ("rad", "15 deg"),
    "curvature": ("rad/ft", "8 deg/100ft"),
    "speed": ("ft/min", "200 ft/hr"),
    "length": ("ft", "14.997 ft"),
    "time": ("min", "4.5 min"),
    "rate": ("1/min", "0.01 /min"),
    "per_length": ("1/ft", "0.07 /ft"),
    "angular_rate": ("rad/min", "2 pi rad/s"),
    "magnetic_field": ("nT", "50000 nT"),
    "acceleration": ("m/s^2", "9.80665 m/s^2"),
}

# ----------------------------------------------------------------------------- the table

#: Base units and their dimension (pint: ``meter = [length]``, ``second = [time]``,
#: ``radian = []``: an angle is dimensionless, but a unit; ``gram = [mass]``, ``ampere =
#: [current]`` for the magnetic field of a survey error model).
_BASE: dict[str, str] = {"meter": "[length]", "second": "[time]", "radian": "",
                         "gram": "[mass]", "ampere": "[current]"}

#: The units drillctl reads without pint: name -> (scale, reference), as pint's
#: ``default_en.txt`` defines them (``foot = yard / 3``, ``degree = π / 180 * radian``, a
#: prefixed unit as its prefix times the unit), with the scale's type and rounding as pint
#: holds it (``1 / 3``, an int 60).  ``percent`` as drillctl defines it (``pct``).
_DEFINED: dict[str, tuple[float | int, dict[str, int]]] = {
    "yard": (0.9144, {"meter": 1}),
    "foot": (1 / 3, {"yard": 1}),
    "inch": (1 / 36, {"yard": 1}),
    "mile": (1760, {"yard": 1}),
    "kilometer": (1e3, {"meter": 1}),
    "centimeter": (1e-2, {"meter": 1}),
    "millimeter": (1e-3, {"meter": 1}),
    "millisecond": (1e-3, {"second": 1}),
    "minute": (60, {"second": 1}),
    "hour": (60, {"minute": 1}),
    "day": (24, {"hour": 1}),
    "pi": (3.1415926535897932384626433832795028841971693993751, {}),
    "degree": (1 / 180, {"pi": 1, "radian": 1}),
    "turn": (2, {"pi": 1, "radian": 1}),
    "percent": (0.01, {}),
    "kilogram": (1e3, {"gram": 1}),
    "newton": (1, {"kilogram": 1, "meter": 1, "second": -2}),
    "joule": (1, {"newton": 1, "meter": 1}),
    "watt": (1, {"joule": 1, "second": -1}),
    "volt": (1, {"watt": 1, "ampere": -1}),
    "weber": (1, {"volt": 1, "second": 1}),
    "tesla": (1, {"weber": 1, "meter": -2}),
    "nanotesla": (1e-9, {"tesla": 1}),
    "microtesla": (1e-6, {"tesla": 1}),
}

#: Names, aliases and plurals as written -> the unit (each as pint resolves it).
_NAMES: dict[str, str] = {
    **dict.fromkeys(("m", "meter", "meters", "metre", "metres"), "meter"),
    **dict.fromkeys(("km", "kilometer", "kilometers", "kilometre", "kilometres"), "kilometer"),
    **dict.fromkeys(("cm", "centimeter", "centimeters"), "centimeter"),
    **dict.fromkeys(("mm", "millimeter", "millimeters"), "millimeter"),
    **dict.fromkeys(("ft", "foot", "feet"), "foot"),
    **dict.fromkeys(("in", "inch", "inches"), "inch"),
    **dict.fromkeys(("yd", "yard", "yards"), "yard"),
    **dict.fromkeys(("mi", "mile", "miles"), "mile"),
    **dict.fromkeys(("s", "sec", "second", "seconds"), "second"),
    **dict.fromkeys(("ms", "millisecond", "milliseconds"), "millisecond"),
    **dict.fromkeys(("min", "minute", "minutes"), "minute"),
    **dict.fromkeys(("h", "hr", "hour", "hours"), "hour"),
    **dict.fromkeys(("day", "days"), "day"),
    **dict.fromkeys(("rad", "radian", "radians"), "radian"),
    **dict.fromkeys(("deg", "degree", "degrees"), "degree"),
    **dict.fromkeys(("turn", "turns", "revolution", "revolutions"), "turn"),
    **dict.fromkeys(("pi", "π"), "pi"),
    **dict.fromkeys(("percent", "pct"), "percent"),
    **dict.fromkeys(("T", "tesla"), "tesla"),
    **dict.fromkeys(("nT", "nanotesla"), "nanotesla"),
    **dict.fromkeys(("uT", "microtesla"), "microtesla"),
}

#: Dimension of each kind, as {base dimension: exponent}.
_KIND_DIMENSION: dict[str, dict[str, int]] = {
    "angle": {},
    "curvature": {"[length]": -1},
    "speed": {"[length]": 1, "[time]": -1},
    "length": {"[length]": 1},
    "time": {"[time]": 1},
    "rate": {"[time]": -1},
    "per_length": {"[length]": -1},
    "angular_rate": {"[time]": -1},
    "magnetic_field": {"[mass]": 1, "[current]": -1, "[time]": -2},
    "acceleration": {"[length]": 1, "[time]": -2},
}


class _NotInTable(Exception):
    """The table cannot read this text (pint will)."""


# pint's string preprocessing (pint.util.string_preprocessor), the steps that matter for
# the table's names: spaces merged, a number glued to a name multiplied ("100ft"), a space
# between operands a product, ``^`` a power.
_MERGE_SPACES = re.compile(r"([\w\.\-\+\*\\\^])\s+")
_NUMBER_LETTER = re.compile(r"\b([0-9]+\.?[0-9]*)(?=[e|E][a-zA-Z]|[a-df-zA-DF-Z])")
_SPACE_PRODUCT = re.compile(r"([\w\.\)])\s+(?=[\w\(])")
_TOKEN = re.compile(r"\s*(?:(?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?)"
                    r"|(?P<name>[A-Za-zπ_][A-Za-z0-9_]*)|(?P<op>\*\*|[*/()\-]))")
_TABLE_TEXT = re.compile(r"^[A-Za-z0-9_.\s*/()^+\-π]*$")


def _tokens(text: str) -> list[tuple[str, object]]:
    """The tokens of ``text`` after pint's preprocessing: ("num", int | float), ("name",
    str) or ("op", str).  Raises _NotInTable for anything pint would read differently
    (words pint rewrites, other characters)."""
    if not _TABLE_TEXT.match(text) or re.search(r"\b(per|squared|cubed|cubic|square|sq)\b",
                                                text):
        raise _NotInTable(text)
    text = _MERGE_SPACES.sub(r"\1 ", text)
    text = _NUMBER_LETTER.sub(r"\1*", text)
    text = _SPACE_PRODUCT.sub(r"\1*", text).replace("^", "**").strip()
    out, pos = [], 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise _NotInTable(text)
        pos = m.end()
        if m["num"] is not None:
            num = m["num"]
            if re.match(r"0\d", num):  # not a Python number (pint's tokenizer refuses it)
                raise _NotInTable(text)
            out.append(("num", int(num) if num.isdigit() else float(num)))
        elif m["name"] is not None:
            out.append(("name", m["name"]))
        else:
            out.append(("op", m["op"]))
    return out


class _Expression:
    """Evaluation of a token list by pint's precedence (``**`` right-associative above a
    unary minus, above ``*``, ``/`` and the implied product, left-associative): values are
    numbers or quantities ``(magnitude, {unit: exponent})``, combined as pint's Quantity
    combines them (magnitudes by the same operation, unit exponents added in order of
    first appearance, zero exponents dropped)."""

    def __init__(self, tokens):
        self.tokens = tokens
        self.i = 0

    def peek(self):
        return self.tokens[self.i] if self.i < len(self.tokens) else (None, None)

    def take(self):
        tok = self.peek()
        self.i += 1
        return tok

    def product(self):
        left = self.unary()
        while True:
            kind, tok = self.peek()
            if kind == "op" and tok in "*/":
                self.take()
                left = _combine(left, self.unary(), tok)
            elif kind in ("num", "name") or (kind == "op" and tok == "("):
                left = _combine(left, self.unary(), "*")  # implied product
            else:
                return left

    def unary(self):
        if self.peek() == ("op", "-"):
            self.take()
            v = self.unary()
            if isinstance(v, tuple):
                raise _NotInTable("a negative quantity")
            return v * -1
        return self.power()

    def power(self):
        base = self.atom()
        if self.peek() == ("op", "**"):
            self.take()
            exp = self.unary()
            if isinstance(exp, tuple) or not isinstance(exp, int):
                raise _NotInTable("a power that is not an integer")
            if isinstance(base, tuple):
                return base[0] ** exp, {k: v * exp for k, v in base[1].items()}
            return base ** exp
        return base

    def atom(self):
        kind, tok = self.take()
        if kind == "num":
            return tok
        if kind == "name":
            if tok == "dimensionless":
                return 1, {}
            if tok not in _NAMES:
                raise _NotInTable(tok)
            return 1, {_NAMES[tok]: 1}
        if (kind, tok) == ("op", "("):
            v = self.product()
            if self.take() != ("op", ")"):
                raise _NotInTable("unbalanced parentheses")
            return v
        raise _NotInTable(f"unexpected {tok!r}")


def _units_op(a: dict, b: dict, sign: int) -> dict:
    """``a * b`` (sign +1) or ``a / b`` (-1) of two unit products, as pint's
    UnitsContainer: a's order, b's new units after, zero exponents dropped."""
    out = dict(a)
    for k, v in b.items():
        out[k] = out.get(k, 0) + sign * v
        if out[k] == 0:
            del out[k]
    return out


def _combine(a, b, op: str):
    """``a op b`` for numbers and quantities, as pint computes it."""
    ma, ua = a if isinstance(a, tuple) else (a, None)
    mb, ub = b if isinstance(b, tuple) else (b, None)
    mag = ma * mb if op == "*" else ma / mb
    if ua is None and ub is None:
        return mag
    sign = 1 if op == "*" else -1
    return mag, _units_op(ua or {}, ub or {}, sign)


def _quantity(text: str) -> tuple[float | int, dict[str, int]]:
    """The table's reading of a quantity: (magnitude, {unit: exponent}).  Raises
    _NotInTable when pint has to read it."""
    tokens = _tokens(text)
    if not tokens:
        raise _NotInTable(text)
    ex = _Expression(tokens)
    try:
        v = ex.product()
    except (ZeroDivisionError, OverflowError):  # pint's message for it
        raise _NotInTable(text) from None
    if ex.i != len(tokens):
        raise _NotInTable(text)
    return v if isinstance(v, tuple) else (v, {})


def _root(units: dict[str, int]) -> tuple[float | int, dict[str, int]]:
    """(factor, base units) of a product of units, by pint's rule
    (``PlainRegistry._get_root_units``): the scales met on the way down to the base units
    gathered in a numerator and a denominator by value, equal scales cancelled, the rest
    multiplied in order."""
    base: dict[str, int] = {}
    num: dict[float | int, int] = {}
    den: dict[float | int, int] = {}

    def walk(ref: dict[str, int], exp: int) -> None:
        for name, e in ref.items():
            e2 = exp * e
            if name in _BASE:
                base[name] = base.get(name, 0) + e2
                continue
            scale, reference = _DEFINED[name]
            if e2 < 0:
                den[scale] = den.get(scale, 0) - e2
            else:
                num[scale] = num.get(scale, 0) + e2
            walk(reference, e2)

    walk(units, 1)
    while any(f in den for f in num):
        for f, e in num.items():
            if f in den and e >= den[f]:
                num[f] -= den[f]
                del den[f]
        for f, e in den.items():
            if f in num and e >= num[f]:
                den[f] -= num[f]
                del num[f]
    factor = 1
    for f, e in num.items():
        if e != 0:
            factor *= f ** e
    for f, e in den.items():
        if e != 0:
            factor *= f ** -e
    return factor, {k: v for k, v in base.items() if v != 0}


def _dimension(units: dict[str, int]) -> dict[str, int]:
    """{base dimension: exponent} of a product of units."""
    out: dict[str, int] = {}
    for name, e in _root(units)[1].items():
        dim = _BASE[name]
        if dim:
            out[dim] = out.get(dim, 0) + e
    return {k: v for k, v in out.items() if v != 0}


def _to(mag, src: dict[str, int], dst: dict[str, int]):
    """``mag`` in ``src`` converted to ``dst`` (same dimension), as pint's ``to``."""
    if src == dst:
        return mag
    return mag * _root(_units_op(src, dst, -1))[0]


def _target(unit: str) -> dict[str, int]:
    """A unit to convert to, read by the table (no scale allowed, as pint's parse_units)."""
    mag, units = _quantity(unit)
    if mag != 1:
        raise _NotInTable(unit)
    return units


def _table_value(text: str, kind: str, unit: str) -> float | None:
    """The quantity ``text`` in ``unit`` read by the table, or None when it is pint's to
    read or wrong for ``kind`` (pint then says how)."""
    try:
        mag, units = _quantity(_normalise(text))
        dst = _target(unit)
    except _NotInTable:
        return None
    if not _root(units)[1] or _dimension(units) != _KIND_DIMENSION[kind] or \
            _dimension(dst) != _KIND_DIMENSION[kind]:
        return None
    return float(_to(mag, units, dst))


@lru_cache(maxsize=1024)
def _table_factor(unit_text: str, kind: str, unit: str) -> float | None:
    """The factor from one ``unit_text`` to ``unit`` read by the table (None: pint's)."""
    return _table_value(f"1 {unit_text}", kind, unit)


def _table_ratio(unit_from: str, unit_to: str) -> float | None:
    """Magnitude in ``unit_to`` of one ``unit_from`` read by the table (None: pint's)."""
    try:
        ma, ua = _quantity(_normalise(f"1 {unit_from}"))
        mb, ub = _quantity(_normalise(f"1 {unit_to}"))
    except _NotInTable:
        return None
    if _dimension(ua) != _dimension(ub):
        return None
    ratio = _units_op(ua, ub, -1)
    return float(_to(ma / mb, ratio, {}))


# ----------------------------------------------------------------------------- pint


@lru_cache(maxsize=1)
def _registry():
    """pint's registry (built once, on first use: only for what the table cannot read)."""
    import pint

    ureg = pint.UnitRegistry()
    ureg.define("percent = 0.01 = pct")
    return ureg


def _normalise(text: str) -> str:
    text = text.strip().replace("°", " deg ").replace("µ", "u")
    return _PER_N_UNIT.sub(r"/(\1 \2)", text)


@lru_cache(maxsize=4096)
def _parse(text: str):
    return _registry().Quantity(_normalise(text))


_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def split_quantity(text: str) -> tuple[float, str] | None:
    """``"<number> <unit>"`` -> (the number, the unit text), None for any other text (no
    leading number, or no unit)."""
    m = _NUMBER_UNIT.match(text)
    return (float(m.group(1)), m.group(2)) if m and m.group(2) else None


def _pint_dimension(kind: str):
    return _registry().Quantity(1, KINDS[kind][0]).dimensionality


@lru_cache(maxsize=1024)
def _unit_factor(unit_text: str, kind: str, unit: str) -> tuple[str, float]:
    """(problem, factor): what is wrong with a unit for ``kind`` ("" if nothing), and the
    factor from one ``unit_text`` to ``unit``."""
    factor = _table_factor(unit_text, kind, unit)
    if factor is not None:
        return "", factor
    import pint

    try:
        q = _parse(f"1 {unit_text}")
    except Exception as exc:  # noqa: BLE001 - pint raises many kinds
        return f"cannot be read as a quantity ({exc})", math.nan
    if not isinstance(q, pint.Quantity) or q.unitless:
        return "has no unit", math.nan
    if q.dimensionality != _pint_dimension(kind):
        return f"has dimension {q.dimensionality}", math.nan
    return "", float(q.to(unit).magnitude)


def _pint_magnitude(value: str, kind: str, unit: str, expected: str) -> float:
    """``value`` (not "<number> <unit>") in ``unit``, read by pint."""
    import pint

    try:
        q = _parse(value)
    except Exception as exc:  # pint raises many kinds; all mean "not a quantity"
        raise SpecError(
            f"cannot read {value!r} as a quantity ({exc}); expected {expected}"
        ) from None
    if not isinstance(q, pint.Quantity) or q.unitless:
        raise SpecError(f"{value!r} has no unit; expected {expected}")
    if q.dimensionality != _pint_dimension(kind):
        raise SpecError(
            f"{value!r} has dimension {q.dimensionality}, expected {expected}"
        )
    return float(q.to(unit).magnitude)


def parse_quantity(value: object, kind: str, unit: str | None = None) -> float:
    """Parse ``value`` as a quantity of ``kind`` and return its magnitude in ``unit``.

    Parameters
    ----------
    value : str
        A quantity with its unit, e.g. ``"200 ft/hr"``.  A bare number is refused for
        every kind (angles included: ``15`` could be degrees or radians).
    kind : str
        One of :data:`KINDS`.
    unit : str, optional
        Target unit; the internal unit of ``kind`` by default.

    Returns
    -------
    float
        The magnitude in ``unit``.

    Raises
    ------
    SpecError
        Without file/key: the caller adds them.
    """
    internal, example = KINDS[kind]
    unit = unit or internal
    expected = f"a {kind.replace('_', ' ')} with its unit as a string, e.g. \"{example}\""
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise SpecError(f"expected {expected}, got {value!r}")
    if isinstance(value, (int, float)):
        raise SpecError(f"a bare number ({value!r}) has no unit; expected {expected}")
    m = _NUMBER_UNIT.match(value)
    if m and m.group(2):
        # "<number> <unit>": convert through the (cached) factor of the unit alone, so that
        # thousands of sampled values cost one parse per unit, not one per value
        problem, factor = _unit_factor(m.group(2), kind, unit)
        if problem:
            raise SpecError(f"{value!r} {problem}, expected {expected}")
        mag = float(m.group(1)) * factor
    else:
        mag = _table_value(value, kind, unit)
        if mag is None:
            mag = _pint_magnitude(value, kind, unit, expected)
    if not math.isfinite(mag):
        raise SpecError(f"{value!r} is not finite; expected {expected}")
    return mag


def to_unit(magnitude: float, unit_from: str, unit_to: str) -> float:
    """Convert a plain magnitude between two units (e.g. rad/ft to deg/(100 ft))."""
    ratio = _table_ratio(unit_from, unit_to)
    if ratio is None:
        q = _parse(f"1 {unit_from}") / _parse(f"1 {unit_to}")
        return float(magnitude * q.to("dimensionless").magnitude)
    return float(magnitude * ratio)


#: Conversion factors used in output columns.
FT_PER_MIN_TO_FT_PER_HR = 60.0


def unit_factor(from_unit: str, to_unit: str) -> float:
    """Magnitude in ``to_unit`` of one ``from_unit`` (``"ft/hr"``, ``"m/min"`` -> 0.00508...;
    drilling notation as in :func:`parse_quantity`: ``"deg/100ft"``).

    Raises
    ------
    pint.DimensionalityError
        For units of different dimensions.
    """
    if not (from_unit or to_unit) or from_unit == to_unit:
        return 1.0
    a, b = from_unit or "dimensionless", to_unit or "dimensionless"
    ratio = _table_ratio(a, b)
    if ratio is None:
        q = _parse(f"1 {a}") / _parse(f"1 {b}")
        return float(q.to("dimensionless").magnitude)
    return ratio


def same_dimension(unit_a: str, unit_b: str) -> bool:
    """Whether two units measure the same thing (``"1/ft"`` and ``"1/m"``: yes; ``"1/ft"``
    and ``"1/min"``: no)."""
    try:
        return (_dimension(_quantity(_normalise(f"1 {unit_a or 'dimensionless'}"))[1])
                == _dimension(_quantity(_normalise(f"1 {unit_b or 'dimensionless'}"))[1]))
    except _NotInTable:
        q = _parse(f"1 {unit_a or 'dimensionless'}") / _parse(f"1 {unit_b or 'dimensionless'}")
        return q.dimensionless
