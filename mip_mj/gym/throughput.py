"""Steps per second of MipMj-v1 four ways, on the same robots and actions: the batched env
(:class:`~mip_mj.gym.batched.BatchedMipMjEnv`, N robots in one compiled call), Gymnasium's
``SyncVectorEnv`` and ``AsyncVectorEnv`` of the single env, and bare physics (``mj_step``
alone, ``ratio`` steps per control period in one C call, MuJoCo's profiling timers off as the
batched env has them: the floor any env pays).

    from mip_mj.gym.throughput import throughput
    throughput(num_envs=16, steps=300)   # {"batched": …, "sync": …, "async": …, "bare": …} steps/s

A "step" is one robot advanced one control period (10 ms at 100 Hz, 10 physics steps). Every
robot gets the same balancing action, ``lqr_delay``'s gain on the observation (one numpy product
for all N, whichever way they are stepped), so episodes last; resets count where they happen.
For ``python -m mip_mj.bench``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import gymnasium as gym
import mujoco
import numpy as np

from mip_mj.controllers.policy import ERROR_SCALE
from mip_mj.gym.adapter import controller_policy
from mip_mj.gym.batched import BatchedMipMjEnv
from mip_mj.gym.scaled import ScaledMipMjEnv
from mip_mj.sim import native


def _gain(env: ScaledMipMjEnv) -> np.ndarray:
    """``lqr_delay``'s gain (designed for the env's scenario) in MipMj-v1's units: action per
    scaled error, (2, 6)."""
    K = controller_policy("lqr_delay", env).controller.small_signal().K
    return -K * ERROR_SCALE / env.limit


def _policy(gain: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    return lambda obs: (obs[..., :6] @ gain.T).astype(np.float32)


def _rate(vec: gym.vector.VectorEnv, act: Callable, n: int, steps: int, seed: int) -> float:
    try:
        obs, _ = vec.reset(seed=seed)
        for _ in range(2):  # warm: compilation, worker start, the single env's compiled step (its 2nd step)
            obs, *_ = vec.step(act(obs))
        t0 = time.perf_counter()
        for _ in range(steps):
            obs, *_ = vec.step(act(obs))
        return n * steps / (time.perf_counter() - t0)
    finally:
        vec.close()


def _bare(env: ScaledMipMjEnv, n: int, steps: int, seed: int) -> float:
    env.reset(seed=seed)
    ep = env._episode
    ratio = round(env.scenario.sim.control_period / env.scenario.sim.timestep)
    with native.timers_off():  # as the batched env steps (mip_mj.sim.native)
        t0 = time.perf_counter()
        mujoco.mj_step(ep.model, ep.data, n * steps * ratio)
        return n * steps / (time.perf_counter() - t0)


def throughput(num_envs: int = 16, steps: int = 300, scenario: str = "learned",
               overrides: Sequence[str] = ("disturbances=[]",), seed: int = 0,
               modes: Sequence[str] = ("batched", "sync", "async", "bare")) -> dict[str, float]:
    """Robot-steps per second of each of ``modes`` for ``num_envs`` robots over ``steps``
    vector steps (wall clock; ``bare``: one robot's ``mj_step`` for the same physics)."""
    ov = list(overrides)
    single = ScaledMipMjEnv(scenario, ov)
    act = _policy(_gain(single))
    makers: dict[str, Callable[[], float]] = {
        "batched": lambda: _rate(BatchedMipMjEnv(num_envs, scenario, ov), act, num_envs, steps, seed),
        "sync": lambda: _rate(gym.vector.SyncVectorEnv([lambda: ScaledMipMjEnv(scenario, ov)] * num_envs),
                              act, num_envs, steps, seed),
        "async": lambda: _rate(gym.vector.AsyncVectorEnv([lambda: ScaledMipMjEnv(scenario, ov)] * num_envs),
                               act, num_envs, steps, seed),
        "bare": lambda: _bare(single, num_envs, steps, seed),
    }
    unknown = set(modes) - set(makers)
    if unknown:
        raise ValueError(f"unknown modes {sorted(unknown)} (known: {list(makers)})")
    return {mode: makers[mode]() for mode in modes}
