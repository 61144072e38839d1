"""Unit-vector sliding mode control (paper eqs. 33–39) and the H₂ sliding mode controller.

With a nominal gain K making A_o = A − B K Hurwitz (eq. 34), P solves the Lyapunov
equation A_oᵀ P + P A_o = −Q_L. The sliding variable is s = 2 Bᵀ P e (e = x − r, the
tracking error; eq. 38's ``S = Bᵀ2Px``) and the control is

    u = u_eq + u_sw,  u_eq = −K e (eq. 45),  u_sw = −γ(‖e‖) s/‖s‖ (eq. 39),
    γ(‖e‖) = (α‖e‖ + ε + k) / (1 − β),  k > 0 (eq. 38).

For a matched uncertainty ξ with ‖ξ‖ ≤ α‖e‖ + β‖u_o‖ + ε (eq. 37), V = eᵀPe has
V̇ = −eᵀQ_L e + sᵀ(ξ + u_sw) ≤ −eᵀQ_L e − k‖s‖ < 0. P is scaled so that the largest
eigenvalue of Γ = 2BᵀPB is 1 (any positive scale of P is a Lyapunov matrix); s then has
the units of a torque rate and ``boundary_layer`` δ is comparable between designs. With
δ > 0, u_sw = −γ s/(‖s‖ + δ), the usual cure for chattering. It does not vanish on or near
the surface: for ‖s‖ ≪ δ it is the linear gain u_sw ≈ −(γ(0)/δ) s = −(γ(0)/δ) 2BᵀP e
(:meth:`UnitVectorSMC.small_signal`), which adds to K and, sampled, can make the loop unstable
(:mod:`mip_mj.analysis.sampled_loop`).

Reaching the surface s = 0 in finite time needs more than V̇ < 0: along the nominal
closed loop ṡ = 2BᵀP A_o e + Γ(u_sw + ξ), so s·ṡ < 0 everywhere off the surface when
α ≥ ‖2BᵀP A_o‖ / λ_min(Γ) (:attr:`reaching_alpha`) and ‖ξ‖ < (ε + k) λ_min(Γ)/λ_max(Γ)
(:meth:`reaching_bound`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mip_mj import solvers
from mip_mj.controllers import kernels
from mip_mj.controllers.base import Controller, Fraction, Kernel, NonNegative, Positive, SmallSignal, Weights, register
from mip_mj.controllers.h2 import H2StateFeedback

#: Default closed-loop poles (1/s) of the pole-placement gain for SMC alone: deliberately
#: slow and well damped, as the paper's SMC-alone response (Fig. 4, settling in ~15 s).
DEFAULT_POLES = (-0.6, -0.8, -1.0, -1.5, -3.0, -12.0)

#: H₂-SMC's default boundary layer δ (N·m/s), chosen by the sampled-data analysis
#: (:func:`mip_mj.analysis.sampled_loop.sampling_aware_boundary_layer`): twice (a gain margin of 2 on the
#: switching gain γ/δ) the smallest δ for which the small-signal loop, ZOH-sampled at 1 kHz,
#: is Schur on all 256 corners of ±25 % on every Table 1 parameter (0.01048 → 0.02096),
#: rounded up. Recompute: ``python -m mip_mj.analyze robustness --boundary-layer``. The
#: paper's δ = 1e-3 is ``--set controller.params.boundary_layer=0.001`` (unstable on 96 corners).
SAMPLING_AWARE_BOUNDARY_LAYER = 0.021


class UnitVectorSMC(Controller):
    """u = −K e − γ(‖e‖) s/‖s‖ with s = 2BᵀPe (eqs. 33–39) for a given nominal gain K."""

    signal_names = ("u_eq_1", "u_eq_2", "u_sw_1", "u_sw_2", "s_1", "s_2", "gamma")

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        dt: float,
        K: np.ndarray,
        alpha: NonNegative = 0.0,
        beta: Fraction = 0.0,
        epsilon: NonNegative = 0.75,
        k: Positive = 0.05,
        boundary_layer: NonNegative = 0.001,
        Q_lyap: Weights = 1.0,
    ) -> None:
        super().__init__(A, B, dt)
        if alpha < 0 or epsilon < 0 or k <= 0 or not 0 <= beta < 1 or boundary_layer < 0:
            raise ValueError(
                "need alpha >= 0, 0 <= beta < 1, epsilon >= 0, k > 0 and boundary_layer >= 0"
            )
        self.K = np.asarray(K, dtype=float)
        self.A_o = self.A - self.B @ self.K  # eq. 34
        if np.max(np.linalg.eigvals(self.A_o).real) >= 0:
            raise ValueError("the nominal gain K does not make A - B K Hurwitz")
        QL = np.asarray(Q_lyap, dtype=float)
        QL = QL * np.eye(6) if QL.ndim == 0 else (np.diag(QL) if QL.ndim == 1 else QL)
        P = self.lyapunov(QL)
        gamma_eigs = np.linalg.eigvalsh(2 * self.B.T @ P @ self.B)
        self.P = P / gamma_eigs[-1]  # normalise: λ_max(2BᵀPB) = 1
        self.Q_lyap = QL / gamma_eigs[-1]
        self.S = 2 * self.B.T @ self.P  # s = S e
        self.alpha, self.beta, self.epsilon, self.k = alpha, beta, epsilon, k
        self.boundary_layer = boundary_layer

    def lyapunov(self, QL: np.ndarray) -> np.ndarray:
        """P of A_oᵀP + PA_o = −Q_L (eq. 35), before scaling."""
        return solvers.solve_continuous_lyapunov(self.A_o.T, -QL)

    # -- the sliding-mode quantities, for analysis and tests -------------------------------
    @property
    def Gamma(self) -> np.ndarray:
        """Γ = 2BᵀPB = S B (2×2, symmetric positive definite)."""
        return self.S @ self.B

    @property
    def reaching_alpha(self) -> float:
        """The smallest α for which s·ṡ < 0 off the surface on the nominal linear model."""
        return float(np.linalg.norm(self.S @ self.A_o, 2) / np.linalg.eigvalsh(self.Gamma)[0])

    def reaching_bound(self) -> float:
        """Largest ‖ξ‖ (N·m, matched) for which s·ṡ < 0 is guaranteed when α ≥ reaching_alpha."""
        ev = np.linalg.eigvalsh(self.Gamma)
        return (self.epsilon + self.k) * ev[0] / ev[-1] / (1.0 - self.beta) if ev[-1] > 0 else 0.0

    def gain(self, e_norm: float) -> float:
        """γ(‖e‖) = (α‖e‖ + ε + k)/(1 − β) (eq. 38)."""
        return (self.alpha * e_norm + self.epsilon + self.k) / (1.0 - self.beta)

    # -- the control law (eqs. 33, 38, 39, 45): kernels.unit_vector_smc ---------------------
    __call__ = Controller.call_kernel

    def compiled_law(self) -> Kernel:
        return Kernel(kernels.UNIT_VECTOR_SMC,
                      kernels.UNIT_VECTOR_SMC_PARAMS.pack(
                          K=self.K, S=self.S, alpha=self.alpha, beta=self.beta,
                          epsilon=self.epsilon, k=self.k, delta=self.boundary_layer), np.zeros(0))

    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the linear part A − BK alone (u_sw left out; near the surface it is the
        gain of :meth:`small_signal`, which moves them)."""
        ev = np.linalg.eigvals(self.A_o)
        return ev[np.argsort(ev.real)]

    def small_signal(self) -> SmallSignal:
        """The law near e = 0. With s = S e (eq. 38) and γ(‖e‖) = (α‖e‖ + ε + k)/(1 − β),
        u_sw = −γ(‖e‖) s/(‖s‖ + δ) (eq. 39 with a boundary layer) has, at e = 0, the
        derivative −(γ(0)/δ) S: the ‖s‖ in the denominator and the α‖e‖ in γ only add terms
        of second order in e. So for ‖s‖ ≪ δ, u = u_eq + u_sw ≈ −(K + (γ(0)/δ) S) e
        (eqs. 33, 45), γ(0) = (ε + k)/(1 − β). δ = 0 is a relay: no small-signal gain."""
        if self.boundary_layer <= 0:
            raise ValueError("boundary_layer = 0: u_sw is a relay (unit vector), with no small-signal gain")
        return SmallSignal.static(self.K + self.gain(0.0) / self.boundary_layer * self.S)


