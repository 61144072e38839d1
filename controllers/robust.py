"""Designs for a real loop rate: a delay-aware discrete LQR (``lqr_delay``), one state feedback
with one quadratic Lyapunov function for a whole parameter box (``robust``), and each with eq. 39's
switching term on top (``lqr_delay_smc``, ``robust_smc``).

Each is designed on the ZOH model at its period T with d periods of computation delay (the
``delay`` of its :class:`~mip_mj.controllers.base.DesignContext`), on ξ_k = [e_k; u_{k−1}; …; u_{k−d}]
(:func:`mip_mj.controllers.lmi.augment`); the controller keeps the register of its own past
commands z_k = [u_{k−1}; …; u_{k−d}] and applies u_k = −K e_k − K_z z_k. (It holds the commands
as computed: where the actuator saturates them, the register is the unsaturated ones.)

Measured on the ±25 % box of Table 1's 8 parameters (256 corners; tests/test_robust_design.py):
all four hold every corner at 200 Hz with one period of delay and at 1 kHz without. A common
quadratic Lyapunov function exists there only barely: the V-decay it can certify for the whole
box is at most ~0.02 s⁻¹ at 200 Hz with the delay (~0.3 s⁻¹ at 1 kHz; ±25 % on h alone limits it
to ~3 s⁻¹). So ``robust`` is the conservative design: at 200 Hz with the delay its position mode is at
−0.021 s⁻¹ (τ ≈ 47 s) whatever its weights, and each corner stays Schur with the plant's input
gain scaled within [1/1.08, 1.08] only; ``lqr_delay`` is the better one there ([1/1.58, 1.58]).
At 1 kHz both keep more than [1/2, 2].
"""

from __future__ import annotations

import hashlib
import inspect

import numpy as np

from mip_mj import solvers
from mip_mj.controllers.base import (
    Controller,
    DesignContext,
    Fraction,
    NonNegative,
    Positive,
    SmallSignal,
    Weights,
    parameter_model,
    register,
)
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R, _as_matrix
from mip_mj.controllers.lmi import augment, certified_rate, delayed_cost, robust_gain
from mip_mj.controllers.smc import UnitVectorSMC
from mip_mj.robot.linear import discretize

#: lqr_delay's default R: 100 × the paper's (h2.PAPER_R = 0.8; Q is the paper's, h2.PAPER_Q). The
#: paper's own weights fail 32 of the 256 corners of ±25 % at 200 Hz with one period of delay;
#: of 20, 30, 50, 70, 100, 150, 200 × R (from 20 × on all hold), 100 × gives the widest gain
#: margin on top of the box there: every corner stays Schur with the plant's input gain anywhere
#: in [1/1.58, 1.58] (at 1 kHz: [1/2.2, 2.2]).
DELAY_LQR_R = 100 * PAPER_R
#: robust's default decay (s⁻¹): V falls at least this fast on every corner. Half the largest the
#: box allows at 200 Hz with one period of delay (~0.023 s⁻¹); it only makes the LMI strict there.
ROBUST_DECAY = 0.01
#: robust's default disk centre c: the poles lie within ρ − c of c, away from z = −1 (c = 0.25
#: is infeasible at 200 Hz with the delay; c = 0 leaves a mode at |z| = 0.993 near z = −1).
ROBUST_CENTER = 0.1

_SMC_DEFAULTS = {p.name: p.default for p in inspect.signature(UnitVectorSMC.__init__).parameters.values()}
#: The switching term's default small-signal gain γ(0)/δ (δ = γ(0)/this; s normalised as in
#: :class:`_Sliding`): half (a gain margin of 2) the smallest that keeps the loop Schur on all 256
#: corners, 0.52 for lqr_delay_smc at 200 Hz with one period of delay (0.85 at 1 kHz; robust_smc:
#: 1.76 and 1.20). It adds to the nominal V-decrease below 2.
SWITCHING_GAIN = 0.25


