"""mip_mj.gym: MipMj-v0 against Gymnasium's checker and against mip_mj.run itself."""


import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_offscreen
from gymnasium.utils.env_checker import check_env

import mip_mj.gym
from mip_mj import run
from mip_mj import scenario as scenario_mod
from mip_mj.gym import RewardWeights, controller_policy
from mip_mj.gym.render import unavailable
from mip_mj.logs import npz
from mip_mj.scenario.draws import episode_params
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import ARRAY_FIELDS
from mip_mj.verdict.outcome import evaluate

#: robustness.yaml (±25 % draw, 1 N·m matched pulse) shortened, with sensor noise on φ and φ̇.
SHORT = ["sim.duration=3.0", "disturbances.0.start=1.0", "sensor_noise.std={phi: 0.001, phi_dot: 0.01}"]


def make(scenario="robustness", overrides=SHORT, **kw):
    return gym.make("MipMj-v0", scenario=scenario, overrides=overrides, **kw)


def rollout(env, policy, seed):
    obs, info = env.reset(seed=seed)
    policy.reset()
    steps = [(obs, info)]
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        steps.append((obs, info))
        if terminated or truncated:
            return steps, terminated, truncated


def test_check_env_passes():
    env = make(overrides=["sim.duration=0.6", "disturbances.0.start=0.3", SHORT[2]]).unwrapped
    with warnings.catch_warnings():  # v0: unbounded observations and a torque-scaled action Box are intended
        warnings.filterwarnings("ignore", message=".*(infinity|normalized).*")
        check_env(env)  # its render check runs where MuJoCo renders offscreen (tests/test_gym_v1.py)


def test_h2smc_through_the_env_is_bit_identical_to_mip_mj_run(tmp_path):
    env = make()
    policy = controller_policy("h2smc", env)
    steps, terminated, truncated = rollout(env, policy, seed=7)
    assert truncated and not terminated
    ours = env.unwrapped.trajectory()
    sc_path = str(scenario_mod.locate("robustness"))
    argv = [sc_path, "--seed", "7", "--npz", "--no-mcap", "--no-rerun", "--out", str(tmp_path)]
    for s in SHORT:
        argv += ["--set", s]
    rc = run.main(argv)
    assert rc in (0, 1)
    theirs, meta = npz.read(next(tmp_path.glob("*.npz")))
    assert ours.n == theirs.n == 3001 == len(steps)
    for name in ARRAY_FIELDS:
        if name in ("signals", "u_cmd"):
            continue
        assert np.array_equal(getattr(ours, name), getattr(theirs, name)), name
    # the command at the last sample is never applied; the env holds the last one there
    assert np.array_equal(ours.u_cmd[:-1], theirs.u_cmd[:-1])
    assert np.array_equal(ours.u_cmd[-1], ours.u_cmd[-2])
    assert ours.params.as_dict() == theirs.params.as_dict() and meta["run"]["seed"] == 7
    assert steps[0][1]["params"] == meta["params"]
    assert steps[-1][1]["outcome"]["success"] == (rc == 0) and np.any(ours.measured != ours.state)  # noise on
    assert steps[-1][1]["outcome"]["metrics"] == pytest.approx(
        evaluate(env.unwrapped.scenario, theirs).metrics)


def test_reset_draws_the_robot_from_the_seed_as_a_run_does():
    env = make()
    sc = env.unwrapped.scenario
    _, a = env.reset(seed=11)
    _, b = env.reset(seed=12)
    assert a["params"] == episode_params(sc, 11).as_dict() != b["params"]
    _, c = env.reset()  # no seed: drawn from the env's generator, and recorded
    assert c["params"] == episode_params(sc, c["seed"]).as_dict()


def test_a_fall_terminates_with_the_fall_penalty_and_a_failed_verdict():
    env = make("nominal", ["sim.duration=5.0"], reward={"fall": 7.0})
    env.reset(seed=0)
    zero = np.zeros(2)
    while True:
        _, reward, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            break
    assert terminated and not truncated and reward == -7.0
    assert info["status"] == "fallen" and not info["outcome"]["success"]
    assert abs(info["state"][4]) > env.unwrapped.scenario.success.fall_angle and info["t"] < 5.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(zero)


def test_a_non_finite_torque_terminates_as_a_controller_error():
    env = make("nominal", ["sim.duration=1.0"])
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.array([np.nan, 0.0]))
    assert terminated and info["status"] == "error"  # a NaN action is the policy's fault, not MuJoCo's


