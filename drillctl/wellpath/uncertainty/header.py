"""``[survey.error_model]``: the model name and survey header, validated into an ErrorModel.

::

    [survey.error_model]
    model = "ISCWSA MWD Rev5.11"     # or "ISCWSA MWD Rev4"
    latitude = "60 deg"
    b_total = "50000 nT"             # total magnetic field
    dip = "72 deg"                   # magnetic dip, in (-90, 90) deg
    declination = "-4 deg"           # true azimuth = magnetic azimuth + declination
    convergence = "0 deg"            # optional; true azimuth = grid azimuth + convergence
    gravity = "9.80665 m/s^2"        # optional

:func:`error_model_from_raw` is the one reader, self-contained so that a declaration of the
study's parameters can call it: every problem is one :class:`~drillctl.errors.SpecError`
naming the key (through the caller's ``error(key, message)``, which adds file and line).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from typing import Any

from ...errors import SpecError
from ...units import parse_quantity
from .propagation import ErrorModel
from .terms import MODELS

SECTION = "survey.error_model"

#: key -> (kind, default or None when required, what it is)
HEADER_KEYS: dict[str, tuple[str, str | None, str]] = {
    "model": ("name", None, "the error model"),
    "latitude": ("angle", None, "latitude of the well, in [-90, 90] deg"),
    "b_total": ("magnetic_field", None, "total magnetic field, e.g. \"50000 nT\""),
    "dip": ("angle", None, "magnetic dip, in (-90, 90) deg"),
    "declination": ("angle", None, "magnetic declination, e.g. \"-4 deg\""),
    "convergence": ("angle", "0 deg", "grid convergence"),
    "gravity": ("acceleration", "9.80665 m/s^2", "gravity"),
}


def error_model_from_raw(body: Any, error: Callable[[str, str], SpecError]) -> ErrorModel:
    """Validate the raw ``[survey.error_model]`` table.

    Parameters
    ----------
    body : mapping
        The parsed table.
    error : callable
        ``error(dotted_key, message)`` -> the SpecError to raise (with file and line).

    Raises
    ------
    SpecError
    """
    if not isinstance(body, Mapping):
        raise error(SECTION, "expected a table [survey.error_model] with model, latitude, "
                             "b_total, dip, declination")
    for key in body:
        if key not in HEADER_KEYS:
            hint = difflib.get_close_matches(key, HEADER_KEYS, n=1, cutoff=0.5)
            did = f"; did you mean {hint[0]!r}?" if hint else ""
            raise error(f"{SECTION}.{key}",
                        f"unknown key{did} (valid: {', '.join(HEADER_KEYS)})")
    vals: dict[str, Any] = {}
    for key, (kind, default, what) in HEADER_KEYS.items():
        full = f"{SECTION}.{key}"
        if key not in body and default is None:
            example = f"one of {_models()}" if kind == "name" else f"{what}"
            raise error(full, f"missing; expected {example}")
        raw = body.get(key, default)
        if kind == "name":
            if raw not in MODELS:
                raise error(full, f"unknown model {raw!r} (valid: {_models()})")
            vals[key] = raw
            continue
        try:
            vals[key] = parse_quantity(raw, kind)
        except SpecError as exc:
            raise error(full, exc.message) from None
    half_pi = 0.5 * math.pi
    if not -half_pi <= vals["latitude"] <= half_pi:
        raise error(f"{SECTION}.latitude", f"{math.degrees(vals['latitude']):.6g} deg is "
                                           "outside [-90, 90] deg")
    if not -half_pi < vals["dip"] < half_pi:
        raise error(f"{SECTION}.dip", f"{math.degrees(vals['dip']):.6g} deg is outside "
                                      "(-90, 90) deg (the horizontal field B cos(dip) must "
                                      "not vanish)")
    for key in ("b_total", "gravity"):
        if not vals[key] > 0.0:
            raise error(f"{SECTION}.{key}", "expected a positive value")
    return ErrorModel(vals["model"], vals["latitude"], vals["b_total"], vals["dip"],
                      vals["declination"], vals["convergence"], vals["gravity"])


def _models() -> str:
    return ", ".join(repr(m) for m in MODELS)
