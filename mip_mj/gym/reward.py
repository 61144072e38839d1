"""The environments' reward: stay upright, track the reference, spend little torque, and
(``MipMj-v1``) change it smoothly.

Per control step, on the true state at the step's end (sample k + 1), the torques T applied
during it and T⁻ those of the step before:

    c = upright·(φ/φ_fall)² + position·(x − x_ref)² + heading·(ψ − ψ_ref)²
        + velocity·ẋ² + pitch_rate·φ̇² + yaw_rate·ψ̇²
        + effort·((T1² + T2²) / T_max²) + smooth·(((T1 − T1⁻)² + (T2 − T2⁻)²) / T_max²)
    r = alive − c    (v0)    or    r = alive·exp(−c)    (``bounded``, v1)

and ``r = −fall`` for a step that ends the episode by a fall or a divergence. Bounded, a step
that ends upright is worth more than 0 however far the robot is from the reference, so that
falling never pays; for small c it is alive − alive·c.
φ_fall is the scenario's ``success.fall_angle`` (rad), T_max its torque limit (N·m); x in m,
ψ in rad, so ``position`` is per m², ``heading`` per rad², ``velocity`` per (m/s)²,
``pitch_rate`` and ``yaw_rate`` per (rad/s)².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mip_mj.gym.compiled import cost


@dataclass(frozen=True)
class RewardWeights:
    """The weights of the reward terms (dimensionless per step unless stated); the defaults
    are MipMj-v0's (:data:`V1_REWARD`: MipMj-v1's)."""

    alive: float = 1.0  # for each step that ends upright
    upright: float = 1.0  # × (φ/φ_fall)²
    position: float = 1.0  # × (x − x_ref)², per m²
    heading: float = 0.1  # × (ψ − ψ_ref)², per rad²
    effort: float = 0.01  # × (T1² + T2²)/T_max²
    fall: float = 100.0  # penalty for the step that ends in a fall or a divergence
    velocity: float = 0.0  # × ẋ², per (m/s)²
    pitch_rate: float = 0.0  # × φ̇², per (rad/s)²
    yaw_rate: float = 0.0  # × ψ̇², per (rad/s)²
    smooth: float = 0.0  # × |T − T⁻|²/T_max²
    bounded: bool = False  # alive·exp(−c) instead of alive − c

    def vector(self) -> np.ndarray:
        """The cost's weights in :func:`mip_mj.gym.compiled.cost`'s order: upright, position,
        heading, effort, velocity, pitch_rate, yaw_rate, smooth."""
        return np.array([self.upright, self.position, self.heading, self.effort, self.velocity, self.pitch_rate,
                         self.yaw_rate, self.smooth])

    def of_cost(self, c: float | np.ndarray) -> float | np.ndarray:
        """The reward of a step that ends upright with cost ``c``."""
        return self.alive * np.exp(-c) if self.bounded else self.alive - c

    def step_rewards(self, state: np.ndarray, reference: np.ndarray, torque: np.ndarray, fall_angle: float,
                     torque_limit: float, previous: np.ndarray) -> np.ndarray:
        """The rewards of steps that end upright, for states (…, 6) and references (…, 6) in
        eq. 13's order, torques (…, 2) and ``previous`` (…, 2), those of the step before (the
        torques themselves for a first step: no change). One formula, elementwise, for one
        robot (:meth:`step_reward`), for many (:class:`mip_mj.gym.batched.BatchedMipMjEnv`) and
        in the single env's compiled step (:func:`mip_mj.gym.compiled.cost`)."""
        s, ref, u, du = (np.asarray(a, dtype=np.float64) for a in (state, reference, torque, torque - previous))
        c = cost(self.vector(), s[..., 0] - ref[..., 0], s[..., 1], s[..., 2] - ref[..., 2], s[..., 3],
                 s[..., 4] / fall_angle, s[..., 5], u[..., 0], u[..., 1], du[..., 0], du[..., 1],
                 torque_limit * torque_limit)
        return self.of_cost(c)

    def step_reward(self, state: np.ndarray, reference: np.ndarray, torque: np.ndarray,
                    fall_angle: float, torque_limit: float, previous: np.ndarray | None = None) -> float:
        """The reward of one step that ends upright (``previous`` None: a first step)."""
        torque = np.asarray(torque, dtype=np.float64)
        return float(self.step_rewards(state, reference, torque, fall_angle, torque_limit,
                                       torque if previous is None else previous))


#: MipMj-v1's reward, bounded: c = 1 at the tilt bound (0.35 rad) or 0.35 m off, the torque's
#: change held down (the verdict's limit cycle is a torque oscillation); a fall costs 10 more
#: than the reward it ends (≤ 1/(1 − γ) = 100 at γ = 0.99).
V1_REWARD = RewardWeights(alive=1.0, upright=8.0, position=8.0, heading=2.0, effort=0.1, fall=10.0,
                          velocity=0.25, pitch_rate=0.01, yaw_rate=0.05, smooth=2.0, bounded=True)
