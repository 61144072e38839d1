"""How closely the MuJoCo robot follows the paper's linear model: open-loop growth rate
of the tilt (against √a2) and short torque-pulse responses (against b1, b3, b5).

Used by the physics tests and by the report, so both show the same measurement.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import NOMINAL, MipParams
from mip_mj.robot.plant import StateMap, compile_model

#: A 5 ms pulse read 15 ms later: the soft wheel contacts take a few ms to carry the load,
#: after which the rates follow the rolling model.
PULSE, READ = 0.005, 0.02
#: Fit window for the growth rate: after the fast stable mode has died out.
GROWTH_WINDOW = (0.3, 0.6)


def open_loop(params: MipParams, x0: np.ndarray, torque: tuple[float, float] = (0.0, 0.0),
              pulse: float = 0.0, t_end: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """The robot from paper state ``x0`` with ``torque`` (N·m) for ``pulse`` s, then none;
    returns (t (N,), paper states (N, 6)) at every physics step."""
    m = compile_model(params)
    d = mujoco.MjData(m)
    sm = StateMap(m)
    sm.write(d, np.asarray(x0, float))
    n = round(t_end / m.opt.timestep)
    t, xs = np.zeros(n), np.zeros((n, 6))
    for i in range(n):
        d.ctrl[:] = torque if d.time < pulse - 1e-12 else (0.0, 0.0)
        mujoco.mj_step(m, d)
        t[i] = d.time
        sm.read(d, xs[i])
    return t, xs


def growth_rate(params: MipParams = NOMINAL, tilt: float = 1e-4) -> float:
    """Fitted exponential growth rate (1/s) of |φ| after release from ``tilt`` rad at rest."""
    t, xs = open_loop(params, np.array([0, 0, 0, 0, tilt, 0]), t_end=GROWTH_WINDOW[1])
    k = (t >= GROWTH_WINDOW[0]) & (t <= GROWTH_WINDOW[1])
    return float(np.polyfit(t[k], np.log(np.abs(xs[k, 4])), 1)[0])


def pulse_response(params: MipParams, torque: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(MuJoCo, linear model) paper state at ``READ`` after a ``PULSE`` of ``torque``."""
    _, xs = open_loop(params, np.zeros(6), torque, PULSE, READ)
    A, B = state_space(params)
    _, Gam = discretize(A, B, PULSE)
    Phi, _ = discretize(A, B, READ - PULSE)
    return xs[-1], Phi @ (Gam @ np.asarray(torque, float))
