"""The limit-cycle detector on signals whose answer is known: noise of any level is no
oscillation, a sinusoid or a sign-flipping torque is, with its amplitude and period, a decaying
burst or a converging response is not, and a chaotic burst is caught against the noise floor."""

import math

import numpy as np
import pytest

from mip_mj.verdict import oscillation
from mip_mj.verdict.oscillation import channel, detect, tail_start

DT = 1e-3
N = 4000  # 4 s tails


def tail(y1, y2=None):
    t = np.arange(len(y1)) * DT
    return t, np.column_stack([y1, y1 if y2 is None else y2])


@pytest.mark.parametrize("sigma", [1e-4, 1e-2, 1.0])
def test_white_noise_of_any_level_is_not_an_oscillation(sigma):
    rng = np.random.default_rng(1)
    osc = channel(sigma * rng.standard_normal(N), DT)
    assert osc.amplitude == 0.0
    assert osc.coherence < oscillation.MIN_COHERENCE  # ~1.4: the spread noise leaves in an ACF
    t, u = tail(sigma * rng.standard_normal(N), sigma * rng.standard_normal(N))
    assert detect(t, u, 0.0, np.full(2, sigma)).amplitude == 0.0  # its RMS is what the floor explains


def test_noise_shaped_by_a_loop_is_not_an_oscillation():
    rng = np.random.default_rng(2)
    w = rng.standard_normal(N)
    y = np.zeros(N)
    for k in range(1, N):  # a lightly damped fast mode at z = −0.6: noise with a spectral peak
        y[k] = -0.6 * y[k - 1] + w[k]
    assert channel(y, DT).amplitude == 0.0


@pytest.mark.parametrize("a", [0.004, 0.3])
def test_a_torque_flipping_sign_every_step_is_a_limit_cycle_with_its_amplitude_and_period(a):
    y = a * (-1.0) ** np.arange(N)
    osc = channel(y, DT)
    assert osc.amplitude == pytest.approx(math.sqrt(2) * a, rel=0.02)  # the sinusoid of the same power
    assert osc.period == pytest.approx(2 * DT) and osc.regularity > 100 and osc.persistence == pytest.approx(1.0)


def test_a_sinusoid_under_noise_is_found_and_sized():
    rng = np.random.default_rng(3)
    k = np.arange(N)
    y = 0.05 * np.sin(2 * np.pi * k / 37.0) + 0.05 * rng.standard_normal(N)  # SNR 0.5 in power
    osc = channel(y, DT)
    assert osc.amplitude == pytest.approx(0.05, rel=0.15) and osc.period == pytest.approx(0.037, rel=0.02)


def test_a_decaying_oscillation_and_a_converging_response_are_not_limit_cycles():
    k = np.arange(N)
    decaying = 0.3 * np.exp(-k * DT / 0.8) * np.sin(2 * np.pi * k / 20.0)
    converging = 0.01 * np.exp(-k * DT / 2.0)  # smooth over the tail: the cubic trend removes it
    t, u = tail(decaying, converging)
    found = detect(t, u, 0.0, np.zeros(2))
    assert found.amplitude < 1e-4


def test_bursts_that_regrow_are_caught_as_sustained_against_a_noise_free_floor():
    rng = np.random.default_rng(4)
    y = np.zeros(N)
    start = 0
    while start < N:  # bursts of sign flips at irregular times, of random length, sign and size
        n = min(int(rng.integers(20, 60)), N - start)
        y[start:start + n] = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.0) * (-1.0) ** np.arange(n)
        start += n + int(rng.integers(50, 400))
    t, u = tail(y, 0 * y)
    found = detect(t, u, 0.0, np.zeros(2))  # nothing in the scenario explains this activity
    last = y[t >= found.t_from]  # the tail: the last half
    coherent = channel(last, DT).amplitude  # the periodic part the ACF sees at long lags: a fraction of it
    rms = float(np.sqrt(np.mean(last ** 2)))
    assert found.channel == 0 and found.amplitude == pytest.approx(math.sqrt(2) * rms, rel=0.02)
    assert coherent < 0.6 * found.amplitude
    assert detect(t, u, 0.0, None).amplitude == coherent  # the floor unknown: the coherent part only
    assert detect(t, u, 0.0, np.full(2, rms)).amplitude == coherent  # a floor that explains the RMS


def test_the_tail_is_the_last_half_after_the_last_edge_and_bounded():
    assert tail_start(4.5, 12.0) == pytest.approx(8.25)
    assert tail_start(4.5, 12.0, quiet_from=10.0) == pytest.approx(10.0)
    assert tail_start(0.0, 100.0) == pytest.approx(100.0 - oscillation.MAX_TAIL_S)
    assert tail_start(1.0, 2.0) == pytest.approx(1.0)  # at least MIN_TAIL_S, never before the event
    assert not oscillation.judged(2.0, 2.5) and oscillation.judged(1.0, 2.0)
