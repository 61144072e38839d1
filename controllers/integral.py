"""A delay-aware discrete LQR with integral action on the position and the heading
(``lqr_integral``), for a loop that must reject a sustained torque on the wheels.

Why: a matched torque d on the wheels has one equilibrium, the motors' torque −d with the body
upright (any other leaves a net torque that accelerates the robot). A static gain u = −K e makes
that torque only from a state offset, the position error x = d / K_x, metres for any gain that
holds the ±25 % box at 200 Hz with a period of delay: on the way there the robot leans past the
tilt bound or falls. Two integrators q = ∫ [x − x_ref, ψ − ψ_ref] dt give the controller a state
that holds the counter-torque with e = 0, so the pulse is rejected with the body near upright and
the robot back at its reference once it ends.

Designed on ξ_k = [e_k; u_{k−1}; …; u_{k−d}; q_k], q_{k+1} = q_k + T C e_k (C picks x and ψ),
with :class:`~controllers.robust.DelayLQR`'s exactly sampled cost on e and u, ``Q_i`` · T on q and,
optionally, ``R_rate`` on the command's change u_k − u_{k−1} (a command held one period is then
part of the controller's state even without delay); u_k = −K_a ξ_k from
scipy.linalg.solve_discrete_are.
"""

from __future__ import annotations

import numpy as np

from mip_mj import solvers
from mip_mj.controllers.base import DesignContext, SmallSignal, Weights, register
from mip_mj.controllers.h2 import PAPER_Q, _as_matrix
from mip_mj.controllers.lmi import delayed_cost
from mip_mj.controllers.robust import DELAY_LQR_R, RegisterLaw

#: The integrated errors: x − x_ref (m) and ψ − ψ_ref (rad), states 0 and 2 of eq. 13.
INTEGRATED = (0, 2)
#: Default weights on ∫(x − x_ref) and ∫(ψ − ψ_ref) (per s, on m·s and rad·s).
INTEGRAL_Q = (1.0, 0.1)


@register("lqr_integral")
class IntegralLQR(RegisterLaw):
    """u_k = −K e_k − K_z z_k, z = [register of the last d commands; q], q the integrated
    position and heading errors (m·s, rad·s). Q, R: as ``lqr_delay``'s by default (the paper's
    Q, 100 × its R); ``Q_i``: the weights on q (:data:`INTEGRAL_Q`)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights | None = None,
                 R: Weights | None = None, Q_i: Weights | None = None, R_rate: Weights | None = None,
                 context: DesignContext | None = None) -> None:
        super().__init__(A, B, dt, (context or DesignContext()).delay)
        self.Q = _as_matrix(PAPER_Q if Q is None else Q, 6, "Q")
        self.R = _as_matrix(DELAY_LQR_R if R is None else R, 2, "R")
        self.Q_i = _as_matrix(INTEGRAL_Q if Q_i is None else Q_i, 2, "Q_i")
        self.R_rate = _as_matrix(0.0 if R_rate is None else R_rate, 2, "R_rate")
        rate = bool(np.any(self.R_rate))
        # the command register: the plant's d delayed commands, or one held only to weigh u_k − u_{k−1}
        self.slots = max(self.delay, 1 if rate else 0)
        self.z = np.zeros(2 * self.slots)
        self.C = np.zeros((2, 6))
        self.C[[0, 1], list(INTEGRATED)] = 1.0
        self.q = np.zeros(2)
        n_plant, n = self.A_a.shape[0], 6 + 2 * self.slots
        A_i, B_i = np.zeros((n + 2, n + 2)), np.zeros((n + 2, 2))
        A_i[:n_plant, :n_plant], B_i[:n_plant] = self.A_a, self.B_a
        if self.slots > self.delay:  # delay 0: the held command u_{k−1} is the plant's input of no period
            B_i[6:8] = np.eye(2)
        A_i[n:, :6] = self.dt * self.C
        A_i[n:, n:] = np.eye(2)
        Qa, Ra, Na = delayed_cost(self.A, self.B, self.Q, self.R, self.dt, self.delay)
        Q_all = np.zeros((n + 2, n + 2))
        N_all = np.zeros((n + 2, 2))
        Q_all[:n_plant, :n_plant], N_all[:n_plant] = Qa, Na
        Q_all[n:, n:] = self.dt * self.Q_i
        if rate:  # (u_k − u_{k−1})ᵀ R_rate (u_k − u_{k−1}), u_{k−1} the register's first slot
            Q_all[6:8, 6:8] += self.R_rate
            N_all[6:8] -= self.R_rate
            Ra = Ra + self.R_rate
        P = solvers.solve_discrete_are(A_i, B_i, Q_all, Ra, s=N_all)
        self.K_a = np.linalg.solve(Ra + B_i.T @ P @ B_i, B_i.T @ P @ A_i + N_all.T)
        self.A_a, self.B_a, self.P = A_i, B_i, P

    def reset(self) -> None:
        super().reset()
        self.q[:] = 0.0

    def __call__(self, t: float, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Wheel torques [T1, T2] (N·m) for state x and reference r; shifts the register, integrates."""
        e = np.asarray(x, float) - np.asarray(r, float)
        u = self.command(np.concatenate([e, self.z, self.q]))
        if self.slots:
            self.z = np.concatenate([u, self.z[:-2]])
        self.q = self.q + self.dt * (self.C @ e)
        return u

    def small_signal(self) -> SmallSignal:
        """z = [register; q]: the register takes u_k and shifts, q_{k+1} = q_k + T C e_k."""
        K_a = self.small_gain()
        nr = 2 * self.slots
        K, K_z = K_a[:, :6], K_a[:, 6:]
        F, G = np.zeros((nr + 2, nr + 2)), np.zeros((nr + 2, 6))
        if nr:
            F[:2], G[:2] = -K_z, -K
            F[2:nr, :nr - 2] = np.eye(nr - 2)
        F[nr:, nr:] = np.eye(2)
        G[nr:] = self.dt * self.C
        return SmallSignal(K, K_z, F, G)
