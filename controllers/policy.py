"""A saved learned policy as a controller (``controller.name: policy``), and the
observation layout that the Gymnasium environment (``mip_mj.gym``) gives a policy.

A policy sees what a controller sees at each control step: the measured paper state
``x`` (eq. 13, with the scenario's sensor noise) followed by the reference state ``r``,
12 float64 values (:data:`OBSERVATION_NAMES`). It returns the wheel torques [T1, T2] in
N·m. Because the layout is defined once here, a policy trained on ``MipMj-v0`` runs in
``mip_mj.run``, a sweep or the worst-case search exactly as it acted in training.

Loading a policy needs stable-baselines3 (and torch): ``pip install 'mip-mj[rl]'``;
they are imported only when a policy controller is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.controllers.base import Controller, register
from mip_mj.robot.state import STATE_NAMES  # numpy only: no MuJoCo here either

#: The observation vector: the measured state, then the reference (SI units, rad).
OBSERVATION_NAMES = (*STATE_NAMES, *(f"{n}_ref" for n in STATE_NAMES))

#: stable-baselines3 algorithms whose saved .zip a policy controller can load.
ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")


def observation(x: np.ndarray, r: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The observation (12,) float64: measured state ``x`` (6,) then reference ``r`` (6,)."""
    out = np.empty(12) if out is None else out
    out[:6] = x
    out[6:] = r
    return out


def load_policy(path: str, algorithm: str = "PPO") -> Any:
    """A stable-baselines3 model saved with ``model.save(path)``; ValueError (one line)
    when the file or the library is missing or the file is not such a model."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"params.algorithm: {algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    if not path:
        raise ValueError("params.path: the saved policy (.zip) is required")
    if not Path(path).is_file():
        raise ValueError(f"params.path: {path}: no such file")
    try:
        import stable_baselines3
    except ImportError:
        raise ValueError("a policy controller needs stable-baselines3 and torch: pip install 'mip-mj[rl]'") from None
    try:
        return getattr(stable_baselines3, algorithm).load(path, device="cpu")
    except Exception as e:  # a zip of another kind, a truncated file, a pickle of another version
        raise ValueError(f"params.path: {path}: cannot load a {algorithm} policy: {type(e).__name__}: {e}") from None


@register("policy")
class PolicyController(Controller):
    """A learned policy saved by stable-baselines3 (``path``: its .zip, relative to the
    working folder; ``algorithm``: the class that saved it), acting on
    :func:`observation`. ``deterministic``: the policy's mean action (no exploration noise).
    It is not designed from (A, B): it is what it learned, on whatever it was trained on."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, path: str = "", algorithm: str = "PPO",
                 deterministic: bool = True) -> None:
        super().__init__(A, B, dt)
        self.model = load_policy(path, algorithm)
        shape = getattr(self.model.observation_space, "shape", None)
        if shape != (len(OBSERVATION_NAMES),):
            raise ValueError(f"params.path: {path}: the policy observes shape {shape}, "
                             f"not the {len(OBSERVATION_NAMES)} values of mip_mj.gym's observation")
        self.deterministic = deterministic
        self._obs = np.empty(len(OBSERVATION_NAMES))

    def __call__(self, t: float, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(observation(x, r, self._obs), deterministic=self.deterministic)
        return np.asarray(action, dtype=float).reshape(2)
