"""The sampled, delayed plant of a design and the LMI of :mod:`mip_mj.controllers.robust`.

A computation delay of d control periods (``sim.control_delay``: the torque applied in period
k is the command u_{k−d}) makes the plant, ZOH-sampled at T (:func:`mip_mj.robot.linear.discretize`),
x_{k+1} = Φ x_k + Γ u_{k−d}; with the register of the last d commands it is the delay-free
ξ_{k+1} = A_a ξ_k + B_a u_k on ξ_k = [x_k; u_{k−1}; …; u_{k−d}] (:func:`augment`, the layout of
:func:`mip_mj.analysis.stability.closed_loop`).

:func:`robust_gain` finds, with cvxpy and CLARABEL, one state feedback u = −K ξ for a set of such
plants (a parameter box's corners) with one quadratic Lyapunov function V = ξᵀPξ for all of them.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from mip_mj import solvers
from mip_mj.controllers.discrete import sampled_cost
from mip_mj.robot.linear import discretize

#: u = [T1, T2] = E v, v = [(T1 + T2)/2, (T1 − T2)/2]: eq. 19 splits in these inputs on every
#: parameter set (the planar x, ẋ, φ, φ̇ feel only v1; the yaw ψ, ψ̇ of eq. 18 only v2).
COMMON_DIFFERENTIAL = np.array([[1.0, 1.0], [1.0, -1.0]])


def augment(Phi: np.ndarray, Gam: np.ndarray, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """A_a, B_a of the sampled plant with ``delay`` periods of delay, on ξ = [x; u_{k−1}; …; u_{k−d}]."""
    n, m = Gam.shape
    if delay == 0:
        return Phi, Gam
    N = n + m * delay
    A, B = np.zeros((N, N)), np.zeros((N, m))
    A[:n, :n], A[:n, N - m:] = Phi, Gam  # x_{k+1} = Φ x_k + Γ u_{k−d}
    B[n:n + m] = np.eye(m)  # the new command enters the first slot …
    A[n + m:, n:N - m] = np.eye(m * (delay - 1))  # … and the others shift by one
    return A, B


def predictor(Phi: np.ndarray, Gam: np.ndarray, delay: int) -> np.ndarray:
    """C (n × n + m·d) with x_{k+d} = C ξ_k: the state that u_k first acts on, fixed by ξ_k."""
    slots = [np.linalg.matrix_power(Phi, j - 1) @ Gam for j in range(1, delay + 1)]  # u_{k−j}
    return np.hstack([np.linalg.matrix_power(Phi, delay), *slots])


def delayed_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, dt: float, delay: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q_a, R_a, N_a on [ξ_k; u_k]: the exactly sampled cost ∫ xᵀQx + uᵀRu dt (eq. 43,
    :func:`mip_mj.controllers.discrete.sampled_cost`) of the period in which u_k is applied,
    [x_{k+d}; u_k]ᵀ [[Q_d, N_d], [N_dᵀ, R_d]] [x_{k+d}; u_k] with x_{k+d} = C ξ_k. Summed over k it
    differs from the cost of the delayed loop only by its first d periods, which ξ_0 alone fixes:
    the same minimiser. (The register is weighted through C, not by a weight of its own.)"""
    Phi, Gam = discretize(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B, Q, R, dt)
    C = predictor(Phi, Gam, delay)
    Qa = C.T @ Qd @ C
    return 0.5 * (Qa + Qa.T), Rd, C.T @ Nd


def certified_rate(P: np.ndarray, closed_loops: Sequence[np.ndarray]) -> float:
    """The smallest ρ with A_clᵀ P A_cl ⪯ ρ² P for every closed loop (max of ‖A_cl‖ in the P-norm)."""
    L = np.linalg.cholesky(P)  # P = L Lᵀ: ‖A‖_P = ‖Lᵀ A L⁻ᵀ‖₂
    Li = np.linalg.inv(L)
    return max(float(np.linalg.norm(L.T @ M @ Li.T, 2)) for M in closed_loops)


