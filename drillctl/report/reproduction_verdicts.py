"""How a measured claim of the reproduction report reads: verdicts, measured values, headline.

The claims C1-C6 (docs/paper.md) are measured by :mod:`drillctl.claims`, under the two readings
of the attitude gains (``physical`` and ``per-a``; see :mod:`drillctl.report.reproduction`).
This module turns one measured :class:`~drillctl.claims.Claim` into the text and tables of
the report: :func:`verdict_text` (the claim's ``holds`` flag as :data:`HOLDS` /
:data:`NOT_HOLDS`, never recomputed here, or why a reading has no verdict),
:func:`measured_rows` (its ``measured`` dicts as one table, a column per reading) and the
one-line headline of the summary table (3 significant digits).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pandas as pd

from ..run_status import DIVERGED
from .labels import CONTROLLER_LABELS, column_words, header

__all__ = ["HOLDS", "NOT_APPLICABLE", "NOT_HOLDS", "READING_TITLES", "demand_text", "headline",
           "measured_rows", "measured_tables", "verdict_text"]

#: Verdict texts of the summary and the claim sections.
HOLDS = "holds"
NOT_HOLDS = "does not hold"
#: Why a claim has no verdict under a reading (the claim was measured under one only).
NOT_APPLICABLE = {
    "C1": "n/a: open loop, no controller gains",
    "C5": "n/a: servo loops, no attitude gains",
}
READING_TITLES = {"physical": "physical units", "per-a": "per-a reading"}


def verdict_text(claim, reading: str) -> str:
    """``"holds"`` / ``"does not hold"`` from the claim's flag, or why there is none; a
    reading whose runs demanded more curvature than K_dls says how much
    (:func:`demand_text`)."""
    names = [r.reading for r in claim.readings]
    if reading not in names:
        return NOT_APPLICABLE.get(claim.id, "n/a: not measured under this reading")
    verdict = HOLDS if claim.reading(reading).holds else NOT_HOLDS
    demand = demand_text(claim.reading(reading).measured)
    return f"{verdict} ({demand})" if demand else verdict


def demand_text(measured: dict) -> str:
    """The largest curvature demand of each controller of a measured reading
    (``measured[kind]["max_duty"]``, U_dls / K_dls) when one exceeds 1, else ``""``:
    ``"curvature demand up to PI 27.7 x K_dls (diverging), QBPI 0.645 x K_dls;
    saturation off"``."""
    duties = {k: v["max_duty"] for k, v in measured.items()
              if isinstance(v, dict) and v.get("max_duty") is not None}
    if not duties or max(duties.values()) <= 1.0:
        return ""
    parts = [f"{CONTROLLER_LABELS.get(k, k)} {d:.3g} x K_dls"
             + (" (diverging)" if measured[k].get("status") == DIVERGED else "")
             for k, d in duties.items()]
    return "curvature demand up to " + ", ".join(parts) + "; saturation off"


# ----------------------------------------------------------------------------- tables


def unit_of_key(key: str) -> str:
    """Unit of a measured value from the suffix of its key (``delay_margin_min`` -> min)."""
    for suffix, unit in (("_per_min", "1/min"), ("_per_s", "1/s"), ("_min", "min"),
                         ("_s", "s"), ("_rad", "rad"), ("_ft", "ft"),
                         ("_pct_of_step", "% of step"), ("_pct", "%")):
        if key.endswith(suffix):
            return unit
    return ""


def _leaves(d: dict, prefix: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], object]]:
    for k, v in d.items():
        path = (*prefix, str(k))
        if isinstance(v, dict):
            yield from _leaves(v, path)
        elif isinstance(v, list | tuple):
            for i, x in enumerate(v):
                yield (*path[:-1], f"{path[-1]}[{i}/{len(v)}]"), x
        else:
            yield path, v


#: A reader's name for element i of n of a measured list, per claim: the polynomial
#: coefficient, highest power first (C5).
_INDEX_LABELS: dict[str, Callable[[int, int], str]] = {
    "C5": lambda i, n: f" (a{n - 1 - i})",
}


def _index_label(claim_id: str, part: str) -> str:
    """A reader's name for a list element (:data:`_INDEX_LABELS`), empty for others."""
    if "[" not in part or claim_id not in _INDEX_LABELS:
        return ""
    i, n = (int(x) for x in part[part.index("[") + 1:-1].split("/"))
    return _INDEX_LABELS[claim_id](i, n)


_TOKENS = {"pi": "PI", "qbpi": "QBPI", "qb": "quasi-bilinear", "rms": "RMS",
           "inc": "inclination", "azi": "azimuth", "300min": "(300 min runs)"}


def _part_words(part: str) -> str:
    """A key of ``measured`` in words: ``azi_delay_margin_min`` -> ``azimuth delay margin``."""
    return " ".join(_TOKENS.get(w, w) for w in column_words(part).split(" "))


