"""What an episode is built from, besides its loop: the random streams spawned from its seed,
the parameter set it runs on, the reference table and the controller designed for it."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mip_mj import controllers
from mip_mj.linear import state_space
from mip_mj.params import MipParams
from mip_mj.scenario import Scenario


@dataclass(frozen=True)
class Seeds:
    """The independent random streams of one episode, all spawned from one seed."""

    params: np.random.SeedSequence
    sensor: np.random.SeedSequence
    disturbance: np.random.SeedSequence

    @classmethod
    def from_seed(cls, seed: int) -> Seeds:
        return cls(*np.random.SeedSequence(seed).spawn(3))


class DataCache:
    """One MjData kept between the episodes of a process that runs them one at a time (a sweep
    worker). ``mujoco.MjData(model)`` costs ~0.5 ms in the bindings, whatever the model; a
    model of the same structure (MuJoCo's ``signature``: a draw changes values, never sizes)
    takes the last one back reset by ``mj_resetData``, the state a new one starts in (the same
    samples bit for bit: tests/test_sweep_reuse.py)."""

    def __init__(self) -> None:
        self.data: mujoco.MjData | None = None

    def take(self, model: mujoco.MjModel) -> mujoco.MjData:
        """An MjData for ``model`` in its initial state, now the caller's until :meth:`give`."""
        data, self.data = self.data, None
        if data is None or data.signature != model.signature:
            return mujoco.MjData(model)
        mujoco.mj_resetData(model, data)
        return data

    def give(self, data: mujoco.MjData) -> None:
        """Keep ``data`` for the next episode (its caller is done with it)."""
        self.data = data


def episode_params(scenario: Scenario, seed: int) -> MipParams:
    """The parameter set an episode runs with: the scenario's, randomized when asked."""
    base = scenario.base_params()
    rnd = scenario.robot.randomize
    if rnd is None:
        return base
    return base.randomized(Seeds.from_seed(seed).params, rnd.fraction, rnd.names)


def reference_table(scenario: Scenario, t: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The reference state at times ``t`` (N,) into ``out`` (N, 6): position and heading
    steps, zero rates and tilt."""
    ref = scenario.reference
    out[:] = 0.0
    out[:, 0] = np.where(t >= ref.x.start, ref.x.value, 0.0)
    out[:, 2] = np.where(t >= ref.psi.start, ref.psi.value, 0.0)
    return out


def make_controller(scenario: Scenario) -> controllers.Controller:
    """The scenario's controller, designed on the linear model of ``controller.design``, else
    of the *nominal* robot (the scenario's parameters before randomization: a controller
    never knows the draw)."""
    A, B = state_space(scenario.design_params())
    spec = scenario.controller
    return controllers.make(spec.name, A, B, scenario.sim.control_period, **spec.params)
