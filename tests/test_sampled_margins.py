"""Margins of sampled-and-held and of position-guidance loops (drillctl.stability.sampled)
against independent references.

* Sampled loops: the monodromy matrix of the hybrid loop, state by state with matrix
  exponentials (tests/sampled_reference.py: nothing of the modified z-transform), its
  spectral radius bisected in the delay and in the gain to 80 halvings; its stability
  intervals in the delay; an RK4 simulation of the same loop on a fine grid at 0.9 and 1.1
  times the computed margin; ``scipy.signal.cont2discrete`` (zero-order hold) for the
  numerator at integer delays.  Tolerance 1e-9 relative on margins (the bisection resolves
  them to ~1e-15; the kernel's Illinois steps end at 1e-13 of a period).
* Continuous loops: the closed form of drillctl.stability.pi_margins (attitude loops) and the
  generic scan of drillctl.stability.margins (guidance loops, a third-order loop), 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from sampled_reference import critical_delay, critical_gain, lower_delay_limit, simulate

from drillctl.kernels.sampled_loop import a_coeffs, b_coeffs, workspace
from drillctl.stability.margins import freqresp, loop_margins_many, phase_crossovers
from drillctl.stability.pi_margins import pi_loop_margins
from drillctl.stability.sampled import loop_margins

RTOL = 1e-9

# (g, kp, ki, c, tau, T, g1, g0): per-a loops over drilled length (G = 1/ft), stations every
# 30-90 ft, sensor offsets 10-60 ft; with guidance g1 = 1 + (d + T/2)/Delta, g0 = 1/Delta
CASES = {
    "attitude-90ft": (1.0, 0.02, 1e-4, 0.0, 15.0, 90.0, None, None),
    "attitude-drop-pole": (1.0, 0.02, 1e-4, 2e-3, 20.0, 60.0, None, None),
    "attitude-fast-sampling": (1.0, 0.01, 2e-5, 0.0, 40.0, 10.0, None, None),
    "attitude-window": (3.0, 0.01, 5e-5, 0.0, 10.0, 90.0, None, None),  # unstable at 0
    "guidance-90ft": (1.0, 0.02, 1e-4, 0.0, 15.0, 90.0, 1.15, 1 / 400.0),
    "guidance-30ft": (1.0, 0.05, 5e-4, 0.0, 10.0, 30.0, 1 + 25 / 300.0, 1 / 300.0),
}


def _margins(case, **kw):
    g, kp, ki, c, tau, period, g1, g0 = case
    return loop_margins(g, kp, ki, c, delay=tau, period=period, guidance_g1=g1,
                        guidance_g0=g0, **kw)


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_sampled_margins_against_the_monodromy_matrix(name):
    """Delay margin, its lower limit, both gain margins.  The reference scans the spectral
    radius from the loop's delay up to 1.5 times the computed margin (an earlier loss of
    stability would be found there; a later one leaves the scan empty: inf)."""
    case = CASES[name]
    g, kp, ki, c, tau, period, g1, g0 = case
    m = _margins(case)
    assert bool(m.stable)
    dm = critical_delay(g, kp, ki, c, period, tau, g1, g0, upto=1.5 * float(m.delay_margin))
    assert float(m.delay_margin) == pytest.approx(dm, rel=RTOL)
    # a window above 0 where a shorter delay is unstable (the hold then applies one sample
    # for the whole period): the lower end of the stable delay interval
    low_t = lower_delay_limit(g, kp, ki, c, period, tau, g1, g0)
    assert float(m.delay_margin_lower) == pytest.approx(low_t, rel=RTOL, abs=1e-12)
    assert bool(m.stable_without_delay) == (low_t == 0.0)
    gm = float(m.gain_margin)
    up = critical_gain(g, kp, ki, c, period, tau, g1, g0, up=True, kmax=1.5 * gm)
    assert gm == pytest.approx(up, rel=RTOL)
    low = float(m.gain_margin_lower)
    ref = critical_gain(g, kp, ki, c, period, tau, g1, g0, up=False,
                        kmax=1e3 if low == 0.0 else 1.5 / low)
    assert low == (0.0 if ref == 0.0 else pytest.approx(ref, rel=RTOL))


def test_guidance_makes_the_loop_conditionally_stable():
    """The guidance loop is a triple integrator: too little gain destabilises it too."""
    m = _margins(CASES["guidance-90ft"])
    assert 0.05 < float(m.gain_margin_lower) < 1.0
    assert float(_margins(CASES["attitude-90ft"]).gain_margin_lower) == 0.0


@pytest.mark.parametrize("name", ["attitude-90ft", "guidance-30ft"])
def test_rk4_simulation_decays_inside_and_grows_outside_the_delay_margin(name):
    g, kp, ki, c, tau, period, g1, g0 = CASES[name]
    dm = float(_margins(CASES[name]).delay_margin)
    steps = 32
    h = period / steps
    for factor, grows in ((0.9, False), (1.1, True)):
        t = round(factor * dm / h) * h  # on the grid: within h/2 of factor * dm
        x = simulate(g, kp, ki, c, t, period, g1, g0, periods=300, steps=steps)
        early, late = np.max(x[75:150]), np.max(x[225:])
        assert (late > 3.0 * early) if grows else (late < 0.3 * early), (factor, early, late)


def test_numerator_at_integer_delays_is_the_zero_order_hold_discretisation():
    """At mu = 0 (a delay of whole periods) B / A is scipy's ZOH discretisation of W."""
    g, kp, ki, c, period = 1.3, 0.02, 1e-4, 3e-3, 45.0
    num = np.array([g * ki, g * kp, 0.0])
    rho = math.exp(-c * period)
    a = np.empty(3)
    a_coeffs(1, rho, a)
    b = np.empty(4)
    ws, _, _ = workspace()
    b_coeffs(0.0, num, 1, c, period, a, b, ws)
    numd, dend, _ = scipy.signal.cont2discrete(([g * kp, g * ki], [1.0, c, 0.0]), period,
                                               method="zoh")
    numd = np.ravel(numd)
    # scipy: numd(z) / dend(z), highest power first; ours: B(w) / A(w), w = 1/z ascending
    w = np.exp(-1j * np.linspace(0.1, 3.0, 7))
    ours = np.polyval(b[:3][::-1], w) / np.polyval(a[::-1], w)
    theirs = np.polyval(numd, 1 / w) / np.polyval(dend, 1 / w)
    np.testing.assert_allclose(ours, theirs, rtol=1e-11)


