"""The terminal view of ``drillctl tune``: the chosen values, the objective against the
study's own values, the requirements and where the binding one binds.

Only :mod:`drillctl.cli` imports this module; it renders the object of
:meth:`drillctl.tune.tuning.TuneResult.to_dict` (nothing here computes results).
"""

from __future__ import annotations

import math

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .terminal import fmt_value

__all__ = ["render_tuning"]

def _shown(v: object) -> str:
    if isinstance(v, float):
        return fmt_value(v)
    if isinstance(v, str) and " " in v:
        number, unit = v.split(" ", 1)
        try:
            return f"{float(number):.6g} {unit}"
        except ValueError:
            return v
    return "-" if v is None else str(v)


def _where(point: dict | None) -> str:
    if not point:
        return ""
    values = ", ".join(f"{k} = {_shown(v)}" for k, v in point.items()
                       if k not in ("index", "loop"))
    return f"design point {point['index']}" + (f" ({values})" if values else "") + \
        f", {point['loop']} loop"


def render_tuning(console: Console, info: dict, params_spec: list[dict]) -> None:
    """The result of a tuning (``info``: the ``--json`` object; ``params_spec``: the
    record's ``params`` and ``ties`` rows)."""
    obj = info["objective"]
    stat = f"{obj['statistic']}({obj['metric']})"
    title = (f"{info['study']}: {'tuned' if info['feasible'] else 'no feasible values'}; "
             f"{info['evaluations']} Monte Carlo evaluations of the design, "
             f"{info['margin_evaluations']} of its margins, {info['wall_s']:.1f} s")
    t = Table(title=escape(title))
    for c in ("key", "study's value", "chosen" if info["feasible"] else "closest",
              "bounds"):
        t.add_column(c, justify="left" if c == "key" else "right")
    base = obj["baseline_params"]
    for row in params_spec:
        key = row["key"]
        bounds = (f"{row['low']:.6g} .. {row['high']:.6g}"
                  + (f" {row['unit']}" if row.get("unit") else "")
                  + f" ({row['scale']})") if "low" in row else f"= {row['same_as']}"
        t.add_row(escape(key), _shown(base.get(key)), _shown(info["params"].get(key)),
                  escape(bounds))
    console.print(t)
    unit = f" {obj['unit']}" if obj["unit"] else ""
    value = "-" if obj["value"] is None else f"{obj['value']:.6g}{unit}"
    start = "-" if obj["baseline"] is None else f"{obj['baseline']:.6g}{unit}"
    note = "" if obj["baseline_feasible"] else " (the study's own values miss a requirement)"
    console.print(f"objective {escape(stat)}: {value}, the study's own values: {start}{note}",
                  highlight=False)
    m = info["margins"]
    loops = {"as-run": "the loops as they run", "continuous": "the continuous loops"}
    r = Table(title="requirements at every loop of every design point "
                    f"({loops[m.get('loops', 'continuous')]})")
    for c in ("requirement", "required", "at the chosen values" if info["feasible"]
              else "at the closest", "binds at"):
        r.add_column(c, justify="left" if c in ("requirement", "binds at") else "right")
    binding = m["binding"]
    for req in info["requirements"]:
        name = req["requirement"]
        need = req.get("at_least") or req.get("at_most")
        got = f"{_shown(req['value'])} {req['unit']}".strip()
        sign = ">=" if "at_least" in req else "<="
        r.add_row(escape(name.replace("_", " ")), f"{sign} {escape(str(need))}", got,
                  escape(_where(m["worst_point"])) if name == binding else "")
    if binding == "stability":
        r.add_row("stability", "every loop stable", "no", escape(_where(m["worst_point"])))
    console.print(r)
    curve = info.get("tradeoff") or []
    if curve:
        key = next(k for k in curve[0] if k.startswith("delay_margin"))
        unit = key.rsplit("_", 1)[1]
        c = Table(title="trade-off: best objective per required delay margin")
        c.add_column(escape(f"delay margin >= [{unit}]"), justify="right")
        c.add_column(escape(f"{stat} [{obj['unit'] or '-'}]"), justify="right")
        for row in curve:
            c.add_row(f"{row[key]:.4g}", "-" if row["objective"] is None or not math.isfinite(
                row["objective"]) else f"{row['objective']:.6g}")
        console.print(c)
