"""The environment's reward: stay upright, track the reference, spend little torque.

Per control step, on the true state at the step's end (sample k + 1) and the torques
applied during it:

    r = alive − upright·(φ/φ_fall)² − position·(x − x_ref)² − heading·(ψ − ψ_ref)²
        − effort·((T1² + T2²) / T_max²)

and ``r = −fall`` for a step that ends the episode by a fall or a divergence.
φ_fall is the scenario's ``success.fall_angle`` (rad), T_max its torque limit (N·m);
x in m, ψ in rad, so ``position`` is per m² and ``heading`` per rad².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RewardWeights:
    """The weights of the reward terms (dimensionless per step unless stated)."""

    alive: float = 1.0  # for each step that ends upright
    upright: float = 1.0  # × (φ/φ_fall)²
    position: float = 1.0  # × (x − x_ref)², per m²
    heading: float = 0.1  # × (ψ − ψ_ref)², per rad²
    effort: float = 0.01  # × (T1² + T2²)/T_max²
    fall: float = 100.0  # penalty for the step that ends in a fall or a divergence

    def step_reward(self, state: np.ndarray, reference: np.ndarray, torque: np.ndarray,
                    fall_angle: float, torque_limit: float) -> float:
        """The reward of one step that ends upright (state, reference: eq. 13's order)."""
        ex, epsi = float(state[0] - reference[0]), float(state[2] - reference[2])
        tilt = float(state[4]) / fall_angle
        effort = (float(torque[0]) ** 2 + float(torque[1]) ** 2) / torque_limit**2
        return (self.alive - self.upright * tilt * tilt - self.position * ex * ex - self.heading * epsi * epsi
                - self.effort * effort)
