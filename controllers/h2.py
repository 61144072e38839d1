"""H₂ state feedback (paper eqs. 40–47).

With full-state measurement (eq. 31) the H₂-optimal controller for e = C1 x + D12 u
(eq. 30) is the static gain of eq. 46, K = R_f⁻¹ (B2ᵀ P + N_fᵀ), with P the stabilizing
solution of the Riccati equation (47), Q_f = C1ᵀC1, N_f = C1ᵀD12, R_f = D12ᵀD12 (eq. 42).
(The paper's eqs. 46–47 print B1 where B2 is meant.)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mip_mj import solvers
from mip_mj.controllers import kernels
from mip_mj.controllers.base import Controller, Kernel, SmallSignal, Weights, register

#: Default weights: NOT printed by the paper (it gives no Q, R). Fitted so that eq. 46 on
#: the Table 1 model reproduces the paper's printed K (:data:`mip_mj.robot.paper.PAPER_K`,
#: Section IV): diag Q to 4 digits, R = 0.8·I; see tests/test_controllers.py. They are this
#: controller's defaults, not paper values, so they live here and not in :mod:`mip_mj.robot.paper`.
PAPER_Q = (2.0002, 0.7957, 1.0001, 0.9978, 4.501, 1.0305)
PAPER_R = 0.8


def weights_from_outputs(C1: np.ndarray, D12: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q_f, R_f, N_f of eq. 42 from the performance output e = C1 x + D12 u."""
    C1, D12 = np.atleast_2d(C1), np.atleast_2d(D12)
    return C1.T @ C1, D12.T @ D12, C1.T @ D12


def h2_gain(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """K (eq. 46) and P (eq. 47) for the cost ∫ xᵀQx + 2xᵀNu + uᵀRu dt (eq. 43)."""
    N = np.zeros((A.shape[0], B.shape[1])) if N is None else np.asarray(N, float)
    P = solvers.solve_continuous_are(A, B, Q, R, s=N)
    K = np.linalg.solve(R, B.T @ P + N.T)
    return K, P


def _as_matrix(w: float | Sequence[float] | np.ndarray, n: int, what: str) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    if w.ndim == 0:
        return float(w) * np.eye(n)
    if w.ndim == 1 and w.shape == (n,):
        return np.diag(w)
    if w.shape == (n, n):
        return w
    raise ValueError(f"{what} must be a scalar, a length-{n} diagonal or an {n}×{n} matrix")


class StateFeedback(Controller):
    """u = −K (x − r): a static state-feedback gain on the tracking error."""

    signal_names = ("u_eq_1", "u_eq_2")

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, K: np.ndarray) -> None:
        super().__init__(A, B, dt)
        self.K = np.asarray(K, dtype=float)

    __call__ = Controller.call_kernel  # kernels.state_feedback

    def compiled_law(self) -> Kernel:
        return Kernel(kernels.STATE_FEEDBACK, kernels.STATE_FEEDBACK_PARAMS.pack(K=self.K), np.zeros(0))

    def closed_loop_poles(self) -> np.ndarray:
        ev = np.linalg.eigvals(self.A - self.B @ self.K)
        return ev[np.argsort(ev.real)]

    def small_signal(self) -> SmallSignal:
        """u = −K e: already linear."""
        return SmallSignal.static(self.K)


@register("h2")
class H2StateFeedback(StateFeedback):
    """H₂ state feedback (eq. 45). Weights as Q, R (and optional cross term N), or as the
    performance output matrices C1, D12 of eq. 30. Defaults reproduce the paper's K."""

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        dt: float,
        Q: Weights | None = None,
        R: Weights | None = None,
        N: Sequence[Sequence[float]] | None = None,
        C1: Sequence[Sequence[float]] | None = None,
        D12: Sequence[Sequence[float]] | None = None,
    ) -> None:
        if (C1 is None) != (D12 is None):
            raise ValueError("give both C1 and D12, or neither")
        if C1 is not None:
            if Q is not None or R is not None or N is not None:
                raise ValueError("give weights either as C1, D12 or as Q, R, N")
            Qm, Rm, Nm = weights_from_outputs(np.asarray(C1, float), np.asarray(D12, float))
        else:
            Qm = _as_matrix(PAPER_Q if Q is None else Q, 6, "Q")
            Rm = _as_matrix(PAPER_R if R is None else R, 2, "R")
            Nm = None if N is None else np.asarray(N, float)
        K, P = h2_gain(np.asarray(A, float), np.asarray(B, float), Qm, Rm, Nm)
        super().__init__(A, B, dt, K)
        self.Q, self.R, self.N, self.P = Qm, Rm, Nm, P
