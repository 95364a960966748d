"""Result dataclasses -> plain JSON-ready data: the one rule behind every ``to_dict``.

A result class derives from :class:`PlainData`; its ``to_dict()`` is :func:`plain` of
itself: its fields in declaration order, then the properties it names in
``PLAIN_PROPERTIES`` (e.g. a ``verdict`` computed from a field).  Values become plain Python:
nested dataclasses dicts, tuples and lists lists, numpy arrays lists of floats, numpy
scalars Python numbers, and a float that is not finite ``None`` (JSON has no inf or NaN).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

__all__ = ["PlainData", "plain"]


def plain(value: Any) -> Any:
    """``value`` as plain JSON-ready data (module docstring)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        for name in getattr(type(value), "PLAIN_PROPERTIES", ()):
            out[name] = plain(getattr(value, name))
        return out
    if isinstance(value, np.ndarray):
        return plain(np.asarray(value, dtype=float).tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


class PlainData:
    """Mixin of a result dataclass: :meth:`to_dict` by :func:`plain`."""

    #: Properties written after the fields.
    PLAIN_PROPERTIES: ClassVar[tuple[str, ...]] = ()

    def to_dict(self) -> dict:
        """Plain JSON-serialisable form (:func:`drillctl.plain.plain`): infinities and NaN
        become ``None``."""
        return plain(self)
