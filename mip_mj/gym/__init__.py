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

from mip_mj import lazy_exports

ENV_ID = "MipMj-v0"

if ENV_ID not in gymnasium.registry:  # by name: gym.make imports the environment's module
    gymnasium.register(id=ENV_ID, entry_point="mip_mj.gym.env:MipMjEnv")

__getattr__, __dir__ = lazy_exports(__name__, {
    "adapter": ("ControllerPolicy", "controller_policy"),
    "env": ("MipMjEnv",),
    "reward": ("RewardWeights",),
})
