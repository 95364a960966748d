"""Units: one pint registry, and parsing of quantities with an expected dimension.

Drilling notation is accepted: ``"8 deg/100ft"`` means 8 degrees per 100 feet
(pint alone would read it as ``8 deg / 100 * ft``), ``"°"`` is a degree.
Values are converted to drillctl's internal unit system (see :mod:`drillctl`):
minutes, radians, feet.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import pint

from .errors import SpecError

UREG = pint.UnitRegistry()
UREG.define("percent = 0.01 = pct")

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

_DIM = {
    "angle": UREG.Quantity(1, "rad").dimensionality,
    "curvature": UREG.Quantity(1, "rad/ft").dimensionality,
    "speed": UREG.Quantity(1, "ft/min").dimensionality,
    "length": UREG.Quantity(1, "ft").dimensionality,
    "time": UREG.Quantity(1, "min").dimensionality,
    "rate": UREG.Quantity(1, "1/min").dimensionality,
    "per_length": UREG.Quantity(1, "1/ft").dimensionality,
    "angular_rate": UREG.Quantity(1, "rad/min").dimensionality,
    "magnetic_field": UREG.Quantity(1, "nT").dimensionality,
    "acceleration": UREG.Quantity(1, "m/s^2").dimensionality,
}


def _normalise(text: str) -> str:
    text = text.strip().replace("°", " deg ").replace("µ", "u")
    return _PER_N_UNIT.sub(r"/(\1 \2)", text)


@lru_cache(maxsize=4096)
def _parse(text: str) -> pint.Quantity:
    return UREG.Quantity(_normalise(text))


_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@lru_cache(maxsize=1024)
def _unit_factor(unit_text: str, kind: str, unit: str) -> tuple[str, float]:
    """(problem, factor): what is wrong with a unit for ``kind`` ("" if nothing), and the
    factor from one ``unit_text`` to ``unit``."""
    try:
        q = _parse(f"1 {unit_text}")
    except Exception as exc:  # noqa: BLE001 - pint raises many kinds
        return f"cannot be read as a quantity ({exc})", math.nan
    if not isinstance(q, pint.Quantity) or q.unitless:
        return "has no unit", math.nan
    if q.dimensionality != _DIM[kind]:
        return f"has dimension {q.dimensionality}", math.nan
    return "", float(q.to(unit).magnitude)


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
        # thousands of sampled values cost one pint parse per unit, not one per value
        problem, factor = _unit_factor(m.group(2), kind, unit)
        if problem:
            raise SpecError(f"{value!r} {problem}, expected {expected}")
        mag = float(m.group(1)) * factor
    else:
        try:
            q = _parse(value)
        except Exception as exc:  # pint raises many kinds; all mean "not a quantity"
            raise SpecError(
                f"cannot read {value!r} as a quantity ({exc}); expected {expected}"
            ) from None
        if not isinstance(q, pint.Quantity) or q.unitless:
            raise SpecError(f"{value!r} has no unit; expected {expected}")
        if q.dimensionality != _DIM[kind]:
            raise SpecError(
                f"{value!r} has dimension {q.dimensionality}, expected {expected}"
            )
        mag = float(q.to(unit).magnitude)
    if not math.isfinite(mag):
        raise SpecError(f"{value!r} is not finite; expected {expected}")
    return mag


def to_unit(magnitude: float, unit_from: str, unit_to: str) -> float:
    """Convert a plain magnitude between two units (e.g. rad/ft to deg/(100 ft))."""
    ratio = _parse(f"1 {unit_from}") / _parse(f"1 {unit_to}")
    return float(magnitude * ratio.to("dimensionless").magnitude)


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
    ratio = _parse(f"1 {from_unit or 'dimensionless'}") / _parse(f"1 {to_unit or 'dimensionless'}")
    return float(ratio.to("dimensionless").magnitude)
