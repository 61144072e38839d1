"""A discrete-time H₂ sliding-mode design (``h2smc_discrete``), made for the sampler it runs on.

The plant is eq. 19 under zero-order hold at the control period T: x_{k+1} = Φ x_k + Γ u_k.
The gain is the discrete LQR (``control.dlqr``) of the *exactly sampled* H₂ cost: the
continuous cost ∫ xᵀQx + uᵀRu dt of eq. 43 (the same Q and R as ``h2``) integrated over each
hold period, Σ_k [x_k; u_k]ᵀ [[Q_d, N_d], [N_dᵀ, R_d]] [x_k; u_k], with Q_d, N_d, R_d from
Van Loan's matrix exponential (:func:`sampled_cost`). The surface is s = 2BᵀP e with P from
the discrete Lyapunov equation A_dᵀ P A_d − P = −Q_L, A_d = Φ − Γ K (the sampled analogue of
eq. 35), scaled as in :class:`controllers.smc.UnitVectorSMC`; the switching law is eq. 39's.
"""

from __future__ import annotations

import numpy as np

from mip_mj import solvers
from mip_mj.controllers.base import NonNegative, Weights, register
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R, _as_matrix
from mip_mj.controllers.smc import UnitVectorSMC
from mip_mj.robot.linear import discretize

#: Boundary layer δ (N·m/s) of h2smc_discrete: the sampling-aware choice for this design,
#: computed exactly as for h2smc (``controllers/smc.py``, SAMPLING_AWARE_BOUNDARY_LAYER):
#: twice the smallest δ keeping the sampled loop Schur on all 256 corners of ±25 % at 1 kHz
#: (0.002461 → 0.004922), rounded up. Recompute: ``python -m mip_mj.analyze robustness --set
#: controller.name=h2smc_discrete --boundary-layer``.
DISCRETE_BOUNDARY_LAYER = 0.005


def sampled_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, dt: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q_d, R_d, N_d: ∫₀^T xᵀQx + uᵀRu dt over one hold period = [x_k; u_k]ᵀ W [x_k; u_k].

    Van Loan (1978): with the hold as a state, F = [[A, B], [0, 0]] and W_c = diag(Q, R),
    expm([[−Fᵀ, W_c], [0, F]] T) = [[·, E12], [0, E22]] gives W = E22ᵀ E12."""
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    Wc = solvers.block_diag(Q, R)
    M = np.block([[-F.T, Wc], [np.zeros_like(F), F]]) * dt
    E = solvers.expm(M)
    W = E[n + m:, n + m:].T @ E[: n + m, n + m:]
    W = 0.5 * (W + W.T)
    return W[:n, :n], W[n:, n:], W[:n, n:]


@register("h2smc_discrete")
class DiscreteH2SlidingMode(UnitVectorSMC):
    """H₂-SMC designed in discrete time at its control period (module docstring)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights | None = None,
                 R: Weights | None = None, boundary_layer: NonNegative = DISCRETE_BOUNDARY_LAYER, **smc) -> None:
        A, B = np.asarray(A, float), np.asarray(B, float)
        self.Q = _as_matrix(PAPER_Q if Q is None else Q, 6, "Q")
        self.R = _as_matrix(PAPER_R if R is None else R, 2, "R")
        self.Phi, self.Gam = discretize(A, B, dt)
        self.Q_d, self.R_d, self.N_d = sampled_cost(A, B, self.Q, self.R, dt)
        import control  # here: importing python-control costs ~1.4 s, which only this design needs

        K, _, _ = control.dlqr(self.Phi, self.Gam, self.Q_d, self.R_d, self.N_d)
        super().__init__(A, B, dt, np.asarray(K), boundary_layer=boundary_layer, **smc)

    def lyapunov(self, QL: np.ndarray) -> np.ndarray:
        """P of A_dᵀ P A_d − P = −Q_L, A_d = Φ − Γ K."""
        Ad = self.Phi - self.Gam @ self.K
        return solvers.solve_discrete_lyapunov(Ad.T, QL)

    def sampled_poles(self) -> np.ndarray:
        """Eigenvalues of Φ − Γ K (the linear part, sampled; all inside the unit circle)."""
        return np.linalg.eigvals(self.Phi - self.Gam @ self.K)
