"""Stability of a sampled closed loop: the zero-order-hold loop of a controller's small-signal
law (:meth:`mip_mj.controllers.Controller.small_signal`) with eq. 19 on one parameter set, its
modes, and the two numbers that say how stable it is.

Every mode z of the loop has a continuous-time equivalent s = ln(z)/T. The **slow** modes
(|s| < :data:`SLOW_BAND`) are the near-integrator ones that position and heading keep: at
1 kHz they sit at |z| ≈ e^{−T/τ} ≈ 0.999 whatever the design, so the spectral radius ρ (the
largest |z|) says nothing about how close a robot is to a sampled-data instability. The
**fast** modes (|s| ≥ SLOW_BAND: the balance loop's fast poles, and every mode near z = −1,
where a sampled-data limit cycle is born) carry that: their radius ρ_fast is the fast-mode
stability degree's complement, 1 − ρ_fast. A loop is asymptotically stable when every mode
has |z| < 1 − :data:`SCHUR_TOL`.

Pure linear algebra on numpy and scipy: imported by the verdict of every episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mip_mj import solvers
from mip_mj.controllers import SmallSignal
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import MipParams

#: rad/s: modes slower than this are the near-integrator slow modes (4× the pendulum's own
#: open-loop rate √a2 = 12.17 s⁻¹; the paper's H₂ loop has its slow poles at 1–2.5 s⁻¹, its
#: fast ones at 570–1700 s⁻¹; a mode near z = −1 has |s| ≈ π/T ≥ 314 s⁻¹ up to a 10 ms period).
SLOW_BAND = 50.0
#: |z| ≥ 1 − SCHUR_TOL counts as not asymptotically stable: a decay slower than 10⁻⁶ per period
#: (a time constant over 10⁶ periods) is an undamped integrator up to round-off (a double
#: eigenvalue 1, as an uncontrolled heading has, is computed within √eps ≈ 1.5e-8 of 1).
SCHUR_TOL = 1e-6


def closed_loop(Phi: np.ndarray, Gam: np.ndarray, law: SmallSignal, delay: int = 0) -> np.ndarray:
    """The closed-loop matrix on [x_k; z_k; u_{k−1}; …; u_{k−d}] (6 + nz + 2d states).

    x_{k+1} = Φ x_k + Γ u_{k−d}, z_{k+1} = F z_k + G x_k, u_k = −K x_k − K_z z_k, and the
    register shifts by one (the error is the state: reference 0)."""
    n, m, nz = Phi.shape[0], Gam.shape[1], law.F.shape[0]
    N = n + nz + m * delay
    M = np.zeros((N, N))
    command = np.zeros((m, N))  # u_k as a row block on the augmented state
    command[:, :n], command[:, n:n + nz] = -law.K, -law.K_z
    M[:n, :n] = Phi
    M[n:n + nz, :n], M[n:n + nz, n:n + nz] = law.G, law.F
    if delay == 0:
        M[:n] += Gam @ command
        return M
    r = n + nz  # first register slot: u_{k−1} after the shift holds u_k
    M[:n, r + m * (delay - 1):] = Gam  # applied: u_{k−d}, the last slot
    M[r:r + m] = command
    for j in range(1, delay):
        M[r + m * j:r + m * (j + 1), r + m * (j - 1):r + m * j] = np.eye(m)
    return M


def spectral_radius(M: np.ndarray) -> float:
    """max |eig(M)|."""
    return float(np.abs(np.linalg.eigvals(M)).max())


@dataclass(frozen=True)
class Modes:
    """The loop's spectral radius ``rho``, the radius of its fast modes ``rho_fast`` (0 when it
    has none) and of its slow ones ``rho_slow`` (0 when none), dimensionless."""

    rho: float
    rho_fast: float
    rho_slow: float

    @property
    def stable(self) -> bool:
        """Asymptotically stable: every |z| < 1 − SCHUR_TOL."""
        return self.rho < 1.0 - SCHUR_TOL

    @property
    def fast_degree(self) -> float:
        """1 − ρ_fast: how far the fast modes are from the unit circle (1 = deadbeat, ≤ 0 unstable)."""
        return 1.0 - self.rho_fast

    @property
    def robustness(self) -> float:
        """The requirement "the robot's own sampled loop is asymptotically stable" as a signed
        value (:mod:`mip_mj.verdict.outcome`): 1 − ρ_fast while stable (≤ 1), 1/ρ − 1 (≤ 0) once a mode
        reaches the unit circle, so it crosses 0 where the loop loses stability."""
        if not self.stable:
            return min(1.0 / self.rho - 1.0, 0.0) if self.rho > 0 else 0.0
        return self.fast_degree


def modes(M: np.ndarray, dt: float) -> Modes:
    """The :class:`Modes` of a closed-loop matrix sampled at period ``dt`` (s)."""
    z = np.linalg.eigvals(M)
    r = np.abs(z)
    with np.errstate(divide="ignore"):
        speed = np.abs(np.log(z.astype(complex))) / dt  # |s|, rad/s (z = 0: infinitely fast)
    fast = speed >= SLOW_BAND
    return Modes(float(r.max()), float(r[fast].max()) if fast.any() else 0.0,
                 float(r[~fast].max()) if (~fast).any() else 0.0)


@dataclass(frozen=True)
class SampledLoop:
    """``law`` in closed loop with eq. 19 on one parameter set, ZOH-sampled at ``dt`` (s) with
    ``delay`` control periods of computation delay: built once (one matrix exponential), read
    for its modes and for the torque the sensor noise drives through it."""

    law: SmallSignal
    Gam: np.ndarray  # the sampled input matrix Γ
    M: np.ndarray  # the closed-loop matrix (:func:`closed_loop`)
    dt: float
    delay: int

    @classmethod
    def of(cls, law: SmallSignal, params: MipParams, dt: float, delay: int = 0) -> SampledLoop:
        Phi, Gam = discretize(*state_space(params), dt)
        return cls(law, Gam, closed_loop(Phi, Gam, law, delay), dt, delay)

    def modes(self) -> Modes:
        return modes(self.M, self.dt)

    def noise_torque_rms(self, std: np.ndarray) -> np.ndarray | None:
        """The steady-state RMS (N·m) of each commanded torque that white sensor noise of
        standard deviation ``std`` (6,) on the measured state drives through the loop, linear:
        u_k = −K(x_k + n_k) − K_z z_k, z_{k+1} = F z_k + G(x_k + n_k). From the discrete Lyapunov
        equation X = M X Mᵀ + E N Eᵀ: Cov u = C X Cᵀ + K N Kᵀ. None when the loop is not stable
        (no steady state)."""
        law, M, Gam = self.law, self.M, self.Gam
        if spectral_radius(M) >= 1.0 - SCHUR_TOL:
            return None
        n, m, nz = 6, 2, law.F.shape[0]
        N = np.diag(np.asarray(std, float) ** 2)
        E = np.zeros((M.shape[0], n))  # how n_k enters the next augmented state
        E[n:n + nz] = law.G
        if self.delay == 0:
            E[:n] = -Gam @ law.K
        else:
            E[n + nz:n + nz + m] = -law.K
        C = np.zeros((m, M.shape[0]))
        C[:, :n], C[:, n:n + nz] = -law.K, -law.K_z
        X = solvers.solve_discrete_lyapunov(M, E @ N @ E.T)
        cov = C @ X @ C.T + law.K @ N @ law.K.T
        return np.sqrt(np.maximum(np.diag(cov), 0.0))


def robot_modes(law: SmallSignal, params: MipParams, dt: float, delay: int = 0) -> Modes:
    """The modes of ``law`` in closed loop with eq. 19 on ``params``, ZOH-sampled at ``dt`` (s),
    with ``delay`` control periods of computation delay."""
    return SampledLoop.of(law, params, dt, delay).modes()


def noise_torque_rms(law: SmallSignal, params: MipParams, dt: float, delay: int,
                     std: np.ndarray) -> np.ndarray | None:
    """:meth:`SampledLoop.noise_torque_rms` of ``law`` on ``params`` (N·m per wheel; None: unstable)."""
    return SampledLoop.of(law, params, dt, delay).noise_torque_rms(std)


def law_of(controller: object) -> SmallSignal | None:
    """A controller's small-signal law, or None where it has none (a relay, a learned policy)."""
    try:
        return controller.small_signal()  # type: ignore[attr-defined]
    except (NotImplementedError, ValueError, AttributeError):
        return None
