"""The nominal linear loop of eq. 19 with a controller, for the design tests: ZOH at the
controller's period, ``delay`` periods of computation delay, a constant wheel torque added."""

import numpy as np

from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import NOMINAL

A, B = state_space(NOMINAL)


def run_delayed(ctrl, dt, delay, duration, x0, d=(0.0, 0.0)):
    """The torque applied in period k is the command of k − delay (zero before), plus ``d``
    (N·m per wheel). States (N, 6) and commands (N, 2)."""
    Phi, Gam = discretize(A, B, dt)
    d = np.asarray(d, float)
    ctrl.reset()
    x, pending, xs, us = np.asarray(x0, float), [np.zeros(2)] * delay, [], []
    for k in range(round(duration / dt)):
        u = np.asarray(ctrl(k * dt, x, np.zeros(6)), float).copy()
        xs.append(x)
        us.append(u)
        pending.append(u)
        x = Phi @ x + Gam @ (pending.pop(0) + d)
    return np.array(xs), np.array(us)
