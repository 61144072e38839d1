"""The paper's linear model (eqs. 19–28) from a parameter set.

State ``[x, ẋ, ψ, ψ̇, φ, φ̇]`` (eq. 13), input ``[T1, T2]`` wheel torques in N·m (T1 the
right wheel). Linearised at upright rest (eqs. 14–15).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mip_mj import solvers
from mip_mj.robot.params import NOMINAL, MipParams


@dataclass(frozen=True)
class Coefficients:
    """a1, a2, b1 (= b2), b3 (= b4), b5 (= b6) of eqs. 21–28, SI units."""

    a1: float  # m·s⁻² per rad
    a2: float  # s⁻²
    b1: float  # m·s⁻² per N·m
    b3: float  # rad·s⁻² per N·m
    b5: float  # rad·s⁻² per N·m


def coefficients(p: MipParams = NOMINAL) -> Coefficients:
    """Eqs. 21–28. With M = M_b + 2M_w + 2I_a/R² and J = M_b h² + I_x the planar
    dynamics are M ẍ + M_b h φ̈ = T/R and M_b h ẍ + J φ̈ − M_b g h φ = −T (T = T1 + T2);
    eqs. 21–24 and 27–28 share the determinant R²(M J − (M_b h)²)."""
    M = p.M_b + 2 * p.M_w + 2 * p.I_a / p.R**2
    J = p.M_b * p.h**2 + p.I_x
    det = M * J - (p.M_b * p.h) ** 2
    return Coefficients(
        a1=-((p.M_b * p.h) ** 2) * p.g / det,  # eq. 21
        a2=M * p.M_b * p.g * p.h / det,  # eq. 22
        b1=(J / p.R + p.M_b * p.h) / det,  # eqs. 23–24
        b3=p.l / (p.R * (2 * (p.M_w + p.I_a / p.R**2) * p.l**2 + p.I_z)),  # eqs. 25–26
        b5=(M + p.M_b * p.h / p.R) / det,  # eqs. 27–28
    )


def state_space(p: MipParams = NOMINAL) -> tuple[np.ndarray, np.ndarray]:
    """The linear model of eq. 19, ẋ = A x + B u, about the upright.

    Parameters
    ----------
    p : MipParams
        The robot's parameters (Table 1 by default).

    Returns
    -------
    A : numpy.ndarray
        (6, 6), 1/s and 1/s² entries, on the state ``[x, ẋ, ψ, ψ̇, φ, φ̇]`` (eq. 13).
    B : numpy.ndarray
        (6, 2), the response to the wheel torques ``[T1, T2]`` in N·m (eqs. 21–28).
    """
    c = coefficients(p)
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, 4] = c.a1
    A[5, 4] = c.a2
    B = np.array(
        [
            [0.0, 0.0],
            [c.b1, c.b1],
            [0.0, 0.0],
            [c.b3, -c.b3],
            [0.0, 0.0],
            [-c.b5, -c.b5],
        ]
    )
    return A, B


def open_loop_poles(p: MipParams = NOMINAL) -> np.ndarray:
    """Eigenvalues of A (1/s), sorted by real part."""
    A, _ = state_space(p)
    ev = np.linalg.eigvals(A)
    return ev[np.argsort(ev.real)]


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization, x[k+1] = Φ x[k] + Γ u[k].

    Parameters
    ----------
    A, B : numpy.ndarray
        The continuous model (n × n, n × m).
    dt : float
        The hold period, s.

    Returns
    -------
    Phi, Gamma : numpy.ndarray
        e^{A dt} and ∫₀^dt e^{A s} ds B, from one matrix exponential (Van Loan).
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = solvers.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def simulate_linear(
    A: np.ndarray,
    B: np.ndarray,
    controller: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    x0: np.ndarray,
    duration: float,
    dt: float,
    reference: Callable[[float], np.ndarray] | None = None,
    disturbance: Callable[[float, np.ndarray], np.ndarray] | None = None,
    torque_limit: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 19 in closed loop, exact between samples (the controller's ZOH at ``dt``).

    Parameters
    ----------
    A, B : numpy.ndarray
        The model (:func:`state_space`).
    controller : callable
        ``controller(t, x, r) -> [T1, T2]`` (N·m): any :class:`mip_mj.controllers.Controller`.
    x0 : numpy.ndarray
        The initial state (6,), SI units and radians.
    duration, dt : float
        The run's length and the control period, s.
    reference : callable, optional
        ``reference(t) -> r`` (6,); zero when None.
    disturbance : callable, optional
        ``disturbance(t, x) -> w``: a matched torque (N·m, (2,)) added to the input after
        saturation (eq. 36).
    torque_limit : float, optional
        Saturation of each wheel torque, N·m.

    Returns
    -------
    t : numpy.ndarray
        (N,) s, N = duration/dt + 1.
    x : numpy.ndarray
        (N, 6) the state at each sample.
    u : numpy.ndarray
        (N, 2) the saturated torques held from each sample, N·m.
    """
    Phi, Gam = discretize(A, B, dt)
    n = round(duration / dt)
    t = np.arange(n + 1) * dt
    xs, us = np.zeros((n + 1, 6)), np.zeros((n + 1, 2))
    x = np.asarray(x0, dtype=float).copy()
    zero = np.zeros(6)
    for k in range(n + 1):
        xs[k] = x
        r = zero if reference is None else reference(t[k])
        u = np.asarray(controller(t[k], x, r), dtype=float)
        if torque_limit is not None:
            u = np.clip(u, -torque_limit, torque_limit)
        us[k] = u
        w = u if disturbance is None else u + disturbance(t[k], x)
        x = Phi @ x + Gam @ w
    return t, xs, us
