"""Metrics on signals with known answers."""

import math

import numpy as np
import pytest

from mip_mj.verdict import metrics

t = np.linspace(0, 20, 200001)


def test_first_order_step():
    tau = 0.5
    y = 1 - np.exp(-t / tau)
    assert metrics.settling_time(t, y, 1.0, 0.02) == pytest.approx(tau * math.log(50), abs=1e-3)
    assert metrics.rise_time(t, y, 0.0, 1.0) == pytest.approx(tau * math.log(9), abs=1e-3)
    assert metrics.overshoot(y, 0.0, 1.0) == 0.0


def test_second_order_overshoot_and_delay():
    zeta, wn, t0 = 0.3, 4.0, 1.0
    wd = wn * math.sqrt(1 - zeta**2)
    tt = np.clip(t - t0, 0, None)
    y = 2.0 * (1 - np.exp(-zeta * wn * tt) * (np.cos(wd * tt) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tt)))
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert metrics.overshoot(y, 0.0, 2.0) == pytest.approx(expected, rel=1e-3)
    # settling inside the 2 % envelope bound 4/(ζ ωn) (the envelope bounds the true value)
    ts = metrics.settling_time(t, y, 2.0, 0.04, t0)
    assert 0.5 * 4 / (zeta * wn) < ts <= math.log(50 / math.sqrt(1 - zeta**2)) / (zeta * wn) + 1e-3


def test_never_settles_is_none():
    y = np.sin(t)
    assert metrics.settling_time(t, y, 0.0, 0.1) is None


def test_effort_chattering_and_peak():
    square = np.where(np.sin(2 * np.pi * 1.0 * t) >= 0, 1.0, -1.0)  # ±1 square wave, 1 Hz, 20 s
    u = np.column_stack([square, np.zeros_like(t)])
    assert metrics.effort(t, u) == pytest.approx(20.0, rel=1e-3)
    # 39 jumps of size 2 (at t = 0.5, 1.0, ..., 19.5) over 20 s
    assert metrics.total_variation_rate(t, u) == pytest.approx(39 * 2 / 20, rel=1e-9)


def test_response_metrics_position_step_and_pendulum():
    tau = 0.4
    x = np.where(t < 1, 0.0, 0.5 * (1 - np.exp(-(t - 1) / tau)))
    phi = np.where(t < 1, 0.0, 0.05 * (t - 1) * np.exp(-(t - 1) / 0.2))
    m = metrics.response_metrics(t, x, phi, np.zeros((len(t), 2)), 0.5, 1.0, x_from=0.0)
    assert m["position_settling_time"] == pytest.approx(tau * math.log(50), abs=1e-3)
    assert m["position_rise_time"] == pytest.approx(tau * math.log(9), abs=1e-3)
    assert m["phi_max_deg"] == pytest.approx(math.degrees(0.05 * 0.2 / math.e), rel=1e-4)
    assert m["phi_min_deg"] == 0.0
    assert m["phi_rise_time"] is not None and 0 < m["phi_rise_time"] < 0.2


def test_metrics_cover_the_window_from_the_event():
    """Before t0 = 5 s: a 0.3 rad tilt and torques flipping ±2 N·m every sample; from t0: a
    known 0.02 rad bump and a constant 0.5 N·m with one 0.2 N·m step at t = 8 s."""
    tt = np.round(np.arange(0, 10.0005, 0.001), 9)
    t0 = 5.0
    before = tt < t0
    phi = np.where(before, 0.3, 0.02 * np.sin(np.pi * (tt - t0) / 5.0))
    flip = np.where(np.arange(len(tt)) % 2 == 0, 2.0, -2.0)
    T = np.where(before, flip, np.where(tt < 8.0, 0.5, 0.7))
    u = np.column_stack([T, np.zeros_like(tt)])
    m = metrics.response_metrics(tt, np.zeros_like(tt), phi, u, 0.0, t0)
    assert m["phi_max_deg"] == pytest.approx(math.degrees(0.02), rel=1e-6)
    assert m["phi_min_deg"] == pytest.approx(0.0, abs=1e-12)
    assert m["max_abs_phi_deg"] == pytest.approx(math.degrees(0.3))  # whole episode, as labelled
    assert "max_abs_phi_deg" in metrics.WHOLE_EPISODE
    assert m["peak_torque"] == pytest.approx(0.7)
    assert m["chattering"] == pytest.approx(0.2 / 5.0)  # one 0.2 N·m step over the 5 s window
    assert m["effort"] == pytest.approx(3.0 * 0.25 + 2.0 * 0.49, rel=1e-3)
