"""The ``drillctl simulate`` command's result: one scenario, run, summarised and written.

:func:`run_scenario` wraps :func:`drillctl.simulate.simulate` (LFM/HFM) and
:func:`drillctl.models.openloop.run_openloop` (the Fig 3 comparison) into a
:class:`ScenarioResult` with a JSON-ready summary and a time-series frame;
:func:`write_timeseries` writes that frame (``simulate --out``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from . import metrics as M
from . import run_status
from .gains import gain_scale
from .scenario import Scenario
from .simulate import TIMESERIES_UNITS, BatchResult, simulate


@dataclass(frozen=True)
class ScenarioResult:
    """Result of one scenario: the batch result of one run, or an open-loop comparison."""

    scenario: Scenario
    batch: BatchResult | None = None
    openloop: object | None = None

    def timeseries(self) -> pd.DataFrame:
        """Time series with the documented column names (units in :data:`TIMESERIES_UNITS`)."""
        if self.batch is not None:
            return self.batch.timeseries_frame(0)
        return self.openloop.to_frame()

    def summary(self) -> dict:
        """JSON-ready summary: status, metrics, delay, plant gain, notes."""
        s = self.scenario
        base = {
            "name": s.name,
            "model": s.model,
            "controller": f"{s.controller.kind}/{s.controller.compensator}",
            "gain_basis": s.controller.gain_basis,
            "domain": s.controller.domain,
            "predictor": s.controller.predictor,
            "delay_min": s.tool.delay0_min,
            "plant_gain_per_min": s.tool.plant_gain_per_min,
        }
        if self.batch is None:
            ol = self.openloop
            base["status"] = run_status.OK
            base["models"] = {
                m: {"azi_rms_diff_rad": ol.azi_rms_diff_rad[m],
                    "azi_max_diff_rad": ol.azi_max_diff_rad[m]}
                for m in ("linear", "quasi-bilinear")
            }
            base["qb_closer"] = bool(ol.qb_closer)
            return base
        b = self.batch
        met = {k: _scalar(v[0]) for k, v in b.metrics.items()}
        max_duty = float(b.metrics["max_duty"][0])
        notes = []
        if s.controller.gain_basis == "per-a" and s.controller.domain == "depth":
            notes.append(
                f"gains per unit of the depth-domain plant gain: controller output scaled by "
                f"{gain_scale(s):.4g} (1/(K_dls*1 ft), K_dls = {s.tool.kdls_rad_per_ft:.4g} rad/ft)"
            )
        elif s.controller.gain_basis == "per-a":
            notes.append(
                f"gains per unit of plant gain: controller output scaled by "
                f"{gain_scale(s):.4g} (1/(a*1 min), a = {s.tool.plant_gain_per_min:.4g} rad/min)"
            )
        if not s.controller.saturate and max_duty > 1.0:
            notes.append(
                f"the curvature demand reached {max_duty:.3g} x K_dls: not achievable by a real "
                "tool (set controller.saturate = true to clip it)"
            )
        if b.status[0] == run_status.DIVERGED:
            notes.append("the run diverged: state non-finite or error beyond solver.error_bound")
        base.update(
            status=str(b.status[0]),
            metrics=met,
            channel_metrics=[m for m in M.METRIC_NAMES],
            max_duty=max_duty,
            notes=notes,
            kernel_s=b.kernel_s,
        )
        return base


def _scalar(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def run_scenario(scenario: Scenario) -> ScenarioResult:
    """Run one scenario with the model it names."""
    if scenario.model == "openloop":
        from .models.openloop import run_openloop

        return ScenarioResult(scenario, openloop=run_openloop(scenario))
    return ScenarioResult(scenario, batch=simulate(scenario))


def write_timeseries(result: ScenarioResult, path: str | Path) -> None:
    """Write the time series atomically: Parquet (``.parquet``/``.pq``: zstd, units in the
    field metadata) or CSV (``.csv``: units in the column names, see :mod:`drillctl.export`).

    Raises
    ------
    SpecError
        For any other suffix (nothing is written).
    """
    from .export import timeseries_format, to_csv
    from .store.parquet import atomic_write_bytes, atomic_write_table

    fmt = timeseries_format(path)
    df = result.timeseries()
    if fmt == "csv":
        atomic_write_bytes(to_csv(df, TIMESERIES_UNITS).encode(), Path(path))
        return
    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = [
        f.with_metadata({b"unit": TIMESERIES_UNITS.get(f.name, "").encode()}) for f in table.schema
    ]
    table = table.cast(pa.schema(fields))
    atomic_write_table(table, Path(path))
