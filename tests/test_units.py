"""drillctl.units reads units without building pint's registry and gives pint's numbers.

The reference is pint itself, used the way drillctl read every quantity before its table: a
registry of its own (``percent = 0.01 = pct`` added), ``"<number> <unit>"`` split and the
unit's factor to the target converted by ``Quantity.to``, any other text parsed whole.
Values are compared bit for bit and error messages character for character.

pint caches conversion factors by the set of units, whatever their order, so in one pint
process ``"deg day"`` and ``"day deg"`` share whichever was converted first (they differ in
the last bit); the table gives what a fresh pint process gives for the order written.
The combinatorial check below therefore skips a case whose units pint met before in
another order (it says how many).
"""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import pint
import pytest

from drillctl import units as U
from drillctl.errors import SpecError

ROOT = Path(__file__).resolve().parent.parent

#: A quoted quantity in the repository's files: a number, then something that is not one.
_QUOTED = re.compile(r'"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*[^"\d\s{}\\][^"{}\\]*)"')
_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
#: Targets the loader converts to besides the kinds' internal units (spec fields' units).
TARGETS = {**{k: [internal] for k, (internal, _) in U.KINDS.items()},
           "time": ["min", "s"], "rate": ["1/min", "1/s"], "angular_rate": ["rad/min", "rad/s"]}


@pytest.fixture(scope="module")
def ureg():
    reg = pint.UnitRegistry()
    reg.define("percent = 0.01 = pct")
    return reg


def pint_reading(ureg, value: str, kind: str, unit: str) -> tuple[str, float | str]:
    """("ok", magnitude) or ("error", message): drillctl's reading before its table."""
    internal, example = U.KINDS[kind]
    expected = f"a {kind.replace('_', ' ')} with its unit as a string, e.g. \"{example}\""
    dim = ureg.Quantity(1, internal).dimensionality

    def parse(text):
        return ureg.Quantity(U._normalise(text))

    m = _NUMBER_UNIT.match(value)
    if m and m.group(2):
        try:
            q = parse(f"1 {m.group(2)}")
        except Exception as exc:  # noqa: BLE001 - pint raises many kinds
            return "error", f"{value!r} cannot be read as a quantity ({exc}), expected {expected}"
        if not isinstance(q, pint.Quantity) or q.unitless:
            return "error", f"{value!r} has no unit, expected {expected}"
        if q.dimensionality != dim:
            return "error", f"{value!r} has dimension {q.dimensionality}, expected {expected}"
        mag = float(m.group(1)) * float(q.to(unit).magnitude)
    else:
        try:
            q = parse(value)
        except Exception as exc:  # noqa: BLE001
            return "error", f"cannot read {value!r} as a quantity ({exc}); expected {expected}"
        if not isinstance(q, pint.Quantity) or q.unitless:
            return "error", f"{value!r} has no unit; expected {expected}"
        if q.dimensionality != dim:
            return "error", f"{value!r} has dimension {q.dimensionality}, expected {expected}"
        mag = float(q.to(unit).magnitude)
    if not math.isfinite(mag):
        return "error", f"{value!r} is not finite; expected {expected}"
    return "ok", mag


def drillctl_reading(value: str, kind: str, unit: str) -> tuple[str, float | str]:
    try:
        return "ok", U.parse_quantity(value, kind, unit)
    except SpecError as exc:
        return "error", str(exc)


def quantities_in_use() -> list[str]:
    """Every quoted "<number> <unit>" of the shipped studies, the docs and the tests."""
    files = [*ROOT.glob("studies/*.toml"), *ROOT.glob("docs/*.md"), ROOT / "README.md",
             *ROOT.glob("tests/*.py"), *ROOT.glob("benchmarks/*.py")]
    found = set()
    for f in files:
        found.update(_QUOTED.findall(f.read_text(encoding="utf-8")))
    return sorted(found)


@pytest.mark.parametrize("value,kind", [
    ("200 ft/hr", "speed"), ("1.0158 m/min", "speed"), ("8 deg/100ft", "curvature"),
    ("14.997 ft", "length"), ("30 m", "length"), ("4.5 min", "time"), ("1 ms", "time"),
    ("15 deg", "angle"), ("0.015 rad", "angle"), ("0.01 /min", "rate"), ("6 /s", "rate"),
    ("0.07 /ft", "per_length"), ("2 rad/s", "angular_rate"), ("50000 nT", "magnetic_field"),
    ("9.80665 m/s^2", "acceleration"),
])
def test_the_common_quantities_are_read_by_the_table(value, kind):
    assert value in quantities_in_use()
    unit_text = _NUMBER_UNIT.match(value).group(2)
    assert U._table_factor(unit_text, kind, U.KINDS[kind][0]) is not None


def test_every_quantity_in_use_reads_as_pint_reads_it(ureg):
    compared = 0
    for value in quantities_in_use():
        for kind, units in TARGETS.items():
            for unit in units:
                assert drillctl_reading(value, kind, unit) == pint_reading(ureg, value, kind,
                                                                           unit), (value, kind)
                compared += 1
    assert compared > 1000


