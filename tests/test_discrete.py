"""The discrete-time H₂-SMC design against control.dlqr and against the sampled cost it claims."""

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from mip_mj import controllers
from mip_mj.analysis.sampled_loop import GAIN_MARGIN, analyse_law, box, sampling_aware_boundary_layer
from mip_mj.controllers.discrete import DISCRETE_BOUNDARY_LAYER, sampled_cost
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R
from mip_mj.robot.linear import discretize, state_space
from mip_mj.scenario import load

A, B = state_space()
Q, R = np.diag(PAPER_Q), PAPER_R * np.eye(2)
DT = 0.001


def test_sampled_cost_is_the_continuous_cost_over_one_hold_period():
    """[x0; u]ᵀ W [x0; u] = ∫₀^T x(t)ᵀQx(t) + uᵀRu dt with x(t) the ZOH response (quadrature)."""
    T = 0.02
    Qd, Rd, Nd = sampled_cost(A, B, Q, R, T)
    rng = np.random.default_rng(7)
    x0, u = rng.standard_normal(6), rng.standard_normal(2)

    def integrand(t):
        Phi, Gam = discretize(A, B, t) if t > 0 else (np.eye(6), np.zeros((6, 2)))
        x = Phi @ x0 + Gam @ u
        return x @ Q @ x + u @ R @ u

    exact, _ = scipy.integrate.quad(integrand, 0, T, epsabs=1e-13, epsrel=1e-11)
    assert x0 @ Qd @ x0 + 2 * x0 @ Nd @ u + u @ Rd @ u == pytest.approx(exact, rel=1e-8)


def test_discrete_design_is_dlqr_of_the_sampled_cost_and_schur():
    ctrl = controllers.make("h2smc_discrete", A, B, DT)
    Phi, Gam = discretize(A, B, DT)
    Qd, Rd, Nd = sampled_cost(A, B, Q, R, DT)
    K, _, E = control.dlqr(Phi, Gam, Qd, Rd, Nd)
    assert np.allclose(ctrl.K, K, rtol=1e-9, atol=1e-9)
    P = scipy.linalg.solve_discrete_are(Phi, Gam, Qd, Rd, s=Nd)  # independent Riccati solve
    assert np.allclose(np.linalg.solve(Rd + Gam.T @ P @ Gam, Gam.T @ P @ Phi + Nd.T), K, rtol=1e-6, atol=1e-8)
    assert np.abs(ctrl.sampled_poles()).max() < 1 and np.allclose(np.sort(np.abs(ctrl.sampled_poles())),
                                                                np.sort(np.abs(E)))
    Ad = Phi - Gam @ ctrl.K  # the surface's P: discrete Lyapunov, scaled so λ_max(2BᵀPB) = 1
    assert np.allclose(Ad.T @ ctrl.P @ Ad - ctrl.P, -ctrl.Q_lyap, atol=1e-9 * np.abs(ctrl.P).max())
    assert np.linalg.eigvalsh(ctrl.P)[0] > 0 and np.linalg.eigvalsh(ctrl.Gamma)[-1] == pytest.approx(1.0)


def test_discrete_gain_tends_to_the_continuous_h2_gain_as_the_period_shrinks():
    K_c = controllers.make("h2", A, B, DT).K
    errs = [np.abs(controllers.make("h2smc_discrete", A, B, dt).K - K_c).max() for dt in (1e-3, 1e-4, 1e-5)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.02 * errs[0]  # first order in the period


def test_discrete_default_boundary_layer_is_its_sampling_aware_one():
    sc = load("robustness", ["controller.name=h2smc_discrete", "controller.params={}"])
    best = sampling_aware_boundary_layer(sc)
    assert best <= DISCRETE_BOUNDARY_LAYER <= 1.05 * best
    law = controllers.make("h2smc_discrete", A, B, DT, boundary_layer=DISCRETE_BOUNDARY_LAYER / GAIN_MARGIN)
    assert analyse_law(law.small_signal(), box(sc), DT).schur
