"""MipMj-v1: Gymnasium's conventions (spaces, scaling, time limit, check_env), the domain
randomization, and controllers driven through it."""


import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_offscreen
from gymnasium.utils.env_checker import check_env

import mip_mj.gym  # noqa: F401
from mip_mj.controllers.policy import ERROR_SCALE, OBS_BOUND
from mip_mj.gym import Randomization, controller_policy
from mip_mj.gym.render import unavailable
from mip_mj.robot.state import STATE_NAMES

SHORT = ["sim.duration=0.6", "disturbances.0.start=0.3"]


def test_registered_with_normalized_spaces_and_a_time_limit():
    env = gym.make("MipMj-v1")
    assert env.spec.max_episode_steps == 1200 == round(12.0 / env.unwrapped.scenario.sim.control_period)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.observation_space == gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (8,), np.float64)
    assert gym.make("MipMj-v0").spec.max_episode_steps is None  # v0 unchanged: the scenario's length
    assert gym.make("MipMj-v0").action_space.high.tolist() == [2.5, 2.5]


def test_check_env_passes_headless_with_no_warning():
    env = gym.make("MipMj-v1", overrides=SHORT).unwrapped
    why = unavailable()
    assert (env.metadata["render_modes"] == []) == (why is not None)  # a render mode only where it renders
    if why is not None:
        assert "MUJOCO_GL" in env.metadata["render_unavailable"]
        with pytest.raises(RuntimeError, match="cannot render offscreen"):
            gym.make("MipMj-v1", overrides=SHORT, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the spaces are what the checker recommends
        check_env(env)


CHECK = """
import sys, warnings
import gymnasium as gym, mip_mj.gym
from gymnasium.utils.env_checker import check_env
from mip_mj.gym.render import unavailable
if unavailable() is not None:
    sys.exit(77)
env = gym.make("MipMj-v1", overrides=["sim.duration=0.3", "disturbances=[]"])
assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
with warnings.catch_warnings():
    warnings.simplefilter("error")
    check_env(env.unwrapped)  # its render check makes an rgb_array env and renders it
"""


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_check_env_renders_where_an_offscreen_backend_exists(backend):
    run_offscreen(CHECK, backend, timeout=300)


def test_the_action_is_scaled_to_the_torque_limit_and_saturates_there():
    env = gym.make("MipMj-v1", overrides=["sim.duration=1.0", "disturbances=[]"])
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.4, -0.2], dtype=np.float32))
    assert info["torque"] == pytest.approx([1.0, -0.5])  # × 2.5 N·m
    _, _, _, _, info = env.step(np.array([3.0, -1.0], dtype=np.float32))
    assert info["torque"].tolist() == [2.5, -2.5]


def test_the_observation_is_the_scaled_error_then_the_previous_action():
    overrides = ["sim.duration=1.0", "disturbances=[]", "reference.x={value: 0.3, start: 0.0}", "initial.phi=0.05"]
    env = gym.make("MipMj-v1", overrides=overrides)
    obs, info = env.reset(seed=0)
    assert obs[4] == pytest.approx(0.05 / ERROR_SCALE[4]) and obs[6:].tolist() == [0.0, 0.0]
    assert obs[0] == pytest.approx(-0.3 / ERROR_SCALE[0])
    action = np.array([0.01, -0.02], dtype=np.float32)
    obs, *_, info = env.step(action)
    assert obs[:6] == pytest.approx((info["state"] - [0.3, 0, 0, 0, 0, 0]) / ERROR_SCALE)
    assert obs[6:].tolist() == action.astype(np.float64).tolist()
    assert env.unwrapped.error_of(obs) == pytest.approx(info["state"] - [0.3, 0, 0, 0, 0, 0])


def test_randomization_is_a_function_of_the_seed_within_its_ranges():
    rz = Randomization()
    base = gym.make("MipMj-v1").unwrapped.scenario
    a, b = rz.scenario(base, 5), rz.scenario(base, 6)
    assert a == rz.scenario(base, 5) and a != b
    draws = [rz.scenario(base, s) for s in range(200)]
    for sc in draws:
        for name in STATE_NAMES:
            assert abs(getattr(sc.initial, name)) <= rz.initial[name]
        for d in sc.disturbances:
            assert abs(d.magnitude) <= rz.magnitude and rz.start[0] <= d.start <= rz.start[1]
    signs = {np.sign(sc.disturbances[0].magnitude) for sc in draws if sc.disturbances}
    assert signs == {-1.0, 1.0} and 0.7 < sum(bool(sc.disturbances) for sc in draws) / 200 < 0.9
    env = gym.make("MipMj-v1", randomize=rz)
    _, info = env.reset(seed=5)
    assert env.unwrapped._episode.scenario == a and info["params"] != env.reset(seed=6)[1]["params"]
    with pytest.raises(ValueError, match="unknown states"):
        Randomization(initial={"theta": 1.0})


def test_a_controller_acts_the_same_through_v1_as_through_v0():
    overrides = ["sim.control_period=0.01", "sim.duration=3.0", "disturbances.0.start=1.0",
                 "disturbances.0.magnitude=0.2", "initial.phi=0.05"]
    runs = []
    for env_id in ("MipMj-v0", "MipMj-v1"):
        env = gym.make(env_id, scenario="robustness", overrides=overrides)
        policy = controller_policy("lqr_delay", env)
        obs, _ = env.reset(seed=4)
        policy.reset()
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                break
        runs.append(env.unwrapped.trajectory())
    v0, v1 = runs
    assert v0.n == v1.n == 301 and v0.status == v1.status
    assert np.allclose(v0.u, v1.u, rtol=0, atol=1e-12) and np.allclose(v0.state, v1.state, rtol=0, atol=1e-10)
    assert np.abs(v0.u).max() > 0.05  # it did act