def test_fast_sampling_tends_to_the_continuous_loop_less_half_a_period():
    """A zero-order hold delays by T/2 on average: as T -> 0 the sampled delay margin tends
    to the continuous one minus T/2.  What is left is of second order,
    ``|error| <= 0.1 (w_c T)^2 tau*`` (its coefficient moves with where the critical delay
    falls between two samples: the loop is periodic, not time-invariant)."""
    g, kp, ki, tau = 1.0, 0.02, 1e-4, 10.0
    cont = loop_margins(g, kp, ki, delay=tau)
    dm, wc = float(cont.delay_margin), float(cont.crossover_rad_per_unit)
    for period in (8.0, 4.0, 2.0, 1.0, 0.5):
        s = float(loop_margins(g, kp, ki, delay=tau, period=period).delay_margin)
        assert abs(s + period / 2 - dm) <= 0.1 * (wc * period) ** 2 * dm, period


def test_continuous_attitude_loops_equal_the_closed_form():
    rng = np.random.default_rng(7)
    n = 300
    g = 10 ** rng.uniform(-3, 1, n)
    kp = 10 ** rng.uniform(-2, 1, n)
    ki = 10 ** rng.uniform(-4, -1, n)
    c = np.where(rng.random(n) < 0.3, 10 ** rng.uniform(-4, -1, n), 0.0)
    tau = rng.uniform(0, 20, n)
    new = loop_margins(g, kp, ki, c, delay=tau)
    ref = pi_loop_margins(g, kp, ki, c, tau)
    stable = ref["stable"]
    assert new.stable.tolist() == stable.tolist()
    np.testing.assert_allclose(new.delay_margin[stable], ref["delay_margin_min"][stable],
                               rtol=RTOL)
    np.testing.assert_allclose(new.crossover_rad_per_unit[stable],
                               ref["crossover_rad_per_min"][stable], rtol=RTOL)
    # the phase margin at the delay: the delay-free one less w_c tau
    pm = ref["phase_margin_rad"] - ref["crossover_rad_per_min"] * tau
    np.testing.assert_allclose(new.phase_margin_rad[stable], pm[stable], rtol=RTOL, atol=1e-12)
    # pi_margins' gain margin is the smallest 1/|L| over the phase crossings up to 1e3 w_c:
    # ours where that is above 1 and finite (ours follows the phase further: a short delay
    # crosses -pi only far above the crossover)
    above = stable & (ref["gain_margin"] > 1.0) & np.isfinite(ref["gain_margin"])
    np.testing.assert_allclose(new.gain_margin[above], ref["gain_margin"][above], rtol=RTOL)
    assert np.all(np.isnan(new.phase_margin_rad[~stable]))
    assert np.all(np.isnan(new.gain_margin[~stable]))


