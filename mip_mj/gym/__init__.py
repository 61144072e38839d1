"""The testbed as a Gymnasium environment: importing this module registers ``MipMj-v0``.

    import gymnasium as gym
    import mip_mj.gym                       # or gym.make("mip_mj.gym:MipMj-v0", ...)
    env = gym.make("MipMj-v0", scenario="disturbance", overrides=["sim.duration=6"])
    policy = mip_mj.gym.controller_policy("h2smc", env)

(Gymnasium ≥ 1.0 has no plug-in entry points for environments, so registration happens on
import.) See :class:`~mip_mj.gym.env.MipMjEnv` for the spaces, the reward and ``info``.
"""

from __future__ import annotations

import gymnasium

from mip_mj.gym.adapter import ControllerPolicy, controller_policy
from mip_mj.gym.env import MipMjEnv
from mip_mj.gym.reward import RewardWeights

ENV_ID = "MipMj-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="mip_mj.gym.env:MipMjEnv")

__all__ = ["ENV_ID", "ControllerPolicy", "MipMjEnv", "RewardWeights", "controller_policy"]
