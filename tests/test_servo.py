"""Toolface servo (Fig 5) against the paper's closed loops, eqs (19) and (36).

The servo is advanced with its exact zero-order-hold discretisation, so for a step demand
the sampled response has *no* truncation error: the expected error is round-off, growing
at most linearly with the number of steps (n eps |x| with n <= 3e5 here, i.e. < 1e-10),
and halving (or multiplying by ten) the step must not change it beyond that.  The
reference is scipy.signal's response of the transfer functions as printed in the paper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from drillctl.kernels.servo import expm_small, servo_step_response, wrap_angle

# (T_a [s], k_p [1/s], k_vp, k_vi [1/s]): Table 4, and corners / interior points of the
# intervals of Sections 4.1-4.2 (T_a in [0.5, 3], k_vp in [0.25, 0.7], k_vi in [3, 6],
# k_p in [0.2, 0.42]).
SERVOS = {
    "table4": (0.05, 1.0, 0.5, 6.0),
    "slow-corner": (3.0, 0.2, 0.25, 3.0),
    "fast-corner": (0.5, 0.42, 0.7, 6.0),
    "mixed": (3.0, 0.42, 0.7, 3.0),
    "interior": (1.5, 0.3, 0.45, 4.5),
}

# Round-off bound: n steps * a few eps, with margin (see module docstring).
ROUNDOFF_TOL = 1e-10


def _reference(servo, mode, t_s):
    ta, kp, kvp, kvi = servo
    if mode == "velocity":  # eq (19)
        sys = scipy.signal.lti([kvp, kvi], [ta, 1.0 + kvp, kvi])
    else:  # eq (36)
        sys = scipy.signal.lti([kp * kvp, kp * kvi], [ta, 1.0 + kvp, kvi + kvp * kp, kvi * kp])
    _, y = scipy.signal.step(sys, T=t_s)
    return y


def _horizon_s(servo, mode):
    """Five slowest time constants of the closed loop (the response has settled)."""
    ta, kp, kvp, kvi = servo
    den = [ta, 1.0 + kvp, kvi] if mode == "velocity" else [ta, 1 + kvp, kvi + kvp * kp, kvi * kp]
    slowest = min(-np.roots(den).real)
    return 5.0 / slowest


@pytest.mark.parametrize("mode", ["velocity", "position"])
@pytest.mark.parametrize("servo", list(SERVOS.values()), ids=list(SERVOS))
def test_step_response_matches_transfer_function(servo, mode):
    amplitude = 2.0  # rad/s or rad (< pi: the position-error wrap is not involved)
    horizon = _horizon_s(servo, mode)
    errors = []
    for step_s in (2e-3, 1e-3, 1e-2):  # h, h/2 and 10 h: exact ZOH, same error
        n = int(math.ceil(horizon / step_s))
        t, w, phi = servo_step_response(*servo, mode, amplitude, step_s, n)
        y = w if mode == "velocity" else phi
        ref = amplitude * _reference(servo, mode, t)
        errors.append(np.max(np.abs(y - ref)))
    assert max(errors) < ROUNDOFF_TOL * amplitude
    # the final value is reached (integral action: zero steady-state error)
    assert abs(y[-1] - amplitude) < 0.02 * amplitude


@pytest.mark.parametrize("servo", list(SERVOS.values()), ids=list(SERVOS))
def test_velocity_mode_angle_is_integral_of_rate(servo):
    # phi' = w: the angle must be the time integral of the rate (trapezoid of the exact
    # samples; error h^2/12 max|w''| T, with |w''| <= amplitude/T_a^2 here).
    step_s = 1e-3
    t, w, phi = servo_step_response(*servo, "velocity", 1.0, step_s, 20000)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * step_s)])
    tol = step_s**2 / 12.0 / servo[0] ** 2 * t[-1]
    assert np.max(np.abs(phi - integral)) < tol


def test_position_error_is_wrapped():
    # A demand of 3 pi / 2 is reached the short way, at -pi / 2 (the wrap of Fig 5's
    # position error): the final angle is -pi/2 to the settling accuracy.
    servo = SERVOS["table4"]
    t, w, phi = servo_step_response(*servo, "position", 1.5 * math.pi, 1e-3, 60000)
    assert abs(phi[-1] - (-0.5 * math.pi)) < 1e-6
    assert np.all(phi <= 1e-12)  # never moved the long way round


@pytest.mark.parametrize("seed", [0, 1, 2], ids=["seed0", "seed1", "seed2"])
def test_expm_small_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(4, 4)) * 20.0  # norms well above 1/2: squaring is exercised
    np.testing.assert_allclose(expm_small(m), scipy.linalg.expm(m), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize(
    "x,expected",
    [(0.0, 0.0), (math.pi, -math.pi), (-math.pi, -math.pi), (7.0, 7.0 - 2 * math.pi)],
    ids=["zero", "pi", "minus-pi", "seven"],
)
def test_wrap_angle(x, expected):
    assert wrap_angle(x) == pytest.approx(expected, abs=1e-15)


def test_unknown_mode_rejected():
    with pytest.raises(ValueError, match="velocity"):
        servo_step_response(0.05, 1.0, 0.5, 6.0, "torque", 1.0, 1e-3, 10)
