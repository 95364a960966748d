"""Every shipped study stores the results it stored before the campaign-engine redesign.

``tests/golden/<study>.parquet`` are the runs tables of every shipped study as swept by
drillctl before the design-as-columns / one-schema / closed-form-margins redesign (made with
``drillctl sweep studies/<file> --db DIR`` at commit 9fd9104, ``wall_time_s`` and
``kernel_time_s`` dropped).  This test sweeps each study again into a fresh database, reads
the runs back with plain pandas (no drillctl reader) and matches them to the golden rows by
design point (``point_index``).

The golden files store each design parameter a second time under its dotted key
(``tool.rop``, in the unit the study file gives it); the runs parts now store it only in its
schema column (``rop_ft_per_hr``, :func:`drillctl.schema.key_column`), so each dotted
golden column is compared with that column, converted from the study's unit (pint).

Tolerances: simulation metrics and design columns must agree to 1e-12 relative (the kernels
did not change; in practice they are bit-identical; a unit conversion such as rad -> deg
adds a few 1e-16).  The loop margins (``*_margin_*``,
``*_crossover_*``) were computed by a numerical phase-crossover scan before and in closed
form / compiled Newton steps after; the two agree to 1e-9 relative (the accuracy the margin
tests demand of the closed form against the scan), which is the tolerance used here.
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
MARGIN_TOKENS = ("margin", "crossover")


def _study_file(sid: str) -> Path:
    for path in STUDIES.values():
        if f'name = "{sid}"' in path.read_text():
            return path
    raise AssertionError(f"no shipped study is named {sid!r}")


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
            np.testing.assert_allclose(a.to_numpy(float), b.to_numpy(float), rtol=1e-12,
                                       atol=0.0, err_msg=f"{sid}.{key} as {col.name}")
        else:
            assert a.tolist() == b.tolist(), f"{sid}.{key} as {col.name}"
    missing = [c for c in old.columns if c not in new.columns and c not in VOLATILE]
    assert not missing, f"{sid}: columns no longer stored: {missing}"
    for col in old.columns:
        if col in VOLATILE:
            continue
        a, b = new[col], old[col]
        if pd.api.types.is_float_dtype(b) or pd.api.types.is_float_dtype(a):
            rtol = 1e-9 if any(t in col for t in MARGIN_TOKENS) else 1e-12
            av, bv = a.to_numpy(float), b.to_numpy(float)
            assert np.array_equal(np.isnan(av), np.isnan(bv)), f"{sid}.{col}: NaN pattern"
            np.testing.assert_allclose(av, bv, rtol=rtol, atol=1e-300, equal_nan=True,
                                       err_msg=f"{sid}.{col}")
        else:
            assert a.astype(object).where(a.notna(), None).tolist() == \
                b.astype(object).where(b.notna(), None).tolist(), f"{sid}.{col}"
