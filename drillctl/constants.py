"""Conversion factors needed by pint-free modules (kernels' front doors, output columns).

:mod:`drillctl.units` parses user input with pint; the factors the outputs are written with
live here, in plain arithmetic, so that modules which must not import pint (the batch front
door :mod:`drillctl.simulate`, the well-path geometry) and :mod:`drillctl.units` share one
definition.  ``tests/test_constants.py`` checks them against pint.
"""

from __future__ import annotations

import math

#: Dogleg severity / build rate: rad/ft -> deg/(100 ft).
RAD_PER_FT_TO_DEG_PER_100FT = math.degrees(1.0) * 100.0

#: Factors from a scenario's unit to a stored column's unit (:mod:`drillctl.parameters`),
#: the pairs the stored columns use; ``tests/test_constants.py`` checks each against pint.
FACTORS: dict[tuple[str, str], float] = {
    ("rad", "deg"): math.degrees(1.0),
    ("ft/min", "ft/hr"): 60.0,
    ("ft", "in"): 12.0,
    ("rad/ft", "deg/100ft"): RAD_PER_FT_TO_DEG_PER_100FT,
}


def factor(from_unit: str | None, to_unit: str | None) -> float:
    """Magnitude in ``to_unit`` of one ``from_unit``: 1 for the same unit (or none), else
    :data:`FACTORS` (KeyError for a pair it does not hold)."""
    if (from_unit or "") == (to_unit or ""):
        return 1.0
    return FACTORS[from_unit, to_unit]
