"""lqr_integral (controllers/integral.py) against theory, on the linear model of eq. 19: under a
constant matched torque on the wheels a static gain settles with the position off by d / K_x,
the integrators bring it and the heading back with the motors holding −d; its __call__ is the
small-signal law the analysis closes the loop with, with and without delay and the rate weight;
it is Schur on the 256 corners of ±25 % at 200 Hz with one period of delay."""

import itertools

import numpy as np
import pytest
from linear_loop import run_delayed  # tests/ is on sys.path

from mip_mj import controllers
from mip_mj.analysis.stability import closed_loop, spectral_radius
from mip_mj.controllers import DesignContext
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import NOMINAL, TABLE1

A, B = state_space(NOMINAL)
DT, DELAY = 0.005, 1


def test_a_constant_wheel_torque_leaves_no_position_error_with_the_integrators():
    d = np.array([0.05, 0.03])  # N·m on each wheel: forward and turning
    static = controllers.make("lqr_delay", A, B, DT, context=DesignContext(DELAY))
    integral = controllers.make("lqr_integral", A, B, DT, context=DesignContext(DELAY))
    xs, _ = run_delayed(static, DT, DELAY, 200.0, np.zeros(6), d)
    K = static.K
    # the static loop's equilibrium: −K_a ξ = −d with the body upright, rates zero
    assert abs(xs[-1, 0]) > 0.1 and np.allclose(xs[-1, [1, 3, 5]], 0, atol=1e-6)
    np.testing.assert_allclose(-K[:, [0, 2]] @ xs[-1, [0, 2]] - static.small_signal().K_z @ (-d), -d, atol=1e-4)
    xs, us = run_delayed(integral, DT, DELAY, 200.0, np.zeros(6), d)
    np.testing.assert_allclose(xs[-1], 0, atol=1e-4)
    np.testing.assert_allclose(us[-1], -d, atol=1e-5)


@pytest.mark.parametrize(("dt", "delay", "params"), [(0.005, 1, {}), (0.001, 0, {}), (0.005, 1, {"R_rate": 5.0}),
                                                     (0.01, 0, {"R_rate": 5.0}), (0.002, 2, {"Q_i": [3.0, 1.0]})])
def test_call_is_the_small_signal_law(dt, delay, params):
    ctrl = controllers.make("lqr_integral", A, B, dt, context=DesignContext(delay), **params)
    x0 = np.array([0.1, 0, 0.2, 0, 0.05, 0])
    xs, _ = run_delayed(ctrl, dt, delay, 300 * dt, x0)
    M = closed_loop(*discretize(A, B, dt), ctrl.small_signal(), delay)
    assert spectral_radius(M) < 1.0
    w = np.concatenate([x0, np.zeros(M.shape[0] - 6)])
    for k in range(300):
        np.testing.assert_allclose(xs[k], w[:6], atol=1e-12)
        w = M @ w


def test_schur_on_every_corner_at_200_hz_with_the_delay():
    ctrl = controllers.make("lqr_integral", A, B, DT, context=DesignContext(DELAY))
    law = ctrl.small_signal()
    for signs in itertools.product((0.75, 1.25), repeat=len(TABLE1)):
        Ai, Bi = state_space(NOMINAL.scaled(dict(zip(TABLE1, signs, strict=True))))
        assert spectral_radius(closed_loop(*discretize(Ai, Bi, DT), law, DELAY)) < 1.0
