"""A PID cascade balancer: what most hobby balancing robots run.

Outer loop (position, PID): the tilt to lean at, φ_ref = −(k_px e_x + k_dx e_ẋ + k_ix ∫e_x),
clipped to ±``max_tilt``. Inner loop (pitch, PD): the mean wheel torque
T̄ = k_pφ (φ − φ_ref) + k_dφ φ̇. Yaw (PD): T1 − T2 = −2 (k_pψ e_ψ + k_dψ e_ψ̇).
Then T1 = T̄ + ½(T1 − T2), T2 = T̄ − ½(T1 − T2). Sign: leaning forward (φ > 0) needs a
forward (positive) torque to catch the body (eq. 19: φ̈ = a2 φ − b5 (T1 + T2)).
Defaults are of the same size as the paper's H₂ gain, so the two are comparable.
"""

from __future__ import annotations

import numpy as np

from mip_mj.controllers import kernels
from mip_mj.controllers.base import Controller, Kernel, NonNegative, Positive, SmallSignal, register


@register("pid")
class PidCascade(Controller):
    """Cascade PID balancer; the position integrator stops while φ_ref is clipped."""

    signal_names = ("phi_ref", "x_integral", "T_mean", "T_diff")

    def __init__(
        self, A: np.ndarray, B: np.ndarray, dt: float,
        k_px: NonNegative = 0.20, k_dx: NonNegative = 0.27, k_ix: NonNegative = 0.01,  # position PID (rad per m ...)
        k_pphi: NonNegative = 5.4, k_dphi: NonNegative = 1.26,  # pitch PD, N·m/rad, N·m·s/rad
        k_ppsi: NonNegative = 0.79, k_dpsi: NonNegative = 0.79,  # yaw PD, N·m/rad, N·m·s/rad
        max_tilt: Positive = 0.2,  # rad, the outer loop's tilt command limit
    ) -> None:
        super().__init__(A, B, dt)
        self.k_px, self.k_dx, self.k_ix = k_px, k_dx, k_ix
        self.k_pphi, self.k_dphi = k_pphi, k_dphi
        self.k_ppsi, self.k_dpsi = k_ppsi, k_dpsi
        self.max_tilt = max_tilt
        self._z = np.zeros(1)  # ∫e_x, m·s

    def reset(self) -> None:
        super().reset()
        self._z[:] = 0.0

    __call__ = Controller.call_kernel  # kernels.pid_cascade

    def compiled_law(self) -> Kernel:
        p = kernels.PID_CASCADE_PARAMS.pack(
            k_px=self.k_px, k_dx=self.k_dx, k_ix=self.k_ix, k_pphi=self.k_pphi, k_dphi=self.k_dphi,
            k_ppsi=self.k_ppsi, k_dpsi=self.k_dpsi, max_tilt=self.max_tilt, dt=self.dt)
        return Kernel(kernels.PID_CASCADE, p, self._z)

    def _gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Kx (2×6), Kz (2×1) of the unclipped cascade: u = −Kx e − Kz z, z = ∫e_x."""
        kp = self.k_pphi
        mean = np.array([kp * self.k_px, kp * self.k_dx, 0, 0, kp, self.k_dphi])
        yaw = np.array([0, 0, -self.k_ppsi, -self.k_dpsi, 0, 0])
        Kx = -np.vstack([mean + yaw, mean - yaw])
        Kz = -np.array([[kp * self.k_ix], [kp * self.k_ix]])
        return Kx, Kz

    def small_signal(self) -> SmallSignal:
        """The unclipped cascade at its period: z_{k+1} = z_k + dt e_x,k (forward Euler, as
        :meth:`__call__`), u_k = −Kx e_k − Kz z_k."""
        Kx, Kz = self._gains()
        G = np.zeros((1, 6))
        G[0, 0] = self.dt
        return SmallSignal(Kx, Kz, np.eye(1), G)

    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the unclipped cascade on the linear model, state [x; ∫e_x] (7 poles)."""
        Kx, Kz = self._gains()
        Acl = np.zeros((7, 7))
        Acl[:6, :6] = self.A - self.B @ Kx
        Acl[:6, 6:] = -self.B @ Kz
        Acl[6, 0] = 1.0
        ev = np.linalg.eigvals(Acl)
        return ev[np.argsort(ev.real)]
