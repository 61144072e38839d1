"""``MipMj-v0``: one scenario of the testbed as a Gymnasium environment, in SI units.

It drives :class:`mip_mj.sim.episode.Episode`, the loop ``python -m mip_mj.run`` uses, one
control period per step: ``reset(seed=s)`` builds the episode exactly as
``python -m mip_mj.run SCENARIO --seed s`` does (the robot's randomized parameters, the
disturbances and the sensor noise all drawn from ``s``); ``step(action)`` applies the wheel
torques for ``sim.control_period`` seconds (from the second step on in one compiled call,
:mod:`mip_mj.gym.fast`, with the same samples). :mod:`mip_mj.gym.scaled` is ``MipMj-v1``, the
same loop with Gymnasium's conventions (scaled spaces, a registered time limit).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from mip_mj import scenario as scenario_mod
from mip_mj.controllers.policy import OBSERVATION_NAMES, observation
from mip_mj.gym.fast import CompiledStep, compilable
from mip_mj.gym.render import Renderer, unavailable
from mip_mj.gym.reward import RewardWeights
from mip_mj.scenario import Scenario
from mip_mj.scenario.draws import episode_params
from mip_mj.sim.episode import Episode
from mip_mj.sim.trajectory import Trajectory
from mip_mj.verdict.outcome import Outcome, evaluate

#: Upper bound (exclusive) of the episode seeds drawn when ``reset`` gets no seed.
SEED_BOUND = 2**32
FLOAT64 = np.dtype(np.float64)  # a dtype, not the type: np.asarray converts no descriptor (0.2 µs a step here)


def load_scenario(scenario: str | Path | Scenario, overrides: Sequence[str]) -> Scenario:
    """A shipped name, a path or a :class:`Scenario` (``overrides``: ``--set`` strings, files only)."""
    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario file or name; change a Scenario with model_copy")
        return scenario
    return scenario_mod.load(scenario, list(overrides))


class MipMjEnv(gym.Env):
    """The mobile inverted pendulum of a scenario (``scenario``: a shipped name, a path or a
    :class:`Scenario`; ``overrides``: ``--set``-style ``"key.path=value"`` strings).

    ==============  ==========================================================================
    action          ``Box(−T_max, T_max, (2,), float64)``: wheel torques [T1, T2], N·m (T1 right);
                    T_max = ``actuator.torque_limit``; saturated by the episode, which records
                    the command as given
    observation     ``Box(−∞, ∞, (12,), float64)``: the measured ``x`` m, ``x_dot`` m/s, ``psi``
                    rad, ``psi_dot`` rad/s, ``phi`` rad, ``phi_dot`` rad/s (eq. 13, with the
                    scenario's sensor noise), then the reference, same units
                    (:data:`~mip_mj.controllers.policy.OBSERVATION_NAMES`); float64: the bits a
                    controller sees in ``mip_mj.run``
    reward          :class:`~mip_mj.gym.reward.RewardWeights` (its defaults)
    render          ``rgb_array`` where MuJoCo renders offscreen, else no mode
                    (:func:`mip_mj.gym.render.unavailable` says why)
    terminated      a fall (``|φ| > success.fall_angle``), a divergence, a non-finite action
    truncated       ``sim.duration`` reached (no registered time limit: the scenario's length)
    ==============  ==========================================================================

    ``info`` always has ``t`` (s), the true ``state`` and the applied ``torque`` (the verdict's
    inputs, per sample); after ``reset`` the episode ``seed`` and the drawn ``params``; at the
    end ``status``, ``reason`` and ``outcome`` (success, failures, metrics from
    :func:`mip_mj.verdict.outcome.evaluate`). :meth:`trajectory` and :meth:`outcome` give the
    whole record.

    Versions: v0, this one (the spaces of the first release, kept so that a controller through
    the env gives ``mip_mj.run``'s trajectory bit for bit); v1, :class:`mip_mj.gym.scaled.ScaledMipMjEnv`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}
    default_reward: ClassVar[RewardWeights] = RewardWeights()

    def __init__(self, scenario: str | Path | Scenario = "disturbance", overrides: Sequence[str] = (),
                 reward: RewardWeights | Mapping[str, float] | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480) -> None:
        self.scenario = sc = load_scenario(scenario, overrides)
        if isinstance(reward, RewardWeights):
            self.weights = reward
        else:
            self.weights = RewardWeights(**{**vars(self.default_reward), **(reward or {})})
        self.limit = sc.actuator.torque_limit
        self.action_space, self.observation_space = self.spaces()
        if render_mode is not None and render_mode not in type(self).metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array' is supported")
        why = unavailable()
        if why is not None:  # no render mode here: check_env's render check has nothing to check
            self.metadata = {**type(self).metadata, "render_modes": [], "render_unavailable": why}
            if render_mode is not None:
                raise RuntimeError(f"render_mode={render_mode!r}: {why}")
        self.render_mode = render_mode
        self._renderer = Renderer(width, height) if render_mode else None
        self._episode: Episode | None = None
        self._compiled: CompiledStep | None = None
        self._obs = np.zeros(self.observation_space.shape)
        self._done = True

    # What v1 changes (mip_mj.gym.scaled): the spaces, their conversions, each episode's scenario.
    def spaces(self) -> tuple[gym.spaces.Box, gym.spaces.Box]:
        """(action space, observation space)."""
        return (gym.spaces.Box(-self.limit, self.limit, shape=(2,), dtype=np.float64),
                gym.spaces.Box(-np.inf, np.inf, shape=(len(OBSERVATION_NAMES),), dtype=np.float64))

    def encode(self, measured: np.ndarray, reference: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The observation of a measured state and a reference (eq. 13's order, SI)."""
        return observation(measured, reference, out)

    def torque(self, action: np.ndarray) -> np.ndarray:
        """The wheel torques [T1, T2] (N·m, float64) an action commands."""
        cmd = np.asarray(action, FLOAT64)
        return cmd if cmd.shape == (2,) else cmd.reshape(2)

    def episode_scenario(self, seed: int) -> Scenario:
        """The scenario episode ``seed`` runs."""
        return self.scenario

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """A new episode; ``seed`` as ``mip_mj.run --seed`` (None: drawn from the env's
        generator, itself seeded by the first seeded reset; ``info['seed']`` says which)."""
        super().reset(seed=seed)
        ep_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        sc = self.episode_scenario(ep_seed)
        params = episode_params(sc, ep_seed)
        self._episode = ep = Episode(sc, params, ep_seed)
        ep.record_signals(())
        meas = ep.observe()
        if meas is None:  # the initial state already beyond the fall angle
            raise ValueError(f"{sc.source}: initial: {ep.traj.reason}")
        self._obs = self.encode(meas, ep.traj.reference[0])
        self._done = False
        own = type(self).encode is MipMjEnv.encode  # v0's observation: written by the compiled step
        self._compiled = (CompiledStep(ep, self.weights.vector(), self._obs if own else np.zeros(0))
                          if compilable(ep) else None)
        return self._obs.copy(), {**self._sample_info(), "seed": ep_seed, "params": params.as_dict()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        ep = self._episode
        if ep is None or self._done:
            raise RuntimeError("MipMjEnv.step: the episode has ended; call reset()")
        cmd = self.torque(action)
        fast = self._compiled
        if fast is not None and ep.k:  # the period, its samples and the reward's cost in one compiled call
            info = np.empty(8)  # the info's state and torque
            r = fast(cmd, info)
            if r is not None:
                k = ep.k
                if not fast.encodes:
                    self._obs = self.encode(fast.measured(k), ep.traj.reference[k], self._obs)
                reward = float(self.weights.of_cost(r[1]))
                if k < ep.n_ctrl:
                    return self._obs.copy(), reward, False, False, {"t": r[2], "state": info[:6], "torque": info[6:]}
                return self._stepped(cmd, k, reward)
            meas = None
        else:
            meas = ep.observe() if ep.act(cmd) else None
        traj, k = ep.traj, ep.k
        if meas is None:  # a fall, or a divergence (in the torques, the physics or the state)
            state = traj.state[traj.n - 1]
            if np.all(np.isfinite(state)):
                self._obs = self.encode(state, traj.reference[traj.n - 1])
            return self._finish(-self.weights.fall, terminated=True)
        self._obs = self.encode(meas, traj.reference[k], self._obs)
        reward = self.weights.step_reward(traj.state[k], traj.reference[k], traj.u[k - 1],
                                          ep.scenario.success.fall_angle, self.limit,
                                          traj.u[k - 2] if k > 1 else None)
        return self._stepped(cmd, k, reward)

    def _stepped(self, cmd: np.ndarray, k: int, reward: float) -> tuple[np.ndarray, float, bool, bool, dict]:
        if k == self._episode.n_ctrl:  # the last sample: the command is held there, nothing more is simulated
            self._episode.act(cmd)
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
        """Metrics and verdict of the episode so far (the episode's scenario's success criteria)."""
        return evaluate(self._episode.scenario, self.trajectory())

    def render(self) -> np.ndarray | None:
        """The robot at the current sample, (height, width, 3) uint8 (``render_mode="rgb_array"``,
        which is offered only where MuJoCo renders offscreen: ``MUJOCO_GL=egl`` or ``osmesa``)."""
        if self._renderer is None or self._episode is None:
            return None
        traj = self._episode.traj
        return self._renderer.frame(traj.model, traj.qpos[traj.n - 1])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        super().close()