@register("smc")
class PolePlacementSMC(UnitVectorSMC):
    """SMC alone (Fig. 4): the nominal gain K places the poles of A − BK at ``poles``."""

    def __init__(
        self, A: np.ndarray, B: np.ndarray, dt: float, poles: Sequence[float] = DEFAULT_POLES, **smc
    ) -> None:
        poles = np.asarray(poles, dtype=complex)
        if poles.shape != (6,) or np.any(poles.real >= 0):
            raise ValueError("poles must be 6 values with negative real parts")
        K = solvers.place_poles(np.asarray(A, float), np.asarray(B, float), poles)
        super().__init__(A, B, dt, K, **smc)
        self.poles = poles


@register("h2smc")
class H2SlidingMode(UnitVectorSMC):
    """The paper's H₂ sliding mode controller (eq. 33): u_eq from H₂ state feedback
    (eq. 45, the weights of :class:`controllers.h2.H2StateFeedback`) plus eq. 39's u_sw."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights | None = None,
                 R: Weights | None = None, boundary_layer: NonNegative = SAMPLING_AWARE_BOUNDARY_LAYER,
                 **smc) -> None:
        h2 = H2StateFeedback(A, B, dt, Q=Q, R=R)
        super().__init__(A, B, dt, h2.K, boundary_layer=boundary_layer, **smc)
