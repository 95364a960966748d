"""Invariants of the SIMD LFM batch kernel (drillctl.kernels.lfm).

The kernel integrates ``LANES`` runs side by side; these tests check that a run's result
does not depend on the runs sharing its chunk (modes, compensators, saturation, delays,
schedules mixed; batch sizes that are not a multiple of ``LANES``; diverging neighbours).
Lanes never exchange data and every lane executes the same instructions whatever its
neighbours are, so a run alone and the same run in a batch must agree to roundoff: 1e-13
(absolute; the signals are O(1) rad or O(1) controls, ~1000 ulp of slack for any
reassociation difference between code paths).  Short runs (40 min, 4,000 steps) keep the
file fast; the accuracy against independent references is tested elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from lfm_variants import VARIANTS, table3_case

from drillctl.kernels import layout as L
from drillctl.kernels.lfm import simulate_lfm_batch
from drillctl.kernels.lfm_simd import LANES
from drillctl.packing import pack, slice_runs

DEG = math.pi / 180.0
TOL = 1e-13


def _run(scens):
    pk = pack(scens)
    sv = scens[0].solver
    n_steps = int(round(sv.duration_min / sv.step_min))
    every = int(round(sv.record_every_min / sv.step_min))
    return simulate_lfm_batch(*pk.arrays, sv.step_min, n_steps, every)


@pytest.fixture(scope="module")
def alone():
    """Each variant simulated in a batch of one."""
    return {k: _run([s]) for k, s in VARIANTS.items()}


def _same(a, b):
    """Records equal to TOL with NaN at the same places (after divergence), same status."""
    rec_a, st_a, sat_a = a
    rec_b, st_b, sat_b = b
    assert st_a == st_b
    assert sat_a == sat_b
    assert np.array_equal(np.isnan(rec_a), np.isnan(rec_b))
    np.testing.assert_allclose(rec_a, rec_b, rtol=0.0, atol=TOL, equal_nan=True)


def test_variants_exercise_the_paths(alone):
    # the set is only useful if it contains a diverging run, saturated runs and ok runs
    st = {k: int(v[1][0]) for k, v in alone.items()}
    assert st["diverging"] == L.STATUS_DIVERGED
    assert all(s == L.STATUS_OK for k, s in st.items() if k != "diverging")
    assert alone["sat_aw"][2][0] > 0 and alone["sat_noaw_pi"][2][0] > 0
    assert alone["qbpi_eq72"][2][0] == 0


@pytest.mark.parametrize("n", [1, LANES - 1, LANES + 3, 2 * LANES + 5],
                         ids=lambda n: f"batch{n}")
def test_mixed_batch_matches_alone(alone, n):
    names = list(VARIANTS)
    order = [names[(3 * i + n) % len(names)] for i in range(n)]  # shuffled, with repeats
    rec, st, sat = _run([VARIANTS[k] for k in order])
    for i, k in enumerate(order):
        _same((rec[i], st[i], sat[i]), (alone[k][0][0], alone[k][1][0], alone[k][2][0]))


@pytest.mark.parametrize("name", ["qbpi_eq72", "sat_aw", "rop_schedule", "delay0"])
def test_diverging_neighbours_do_not_disturb(alone, name):
    # a chunk full of diverging runs around one healthy run, in every lane position
    div = VARIANTS["diverging"]
    for pos in (0, LANES // 2, LANES - 1):
        scens = [div] * LANES
        scens[pos] = VARIANTS[name]
        rec, st, sat = _run(scens)
        _same((rec[pos], st[pos], sat[pos]), tuple(x[0] for x in alone[name]))
        others = [i for i in range(LANES) if i != pos]
        assert (st[others] == L.STATUS_DIVERGED).all()
        for i in others:
            _same((rec[i], st[i], sat[i]), tuple(x[0] for x in alone["diverging"]))


def test_diverged_run_records_stop(alone):
    rec, st, _ = alone["diverging"]
    finite = np.isfinite(rec[0, :, L.S_T])
    k = int(finite.sum())
    assert 0 < k < rec.shape[1]
    assert finite[:k].all()  # records up to the divergence, NaN after
    assert np.isnan(rec[0, k:, L.S_INC]).all()


def test_batch_size_independent_of_position():
    # the same run in every lane of two chunks gives the same result everywhere
    s = VARIANTS["formation_steps"]
    rec, st, sat = _run([s] * (LANES + 2))
    for i in range(1, LANES + 2):
        np.testing.assert_allclose(rec[i], rec[0], rtol=0.0, atol=TOL)
    assert (st == st[0]).all() and (sat == sat[0]).all()


def test_empty_batch():
    s = table3_case()
    pk = pack([s])
    rec, st, sat = simulate_lfm_batch(*slice_runs(pk.arrays, slice(0, 0)), 0.01, 100, 50)
    assert rec.shape == (0, 3, L.N_SIGNALS) and st.shape == (0,) and sat.shape == (0,)