@pytest.mark.parametrize("value,kind,message", [
    ("200 ft", "speed", "'200 ft' has dimension [length], expected a speed"),
    ("15 pct", "angle", "'15 pct' has no unit, expected"),
    ("3 flurbs/hr", "speed", "'3 flurbs/hr' cannot be read as a quantity ('flurbs' is not "
                             "defined in the unit registry)"),
    ("fast", "angle", "cannot read 'fast' as a quantity"),
], ids=["wrong-dimension", "no-unit", "unknown-unit", "no-number"])
def test_errors_keep_pints_messages(value, kind, message):
    with pytest.raises(SpecError, match="^" + re.escape(message)):
        U.parse_quantity(value, kind)


def test_table_units_are_pints_definitions(ureg):
    for name, unit in U._NAMES.items():
        assert ureg.get_name(name) == unit, name
    for unit in [*U._BASE, *U._DEFINED]:
        factor, root = ureg.get_root_units(unit)
        mine, base = U._root({unit: 1})
        assert (type(mine), mine) == (type(factor), factor), unit
        expr = " * ".join(f"{k} ** {v}" for k, v in base.items()) or "dimensionless"
        assert root == ureg.Unit(expr), unit
    for kind, (internal, _) in U.KINDS.items():
        assert dict(ureg.Quantity(1, internal).dimensionality) == U._KIND_DIMENSION[kind]


def _expressions() -> list[str]:
    names = ["m", "ft", "in", "yd", "s", "ms", "min", "hr", "rad", "deg", "pi", "pct",
             "dimensionless"]
    out = set()
    for a in names:
        out |= {a, f"/{a}", f"{a}^-1", f"{a}**2", f"1/{a}"}
    for a, b in itertools.product(names, repeat=2):
        out |= {f"{a}/{b}", f"{a} {b}", f"{a}/100{b}", f"{a}/{b}^2"}
    out |= {"pi rad/s", "rad/s min", "ft/hr/hr", "1/(ft/min)", "/s^3", "° /100ft",
            "deg / 100 ft", "2.5e-1 rad/ft", "(ft)/(min)"}
    return sorted(out)


def test_combinations_convert_as_pint_converts(ureg):
    """Products, ratios and powers of the table's units to every kind's targets: the
    table's factor (where it reads the text) is pint's, bit for bit."""
    seen: dict[frozenset, list] = {}

    def fresh(units: dict) -> bool:
        """pint has not met these units in another order (its cache would answer)."""
        key = frozenset(units.items())
        if seen.setdefault(key, list(units)) != list(units):
            return False
        return True

    compared = skipped = 0
    for text in _expressions():
        for kind, targets in TARGETS.items():
            for unit in targets:
                fast = U._table_factor(text, kind, unit)
                if fast is None:
                    continue
                _, src = U._quantity(U._normalise(f"1 {text}"))
                to_root = U._units_op(src, U._root(src)[1], -1)
                conversion = U._units_op(src, U._target(unit), -1)
                if not (fresh(src) and fresh(to_root) and fresh(conversion)):
                    skipped += 1
                    continue
                want = pint_reading(ureg, f"1 {text}", kind, unit)
                assert ("ok", fast) == want, (text, kind, unit)
                compared += 1
    assert compared > 500 and skipped < compared / 3, (compared, skipped)


#: The units of the stored columns and of the studies' keys (unit_factor's pairs).
UNITS = ["ft", "m", "rad/ft", "deg/100ft", "deg/30m", "ft/hr", "ft/min", "m/min", "min", "s",
         "1/min", "1/s", "1/ft", "1/m", "rad", "deg", "rad/s", "deg/s", ""]


def test_unit_factor_and_to_unit_are_pints(ureg):
    compared = 0
    for a, b in itertools.product(UNITS, repeat=2):
        qa = ureg.Quantity(U._normalise(f"1 {a or 'dimensionless'}"))
        qb = ureg.Quantity(U._normalise(f"1 {b or 'dimensionless'}"))
        try:
            want = float((qa / qb).to("dimensionless").magnitude)
        except pint.DimensionalityError:
            assert not U.same_dimension(a, b), (a, b)
            with pytest.raises(pint.DimensionalityError):
                U.unit_factor(a, b)
            continue
        assert U.same_dimension(a, b), (a, b)
        if a == b or not (a or b):
            assert U.unit_factor(a, b) == 1.0
            continue
        assert U.unit_factor(a, b) == want, (a, b)
        assert U.to_unit(3.7e-4, a, b) == float(3.7e-4 * want), (a, b)
        compared += 1
    assert compared > 40


def test_reading_a_study_does_not_import_pint():
    code = ("import sys; from drillctl.units import parse_quantity as p; "
            "v = [p('8 deg/100ft', 'curvature'), p('200 ft/hr', 'speed'), p('1 ms', 'time', 's'),"
            " p('0.01 /min', 'rate'), p('2 pi rad/s', 'angular_rate')]; "
            "print('pint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
