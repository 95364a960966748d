"""The kernel registry: one signature over the LFM and HFM kernels, record counts, costs.

References: the compiled kernels called directly with their own signatures (the registry
must give the same arrays bit for bit), and the record grid written out by hand.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from tiny import tiny_scenario

from drillctl.kernels.hfm import simulate_hfm_batch
from drillctl.kernels.lfm import simulate_lfm_batch
from drillctl.kernels.registry import KERNELS, kernel
from drillctl.packing import pack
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
    np.testing.assert_array_equal(share, ref_sat / (n_steps + 1))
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
                                                      plan=a[8:12], survey=a[12:])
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


def test_cost_scales_with_steps(scenario):
    lfm = kernel("lfm")
    half = dataclasses.replace(scenario.solver, step_min=0.025)
    assert lfm.cost_s(half) == pytest.approx(2 * lfm.cost_s(scenario.solver), rel=1e-12)
    assert lfm.cost_s(scenario.solver) == pytest.approx(1000 * 50e-9, rel=1e-12)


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
