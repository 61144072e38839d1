"""The designs for a real loop rate (controllers/robust.py, controllers/lmi.py): the delay-aware
LQR against python-control, the robust LMI's certificate on every corner of the ±25 % box, the
register's small-signal law against the augmented design, and the torques from a 5° tilt."""

import itertools

import numpy as np
import pytest
import scipy.linalg
from linear_loop import run_delayed  # tests/ is on sys.path

from mip_mj import controllers
from mip_mj.analysis.stability import closed_loop, spectral_radius
from mip_mj.controllers import DesignContext
from mip_mj.controllers.lmi import augment, delayed_cost, predictor, robust_gain
from mip_mj.controllers.robust import RegisterLaw
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import NOMINAL, TABLE1

A, B = state_space(NOMINAL)
#: Eq. 19 on the 256 corners of ±25 % of Table 1's 8 parameters, as sim.setup.design_box makes them.
BOX = tuple(state_space(NOMINAL.scaled(dict(zip(TABLE1, signs, strict=True))))
            for signs in itertools.product((0.75, 1.25), repeat=len(TABLE1)))
RATES = [(0.005, 1), (0.001, 0)]  # (control period s, delay periods): the board, and 1 kHz
NAMES = ("lqr_delay", "robust", "lqr_delay_smc", "robust_smc")
TILT = np.deg2rad(5.0)


@pytest.fixture(scope="module")
def designs():
    """Every design at both rates, through controllers.make with the box as its context."""
    return {(dt, d): {name: controllers.make(name, A, B, dt, context=DesignContext(d, BOX)) for name in NAMES}
            for dt, d in RATES}


def corner_plants(dt, d):
    return [augment(*discretize(Ai, Bi, dt), d) for Ai, Bi in BOX]


@pytest.mark.parametrize(("dt", "delay"), RATES)
def test_the_lmi_certificate_holds_on_every_corner(designs, dt, delay):
    ctrl = designs[(dt, delay)]["robust"]
    P, rho = ctrl.P, ctrl.rho
    assert np.linalg.eigvalsh(P).min() > 0
    assert rho < 1.0
    for Aa, Ba in corner_plants(dt, delay):
        Acl = Aa - Ba @ ctrl.K_a
        # A_clᵀ P A_cl − ρ² P ≺ 0, by its eigenvalues relative to P (P ≻ 0: the same sign)
        assert scipy.linalg.eigvalsh(Acl.T @ P @ Acl - rho**2 * P, P).max() < 0
        assert spectral_radius(Acl) < 1.0


@pytest.mark.parametrize(("dt", "delay"), RATES)
@pytest.mark.parametrize("name", NAMES)
def test_the_register_law_gives_the_design_loop(designs, dt, delay, name):
    """closed_loop() with the small-signal law (register as controller state) has the spectral
    radius of the augmented design matrix A_a − B_a K_a, on the nominal and on every corner: Schur."""
    ctrl = designs[(dt, delay)][name]
    law = ctrl.small_signal()
    assert law.K_z.shape == (2, 2 * delay) and law.F.shape == (2 * delay, 2 * delay)
    for Ai, Bi in ((A, B), *BOX):
        Phi, Gam = discretize(Ai, Bi, dt)
        Aa, Ba = augment(Phi, Gam, delay)
        ours = spectral_radius(Aa - Ba @ ctrl.small_gain())
        assert spectral_radius(closed_loop(Phi, Gam, law, delay)) == pytest.approx(ours, rel=1e-9)
        assert ours < 1.0


