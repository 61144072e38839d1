"""Sampled-data analysis on the linear model: the zero-order-hold closed loop of a
controller's small-signal law, at nominal and on every corner of a ±fraction box.

The plant is eq. 19 on the corner's parameters, discretized exactly at the control period
(x_{k+1} = Φ x_k + Γ u_k, :func:`mip_mj.linear.discretize`); the controller is designed on
the scenario's nominal model and enters through
:meth:`mip_mj.controllers.Controller.small_signal` (u_k = −K e_k − K_z z_k,
z_{k+1} = F z_k + G e_k; for the sliding-mode designs K includes the boundary layer's gain
(γ/δ)·2BᵀP). A computation delay of d periods (``sim.control_delay``: the torque applied
during period k is u_{k−d}) is a shift register of the last d commands. The loop is
asymptotically stable exactly when the spectral radius ρ of the augmented matrix is < 1
(Schur); ρ ≥ 1 on a corner predicts a fall or a limit cycle there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mip_mj.controllers import SmallSignal, lookup, make, parameter_model
from mip_mj.linear import discretize, state_space
from mip_mj.params import MipParams
from mip_mj.scenario import Scenario, ScenarioError, Sweep
from mip_mj.sweep.designs import design

#: A corner is predicted to fail when ρ ≥ 1 (not Schur).
SCHUR_LIMIT = 1.0
#: The margin of the sampling-aware boundary layer: Schur with the switching gain γ/δ doubled
#: (6 dB). A spectral-radius margin (ρ ≤ ρ_max < 1) cannot serve here: the slow modes of every
#: design sit at |z| = e^{−T/τ} ≈ 0.999 at 1 kHz whatever δ is.
GAIN_MARGIN = 2.0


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
class Corner:
    """One plant of the box: index (the corner sweep's episode index), factors (×nominal)
    and the ZOH matrices of eq. 19 on it at the control period."""

    index: int
    factors: dict[str, float]
    Phi: np.ndarray
    Gam: np.ndarray


@dataclass(frozen=True)
class Box:
    """The scenario's ±fraction box: the nominal plant and its 2^k corners."""

    fraction: float
    names: tuple[str, ...]
    nominal: Corner
    corners: tuple[Corner, ...]


def corner_plant(index: int, params: MipParams, factors: dict[str, float], dt: float) -> Corner:
    A, B = state_space(params.scaled(factors))
    return Corner(index, factors, *discretize(A, B, dt))


def box(sc: Scenario) -> Box:
    """The box of the scenario's sweep section (fraction, names), else of
    ``robot.randomize``; corners in the order of ``sweep.method=corners`` with n = 2^k.
    With neither, the box is the nominal plant alone (no corners)."""
    base, dt = sc.base_params(), sc.sim.control_period
    if sc.sweep is not None:
        fraction, names = sc.sweep.fraction, sc.sweep.names
    elif sc.robot.randomize is not None:
        fraction, names = sc.robot.randomize.fraction, sc.robot.randomize.names
    else:
        return Box(0.0, (), corner_plant(-1, base, {}, dt), ())
    n = 2 ** len(names)
    factors = design(Sweep(method="corners", fraction=fraction, names=names, episodes=n), 0, n)
    corners = tuple(corner_plant(i, base, f or {}, dt) for i, f in enumerate(factors))
    return Box(fraction, tuple(names), corner_plant(-1, base, {}, dt), corners)


@dataclass(frozen=True)
class Analysis:
    """Spectral radius of the sampled small-signal loop at nominal and on each corner."""

    dt: float  # s
    delay: int  # control periods
    box: Box
    nominal_rho: float
    rho: tuple[float, ...]  # per corner, in corner order

    @property
    def failing(self) -> list[int]:
        """Indices of the corners predicted to fail (ρ ≥ 1)."""
        return [i for i, r in enumerate(self.rho) if r >= SCHUR_LIMIT]

    @property
    def max_rho(self) -> float:
        """The largest ρ, nominal included."""
        return max((self.nominal_rho, *self.rho))

    @property
    def schur(self) -> bool:
        """Schur at nominal and on every corner."""
        return self.max_rho < SCHUR_LIMIT


def analyse_law(law: SmallSignal, bx: Box, dt: float, delay: int = 0) -> Analysis:
    """ρ of ``law`` in closed loop with the nominal plant and with every corner of ``bx``."""
    rho = tuple(spectral_radius(closed_loop(c.Phi, c.Gam, law, delay)) for c in bx.corners)
    return Analysis(dt, delay, bx, spectral_radius(closed_loop(bx.nominal.Phi, bx.nominal.Gam, law, delay)), rho)


def schur_boundary_layer(law_for: Callable[[float], SmallSignal], bx: Box, dt: float, delay: int = 0,
                         bracket: Sequence[float] = (1e-5, 1.0), rel_tol: float = 1e-4) -> float:
    """The smallest δ (log bisection to ``rel_tol``) whose law ``law_for(δ)`` is Schur
    (ρ < 1) on every corner of ``bx``. Assumes a larger δ (a weaker switching gain γ/δ)
    never makes a corner unstable (tests/test_sampled.py scans it); checks the bracket."""
    def schur(delta: float) -> bool:
        return analyse_law(law_for(delta), bx, dt, delay).max_rho < SCHUR_LIMIT

    lo, hi = bracket
    if not schur(hi):
        raise ValueError(f"even boundary_layer = {hi:g} leaves the sampled loop unstable on some corner")
    if schur(lo):
        return lo
    while hi / lo > 1 + rel_tol:
        mid = float(np.sqrt(lo * hi))
        lo, hi = (lo, mid) if schur(mid) else (mid, hi)
    return hi


def boundary_layer_law(sc: Scenario) -> Callable[[float], SmallSignal]:
    """δ → the small-signal law of the scenario's controller (designed on its nominal model,
    at its control period) with ``boundary_layer`` = δ."""
    A, B = state_space(sc.base_params())
    spec, dt = sc.controller, sc.sim.control_period
    if "boundary_layer" not in parameter_model(lookup(spec.name)).model_fields:
        raise ScenarioError(f"{sc.source}: controller.name: {spec.name!r} has no boundary_layer")
    return lambda delta: make(spec.name, A, B, dt, **{**spec.params, "boundary_layer": delta}).small_signal()


def sampling_aware_boundary_layer(sc: Scenario, gain_margin: float = GAIN_MARGIN) -> float:
    """``gain_margin`` × :func:`schur_boundary_layer` for the scenario's controller, box, control
    period and delay: the smallest δ whose sampled small-signal loop stays Schur on every
    corner even with its switching gain γ/δ multiplied by ``gain_margin``."""
    law = boundary_layer_law(sc)
    return gain_margin * schur_boundary_layer(law, box(sc), sc.sim.control_period, sc.sim.control_delay)
