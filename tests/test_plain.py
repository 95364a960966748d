"""The one to_dict rule (drillctl.plain): fields in order, then named properties; plain
Python values; infinities and NaN as None (JSON has neither)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from drillctl.stability.attitude import pi_loop
from drillctl.stability.margins import LoopMargins, loop_margins
from drillctl.stability.routh import routh


def test_loop_margins_to_dict_follows_the_fields_and_maps_infinities_to_none():
    # PI on an integrator without delay: phase -180 deg + atan(w kp/ki) never reaches -180
    # deg again, so no phase crossover and an infinite gain margin; no delay, tau* finite
    m = loop_margins(*pi_loop(0.1, 0.15, 0.01), delay_min=0.0)
    assert math.isinf(m.gain_margin)
    d = m.to_dict()
    assert list(d) == [f.name for f in dataclasses.fields(LoopMargins)] + ["verdict"]
    assert d["gain_margin"] is None and d["verdict"] == m.verdict
    assert d["delay_margin_min"] == m.delay_margin_min
    assert d["crossovers_rad_per_min"] == list(m.crossovers_rad_per_min)
    json.dumps(d, allow_nan=False)  # would raise on a non-finite float left in


def test_numpy_arrays_become_lists_of_python_floats():
    r = routh([1, 7, 6, 42, 8, 56])  # integer coefficients: floats in the dict
    d = r.to_dict()
    assert d["coefficients"] == [1.0, 7.0, 6.0, 42.0, 8.0, 56.0]
    assert all(type(v) is float for v in d["coefficients"])
    assert np.array_equal(np.array(d["table"], dtype=float), r.table)
    assert type(d["n_rhp"]) is int and d["verdict"] == r.verdict
