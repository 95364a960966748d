"""The kernel registry: one signature over the LFM and HFM kernels, record counts, costs.

References: the compiled kernels called directly with their own signatures (the registry
must give the same arrays bit for bit), the record grid and the HFM's drilling cycles
written out by hand, the LFM's saturated share counted from its records, and the cost
estimate against the kernels' measured CPU time.
"""

from __future__ import annotations

import dataclasses
import re
import time
from pathlib import Path

import numpy as np
import pytest
from tiny import tiny_scenario

from drillctl.kernels import layout as L
from drillctl.kernels.hfm import simulate_hfm_batch
from drillctl.kernels.lfm import simulate_lfm_batch
from drillctl.kernels.registry import KERNELS, kernel
from drillctl.packing import pack
from drillctl.scenario import Attitude
from drillctl.simulate import simulate_batch
from drillctl.spec import load_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("reg") / "tiny.toml"
    path.write_text(tiny_scenario("reg", 3))
    return load_scenario(path)[0]


def test_lfm_through_the_registry_is_the_kernel(scenario):
    pk = pack([scenario] * 3)
    rec, status, share, _ = kernel("lfm").run(pk.arrays, scenario.solver)
    n_steps = 1000  # 50 min at 0.05 min
    ref_rec, ref_status, ref_sat = simulate_lfm_batch(*pk.arrays, 0.05, n_steps, 20)
    np.testing.assert_array_equal(rec, ref_rec)
    np.testing.assert_array_equal(status, ref_status)
    assert (share == 0).all() and (ref_sat == 0).all()  # the tiny runs never saturate
    assert kernel("lfm").n_records(scenario.solver) == rec.shape[1] == 51
    np.testing.assert_array_equal(kernel("lfm").record_times_min(scenario.solver),
                                  np.arange(51) * 1.0)


def test_hfm_through_the_registry_is_the_kernel(scenario):
    sv = dataclasses.replace(scenario.solver, duration_min=2.0, record_every_min=0.5)
    hfm = dataclasses.replace(scenario, model="hfm", solver=sv)
    servo = [dataclasses.replace(hfm.servo, cycle_s=c) for c in (10.0, 7.0)]
    runs = [dataclasses.replace(hfm, servo=s) for s in servo]
    pk = pack(runs)
    rec, status, share, _ = kernel("hfm").run(pk.arrays, sv)
    a = pk.arrays
    ref_rec, ref_status, ref_sat = simulate_hfm_batch(*a[:8], 2.0, sv.servo_step_s, 0.5,
                                                      plan=a[8:13], survey=a[13:])
    np.testing.assert_array_equal(rec, ref_rec)
    np.testing.assert_array_equal(status, ref_status)
    # each run's share is over its own number of drilling cycles: 12 of 10 s, 18 of 7 s
    np.testing.assert_array_equal(share, ref_sat / np.array([12.0, 18.0]))
    assert kernel("hfm").n_records(sv) == rec.shape[1] == 5
    res = simulate_batch(runs)
    np.testing.assert_array_equal(res.t_min, [0.0, 0.5, 1.0, 1.5, 2.0])


def test_unknown_model_names_the_known_ones():
    with pytest.raises(KeyError, match="openloop.*lfm, hfm"):
        kernel("openloop")


@pytest.mark.parametrize("saturate", [False, True], ids=["unclipped", "saturated"])
def test_lfm_saturated_share_is_the_share_of_recorded_steps(scenario, saturate):
    """The LFM's saturated share, counted from its records rather than from the kernel's
    counter: recorded at every step (t = 0 included), it is the share of the records whose
    curvature demand |U_dls| exceeds K_dls (saturation off) or is clipped to it (on).  The
    per-a gains ask 0.645 K_dls of a 0.015 rad offset at most (never saturated), more than
    K_dls for the first minutes of a 0.03 rad one and for most of a 0.2 rad one."""
    sc = dataclasses.replace(
        scenario, solver=dataclasses.replace(scenario.solver, record_every_min=0.05),
        controller=dataclasses.replace(scenario.controller, gain_basis="per-a",
                                       saturate=saturate))
    i0 = sc.initial
    runs = [dataclasses.replace(sc, target=Attitude(i0.inc_rad + d, i0.azi_rad + d))
            for d in (0.015, 0.03, 0.2)]
    rec, status, share, _ = kernel("lfm").run(pack(runs).arrays, sc.solver)
    assert rec.shape[1] == 1001 and (status == L.STATUS_OK).all()
    duty = np.abs(rec[:, :, L.S_DLS]) / sc.tool.kdls_rad_per_ft
    over = np.isclose(duty, 1.0, rtol=0, atol=1e-12) if saturate else duty > 1.0
    np.testing.assert_array_equal(share, over.mean(axis=1))
    assert share[0] == 0 < share[1] < share[2]


def test_cost_is_the_kernels_cpu_time(scenario):
    """``cost_s`` (the rough kernel time of one run on one core that sizes batches and
    decides whether a study runs in-process) is within a factor of 3 of the kernels' CPU
    time measured here (this thread's CPU time, the least of 5 calls; ~1.0-1.4x on the
    loaded 2-core test machine), and scales with the number of steps."""
    hfm_sv = dataclasses.replace(scenario.solver, duration_min=2.0, record_every_min=0.5)
    cases = [("lfm", [scenario] * 64, scenario.solver),
             ("hfm", [dataclasses.replace(scenario, model="hfm", solver=hfm_sv)] * 2, hfm_sv)]
    for model, runs, sv in cases:
        k, arrays = kernel(model), pack(runs).arrays
        k.run(arrays, sv)  # loaded and warm
        cpu_s = []
        for _ in range(5):
            t0 = time.thread_time()
            k.run(arrays, sv)
            cpu_s.append(time.thread_time() - t0)
        ratio = min(cpu_s) / len(runs) / k.cost_s(sv)
        assert 1 / 3 < ratio < 3, (model, ratio)
    lfm = kernel("lfm")
    half = dataclasses.replace(scenario.solver, step_min=0.025)
    assert lfm.cost_s(half) == pytest.approx(2 * lfm.cost_s(scenario.solver), rel=1e-12)


def test_no_model_branches_outside_the_registry():
    """Model-specific run code (steps, record counts, denominators) lives in the registry:
    no ``model == "lfm"``-style branch on the way from a batch to its results (simulate,
    the study engine, the store, the kernels).  The spec loader may still refuse options
    a model lacks (its error messages name the model)."""
    pattern = re.compile(r"model\s*[!=]=\s*[\"'](lfm|hfm)[\"']|[\"'](lfm|hfm)[\"']\s*[!=]=")
    run_path = [ROOT / "drillctl" / "simulate.py", *(ROOT / "drillctl" / "study").rglob("*.py"),
                *(ROOT / "drillctl" / "store").rglob("*.py"),
                *(ROOT / "drillctl" / "kernels").rglob("*.py")]
    offenders = [str(p.relative_to(ROOT)) for p in run_path
                 if p.name != "registry.py" and pattern.search(p.read_text())]
    assert offenders == []
    assert set(KERNELS) == {"lfm", "hfm"}
