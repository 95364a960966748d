"""The LFM kernel's results, bit for bit, against those of the kernel before its driver was
split into per-step pieces.

``tests/golden/lfm-kernel-variants.npz`` holds the records, status and saturated-step count
of every scenario of ``lfm_variants.ALL_VARIANTS`` (every measurement mode, compensators,
saturation and anti-windup, schedules, divergence, depth domain, Smith predictors, plan
following, survey stations), each simulated alone by the kernel of commit cb7392d (one
driver function, before the split into :mod:`drillctl.kernels.lfm_steps`).  A refactoring
of the kernel must leave every bit of them unchanged: the same arithmetic in the same order.
The test runs each scenario alone and all of them mixed in one batch (lanes never exchange
data: a run's bits do not depend on its neighbours).

Bit identity holds on the CPU the file was made on: numba compiles for the host CPU, and
with the kernel's ``contract`` fast-math flag another CPU may fuse multiply-adds
differently (last-bit differences).  Elsewhere the test is skipped, saying so; the batch
independence and accuracy of the kernel are tested in ``test_lfm_kernel.py`` and
``test_lfm.py`` on any CPU.
"""

from __future__ import annotations

from pathlib import Path

import llvmlite.binding as llb
import numpy as np
import pytest
from lfm_variants import ALL_VARIANTS

from drillctl.kernels.lfm import simulate_lfm_batch
from drillctl.packing import pack

GOLDEN = Path(__file__).resolve().parent / "golden" / "lfm-kernel-variants.npz"


@pytest.fixture(scope="module")
def golden():
    g = np.load(GOLDEN)
    cpu = str(g["host_cpu"])
    if llb.get_host_cpu_name() != cpu:
        pytest.skip(f"bit identity is checked on the CPU the golden file was made on ({cpu})")
    return g


def _run(scens):
    sv = scens[0].solver
    n_steps = int(round(sv.duration_min / sv.step_min))
    every = int(round(sv.record_every_min / sv.step_min))
    return simulate_lfm_batch(*pack(scens).arrays, sv.step_min, n_steps, every)


def _same_bits(golden, name, rec, status, sat):
    assert status == golden[f"status__{name}"], name
    assert sat == golden[f"sat__{name}"], name
    ref = golden[f"rec__{name}"]
    assert rec.tobytes() == ref.tobytes(), (
        f"{name}: {np.sum(rec.view(np.int64) != ref.view(np.int64))} of {rec.size} values differ")


@pytest.mark.parametrize("name", list(ALL_VARIANTS))
def test_each_variant_alone(golden, name):
    rec, st, sat = _run([ALL_VARIANTS[name]])
    _same_bits(golden, name, rec[0], st[0], sat[0])


def test_all_variants_mixed_in_one_batch(golden):
    names = list(ALL_VARIANTS)
    order = [names[(7 * i + 3) % len(names)] for i in range(len(names) + 5)]  # with repeats
    rec, st, sat = _run([ALL_VARIANTS[k] for k in order])
    for i, name in enumerate(order):
        _same_bits(golden, name, rec[i], st[i], sat[i])
