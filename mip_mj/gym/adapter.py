"""Any registered controller as a policy of ``MipMj-v0``: observation → action.

The controller is designed exactly as ``mip_mj.run`` designs it
(:func:`mip_mj.sim.episode.make_controller`: the scenario's nominal model and control period),
so driving the environment with it reproduces ``mip_mj.run``'s episode sample for sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj import scenario as scenario_mod
from mip_mj.controllers import Controller
from mip_mj.scenario import ControllerSpec, Scenario
from mip_mj.sim.setup import make_controller


class ControllerPolicy:
    """Calls a controller with the observation's measured state (first 6 values) and
    reference (last 6) at t = k·control_period, k counting calls since :meth:`reset`
    (call it with each ``env.reset``). Returns [T1, T2] (N·m) as the controller commands them."""

    def __init__(self, controller: Controller, control_period: float) -> None:
        self.controller = controller
        self.control_period = control_period
        self.k = 0
        controller.reset()

    @property
    def signals(self) -> np.ndarray:
        """The controller's internals after the last call (``controller.signal_names``)."""
        return self.controller.signals

    def reset(self) -> None:
        self.controller.reset()
        self.k = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        t = self.k * self.control_period
        self.k += 1
        return np.array(self.controller(t, obs[:6], obs[6:]), dtype=np.float64)


def controller_policy(name: str | None = None, scenario: str | Path | Scenario | Any = "disturbance",
                      overrides: Sequence[str] = (), params: dict[str, Any] | None = None) -> ControllerPolicy:
    """Controller ``name`` (None: the scenario's own) designed for ``scenario`` (a shipped
    name, a path, a Scenario, or a ``MipMj-v0`` env, whose scenario is used) with ``params``
    (None: the scenario's when ``name`` is its controller, else the controller's defaults)."""
    env_scenario = getattr(getattr(scenario, "unwrapped", None), "scenario", None)
    if env_scenario is not None:
        sc = env_scenario
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        sc = scenario_mod.load(scenario, list(overrides))
    if name is not None and (name != sc.controller.name or params is not None):
        sc = sc.model_copy(update={"controller": ControllerSpec(name=name, params=params or {})})
    elif params is not None:
        sc = sc.model_copy(update={"controller": ControllerSpec(name=sc.controller.name, params=params)})
    return ControllerPolicy(make_controller(sc), sc.sim.control_period)