class RegisterLaw(Controller):
    """u_k = −K_a ξ_k on ξ_k = [e_k; u_{k−1}; …; u_{k−d}]: a gain on the error and on the
    register of the last d commands, which it keeps (reset() clears it). Subclasses set
    ``K_a`` (2 × 6 + 2d) and ``P`` (the Lyapunov matrix of the nominal ξ-loop) in their design."""

    signal_names = ("u_eq_1", "u_eq_2")

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, delay: int) -> None:
        super().__init__(A, B, dt)
        if delay < 0:
            raise ValueError(f"delay must be >= 0 periods, got {delay}")
        self.delay = int(delay)
        self.Phi, self.Gam = discretize(self.A, self.B, self.dt)
        self.A_a, self.B_a = augment(self.Phi, self.Gam, self.delay)
        self.z = np.zeros(2 * self.delay)
        self.K_a = np.zeros((2, 6 + 2 * self.delay))

    @property
    def K(self) -> np.ndarray:
        """The gain on the error e (2 × 6), N·m per state unit."""
        return self.K_a[:, :6]

    def reset(self) -> None:
        super().reset()
        self.z[:] = 0.0

    def command(self, xi: np.ndarray) -> np.ndarray:
        """u_k (N·m) from ξ_k; its parts into ``signals``."""
        u = -self.K_a @ xi
        self.signals[:2] = u
        return u

    def __call__(self, t: float, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Wheel torques [T1, T2] (N·m) for state x and reference r; shifts the register."""
        u = self.command(np.concatenate([np.asarray(x, float) - np.asarray(r, float), self.z]))
        if self.delay:
            self.z = np.concatenate([u, self.z[:-2]])
        return u

    def small_gain(self) -> np.ndarray:
        """The gain on ξ near e = 0 (K_a here; more with a switching term)."""
        return self.K_a

    def small_signal(self) -> SmallSignal:
        """z_{k+1} = F z_k + G e_k: the register takes u_k = −K e_k − K_z z_k and shifts."""
        Kt = self.small_gain()
        K, K_z, nz = Kt[:, :6], Kt[:, 6:], 2 * self.delay
        F, G = np.zeros((nz, nz)), np.zeros((nz, 6))
        if nz:
            F[:2], G[:2] = -K_z, -K
            F[2:, :-2] = np.eye(nz - 2)
        return SmallSignal(K, K_z, F, G)

    def sampled_poles(self) -> np.ndarray:
        """Eigenvalues of the nominal ξ-loop A_a − B_a K (near e = 0)."""
        return np.linalg.eigvals(self.A_a - self.B_a @ self.small_gain())

    def closed_loop_poles(self) -> np.ndarray:
        """The continuous equivalents ln(z)/T (1/s) of :meth:`sampled_poles`, by real part (z = 0,
        the register's deadbeat modes: −inf)."""
        with np.errstate(divide="ignore"):
            s = np.log(self.sampled_poles().astype(complex)) / self.dt
        return s[np.argsort(s.real)]


@register("lqr_delay")
class DelayLQR(RegisterLaw):
    """Discrete LQR of the delayed plant (A_a, B_a) with the exactly sampled cost of
    ∫ xᵀQx + uᵀRu dt (eq. 43, :func:`mip_mj.controllers.lmi.delayed_cost`), from
    scipy.linalg.solve_discrete_are. Q, R: the paper's Q and 100 × its R (:data:`DELAY_LQR_R`).
    The optimum is the delay-free sampled LQR gain on the predicted state x_{k+d}."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights | None = None,
                 R: Weights | None = None, context: DesignContext | None = None) -> None:
        super().__init__(A, B, dt, (context or DesignContext()).delay)
        self.Q = _as_matrix(PAPER_Q if Q is None else Q, 6, "Q")
        self.R = _as_matrix(DELAY_LQR_R if R is None else R, 2, "R")
        self.Q_a, self.R_a, self.N_a = delayed_cost(self.A, self.B, self.Q, self.R, self.dt, self.delay)
        P = solvers.solve_discrete_are(self.A_a, self.B_a, self.Q_a, self.R_a, s=self.N_a)
        Ba = self.B_a
        self.K_a = np.linalg.solve(self.R_a + Ba.T @ P @ Ba, Ba.T @ P @ self.A_a + self.N_a.T)
        self.P = P


_DESIGNS: dict[bytes, tuple[np.ndarray, np.ndarray, float]] = {}  # robust designs made in this process


@register("robust")
class RobustStateFeedback(RegisterLaw):
    """One state feedback for every corner of the box with one quadratic Lyapunov function
    (:func:`mip_mj.controllers.lmi.robust_gain`): A_cl,iᵀ P A_cl,i ⪯ ρ² P on each corner's
    delayed plant and the nominal, ρ = e^{−decay·T}, poles in the disk of centre ``center``;
    among those gains the one of least guaranteed H₂ cost on the nominal (the paper's H₂ problem,
    eqs. 29, 43, with its Q, R by default, the disturbance matched: B_w = Γ, eq. 36), which
    keeps the gain moderate (the SDP on the nominal alone with ρ = 1 is lqr_delay's LQR). With an
    empty box: the nominal alone. ``P`` and ``rho`` (the smallest ρ it certifies, to 1e-9) are the
    certificate; a design is made once per process for the same model, box and parameters."""

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, Q: Weights | None = None,
                 R: Weights | None = None, decay: NonNegative = ROBUST_DECAY, center: Fraction = ROBUST_CENTER,
                 context: DesignContext | None = None) -> None:
        context = context or DesignContext()
        super().__init__(A, B, dt, context.delay)
        self.Q = _as_matrix(PAPER_Q if Q is None else Q, 6, "Q")
        self.R = _as_matrix(PAPER_R if R is None else R, 2, "R")
        self.decay, self.center = float(decay), float(center)
        corners = [augment(*discretize(Ai, Bi, self.dt), self.delay) for Ai, Bi in context.box]
        corners.append((self.A_a, self.B_a))
        self.corners = corners
        key = hashlib.sha256(b"".join(np.ascontiguousarray(M, float).tobytes() for M in (
            self.A, self.B, self.Q, self.R, np.array([self.dt, self.delay, self.decay, self.center]),
            *(M for pair in context.box for M in pair)))).digest()
        if key not in _DESIGNS:
            rho = np.exp(-self.decay * self.dt)
            if not self.center < rho:
                raise ValueError(f"center must be below the decay rate per period {rho:.6f}")
            W = np.zeros_like(self.B_a)
            W[:6] = self.Gam
            Qa, Ra, Na = delayed_cost(self.A, self.B, self.Q, self.R, self.dt, self.delay)
            K, P = robust_gain((self.A_a, self.B_a, W), corners, np.block([[Qa, Na], [Na.T, Ra]]),
                               self.delay, rho, self.center)
            certified = certified_rate(P, [Aa - Ba @ K for Aa, Ba in corners]) + 1e-9  # strict, to 1e-9
            if not certified < 1.0:
                raise ValueError(f"the robust LMI's solution certifies no decrease (rho = {certified:.9f})")
            while len(_DESIGNS) >= 8:
                del _DESIGNS[next(iter(_DESIGNS))]
            _DESIGNS[key] = (K, P, certified)
        K, P, self.rho = _DESIGNS[key]
        self.K_a, self.P = K.copy(), P.copy()


class _Sliding(RegisterLaw):
    """Eq. 39's unit-vector switching term on a register law's linear part, made for the sampled,
    delayed loop. The sliding variable is the gradient of the nominal V(ξ_{k+1}) = ξ_{k+1}ᵀ P ξ_{k+1}
    in the command: s = S ξ, S = 2 B_aᵀ P A_cl (→ eq. 38's 2BᵀPe as T → 0, d = 0), P scaled so
    λ_max(2 B_aᵀ P B_a) = 1, and u = −K_a ξ + u_sw, u_sw = −γ(‖e‖) s/(‖s‖ + δ) (eqs. 38–39,
    γ as :meth:`UnitVectorSMC.gain`). Then V(ξ_{k+1}) gains u_swᵀ s + u_swᵀ B_aᵀPB_a u_sw: with
    δ = 0 a decrease wherever ‖s‖ > γ/2 (a quasi-sliding band), near s = 0 (u_sw ≈ −(γ(0)/δ) s) a
    decrease for γ(0)/δ < 2. Eqs. 35–37's continuous argument does not hold on a delayed sampled
    loop; this is its discrete counterpart on the nominal (the box: :data:`SWITCHING_GAIN`). With
    an LMI certificate P (robust_smc) S is its gradient on every corner's shared V."""

    signal_names = UnitVectorSMC.signal_names
    gain = UnitVectorSMC.gain  # eq. 38

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, alpha: NonNegative = _SMC_DEFAULTS["alpha"],
                 beta: Fraction = _SMC_DEFAULTS["beta"], epsilon: NonNegative = _SMC_DEFAULTS["epsilon"],
                 k: Positive = _SMC_DEFAULTS["k"], boundary_layer: NonNegative | None = None, **design) -> None:
        checked = parameter_model(UnitVectorSMC).model_validate(
            {"alpha": alpha, "beta": beta, "epsilon": epsilon, "k": k})  # smc.py's own declaration
        super().__init__(A, B, dt, **design)
        self.alpha, self.beta, self.epsilon, self.k = checked.alpha, checked.beta, checked.epsilon, checked.k
        self.boundary_layer = self.gain(0.0) / SWITCHING_GAIN if boundary_layer is None else boundary_layer
        if self.boundary_layer < 0:
            raise ValueError("boundary_layer must be >= 0")
        Ps = self.P / np.linalg.eigvalsh(2 * self.B_a.T @ self.P @ self.B_a)[-1]
        self.S = 2 * self.B_a.T @ Ps @ (self.A_a - self.B_a @ self.K_a)

    def command(self, xi: np.ndarray) -> np.ndarray:
        u_eq, s = -self.K_a @ xi, self.S @ xi
        gamma = self.gain(float(np.linalg.norm(xi[:6])))
        norm = float(np.linalg.norm(s)) + self.boundary_layer
        u_sw = -gamma * s / norm if norm > 0 else np.zeros(2)
        self.signals[:] = (*u_eq, *u_sw, *s, gamma)
        return u_eq + u_sw

    def small_gain(self) -> np.ndarray:
        """K_a + (γ(0)/δ) S: u_sw's derivative at e = 0 (as UnitVectorSMC.small_signal)."""
        if self.boundary_layer <= 0:
            raise ValueError("boundary_layer = 0: u_sw is a relay (unit vector), with no small-signal gain")
        return self.K_a + self.gain(0.0) / self.boundary_layer * self.S


@register("robust_smc")
class RobustSlidingMode(_Sliding, RobustStateFeedback):
    """``robust``'s linear part with the switching term of :class:`_Sliding` (P its certificate)."""


@register("lqr_delay_smc")
class DelayLQRSlidingMode(_Sliding, DelayLQR):
    """``lqr_delay``'s linear part with the switching term of :class:`_Sliding` (P its Riccati solution)."""
