"""A plan's landmarks, as a driller names them: kick-off point, end of build, turns.

The plan's stations split it into courses (minimum-curvature arcs, :mod:`.mincurve`).  A
course is *straight* when its dogleg is below :data:`STRAIGHT_RAD`, else it is a build or a
drop (inclination up or down, azimuth constant), a turn (azimuth changes, inclination
constant) or a build/drop and turn.  Consecutive curved courses of the same kind are one
section.  A landmark is where a section starts or ends:

* ``KOP`` (kick-off point): the start of the first curved section that leaves a vertical
  hole (inclination below :data:`VERTICAL_RAD`);
* ``EOB`` (end of build), ``EOD`` (end of drop), and ``start of turn`` / ``end of turn``
  (``start of build``, ``start of drop``, ``start of build and turn`` ... for the others).

A plan that starts curving at its first station starts its first section there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import mincurve as mc
from .plan import WellPlan

__all__ = ["STRAIGHT_RAD", "VERTICAL_RAD", "Landmark", "landmarks"]

#: A course whose dogleg is below this is straight [rad] (1e-9 rad: round-off of stations
#: given in degrees).
STRAIGHT_RAD = 1e-9
#: A hole less inclined than this is vertical [rad] (0.5 deg).
VERTICAL_RAD = math.radians(0.5)


@dataclass(frozen=True)
class Landmark:
    """A named depth of the plan.

    Attributes
    ----------
    md_ft : float
    name : str
        ``"KOP"``, ``"EOB"``, ``"start of turn"``, ...
    short : str
        The label drawn in a figure (``"KOP"``, ``"EOB"``, ``"SOT"``, ``"EOT"``, ...).
    dls_deg_per_100ft : float
        The curvature of the section it starts or ends.
    """

    md_ft: float
    name: str
    short: str
    dls_deg_per_100ft: float


def _kind(d_inc: float, d_azi: float) -> str:
    bend = "build" if d_inc > 0 else "drop"
    if abs(d_azi) > STRAIGHT_RAD:
        return f"{bend} and turn" if abs(d_inc) > STRAIGHT_RAD else "turn"
    return bend


_SHORT = {"build": ("SOB", "EOB"), "drop": ("SOD", "EOD"), "turn": ("SOT", "EOT"),
          "build and turn": ("SOT", "EOT"), "drop and turn": ("SOT", "EOT")}


def landmarks(plan: WellPlan) -> list[Landmark]:
    """The plan's landmarks in depth order (module docstring)."""
    md, inc, azi, _ = plan.stations
    t = mc.direction(inc, azi)
    beta = mc.course_dogleg(t)
    d_azi = np.angle(np.exp(1j * np.diff(azi)))  # wrapped to (-pi, pi]
    out: list[Landmark] = []
    kinds = ["" if b < STRAIGHT_RAD else _kind(float(di), float(da))
             for b, di, da in zip(beta, np.diff(inc), d_azi, strict=True)]
    i = 0
    while i < len(kinds):
        k = kinds[i]
        if not k:
            i += 1
            continue
        j = i
        while j + 1 < len(kinds) and kinds[j + 1] == k:
            j += 1
        dls = float(np.degrees(beta[i:j + 1].sum() / (md[j + 1] - md[i])) * 100.0)
        first = not any(lm.name == "KOP" for lm in out)
        start, end = _SHORT[k]
        if first and inc[i] < VERTICAL_RAD:
            out.append(Landmark(float(md[i]), "KOP", "KOP", dls))
        else:
            out.append(Landmark(float(md[i]), f"start of {k}", start, dls))
        out.append(Landmark(float(md[j + 1]), "end of build" if k == "build" else f"end of {k}",
                            end, dls))
        i = j + 1
    return out