@pytest.mark.parametrize(("dt", "delay"), [*RATES, (0.002, 2)])
def test_lqr_delay_is_python_controls_dlqr_of_the_augmented_plant(dt, delay):
    import control

    ctrl = controllers.make("lqr_delay", A, B, dt, context=DesignContext(delay))
    Qa, Ra, Na = delayed_cost(A, B, ctrl.Q, ctrl.R, dt, delay)
    K, _, _ = control.dlqr(ctrl.A_a, ctrl.B_a, Qa, Ra, Na)
    np.testing.assert_allclose(ctrl.K_a, K, rtol=1e-8, atol=1e-12)
    # and it is the delay-free sampled LQR on the predicted state x_{k+d} (certainty equivalence)
    from mip_mj.controllers.discrete import sampled_cost

    K0, _, _ = control.dlqr(ctrl.Phi, ctrl.Gam, *sampled_cost(A, B, ctrl.Q, ctrl.R, dt))
    np.testing.assert_allclose(ctrl.K_a, K0 @ predictor(ctrl.Phi, ctrl.Gam, delay), rtol=1e-6, atol=1e-10)


@pytest.mark.parametrize(("dt", "delay"), RATES)
def test_the_lmi_on_the_nominal_alone_is_the_lqr(dt, delay):
    """Without corners and with ρ = 1 the SDP's least H₂ cost is the LQR's: the same gain."""
    lqr = controllers.make("lqr_delay", A, B, dt, context=DesignContext(delay), R=0.8)
    W = np.zeros_like(lqr.B_a)
    W[:6] = lqr.Gam
    Qa, Ra, Na = delayed_cost(A, B, lqr.Q, lqr.R, dt, delay)
    K, _ = robust_gain((lqr.A_a, lqr.B_a, W), [(lqr.A_a, lqr.B_a)], np.block([[Qa, Na], [Na.T, Ra]]),
                       delay, 1.0)
    np.testing.assert_allclose(K, lqr.K_a, rtol=5e-3, atol=5e-3 * np.abs(lqr.K_a).max())


@pytest.mark.parametrize("name", NAMES)
def test_a_5_degree_tilt_settles_at_200_hz_with_the_delay_within_the_torque_limit(designs, name):
    """The tilt settles within 10 s; the position returns slowly for robust (its slowest mode is
    −0.021 s⁻¹ at 200 Hz with the delay, whatever its weights: the common Lyapunov function's price)."""
    dt, delay = RATES[0]
    xs, us = run_delayed(designs[(dt, delay)][name], dt, delay, 120.0, [0, 0, 0, 0, TILT, 0])
    assert np.abs(us).max() < 2.5
    assert np.abs(xs[round(10 / dt):, 4]).max() < 1e-3
    half = len(xs) // 2
    assert np.linalg.norm(xs[-1]) < 0.5 * np.linalg.norm(xs[half])  # the whole state decays


@pytest.mark.parametrize(("dt", "delay"), RATES)
def test_call_is_the_small_signal_law(designs, dt, delay):
    """The linear designs' __call__ (register and all) runs exactly the loop closed_loop() builds."""
    ctrl = designs[(dt, delay)]["lqr_delay"]
    x0 = np.array([0.1, 0, 0.2, 0, TILT, 0])
    xs, _ = run_delayed(ctrl, dt, delay, 200 * dt, x0)
    M = closed_loop(*discretize(A, B, dt), ctrl.small_signal(), delay)
    w = np.concatenate([x0, np.zeros(M.shape[0] - 6)])
    for k in range(200):
        np.testing.assert_allclose(xs[k], w[:6], atol=1e-12)
        w = M @ w


def test_reset_clears_the_register(designs):
    ctrl = designs[RATES[0]]["robust"]
    ctrl.reset()
    first = [ctrl(0.0, np.array([0, 0, 0, 0, TILT, 0]), np.zeros(6)).copy() for _ in range(3)]
    ctrl.reset()
    assert not ctrl.z.any()
    again = [ctrl(0.0, np.array([0, 0, 0, 0, TILT, 0]), np.zeros(6)).copy() for _ in range(3)]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[0], first[1])  # the register is fed back


