"""The single env's compiled step (mip_mj.gym.fast) against the Python stepper it replaces:
the same observations, rewards, ends, infos and trajectories, bit for bit, wherever an
episode goes (noise, delay, every tabulated disturbance, falls, bad torques, divergence)."""

import copy
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import mip_mj.gym  # noqa: F401
from mip_mj.gym import Randomization, controller_policy
from mip_mj.gym.compiled import cost, cost_jit
from mip_mj.gym.reward import V1_REWARD
from mip_mj.sim.compiled_loop import PYTHON_LOOP_ENV
from mip_mj.sim.trajectory import ARRAY_FIELDS

NOISY = "sensor_noise.std={phi: 0.001, phi_dot: 0.01, x: 0.002}"
DISTURBANCES = ("disturbances=[{target: wheel_torque, shape: noise, magnitude: 0.05, start: 0.2, duration: 0.5}, "
                "{target: body_torque, axis: yaw, shape: pulse, magnitude: 0.02, start: 0.3, duration: 0.4}, "
                "{target: wheel_torque, shape: impulse, magnitude: 0.001, start: 0.0}]")
#: Each case: env id, scenario, overrides, the actions ("policy": the scenario's controller; or
#: {step: torques} held from that step on), and how the episode ends (its status; "ok": at its end).
CASES = {
    "pulse, noise, ±25 %": ("MipMj-v0", "robustness", ["sim.duration=1.5", "disturbances.0.start=0.5", NOISY],
                            "policy", "ok"),
    "delay 2, noise disturbance, yaw pulse, impulse": (
        "MipMj-v0", "disturbance", ["sim.duration=1.2", "sim.control_delay=2", DISTURBANCES], "policy", "ok"),
    "100 Hz, a step from 0": ("MipMj-v0", "disturbance", [
        "sim.control_period=0.01", "sim.duration=2.0", NOISY, "controller.name=lqr_delay", "controller.params={}",
        "disturbances=[{target: wheel_torque, shape: step, magnitude: 0.05, start: 0.0}]"], "policy", "ok"),
    "fall": ("MipMj-v0", "nominal", ["sim.duration=3.0"], {0: (0.0, 0.0)}, "fallen"),
    "NaN torque": ("MipMj-v0", "nominal", ["sim.duration=1.0"], {0: (0.1, 0.0), 40: (math.nan, 0.0)}, "error"),
    "torque past 1e10 N·m": ("MipMj-v0", "nominal", ["sim.duration=1.0", "actuator.torque_limit=1e12"],
                             {0: (0.1, 0.0), 30: (2e10, 0.0)}, "diverged"),
    "MuJoCo resets": ("MipMj-v0", "nominal", ["sim.duration=0.5", "actuator.torque_limit=1e9"],
                      {0: (0.0, 0.0), 3: (1e9, -1e9)}, "diverged"),
    "v1 randomized, noise": ("MipMj-v1", "learned", ["sim.duration=1.0", "disturbances=[]", NOISY], "policy", "ok"),
    "v1 at 1 kHz, disturbances": ("MipMj-v1", "disturbance", ["sim.duration=1.0", DISTURBANCES], "policy", "ok"),
}


def rollout(env_id, scenario, overrides, action, seed=3, **kw):
    env = gym.make(env_id, scenario=scenario, overrides=overrides, **kw)
    policy = controller_policy(None, env) if action == "policy" else None
    obs, info = env.reset(seed=seed)
    steps, a = [(obs, info)], np.zeros(2)
    for i in range(100_000):
        if policy is not None:
            a = policy(obs)
        else:
            a = np.array(action.get(i, a), dtype=np.float64)
        obs, *rest = env.step(a.astype(env.action_space.dtype))
        steps.append((obs, *rest))
        if rest[1] or rest[2]:
            break
    return env.unwrapped, steps


def same(a, b) -> bool:
    """Equal, NaN equal to NaN, recursively (dicts, lists, arrays, floats)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray | float):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return a == b and type(a) is type(b)


@pytest.mark.parametrize("case", CASES)
def test_the_compiled_step_is_the_python_stepper_bit_for_bit(case, monkeypatch):
    env_id, scenario, overrides, action, status = CASES[case]
    kw = {"randomize": Randomization(start=(0.2, 0.6))} if scenario == "learned" else {}
    fast, ours = rollout(env_id, scenario, overrides, action, **kw)
    assert fast._compiled is not None  # the compiled step ran
    monkeypatch.setenv(PYTHON_LOOP_ENV, "1")
    slow, theirs = rollout(env_id, scenario, overrides, action, **kw)
    assert slow._compiled is None and ours[-1][-1]["status"] == status
    assert len(ours) == len(theirs) > 3
    for i, (x, y) in enumerate(zip(ours, theirs, strict=True)):
        assert same(list(x), list(y)), (case, i)
    a, b = fast.trajectory(), slow.trajectory()
    assert (a.n, a.status, a.reason) == (b.n, b.status, b.reason)
    for name in ARRAY_FIELDS:
        assert same(getattr(a, name), getattr(b, name)), name


def test_the_compiled_cost_is_the_numpy_reward_bit_for_bit():
    rng = np.random.default_rng(0)
    w = V1_REWARD.vector()
    args = rng.normal(0.0, [0.3, 1.0, 0.5, 2.0, 0.4, 2.0, 1.0, 1.0, 0.2, 0.2], (2000, 10))
    compiled = np.array([cost_jit(w, *row, 6.25) for row in args])
    assert np.array_equal(cost(w, *args.T, 6.25), compiled)


def test_a_copy_mid_episode_steps_on_as_the_original_does():
    env = gym.make("MipMj-v0", scenario="robustness", overrides=[
        "sim.duration=1.0", "disturbances.0.start=0.05", "disturbances.0.duration=0.1",
        "disturbances.0.magnitude=0.05", "initial.phi=0", NOISY]).unwrapped
    env.reset(seed=2)
    for _ in range(40):
        env.step(np.array([0.01, 0.0]))
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    before = {name: getattr(env._episode.traj, name).copy() for name in ARRAY_FIELDS}
    steps = [[e.step(np.array([0.02, 0.01])) for _ in range(150)] for e in copies]
    for name, array in before.items():  # the copies wrote into their own arrays only
        assert same(getattr(env._episode.traj, name), array), name
    ours = [env.step(np.array([0.02, 0.01])) for _ in range(150)]
    for theirs in steps:
        assert same([list(s) for s in ours], [list(s) for s in theirs])


def test_the_bench_figure_measures_each_way():
    from mip_mj.bench.gym_step import env_step_1khz, env_step_line

    r = env_step_1khz(steps=20, repeat=1)
    assert set(r) == {"make", "unwrapped", "python_stepper"}
    assert all(v["us_per_step"] > 0 and v["ratio_to_bare"] > 0 for v in r.values())
    assert env_step_line(r).startswith("env.step at 1 kHz") and "× a bare mj_step of the same model" in env_step_line(r)
    with pytest.raises(ValueError, match="at most 4000"):
        env_step_1khz(steps=5000)