def test_reward_terms_follow_their_weights():
    only_effort = RewardWeights(alive=0, upright=0, position=0, heading=0, effort=1.0)
    env = make("nominal", ["sim.duration=1.0"], reward=only_effort)
    env.reset(seed=0)
    _, reward, *_ = env.step(np.array([1.0, -0.5]))
    assert reward == pytest.approx(-(1.0 + 0.25) / 2.5**2)
    _, reward, *_ = env.step(np.array([9.0, 0.0]))  # saturated at the 2.5 N·m limit: what acted counts
    assert reward == pytest.approx(-1.0)
    weights = RewardWeights(alive=0.5, effort=0, heading=0, position=2.0)
    env = make("nominal", ["sim.duration=1.0", "reference.x={value: 0.3, start: 0.0}"], reward=weights)
    env.reset(seed=0)
    obs, reward, *_, info = env.step(np.zeros(2))
    x, phi, fall = info["state"][0], info["state"][4], env.unwrapped.scenario.success.fall_angle
    assert obs[6] == 0.3 and abs(x) < 1e-3
    assert reward == pytest.approx(0.5 - (phi / fall) ** 2 - 2.0 * (x - 0.3) ** 2)


def test_truncated_exactly_at_the_duration():
    env = make("nominal", ["sim.duration=0.05", "sim.control_period=0.01"])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.dtype == np.float64
    assert env.action_space.high.tolist() == [2.5, 2.5]
    policy = controller_policy(None, env)  # the scenario's own controller
    flags = []
    for _ in range(5):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        flags.append((terminated, truncated))
    assert flags == [(False, False)] * 4 + [(False, True)] and info["t"] == pytest.approx(0.05)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs_step_each_env_as_its_seed_says(mode):
    kwargs = {"scenario": "robustness", "overrides": ["sim.duration=0.3", "disturbances.0.start=0.01"]}
    vec = gym.make_vec("MipMj-v0", num_envs=2, vectorization_mode=mode, **kwargs)
    single = gym.make("MipMj-v0", **kwargs)
    try:
        obs, _ = vec.reset(seed=5)
        action = np.array([[0.1, 0.1], [-0.1, 0.2]])
        for _ in range(20):
            obs, reward, *_ = vec.step(action)
        for i in range(2):
            o, _ = single.reset(seed=5 + i)
            for _ in range(20):
                o, r, *_ = single.step(action[i])
            assert np.array_equal(obs[i], o) and reward[i] == r
    finally:
        vec.close()


def test_render_is_a_clear_error_where_mujoco_cannot_render():
    if unavailable() is None:
        pytest.skip("MuJoCo renders offscreen in this process (detected)")
    assert make("nominal", ["sim.duration=0.1"]).unwrapped.metadata["render_modes"] == []
    with pytest.raises(RuntimeError, match=r"cannot render offscreen.*MUJOCO_GL"):
        make("nominal", ["sim.duration=0.1"], render_mode="rgb_array")


RENDER = """
import sys
try:
    import mujoco  # MUJOCO_GL=osmesa without libOSMesa fails here already
    mujoco.GLContext(8, 8).make_current()
except Exception:
    sys.exit(77)  # no offscreen context with this backend here
import gymnasium as gym, numpy as np, mip_mj.gym
env = gym.make("MipMj-v0", scenario="nominal", overrides=["sim.duration=0.1"], render_mode="rgb_array",
               width=64, height=48)
env.reset(seed=0)
frame = env.render()
assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 5, (frame.shape, frame.std())
env.close()
"""


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_render_gives_frames_where_an_offscreen_backend_exists(backend):
    run_offscreen(RENDER, backend, timeout=120)


def test_policy_controller_is_registered_and_refuses_bad_input(tmp_path, capsys):
    assert "policy" in mip_mj.controllers.available()
    argv = ["disturbance", "--no-mcap", "--no-rerun", "--out", str(tmp_path), "--set", "controller.name=policy"]
    assert run.main([*argv, "--set", f"controller.params={{path: {tmp_path / 'none.zip'}}}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "params.path" in err and "no such file" in err
    assert run.main([*argv, "--set", "controller.params={path: x.zip, algorithm: DQN}"]) == 2
    assert "params.algorithm" in capsys.readouterr().err


def test_policy_controller_without_stable_baselines3_says_what_to_install(tmp_path, monkeypatch):
    path = tmp_path / "p.zip"
    path.write_bytes(b"PK")
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if not installed
    sc = scenario_mod.load("disturbance", ["controller.name=policy", f"controller.params={{path: {path}}}"])
    with pytest.raises(ValueError, match=r"pip install 'mip-mj\[rl\]'"):
        make_controller(sc)


def test_a_saved_policy_scores_in_a_run_exactly_as_it_acts_in_the_env(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    env = make(overrides=[*SHORT, "sim.control_period=0.01"])
    model = sb3.PPO("MlpPolicy", env, seed=0, device="cpu")  # untrained: what matters is that it is applied
    model.save(tmp_path / "p.zip")
    obs, _ = env.reset(seed=3)
    while True:
        obs, _, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
        if terminated or truncated:
            break
    ours = env.unwrapped.trajectory()
    sc = scenario_mod.load("robustness", [*SHORT, "sim.control_period=0.01", "seed=3", "controller.name=policy",
                                          f"controller.params={{path: {tmp_path / 'p.zip'}}}"])
    theirs = simulate(sc)
    assert ours.n == theirs.n > 10
    assert np.array_equal(ours.state, theirs.state) and np.array_equal(ours.u, theirs.u)
    assert np.array_equal(ours.u_cmd[:-1], theirs.u_cmd[:-1])
