"""Every shipped study stores the results it stored before the campaign-engine redesign, on
any CPU.

``tests/golden/<study>.parquet`` are the runs tables of every shipped study as swept by
drillctl before the design-as-columns / one-schema / closed-form-margins redesign (made with
``drillctl sweep studies/<file> --db DIR`` at commit 9fd9104 on an Intel Rocket Lake,
``wall_time_s`` and ``kernel_time_s`` dropped).  This test sweeps each study again into a
fresh database, reads the runs back with plain pandas (no drillctl reader) and matches them
to the golden rows by design point (``point_index``).

The golden files store each design parameter a second time under its dotted key
(``tool.rop``, in the unit the study file gives it); the runs parts now store it only in its
schema column (``rop_ft_per_hr``, :func:`drillctl.schema.key_column`), so each dotted
golden column is compared with that column, converted from the study's unit (pint).

Tolerances
----------
The files were made on another CPU: fused multiply-adds, libm and SIMD paths differ between
CPUs in the last bits, and a closed loop carries those bits through thousands of steps.  So
no result is compared at a tight relative tolerance; each column is compared in its own scale
(:func:`tolerance`), each bound justified here:

* attitude metrics in rad (``*_final_abs_error_rad``, ``*_max_abs_error_rad``): absolute
  :data:`ATTITUDE_RAD` = 1e-10 rad.  The largest difference measured between this AMD EPYC
  and the Rocket Lake is 2.0e-14 rad (robustness-campaign, final inclination error; 1e-4
  rad values differ by 3e-11 relative), 5000 times below the bound; a change of the
  physics moves these metrics by 1e-6 rad and more, 10,000 times the bound.  (The bound is
  absolute: on a metric of 1e-4 rad it is 1e-6 relative, far from the last bits.)
* integrals of the error: ``*_iae_rad_min`` to ``ATTITUDE_RAD * duration``, ``*_ise_rad2_min``
  to ``2 * ATTITUDE_RAD * max|e| * duration`` (the attitude bound integrated over the run).
* ``*_overshoot_pct``: ``100 * ATTITUDE_RAD / |step|`` (the attitude bound as a percentage
  of the channel's step, target minus initial attitude).
* times on the record grid (``*_settling_time_min``, ``*_rise_time_min``): half a record
  interval, i.e. the same record.  Record times are multiples of ``record_every`` computed
  the same way everywhere, so a time either agrees exactly or differs by whole records; a
  whole record would need an error within rounding of the settling band at a record.
* ``saturated_share`` (a count of steps over the run's steps): half a step of the run, i.e.
  the same count.
* counts and flags (``*_oscillations``, ``*_converged``, ``loops_stable``, status, indices,
  seeds): exact.
* loop margins (``*_margin_*``, ``*_crossover_*``, role ``margin``): relative 1e-9.  They
  were computed by a numerical phase-crossover scan before and in closed form / compiled
  Newton steps after; the two agree to 1e-9 relative (the accuracy the margin tests demand
  of the closed form against the scan); the largest difference measured is 4.3e-10
  (sobol-sensitivity, azimuth gain margin), the CPUs' share of it a few ulps.
* design parameters (inputs, role ``parameter`` and the dotted copies): relative 1e-9.
  They are the study's values after a unit conversion (a few roundings) and numpy's
  samplers (whose SIMD exp/log may differ by an ulp between CPUs): measured at most 4e-16
  relative; 1e-9 still catches any change of the design.

A float column without a tolerance here fails the test: a new stored quantity must say how
it is compared.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from drillctl import schema
from drillctl.cli import app
from drillctl.study.plan import load_study
from drillctl.units import unit_factor

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
STUDIES = {p.stem: p for p in sorted((ROOT / "studies").glob("*.toml"))}
GOLDEN_FILES = sorted(GOLDEN.glob("*.parquet"))

#: Columns that depend on the machine or on the run-id hashing, not on the physics.
VOLATILE = {"wall_time_s", "kernel_time_s", "run_id", "study_id"}
#: Attitude agreement across CPUs [rad] (module docstring).
ATTITUDE_RAD = 1e-10
#: Relative agreement of the loop margins (scan before, closed form now).
MARGIN_RTOL = 1e-9
#: Relative agreement of the design parameters (inputs after unit conversion, sampling).
PARAMETER_RTOL = 1e-9


def _study_file(sid: str) -> Path:
    for path in STUDIES.values():
        if f'name = "{sid}"' in path.read_text():
            return path
    raise AssertionError(f"no shipped study is named {sid!r}")


def _step_rad(runs: pd.DataFrame, channel: str) -> np.ndarray:
    """|target - initial| of a channel per run [rad]."""
    deg = runs[f"{channel}_target_deg"].to_numpy(float) - runs[f"{channel}0_deg"].to_numpy(float)
    return np.abs(np.radians(deg))


def tolerance(col: str, runs: pd.DataFrame) -> tuple[np.ndarray | float, float]:
    """(absolute bound per run, relative bound) of a float column (module docstring);
    ``runs`` are the new runs, in the golden rows' order (their solver settings, steps and
    errors set the bounds)."""
    declared = {c.name: c for c in schema.RUNS}
    c = declared.get(col)
    if "." in col or (c is not None and c.role == "parameter"):
        return 0.0, PARAMETER_RTOL
    if c is not None and c.role == "margin":
        return 0.0, MARGIN_RTOL
    duration = runs["duration_min"].to_numpy(float)
    name = col.split("_", 1)[1] if col[:4] in ("inc_", "azi_") else col
    channel = col[:3]
    if name in ("final_abs_error_rad", "max_abs_error_rad"):
        return ATTITUDE_RAD, 0.0
    if name == "iae_rad_min":
        return ATTITUDE_RAD * duration, 0.0
    if name == "ise_rad2_min":
        emax = runs[f"{channel}_max_abs_error_rad"].to_numpy(float)
        return 2.0 * ATTITUDE_RAD * np.nan_to_num(emax) * duration, 0.0
    if name == "overshoot_pct":
        with np.errstate(divide="ignore"):
            return 100.0 * ATTITUDE_RAD / _step_rad(runs, channel), 0.0
    if name in ("settling_time_min", "rise_time_min"):
        return 0.5 * runs["record_every_min"].to_numpy(float), 0.0
    if name == "saturated_share":
        return 0.5 * runs["step_min"].to_numpy(float) / duration, 0.0
    raise AssertionError(f"no cross-machine tolerance declared for float column {col!r}")


def assert_close(new: np.ndarray, old: np.ndarray, atol, rtol: float, what: str) -> None:
    """|new - old| <= atol + rtol |old| where both are finite; the same NaN and infinities."""
    assert np.array_equal(np.isnan(new), np.isnan(old)), f"{what}: NaN pattern"
    inf = np.isinf(old) | np.isinf(new)
    assert np.array_equal(new[inf], old[inf]), f"{what}: infinities"
    atol = np.broadcast_to(np.asarray(atol, float), old.shape)
    fin = np.isfinite(old) & np.isfinite(new)
    diff = np.abs(np.where(fin, new, 0.0) - np.where(fin, old, 0.0))
    ok = ~fin | (diff <= atol + rtol * np.abs(np.where(fin, old, 0.0)))
    if not ok.all():
        i = np.flatnonzero(~ok)[:3]
        raise AssertionError(f"{what}: {len(np.flatnonzero(~ok))} of {len(old)} runs differ "
                             f"beyond the bound, e.g. rows {i.tolist()}: new {new[i]}, "
                             f"golden {old[i]}, |diff| {diff[i]}, bound "
                             f"{(atol + rtol * np.abs(old))[i]}")


@pytest.mark.slow
@pytest.mark.parametrize("golden", GOLDEN_FILES, ids=[p.stem for p in GOLDEN_FILES])
def test_stored_results_unchanged(golden: Path, tmp_path: Path):
    sid = golden.stem
    res = CliRunner().invoke(app, ["sweep", str(_study_file(sid)), "--db", str(tmp_path),
                                   "--jobs", "2"])
    assert res.exit_code in (0, 1), res.output
    new = pd.read_parquet(tmp_path / "runs" / f"study_id={sid}")
    old = pd.read_parquet(golden)
    assert len(new) == len(old), f"{sid}: {len(new)} runs stored, golden has {len(old)}"
    new = new.sort_values("point_index").reset_index(drop=True)
    old = old.sort_values("point_index").reset_index(drop=True)
    units = {p.key: p.unit for p in load_study(_study_file(sid)).design.parameters}
    for key in [c for c in old.columns if "." in c]:  # the dotted design copies
        col = schema.key_column(key, units[key])
        a, b = new[col.name], old.pop(key)
        if pd.api.types.is_float_dtype(b):
            b = b * unit_factor(units[key] or "", col.unit)
            assert_close(a.to_numpy(float), b.to_numpy(float), *tolerance(key, new),
                         f"{sid}.{key} as {col.name}")
        else:
            assert a.tolist() == b.tolist(), f"{sid}.{key} as {col.name}"
    missing = [c for c in old.columns if c not in new.columns and c not in VOLATILE]
    assert not missing, f"{sid}: columns no longer stored: {missing}"
    for col in old.columns:
        if col in VOLATILE:
            continue
        a, b = new[col], old[col]
        if pd.api.types.is_float_dtype(b) or pd.api.types.is_float_dtype(a):
            assert_close(a.to_numpy(float), b.to_numpy(float), *tolerance(col, new),
                         f"{sid}.{col}")
        else:
            assert a.astype(object).where(a.notna(), None).tolist() == \
                b.astype(object).where(b.notna(), None).tolist(), f"{sid}.{col}"
