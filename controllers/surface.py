"""Sliding mode control on a designed linear sliding surface: Optimal SMC and integral SMC.

Both put the system in regular form (Utkin): an orthogonal T with T B = [0; B2] splits the
state into x1 (n − m, unactuated directions) and x2 (m, actuated). The surface
s = x2 + M x1 = S x makes the sliding motion ẋ1 = (A11 − A12 M) x1, so M is a state
feedback for the pair (A11, A12). The control is the equivalent control plus a reaching law,

    u = −(S B)⁻¹ (S A e + k s + η s/(‖s‖ + δ)),

which gives ṡ = −k s − η s/(‖s‖ + δ) (+ S B ξ for a matched ξ): s → 0, then the sliding
motion. On the linear model the closed loop has the n − m sliding poles and m poles at −k.

- **Optimal SMC** (Table 2's "optimal sliding mode control"): M from the LQR of the
  reduced system for the cost ∫ xᵀQx dt on the surface (Utkin & Young 1978), Q in the
  original coordinates (default: the paper's H₂ weights).
- **Integral SMC** (registry name ``ibsmc``, kept because it stands in for Table 2's
  "IBSMC" row): the state is augmented with the integrals of the position and heading
  errors, and the sliding surface on the 8-state augmented model is placed by pole placement
  of its sliding motion (``poles``), with the reaching law above. It is *not* the integral
  backstepping SMC of ref. [8] (Adhikary & Mahanta 2013, a cart–pendulum): there is no
  backstepping recursion, no virtual controls and no backstepping Lyapunov design here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mip_mj import solvers
from mip_mj.controllers import kernels
from mip_mj.controllers.base import Controller, Kernel, NonNegative, Positive, SmallSignal, Weights, register
from mip_mj.controllers.h2 import PAPER_Q

#: Integral SMC sliding-motion poles (1/s) on the 8-state augmented model (8 − 2 = 6 poles).
IBSMC_POLES = (-0.8, -1.0, -1.2, -1.5, -2.5, -3.0)


def regular_form(B: np.ndarray) -> np.ndarray:
    """Orthogonal T (n×n) with T B = [0; B2], B2 (m×m) invertible."""
    m = B.shape[1]
    Q, _ = np.linalg.qr(B, mode="complete")  # first m columns span range(B)
    T = np.vstack([Q[:, m:].T, Q[:, :m].T])
    return T


def surface_from_reduced_gain(T: np.ndarray, M: np.ndarray) -> np.ndarray:
    """S = [M  I] T: s = x2 + M x1 in original coordinates."""
    m = M.shape[0]
    return np.hstack([M, np.eye(m)]) @ T


def reduced_system(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """T and the regular-form blocks A11, A12 (the sliding motion's 'plant')."""
    n, m = B.shape
    T = regular_form(B)
    Ar = T @ A @ T.T
    return T, Ar[: n - m, : n - m], Ar[: n - m, n - m:]


def lqr_surface(A: np.ndarray, B: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Utkin–Young optimal surface: minimise ∫ xᵀQx dt on s = 0 (x2 acts as the control)."""
    n, m = B.shape
    T, A11, A12 = reduced_system(A, B)
    Qr = T @ Q @ T.T
    Q11, Q12, Q22 = Qr[: n - m, : n - m], Qr[: n - m, n - m:], Qr[n - m:, n - m:]
    P = solvers.solve_continuous_are(A11, A12, Q11, Q22, s=Q12)
    M = np.linalg.solve(Q22, A12.T @ P + Q12.T)
    return surface_from_reduced_gain(T, M)


def placed_surface(A: np.ndarray, B: np.ndarray, poles: Sequence[complex]) -> np.ndarray:
    """A surface whose sliding motion has the given n − m poles."""
    T, A11, A12 = reduced_system(A, B)
    M = solvers.place_poles(A11, A12, np.asarray(poles))
    return surface_from_reduced_gain(T, M)


class SurfaceSMC(Controller):
    """u = −(SB)⁻¹ (S A e + k s + η s/(‖s‖ + δ)) on the (possibly integral-augmented) error.

    ``integrate``: indices of the state whose errors are integrated (the augmented state is
    [∫e_i ..., e]); the integrators run at the control period ``dt``.
    """

    signal_names = ("s_1", "s_2", "u_eq_1", "u_eq_2", "u_sw_1", "u_sw_2")

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, S: np.ndarray, k: float, eta: float,
                 boundary_layer: float, integrate: Sequence[int] = ()) -> None:
        super().__init__(A, B, dt)
        if k <= 0 or eta < 0 or boundary_layer < 0:
            raise ValueError("need k > 0, eta >= 0 and boundary_layer >= 0")
        self.integrate = tuple(integrate)
        self.Aa, self.Ba = augment(self.A, self.B, self.integrate)
        self.S = np.asarray(S, dtype=float)
        SB = self.S @ self.Ba
        self.SB_inv = np.linalg.inv(SB)
        self.G = self.SB_inv @ self.S @ self.Aa  # equivalent-control gain
        self.k, self.eta, self.boundary_layer = k, eta, boundary_layer
        self._z = np.zeros(len(self.integrate))

    def reset(self) -> None:
        super().reset()
        self._z[:] = 0.0

    __call__ = Controller.call_kernel  # kernels.surface_smc

    def compiled_law(self) -> Kernel:
        p = kernels.SURFACE_SMC_PARAMS.pack(
            k=self.k, eta=self.eta, delta=self.boundary_layer, dt=self.dt, SB_inv=self.SB_inv,
            nz=len(self.integrate), integrated=self.integrate, S=self.S, G=self.G)
        return Kernel(kernels.SURFACE_SMC, p, self._z)

    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the linear part (δ → ∞ removes the η term): sliding motion and −k."""
        Acl = self.Aa - self.Ba @ self.SB_inv @ (self.S @ self.Aa + self.k * self.S)
        ev = np.linalg.eigvals(Acl)
        return ev[np.argsort(ev.real)]

    def small_signal(self) -> SmallSignal:
        """Near s = 0 (‖s‖ ≪ δ) η s/(‖s‖ + δ) ≈ (η/δ) s, so u ≈ −(SB)⁻¹ (S A + (k + η/δ) S) [z; e]
        = −L [z; e]; the integrators run as in :meth:`__call__`: z_{k+1} = z_k + dt C e_k."""
        if self.boundary_layer <= 0:
            raise ValueError("boundary_layer = 0: the reaching law is a relay, with no small-signal gain")
        L = self.SB_inv @ (self.S @ self.Aa + (self.k + self.eta / self.boundary_layer) * self.S)
        nz = len(self.integrate)
        G = self.Aa[:nz, nz:] * self.dt
        return SmallSignal(L[:, nz:], L[:, :nz], np.eye(nz), G)

    def sliding_poles(self) -> np.ndarray:
        """Poles of the sliding motion on s = 0 (n − m of them)."""
        T = regular_form(self.Ba)
        n, m = self.Ba.shape
        Sr = self.S @ T.T  # s = Sr [x1; x2] = S2 (x2 + M x1)
        M = np.linalg.solve(Sr[:, n - m:], Sr[:, : n - m])
        Ar = T @ self.Aa @ T.T
        ev = np.linalg.eigvals(Ar[: n - m, : n - m] - Ar[: n - m, n - m:] @ M)
        return ev[np.argsort(ev.real)]


def augment(A: np.ndarray, B: np.ndarray, integrate: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """[ż; ė] = [[0, C], [0, A]] [z; e] + [0; B] u with ż = C e, C selecting ``integrate``."""
    nz, n = len(integrate), A.shape[0]
    Aa = np.zeros((nz + n, nz + n))
    Aa[nz:, nz:] = A
    for j, i in enumerate(integrate):
        Aa[j, nz + i] = 1.0
    Ba = np.vstack([np.zeros((nz, B.shape[1])), B])
    return Aa, Ba


@register("optimal_smc")
class OptimalSMC(SurfaceSMC):
    """Sliding mode with an LQR-designed surface (weights Q on [x, ẋ, ψ, ψ̇, φ, φ̇])."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights = PAPER_Q,
                 k: Positive = 5.0, eta: NonNegative = 0.05, boundary_layer: NonNegative = 0.05) -> None:
        Qm = np.diag(np.asarray(Q, dtype=float)) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
        S = lqr_surface(np.asarray(A, float), np.asarray(B, float), Qm)
        super().__init__(A, B, dt, S, k, eta, boundary_layer)


@register("ibsmc")
class IntegralSMC(SurfaceSMC):
    """Integral SMC with a pole-placed surface (module docstring; registry name ``ibsmc``):
    integral of the x and ψ errors, sliding motion placed at ``poles``, reaching law
    k s + η s/(‖s‖ + δ). Not a backstepping design."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, poles: Sequence[float] = IBSMC_POLES,
                 k: Positive = 5.0, eta: NonNegative = 0.05, boundary_layer: NonNegative = 0.05) -> None:
        Aa, Ba = augment(np.asarray(A, float), np.asarray(B, float), (0, 2))
        S = placed_surface(Aa, Ba, poles)
        super().__init__(A, B, dt, S, k, eta, boundary_layer, integrate=(0, 2))
        self.poles = tuple(poles)


#: The class's former name (it promised a backstepping design it never was); kept for imports.
IntegralBacksteppingSMC = IntegralSMC
