"""The LFM kernel's results against a stored reference (any CPU) and against itself (bit for
bit, in one process).

Stored reference.  ``tests/golden/lfm-kernel-variants.npz`` holds the records, status and
saturated-step count of every scenario of ``lfm_variants.ALL_VARIANTS`` (every measurement
mode, compensators, saturation and anti-windup, schedules, divergence, depth domain, Smith
predictors, plan following, survey stations), each simulated alone by the kernel of commit
cb7392d (its single-function driver) on another CPU (``host_cpu``).  numba compiles for the
host CPU and the kernel's ``contract`` fast-math flag lets LLVM fuse multiply-adds where the
CPU has them, so another CPU may differ in the last bits: the records are compared in each
signal's own scale, with bounds far below the scheme's truncation error at this step
(~1e-8 rad) and far above rounding (measured on an AMD EPYC against the file: at most
1.7e-16 rad in attitude, 3e-15 in the controls, positions identical):

* angles (attitude, measured attitude, toolface) 1e-10 rad; the virtual controls 1e-10
  (the toolface is atan2 of the controls, so where they are small, in a saturated
  depth-domain Smith run, a rounding of the controls is magnified: 1.3e-12 rad measured
  with numba's generic CPU, no fused multiply-adds);
* the curvature demand 1e-13 rad/ft (K_dls = 1.4e-3 rad/ft: 1e-10 of it);
* measured depth, TVD, north, east 1e-9 ft (runs of ~100-200 ft of hole, 3000 ft deep);
* status equal; the saturated-step count within one step (a step whose demand duty is within
  rounding of 1 may count on one CPU and not on another).

A change of the kernel's arithmetic beyond rounding (another formula, another order of the
stages, a changed constant) moves these signals by far more than the bounds.

Same process, bit for bit.  Lanes never exchange data and every lane runs the same
instructions whatever its neighbours are, so in one process a run alone and the same run in
a mixed batch (with predictor, depth-domain, plan, survey and diverging neighbours, so that
the Smith model's history is kept for the whole batch) give the same bits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from lfm_variants import ALL_VARIANTS

from drillctl.kernels import layout as L
from drillctl.kernels.lfm import simulate_lfm_batch
from drillctl.packing import pack

GOLDEN = Path(__file__).resolve().parent / "golden" / "lfm-kernel-variants.npz"

ANGLES = (L.S_INC, L.S_AZI, L.S_INC_M, L.S_AZI_M, L.S_TF)
#: Absolute bound of each signal column against the stored reference (module docstring).
BOUND = {**dict.fromkeys(ANGLES, 1e-10), L.S_U_INC: 1e-10, L.S_U_AZI: 1e-10,
         L.S_DLS: 1e-13, L.S_MD: 1e-9, L.S_TVD: 1e-9, L.S_NORTH: 1e-9, L.S_EAST: 1e-9,
         L.S_T: 0.0, L.S_PHASE: 0.0}


@pytest.fixture(scope="module")
def golden():
    return np.load(GOLDEN)


def _run(scens):
    sv = scens[0].solver
    n_steps = int(round(sv.duration_min / sv.step_min))
    every = int(round(sv.record_every_min / sv.step_min))
    return simulate_lfm_batch(*pack(scens).arrays, sv.step_min, n_steps, every)


def _close_to_stored(golden, name, rec, status, sat):
    assert status == golden[f"status__{name}"], name
    assert abs(int(sat) - int(golden[f"sat__{name}"])) <= 1, name
    ref = golden[f"rec__{name}"]
    assert np.array_equal(np.isnan(rec), np.isnan(ref)), f"{name}: records end elsewhere"
    for col, bound in BOUND.items():
        err = np.nanmax(np.abs(rec[:, col] - ref[:, col]), initial=0.0)
        assert err <= bound, f"{name}: {L.SIGNAL_NAMES[col]} off by {err:.3g} (> {bound:g})"


@pytest.fixture(scope="module")
def alone():
    return {name: _run([s]) for name, s in ALL_VARIANTS.items()}


def test_bounds_cover_every_signal():
    assert sorted(BOUND) == list(range(L.N_SIGNALS))


@pytest.mark.parametrize("name", list(ALL_VARIANTS))
def test_each_variant_matches_the_stored_records(golden, alone, name):
    rec, st, sat = alone[name]
    _close_to_stored(golden, name, rec[0], st[0], sat[0])


def test_mixed_batch_is_bit_identical_to_each_run_alone(alone):
    names = list(ALL_VARIANTS)
    order = [names[(7 * i + 3) % len(names)] for i in range(len(names) + 5)]  # with repeats
    rec, st, sat = _run([ALL_VARIANTS[k] for k in order])
    for i, name in enumerate(order):
        a_rec, a_st, a_sat = alone[name]
        assert st[i] == a_st[0] and sat[i] == a_sat[0], name
        assert rec[i].tobytes() == a_rec[0].tobytes(), (
            f"{name}: {np.sum(rec[i].view(np.int64) != a_rec[0].view(np.int64))} values differ")

