"""``MipMj-v1`` for N robots stepped in one compiled call: a Gymnasium vector env.

Each robot's episode is built by its own :class:`~mip_mj.gym.scaled.ScaledMipMjEnv` (the
same seeds, parameter draw, randomization, disturbances and noise), then all N are advanced
one control period by :func:`mip_mj.gym.compiled.step_all`, one numba call that runs the
testbed's control step (:mod:`mip_mj.sim.step`'s compiled twins: saturate, delay, disturbance table, ``mj_step``
through :mod:`mip_mj.sim.native`, the state read) on every robot's own MjData. The
observation, reward and end flags are then computed for all N at once with the single env's
own functions, so robot i is env i of a ``SyncVectorEnv`` of ``MipMj-v1`` step for step
(tests/test_gym_batched.py). Autoreset is Gymnasium's ``SAME_STEP``: a robot whose episode
ends is reset in the same call (``info["final_obs"]`` holds its last observation).
Scenarios with a board or state-dependent disturbances are refused (the compiled loop's
limits).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from numba import typed

from mip_mj.controllers.policy import scaled_observation
from mip_mj.gym.compiled import OK, step_all, views
from mip_mj.gym.randomize import Randomization
from mip_mj.gym.reward import RewardWeights
from mip_mj.gym.scaled import V1_MAX_EPISODE_STEPS, ScaledMipMjEnv
from mip_mj.scenario import Scenario
from mip_mj.sim import compiled_loop, native


class BatchedMipMjEnv(gym.vector.VectorEnv):
    """``num_envs`` robots of ``MipMj-v1`` (``scenario``, ``overrides``, ``reward``, ``randomize``
    as :class:`~mip_mj.gym.scaled.ScaledMipMjEnv` takes them), stepped together;
    ``max_episode_steps``: the time limit (``MipMj-v1``'s registered one by default).
    ``reset(seed=s)`` seeds robot i with s + i, as ``SyncVectorEnv`` does."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(self, num_envs: int = 8, scenario: str | Path | Scenario = "learned", overrides: Sequence[str] = (),
                 reward: RewardWeights | Mapping[str, float] | None = None, randomize: Randomization | None = None,
                 max_episode_steps: int | None = V1_MAX_EPISODE_STEPS) -> None:
        if not native.available():
            raise RuntimeError("BatchedMipMjEnv needs the compiled loop (mip_mj.sim.native.available() is False)")
        self.envs = [ScaledMipMjEnv(scenario, overrides, reward, randomize) for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = n = num_envs
        self.single_action_space, self.single_observation_space = first.action_space, first.observation_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, n)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self.max_episode_steps = max_episode_steps
        sc = first.scenario
        self.limit, self.period, self.fall = first.limit, sc.sim.control_period, sc.success.fall_angle
        self.ratio = round(sc.sim.control_period / sc.sim.timestep)
        self.k, self.steps = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.ptrs, self.outcome = np.zeros((n, 2), dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.u, self.u_prev, self.state = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 6))
        self.obs = np.zeros((n, *self.single_observation_space.shape))
        self.ev_next, self.ev_current = np.zeros(n, dtype=np.int64), np.zeros((n, 8))
        self.mj, self.ring, self.ev_step, self.ev_value = typed.List(), typed.List(), typed.List(), typed.List()
        self.noise = self.reference = None  # (n, samples, 6) once reset
        self.dofs = np.zeros(2, dtype=np.int64)

    def _load(self, i: int, obs: np.ndarray) -> None:
        """Take robot i's freshly reset episode into the batch."""
        ep = self.envs[i]._episode
        if ep.board is not None or (ep.dist and not compiled_loop.tabulable(ep)):
            raise ValueError("BatchedMipMjEnv: a board or a state-dependent disturbance needs the Python loop")
        mj, dofs, self.ptrs[i] = views(ep)
        if ep.dist:  # (0, 0) without disturbances; every robot of the batch has the same structure
            self.dofs[:] = dofs
        steps, values = compiled_loop.disturbance_table(ep, 0, ep.n_ctrl, compiled_loop.AppliedForces.of(ep.model))
        for lst, item in ((self.mj, mj), (self.ring, ep.pending), (self.ev_step, steps), (self.ev_value, values)):
            if len(lst) > i:
                lst[i] = item
            else:
                lst.append(item)
        self.k[i] = self.steps[i] = self.ev_next[i] = 0
        self.ev_current[i] = 0.0
        self.state[i], self.obs[i] = ep.traj.state[0], obs
        self.noise[i] = 0.0 if ep.noise is None else ep.noise[: ep.n_ctrl + 1]
        self.reference[i] = ep.traj.reference[: ep.n_ctrl + 1]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        n_ctrl = round(self.envs[0].scenario.sim.duration / self.period)
        self.noise, self.reference = np.zeros((self.num_envs, n_ctrl + 1, 6)), np.zeros((self.num_envs, n_ctrl + 1, 6))
        self.n_ctrl = n_ctrl
        seeds = [None] * self.num_envs if seed is None else [seed + i for i in range(self.num_envs)]
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            self._load(i, env.reset(seed=s)[0])
        return self.obs.copy(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        n, rows = self.num_envs, np.arange(self.num_envs)
        cmd = np.asarray(actions, dtype=np.float64).reshape(n, 2) * self.limit
        first, self.u_prev[:] = self.k == 0, self.u
        self.outcome[:] = OK
        with native.timers_off():
            step_all(np.ones(n, dtype=np.bool_), self.k, cmd, self.ratio, self.period, self.limit, self.ptrs,
                     self.mj, self.ring, self.ev_step, self.ev_value, self.ev_next, self.ev_current, self.dofs,
                     self.u, self.state, self.outcome)
        self.steps += 1
        k = self.k
        ref = self.reference[rows, k]
        fallen = ~(np.abs(self.state[:, 4]) <= self.fall)
        terminated = (self.outcome != OK) | fallen
        finite = np.all(np.isfinite(self.state), axis=1)
        meas = self.state + self.noise[rows, k]
        obs = scaled_observation(np.where(terminated[:, None], self.state, meas), ref, np.asarray(actions, np.float64))
        obs = np.where((terminated & ~finite)[:, None], self.obs, obs)  # a diverged state keeps the last observation
        self.obs[:] = obs
        prev = np.where(first[:, None], self.u, self.u_prev)
        w = self.envs[0].weights
        with np.errstate(all="ignore"):  # a diverged robot's terms: replaced by the fall penalty
            reward = np.where(terminated, -w.fall, w.step_rewards(self.state, ref, self.u, self.fall, self.limit, prev))
        truncated = (~terminated & (k == self.n_ctrl)) | (self.steps >= (self.max_episode_steps or np.inf))
        info: dict[str, Any] = {}
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            final = np.empty(n, dtype=object)
            final[done] = [obs[i].copy() for i in done]
            info = {"final_obs": final, "_final_obs": terminated | truncated}
            for i in done:
                self._load(int(i), self.envs[i].reset()[0])
        return self.obs.copy(), reward, terminated, truncated, info