def _blocks(plants: Sequence[tuple[np.ndarray, ...]], cost: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(states, inputs) of the independent subsystems: the connected components of what couples
    states and inputs in any plant or in the cost (an entry above 1e-12 of its matrix's largest)."""
    n = plants[0][0].shape[0]
    link = np.abs(cost) > 1e-12 * np.abs(cost).max()
    for Aa, *inputs in plants:
        link[:n, :n] |= np.abs(Aa) > 1e-12 * np.abs(Aa).max()
        for Bm in inputs:
            link[:n, n:] |= np.abs(Bm) > 1e-12 * np.abs(Bm).max()
    from scipy.sparse.csgraph import connected_components  # here: scipy.sparse costs ~35 ms to import
    _, label = connected_components(link | link.T, directed=False)
    return [(np.flatnonzero(label[:n] == b), np.flatnonzero(label[n:] == b)) for b in np.unique(label)]


def _solve_block(corners: list[tuple[np.ndarray, np.ndarray]], nominal: tuple[np.ndarray, ...],
                 L: np.ndarray, rho: float, center: float) -> tuple[np.ndarray, np.ndarray]:
    """K, X of one subsystem (the SDP of :func:`robust_gain`)."""
    import cvxpy as cp  # here: importing cvxpy costs ~1 s, which only this design needs

    n, m = nominal[1].shape
    X, Y, Z = cp.Variable((n, n), symmetric=True), cp.Variable((m, n)), cp.Variable((L.shape[0],) * 2, symmetric=True)
    CX = L[:, :n] @ X - L[:, n:] @ Y  # (L_ξ − L_u K) X
    A0, B0, W0 = nominal
    cons = [cp.bmat([[Z, CX], [CX.T, X]]) >> 0,  # Z ⪰ C_cl X C_clᵀ
            cp.bmat([[X - W0 @ W0.T, A0 @ X - B0 @ Y], [(A0 @ X - B0 @ Y).T, X]]) >> 0]  # X ⪰ A_cl X A_clᵀ + B_w B_wᵀ
    for Ai, Bi in corners:  # (A_cl − cI)ᵀ P (A_cl − cI) ⪯ (ρ − c)² P, P = X⁻¹
        M = (Ai - center * np.eye(n)) @ X - Bi @ Y
        cons.append(cp.bmat([[(rho - center) ** 2 * X, M.T], [M, X]]) >> 0)
    problem = cp.Problem(cp.Minimize(cp.trace(Z)), cons)
    try:
        with warnings.catch_warnings():  # "may be inaccurate": the caller checks the certificate
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver="CLARABEL")
    except cp.error.SolverError as e:
        raise ValueError(f"the robust LMI was not solved ({e}); try a smaller decay or center") from None
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise ValueError(f"the robust LMI is {problem.status}: no common quadratic Lyapunov function "
                         f"with decay {rho:.6f} per period; try a smaller decay or center")
    return Y.value @ np.linalg.inv(X.value), X.value


def robust_gain(nominal: tuple[np.ndarray, np.ndarray, np.ndarray], corners: Sequence[tuple[np.ndarray, np.ndarray]],
                cost: np.ndarray, delay: int, rho: float, center: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """K, P: u = −K ξ with A_clᵀ P A_cl ⪯ ρ² P on every corner, of least guaranteed nominal H₂ cost.

    The SDP in X = P⁻¹ ≻ 0, Y = K X (one quadratic Lyapunov function for every corner):
    minimise trace Z subject to [[Z, (L_ξ − L_u K) X], [·ᵀ, X]] ⪰ 0 and
    [[X − B_w B_wᵀ, A_cl X], [·ᵀ, X]] ⪰ 0 on the nominal (trace Z bounds its H₂ norm from the
    matched disturbance B_w to the cost output L [ξ; u], LᵀL = ``cost``: eqs. 29, 36, 43), and on
    every corner i the disk LMI [[(ρ − c)² X, ((A_i − cI) X − B_i Y)ᵀ], [·, X]] ⪰ 0, i.e.
    ‖A_cl,i − cI‖_P ≤ ρ − c, so ‖A_cl,i‖_P ≤ ρ: A_cl,iᵀ P A_cl,i ⪯ ρ² P and the poles lie in the
    disk of centre c and radius ρ − c. c = 0 is the plain decay-rate LMI; c > 0 keeps the poles
    off z = −1 too.

    Parameters
    ----------
    nominal : (A_a, B_a, B_w)
        The plant the cost is taken on, and its disturbance input.
    corners : sequence of (A_a, B_a)
        The plants V must decrease on (the nominal among them to certify it at ρ too).
    cost : numpy.ndarray
        [[Q_a, N_a], [N_aᵀ, R_a]] on [ξ; u] (:func:`delayed_cost`), positive semidefinite.
    delay : int
        The register's length d (ξ = [x; u_{k−1}; …; u_{k−d}]).
    rho, center : float
        The decay rate per period (< 1) and the disk's centre c (0 ≤ c < ρ).

    Returns
    -------
    K, P : numpy.ndarray
        The gain (m × n) and the Lyapunov matrix (n × n). Solved per independent subsystem
        (:func:`_blocks`; eq. 19's planar and yaw parts in the inputs :data:`COMMON_DIFFERENTIAL`),
        which loses nothing: the diagonal blocks of a common P for the whole are common P's of
        the parts. ValueError where no P is found; a solution CLARABEL calls inaccurate is
        returned, to be checked (:func:`certified_rate`, as ``robust`` does).
    """
    n, m = nominal[1].shape
    E = COMMON_DIFFERENTIAL if m == 2 else np.eye(m)
    S = solvers.block_diag(np.eye(n - m * delay), *[E] * delay)  # ξ = S ξ_v: the register in v too
    Si = np.linalg.inv(S)
    in_v = [(Si @ A @ S, Si @ B @ E) for A, B in corners]
    A0, B0, W0 = Si @ nominal[0] @ S, Si @ nominal[1] @ E, Si @ nominal[2] @ E
    SE = solvers.block_diag(S, E)
    cost = SE.T @ cost @ SE
    K, X = np.zeros((m, n)), np.zeros((n, n))
    for s, i in _blocks([*in_v, (A0, B0, W0)], cost):
        si = np.r_[s, n + i]
        lam, V = np.linalg.eigh(cost[np.ix_(si, si)])
        keep = lam > 1e-12 * max(lam.max(), 0.0)
        L = np.sqrt(lam[keep])[:, None] * V[:, keep].T  # LᵀL = the block's cost
        if not i.size:
            raise ValueError(f"no input reaches states {s.tolist()}: no feedback can place them")
        parts = ((A[np.ix_(s, s)], B[np.ix_(s, i)]) for A, B in in_v)  # equal corners once (+0.0: no −0)
        unique = {(np.round(a, 12) + 0.0).tobytes() + (np.round(b, 12) + 0.0).tobytes(): (a, b) for a, b in parts}
        nom = (A0[np.ix_(s, s)], B0[np.ix_(s, i)], W0[np.ix_(s, i)])
        K[np.ix_(i, s)], X[np.ix_(s, s)] = _solve_block(list(unique.values()), nom, L, rho, center)
    P = Si.T @ np.linalg.inv(X) @ Si  # back to [x; u_{k−1}; …] and u = E v
    return E @ K @ Si, 0.5 * (P + P.T)
