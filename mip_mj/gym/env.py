"""``MipMj-v0``: one scenario of the testbed as a Gymnasium environment.

It drives :class:`mip_mj.sim.episode.Episode`, the loop ``python -m mip_mj.run`` uses, one
control period per step: ``reset(seed=s)`` builds the episode exactly as
``python -m mip_mj.run SCENARIO --seed s`` does (the robot's randomized parameters, the
disturbances and the sensor noise all drawn from ``s``); ``step(action)`` applies the wheel
torques [T1, T2] (N·m; saturated at the scenario's torque limit by the episode, which also
records the command as given) for ``sim.control_period`` seconds.

Observation: :data:`mip_mj.controllers.policy.OBSERVATION_NAMES`, float64 — the measured
state (with the scenario's sensor noise) then the reference, what a controller sees.
float64 so that a controller run through the env sees the bits it sees in ``mip_mj.run``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from mip_mj import scenario as scenario_mod
from mip_mj.controllers.policy import OBSERVATION_NAMES, observation
from mip_mj.gym.render import Renderer
from mip_mj.gym.reward import RewardWeights
from mip_mj.scenario import Scenario
from mip_mj.scenario.draws import episode_params
from mip_mj.sim.episode import Episode
from mip_mj.sim.trajectory import Trajectory
from mip_mj.verdict.outcome import Outcome, evaluate

#: Upper bound (exclusive) of the episode seeds drawn when ``reset`` gets no seed.
SEED_BOUND = 2**32


class MipMjEnv(gym.Env):
    """The mobile inverted pendulum of a scenario (``scenario``: a shipped name, a path or a
    :class:`Scenario`; ``overrides``: ``--set``-style ``"key.path=value"`` strings).

    ``terminated``: the robot fell (``|φ| > success.fall_angle``), the simulation diverged,
    or the action was not finite (status ``error``); ``truncated``: the scenario's
    ``sim.duration`` was reached. ``info`` always
    has ``t`` (s), the true ``state`` and the applied ``torque`` (the verdict's inputs, per
    sample); after ``reset`` the episode ``seed`` and the drawn ``params``; at the end,
    ``status``, ``reason`` and ``outcome`` (success, failures, metrics from
    :func:`mip_mj.verdict.outcome.evaluate`). :meth:`trajectory` and :meth:`outcome` give the whole
    record.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, scenario: str | Path | Scenario = "disturbance", overrides: Sequence[str] = (),
                 reward: RewardWeights | Mapping[str, float] | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480) -> None:
        if isinstance(scenario, Scenario):
            if overrides:
                raise ValueError("overrides apply to a scenario file or name; change a Scenario with model_copy")
            self.scenario = scenario
        else:
            self.scenario = scenario_mod.load(scenario, list(overrides))
        self.weights = reward if isinstance(reward, RewardWeights) else RewardWeights(**(reward or {}))
        sc = self.scenario
        self.limit = sc.actuator.torque_limit
        self.action_space = gym.spaces.Box(-self.limit, self.limit, shape=(2,), dtype=np.float64)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(len(OBSERVATION_NAMES),), dtype=np.float64)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array' is supported")
        self.render_mode = render_mode
        self._renderer = Renderer(width, height) if render_mode else None
        self._episode: Episode | None = None
        self._obs = np.zeros(len(OBSERVATION_NAMES))
        self._done = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """A new episode; ``seed`` as ``mip_mj.run --seed`` (None: drawn from the env's
        generator, itself seeded by the first seeded reset; ``info['seed']`` says which)."""
        super().reset(seed=seed)
        ep_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        params = episode_params(self.scenario, ep_seed)
        self._episode = ep = Episode(self.scenario, params, ep_seed)
        ep.record_signals(())
        meas = ep.observe()
        if meas is None:  # the initial state already beyond the fall angle
            raise ValueError(f"{self.scenario.source}: initial: {ep.traj.reason}")
        self._obs = observation(meas, ep.traj.reference[0])
        self._done = False
        return self._obs.copy(), {**self._sample_info(), "seed": ep_seed, "params": params.as_dict()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        ep = self._episode
        if ep is None or self._done:
            raise RuntimeError("MipMjEnv.step: the episode has ended; call reset()")
        cmd = np.asarray(action, dtype=np.float64).reshape(2)
        meas = ep.observe() if ep.act(cmd) else None
        traj, k = ep.traj, ep.k
        if meas is None:  # a fall, or a divergence (in the torques, the physics or the state)
            state = traj.state[traj.n - 1]
            if np.all(np.isfinite(state)):
                self._obs = observation(state, traj.reference[traj.n - 1])
            return self._finish(-self.weights.fall, terminated=True)
        self._obs = observation(meas, traj.reference[k], self._obs)
        reward = self.weights.step_reward(traj.state[k], traj.reference[k], traj.u[k - 1],
                                          self.scenario.success.fall_angle, self.limit)
        if k == ep.n_ctrl:  # the last sample: the command is held there, nothing more is simulated
            ep.act(cmd)
            return self._finish(reward, terminated=False)
        return self._obs.copy(), reward, False, False, self._sample_info()

    def _finish(self, reward: float, terminated: bool) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._done = True
        traj, out = self._episode.traj, self.outcome()
        info = {**self._sample_info(), "status": traj.status, "reason": traj.reason,
                "outcome": {"success": out.success, "failures": list(out.failures), "metrics": dict(out.metrics)}}
        return self._obs.copy(), float(reward), terminated, not terminated, info

    def _sample_info(self) -> dict[str, Any]:
        traj = self._episode.traj
        i = traj.n - 1
        return {"t": float(traj.t[i]), "state": traj.state[i].copy(), "torque": traj.u[max(i - 1, 0)].copy()}

    def trajectory(self) -> Trajectory:
        """The episode so far as ``mip_mj.run`` records it (complete once it has ended)."""
        if self._episode is None:
            raise RuntimeError("MipMjEnv.trajectory: call reset() first")
        return self._episode.result()

    def outcome(self) -> Outcome:
        """Metrics and verdict of the episode so far (the scenario's success criteria)."""
        return evaluate(self.scenario, self.trajectory())

    def render(self) -> np.ndarray | None:
        """The robot at the current sample, (height, width, 3) uint8, where MuJoCo can
        render offscreen (``MUJOCO_GL=egl`` or ``osmesa``); RuntimeError where it cannot."""
        if self._renderer is None or self._episode is None:
            return None
        traj = self._episode.traj
        return self._renderer.frame(traj.model, traj.qpos[traj.n - 1])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        super().close()