def test_the_registry_names_take_the_context_and_declare_their_parameters():
    for name in NAMES:
        assert controllers.base.takes_context(controllers.lookup(name))
    assert list(controllers.parameter_model(controllers.lookup("lqr_delay")).model_fields) == ["Q", "R"]
    assert set(controllers.parameter_model(controllers.lookup("robust_smc")).model_fields) == {
        "alpha", "beta", "epsilon", "k", "boundary_layer", "Q", "R", "decay", "center"}
    with pytest.raises(ValueError, match="unknown parameter"):
        controllers.make("robust", A, B, 0.005, context=DesignContext(1), rho=0.5)
    ctrl = controllers.make("lqr_delay", A, B, 0.005, context=DesignContext(1))
    assert ctrl.delay == 1 and isinstance(ctrl, RegisterLaw)
    assert ctrl.kernel() is None and ctrl.compiled_law() is None  # a Python law
    assert controllers.make("lqr_delay", A, B, 0.005).delay == 0  # no context: no delay


def test_an_empty_box_designs_on_the_nominal_alone_and_designs_are_cached():
    import time

    ctrl = controllers.make("robust", A, B, 0.005, context=DesignContext(1, ()))
    assert len(ctrl.corners) == 1 and ctrl.rho < 1
    t0 = time.perf_counter()
    again = controllers.make("robust", A, B, 0.005, context=DesignContext(1, ()))
    assert time.perf_counter() - t0 < 0.1  # from the cache: no SDP
    np.testing.assert_array_equal(again.K_a, ctrl.K_a)
    other = controllers.make("robust", A, B, 0.005, context=DesignContext(1, ()), center=0.0)
    assert not np.array_equal(other.K_a, ctrl.K_a)


@pytest.mark.parametrize("name", ["robust_smc", "lqr_delay_smc"])
def test_the_switching_term_and_its_small_signal_gain(designs, name):
    ctrl = designs[RATES[0]][name]
    gamma0 = (ctrl.epsilon + ctrl.k) / (1 - ctrl.beta)  # eq. 38 at e = 0
    law = ctrl.small_signal()
    np.testing.assert_allclose(law.K, ctrl.K_a[:, :6] + gamma0 / ctrl.boundary_layer * ctrl.S[:, :6])
    np.testing.assert_allclose(law.K_z, ctrl.K_a[:, 6:] + gamma0 / ctrl.boundary_layer * ctrl.S[:, 6:])
    # near e = 0 the law is its small-signal gain; far out u_sw is γ in size (eq. 39)
    ctrl.reset()
    tiny = np.array([0, 0, 0, 0, 1e-9, 0])
    np.testing.assert_allclose(ctrl(0.0, tiny, np.zeros(6)), -law.K @ tiny, rtol=1e-6)
    ctrl.reset()
    ctrl(0.0, np.array([0, 0, 0, 0, 1e6, 0]), np.zeros(6))
    assert np.linalg.norm(ctrl.signals[2:4]) == pytest.approx(gamma0, rel=1e-3)
    relay = controllers.make(name, A, B, 0.005, context=DesignContext(1, BOX), boundary_layer=0.0)
    with pytest.raises(ValueError, match="relay"):
        relay.small_signal()


def test_the_relay_decreases_v_outside_its_band(designs):
    """δ = 0 on the nominal: V(ξ_{k+1}) with u_sw is below V without it wherever ‖s‖ > γ/2."""
    ctrl = designs[RATES[0]]["robust_smc"]
    Acl = ctrl.A_a - ctrl.B_a @ ctrl.K_a
    Ps = ctrl.P / np.linalg.eigvalsh(2 * ctrl.B_a.T @ ctrl.P @ ctrl.B_a)[-1]
    rng = np.random.default_rng(0)
    checked = 0
    for direction in rng.normal(size=(200, Acl.shape[0])):
        gamma = ctrl.gain(0.0)
        xi = direction / np.linalg.norm(ctrl.S @ direction) * gamma * rng.uniform(0.1, 3.0)  # ‖s‖ ≈ 0.1–3 γ
        s, gamma = ctrl.S @ xi, ctrl.gain(np.linalg.norm(xi[:6]))
        if np.linalg.norm(s) <= gamma / 2:
            continue
        nxt = Acl @ xi
        with_sw = nxt + ctrl.B_a @ (-gamma * s / np.linalg.norm(s))
        assert with_sw @ Ps @ with_sw < nxt @ Ps @ nxt
        checked += 1
    assert checked > 50