def _pivots(measured: dict, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Paths of the dicts whose values are all flat dicts (a table of cases)."""
    out = []
    for k, v in measured.items():
        if isinstance(v, dict) and v:
            path = (*prefix, str(k))
            if all(isinstance(x, dict) and not any(isinstance(y, dict) for y in x.values())
                   for x in v.values()) and len(v) > 1:
                out.append(path)
            else:
                out += _pivots(v, path)
    return out


def _at(d: dict, path: tuple[str, ...]) -> dict:
    for p in path:
        d = d[p]
    return d


def measured_tables(claim) -> tuple[pd.DataFrame, list[tuple[str, pd.DataFrame]]]:
    """The claim's ``measured`` dicts as tables: one row per leaf with a column per reading,
    and each table of cases (a dict of flat dicts, e.g. C1's runs by initial inclination,
    C2's runs by operating inclination) pivoted on its own, a row per case.

    Returns
    -------
    leaves : DataFrame
        Columns ``quantity`` (the leaf's path in words: ``PI / azimuth delay margin``, list
        elements with a reader's label, e.g. C5's coefficient), ``unit`` (``-`` when none)
        and one column per reading.
    pivots : list of (caption, DataFrame)
        One per table of cases and reading: index the case, columns its quantities with
        their units.
    """
    pivot_paths = {r.reading: _pivots(r.measured) for r in claim.readings}
    order: list[tuple[str, ...]] = []
    values: dict[str, dict[tuple[str, ...], object]] = {}
    pivots = []
    for r in claim.readings:
        values[r.reading] = {}
        skip = pivot_paths[r.reading]
        for path, v in _leaves(r.measured):
            if any(path[:len(p)] == p for p in skip):
                continue
            if path not in order:
                order.append(path)
            values[r.reading][path] = v
        for p in skip:
            cases = _at(r.measured, p)
            keys = list(dict.fromkeys(k for case in cases.values() for k in case))
            frame = pd.DataFrame(
                {header(_part_words(k), unit_of_key(k)): [case.get(k) for case in
                                                            cases.values()] for k in keys},
                index=pd.Index(list(cases), name="case")).astype(object)
            pivots.append((f"{' / '.join(map(_part_words, p))} ({READING_TITLES[r.reading]})",
                           frame))
    rows = []
    for path in order:
        base = path[-1].split("[")[0]
        shown = (*path[:-1], base) if "[" in path[-1] else path
        row = {"quantity": " / ".join(map(_part_words, shown))
               + _index_label(claim.id, path[-1]),
               "unit": unit_of_key(base) or "-"}
        for r in claim.readings:
            row[READING_TITLES[r.reading]] = values[r.reading].get(path)
        rows.append(row)
    return pd.DataFrame(rows).astype(object), pivots


def measured_rows(claim) -> pd.DataFrame:
    """The leaf table of :func:`measured_tables`."""
    return measured_tables(claim)[0]


def _g3(x: float | None) -> str:
    return "–" if x is None else f"{x:.3g}"


def _headline_c1(m: dict) -> str:
    p = m["physical"]
    return (f"azimuth RMS difference from nonlinear: quasi-bilinear {_g3(p['qb_rms_rad'])} "
            f"rad vs linear {_g3(p['linear_rms_rad'])} rad")


def _headline_c2(m: dict) -> str:
    return "; ".join(
        f"{READING_TITLES[k]}: spread QBPI {_g3(v['qbpi']['spread'])}, PI "
        f"{_g3(v['pi']['spread'])} of the step" for k, v in m.items())


def _headline_c3(m: dict) -> str:
    parts = []
    for k, v in m.items():
        qb, pi = v["qbpi"], v["pi"]
        settle = max((x for x in (qb["inc_settling_time_min"], qb["azi_settling_time_min"])
                      if x is not None), default=None)
        s = (f"QBPI settles in {_g3(settle)} min" if qb["inc_converged"]
             and qb["azi_converged"] else "QBPI does not converge")
        pi_s = "diverges" if pi["status"] == DIVERGED else "stays bounded"
        parts.append(f"{READING_TITLES[k]}: {s}; PI {pi_s}, azimuth delay "
                     f"margin PI {_g3(pi['azi_delay_margin_min'])} min")
    return "; ".join(parts)


def _headline_c4(m: dict) -> str:
    return "; ".join(
        f"{READING_TITLES[k]}: tail error {_g3(v['tail_error_pct_of_step'])} % of the step"
        for k, v in m.items())


def _headline_c5(m: dict) -> str:
    p = m["physical"]
    return (f"box max real part: velocity {_g3(p['velocity']['box_max_real_part_per_s'])}"
            f" /s, position {_g3(p['position']['box_max_real_part_per_s'])} /s; "
            f"Kharitonov on derived bounds (position): "
            f"{'passes' if p['position']['kharitonov_derived_bounds'] else 'fails'}")


def _headline_c6(m: dict) -> str:
    p = m["physical"]
    return (f"paper gains: max Re(lambda) {_g3(p['max_real_part_per_min'])} /min "
            f"(physical), {_g3(m['per-a']['max_real_part_per_min'])} /min (per-a); "
            f"max Re(lambda)/|lambda| over {p['random_samples']} random sets: "
            f"{_g3(p['random_max_relative_real_part'])}")


#: The headline of each claim from its ``measured`` dicts by reading.
_HEADLINES: dict[str, Callable[[dict], str]] = {
    "C1": _headline_c1, "C2": _headline_c2, "C3": _headline_c3, "C4": _headline_c4,
    "C5": _headline_c5, "C6": _headline_c6,
}


def headline(claim) -> str:
    """The claim's headline figure(s), 3 significant digits, from ``measured``
    (:data:`_HEADLINES`; another claim gets the summary of its first reading)."""
    build = _HEADLINES.get(claim.id)
    if build is None:
        return next(iter(claim.readings)).summary
    return build({r.reading: r.measured for r in claim.readings})
