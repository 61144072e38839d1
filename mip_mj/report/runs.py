"""The runs behind the report: scenario overrides, a scenario on the linear model (eq. 19),
and the parameter set a MuJoCo run used."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mip_mj.robot.linear import simulate_linear, state_space
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import Scenario
from mip_mj.sim.setup import make_controller, reference_table


class LinearRun(NamedTuple):
    """A closed-loop run of eq. 19, sampled at the control period."""

    t: np.ndarray  # (N,) s
    x: np.ndarray  # (N, 6) paper state [x, ẋ, ψ, ψ̇, φ, φ̇]
    u: np.ndarray  # (N, 2) wheel torques [T1, T2] after saturation, N·m


def controller_overrides(name: str) -> list[str]:
    """Scenario overrides that swap in controller ``name`` with its default parameters."""
    return [f"controller.name={name}", "controller.params={}"]


def duration_overrides(quick: bool, quick_s: int, full_s: int | None = None) -> list[str]:
    """Run length: ``quick_s`` seconds in a quick report, else ``full_s`` (None: the
    scenario's own duration)."""
    seconds = quick_s if quick else full_s
    return [] if seconds is None else [f"sim.duration={seconds}"]


def linear_run(sc: Scenario) -> LinearRun:
    """The scenario on eq. 19 (nominal parameters): same controller, reference, initial
    state, torque limit and matched (wheel-torque) disturbances; body disturbances are not
    part of the linear model and are left out."""
    A, B = state_space(sc.base_params())
    ctrl = make_controller(sc)
    ctrl.reset()
    dt = sc.sim.control_period
    n = round(sc.sim.duration / dt)
    tt = np.arange(n + 1) * dt
    ref = reference_table(sc, tt, np.zeros((n + 1, 6)))
    wheel = [d for d in sc.disturbances if d.target == "wheel_torque" and d.shape in ("step", "pulse")]

    def disturbance(t: float, x: np.ndarray) -> np.ndarray:
        v = np.zeros(2)
        for d in wheel:
            if d.start <= t + 1e-12 and (d.duration is None or t + 1e-12 < d.start + d.duration):
                v += d.magnitude * np.asarray(d.split)
        return v

    x0 = np.array([getattr(sc.initial, k) for k in STATE_NAMES])
    return LinearRun(*simulate_linear(A, B, ctrl, x0, sc.sim.duration, dt, reference=lambda t: ref[round(t / dt)],
                                      disturbance=disturbance, torque_limit=sc.actuator.torque_limit))