@pytest.mark.parametrize("tau", [0.0, 3.0, 6.0, 9.0])
def test_continuous_guidance_loop_against_the_generic_scan(tau):
    """W = G (kp s + ki)(g1 s + g0) / s^3 against margins.loop_margins (crossovers from
    numpy.roots, Routh, phase crossings on a 20,000-point scan); unstable beyond 6.97 min."""
    g, kp, ki, g1, g0 = 1.0, 0.15, 0.01, 1.0 + 15.0 / 600.0, 200.0 / 60.0 / 600.0
    new = loop_margins(g, kp, ki, delay=tau, guidance_g1=g1, guidance_g0=g0)
    num = np.polymul([g * kp, g * ki], [g1, g0])
    den = [1.0, 0.0, 0.0, 0.0]
    ref, = loop_margins_many([(num, den, tau)])
    assert bool(new.stable) == ref.stable
    assert float(new.delay_margin) == pytest.approx(ref.delay_margin_min, rel=RTOL)
    if not ref.stable:
        assert np.isnan(float(new.gain_margin)) and np.isnan(float(new.phase_margin_rad))
        return
    ks = 1.0 / np.abs(freqresp(num, den, phase_crossovers(num, den, tau)))
    up = ks[ks > 1.0].min() if np.any(ks > 1.0) else math.inf
    low = ks[ks < 1.0].max()
    assert float(new.gain_margin) == pytest.approx(up, rel=RTOL)
    assert float(new.gain_margin_lower) == pytest.approx(low, rel=1e-7)


def test_modes_give_the_same_numbers():
    case = CASES["guidance-30ft"]
    full, delay, gain = (_margins(case, mode=k) for k in (1, 0, 2))
    assert float(delay.delay_margin) == float(full.delay_margin)
    assert np.isnan(float(delay.gain_margin)) and np.isnan(float(gain.delay_margin))
    assert float(gain.gain_margin) == float(full.gain_margin)
    assert float(gain.phase_margin_rad) == float(full.phase_margin_rad)


def test_unstable_loops_have_no_gain_or_phase_margin():
    g, kp, ki, c, tau, period, _, _ = CASES["attitude-90ft"]
    m = loop_margins(g, kp, ki, c, delay=3.0 * tau + 40.0, period=period)
    assert not bool(m.stable)
    assert all(np.isnan(float(v)) for v in (m.phase_margin_rad, m.gain_margin,
                                           m.gain_margin_lower))
    # the delay margin of an unstable loop: the end of the stable interval below its delay
    assert float(m.delay_margin) == pytest.approx(float(_margins(CASES["attitude-90ft"])
                                                        .delay_margin), rel=1e-12)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="finite"):
        loop_margins(np.nan, 0.1, 0.01)
    with pytest.raises(ValueError, match=">= 0"):
        loop_margins(1.0, 0.1, 0.01, delay=-1.0)
