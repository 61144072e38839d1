"""controller.name: policy with a numpy MLP (.npz): the shipped policy loads, acts and balances;
an exported PPO policy acts as stable-baselines3's own; its small-signal law is its Jacobian."""

import json

import gymnasium as gym
import numpy as np
import pytest

import mip_mj.gym  # noqa: F401
from mip_mj import scenario as scenario_mod
from mip_mj.analysis.stability import law_of
from mip_mj.controllers.policy import ERROR_SCALE, SHIPPED_POLICY, Mlp, scaled_observation
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller


def random_mlp(seed=0, torque_limit=2.5, control_period=0.01, skip=False):
    rng = np.random.default_rng(seed)
    shapes = [(16, 8), (16, 16), (2, 18 if skip else 16)]
    return Mlp([(rng.normal(0, 0.5, s), rng.normal(0, 0.1, s[0])) for s in shapes], torque_limit, control_period,
               skip)


def policy_scenario(path, *more):
    return scenario_mod.load("learned", [f"controller.params={{path: {path}}}", *more])


def test_an_mlp_survives_its_file_and_bad_files_are_refused(tmp_path):
    for skip in (False, True):
        mlp = random_mlp(skip=skip)
        mlp.save(tmp_path / "p.npz")
        back = Mlp.load(tmp_path / "p.npz")
        z = np.linspace(-1, 1, 8)
        assert np.array_equal(back.mean(z), mlp.mean(z)) and back.control_period == 0.01 and back.skip == skip
    np.savez(tmp_path / "bad.npz", W0=np.zeros((2, 3)))
    for bad, why in ((tmp_path / "none.npz", "not a policy"), (tmp_path / "bad.npz", "not a policy")):
        with pytest.raises(ValueError, match=why):
            make_controller(policy_scenario(bad))
    with pytest.raises(ValueError, match=r"control period of 0\.01 s, not 0\.001 s"):
        make_controller(policy_scenario(tmp_path / "p.npz", "sim.control_period=0.001"))
    with pytest.raises(ValueError, match="do not map 8 inputs"):
        Mlp([(np.zeros((4, 6)), np.zeros(4)), (np.zeros((2, 4)), np.zeros(2))], 2.5, 0.01)


def test_the_controller_feeds_back_its_previous_action_and_resets_it(tmp_path):
    random_mlp().save(tmp_path / "p.npz")
    ctrl = make_controller(policy_scenario(tmp_path / "p.npz"))
    x, r = np.array([0.1, 0, 0.05, 0, 0.02, 0.1]), np.zeros(6)
    mlp = ctrl.mlp
    first = np.clip(mlp.mean(scaled_observation(x, r, np.zeros(2))), -1, 1)
    second = np.clip(mlp.mean(scaled_observation(x, r, first)), -1, 1)
    assert np.array_equal(ctrl(0.0, x, r), first * 2.5) and np.array_equal(ctrl(0.01, x, r), second * 2.5)
    ctrl.reset()
    assert np.array_equal(ctrl(0.0, x, r), first * 2.5)


@pytest.mark.parametrize("skip", [False, True])
def test_the_small_signal_law_is_the_policy_linearised_at_its_rest_point(tmp_path, skip):
    random_mlp(5, skip=skip).save(tmp_path / "p.npz")
    ctrl = make_controller(policy_scenario(tmp_path / "p.npz"))
    z_star = ctrl.mlp.rest_error()
    assert np.allclose(ctrl.mlp.mean(z_star), 0, atol=1e-12) and z_star[[1, 3, 4, 5, 6, 7]].tolist() == [0] * 6
    law = law_of(ctrl)
    e_star, h = z_star[:6] * ERROR_SCALE, 1e-6
    for j in range(6):  # central differences of the torque in the error, with no previous torque
        d = np.zeros(6)
        d[j] = h
        du = (ctrl.mlp.mean(np.r_[(e_star + d) / ERROR_SCALE, 0, 0])
              - ctrl.mlp.mean(np.r_[(e_star - d) / ERROR_SCALE, 0, 0])) * 2.5 / (2 * h)
        assert np.allclose(-law.K[:, j], du, rtol=1e-5, atol=1e-7)
    assert np.array_equal(law.G, -law.K) and np.array_equal(law.F, -law.K_z) and law.K_z.shape == (2, 2)
    z = np.r_[z_star[:6], 1e-6, -1e-6]  # and in the previous torque (N·m), through its scaling
    dz = (ctrl.mlp.mean(z) - ctrl.mlp.mean(np.r_[z_star[:6], -1e-6, 1e-6])) / 2e-6
    assert np.allclose(-law.K_z @ [1, -1], dz, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("skip", [False, True])
def test_an_exported_ppo_policy_acts_as_stable_baselines3_predicts(tmp_path, skip):
    sb3 = pytest.importorskip("stable_baselines3")
    from mip_mj.gym.sb3 import SkipPolicy, mlp_of

    env = gym.make("MipMj-v1")
    model = sb3.PPO(SkipPolicy if skip else "MlpPolicy", env, seed=1, device="cpu",
                    policy_kwargs={"net_arch": [16, 16]})
    mlp = mlp_of(model, 2.5, 0.01)
    assert mlp.skip == skip
    obs = np.random.default_rng(2).uniform(-3, 3, (50, 8))
    theirs = model.predict(obs.astype(np.float32), deterministic=True)[0]
    assert np.allclose(np.clip([mlp.mean(o) for o in obs], -1, 1), theirs, atol=1e-6)


@pytest.mark.skipif(not SHIPPED_POLICY.is_file(), reason="no shipped policy in this checkout")
@pytest.mark.parametrize("path", [SHIPPED_POLICY, SHIPPED_POLICY.with_name("ppo_policy_nominal.npz")],
                         ids=["randomized", "nominal"])
def test_the_shipped_policies_load_act_and_balance_a_nominal_robot(path):
    record = json.loads(path.with_suffix(".json").read_text())
    assert {"command", "seed", "timesteps", "train_wall_s", "sweep"} <= set(record)
    assert path.stat().st_size < 100_000
    sc = scenario_mod.load("nominal", ["controller.name=policy", f"controller.params={{path: {path}}}",
                                       "sim.control_period=0.01", "sim.duration=4.0"])
    ctrl = make_controller(sc)
    assert ctrl.mlp.control_period == 0.01 and np.all(np.isfinite(ctrl(0.0, np.full(6, 0.01), np.zeros(6))))
    traj = simulate(sc)
    assert traj.status != "fallen" and traj.n == 401  # held for the whole 4 s from nominal.yaml's 5° tilt
    assert np.abs(traj.state[-50:, 4]).max() < 0.01 and np.abs(traj.state[-1, 0]) < 0.2
