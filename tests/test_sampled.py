"""The sampled-data analysis against hand-checked loops, against the controllers' own laws,
and against the MuJoCo robot (delay and predicted failures)."""

import json

import numpy as np
import pytest

from mip_mj import analyze, controllers
from mip_mj.analysis import sampled_loop as sampled
from mip_mj.controllers import SmallSignal
from mip_mj.controllers.smc import SAMPLING_AWARE_BOUNDARY_LAYER
from mip_mj.robot.linear import state_space
from mip_mj.scenario import load
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.verdict.metrics import total_variation_rate

A, B = state_space()
DT = 0.001


def test_double_integrator_loop_matches_the_hand_computed_eigenvalues():
    """ẍ = u, ZOH T = 0.1, u = −10 x − 5 ẋ: Φ − ΓK has trace 2 − k1T²/2 − k2T = 1.45 and
    determinant 1 − k2T + k1T²/2 = 0.55, complex roots, so ρ = √0.55."""
    T = 0.1
    Phi, Gam = np.array([[1, T], [0, 1]]), np.array([[T * T / 2], [T]])
    M = sampled.closed_loop(Phi, Gam, SmallSignal(np.array([[10.0, 5.0]]), np.zeros((1, 0)),
                                                   np.zeros((0, 0)), np.zeros((0, 2))))
    assert np.trace(M) == pytest.approx(1.45) and np.linalg.det(M) == pytest.approx(0.55)
    assert sampled.spectral_radius(M) == pytest.approx(np.sqrt(0.55))


def test_scalar_loop_with_delay_and_with_an_integrator_by_hand():
    """ẋ = u (Φ = 1, Γ = T). Delay 1: z² − z + kT = 0, a double root 1/2 at kT = 1/4, |z| = 1
    at kT = 1. Integrator z' = z + T e, u = −k e − k_i z: (λ − 1 + kT)(λ − 1) + k_i T² = 0,
    a double root 3/4 at kT = 1/2, k_i T² = 1/16."""
    T = 0.01
    Phi, Gam = np.ones((1, 1)), np.full((1, 1), T)

    def static(k):
        return SmallSignal(np.array([[k]]), np.zeros((1, 0)), np.zeros((0, 0)), np.zeros((0, 1)))

    assert sampled.spectral_radius(sampled.closed_loop(Phi, Gam, static(0.25 / T), 1)) == pytest.approx(0.5, abs=1e-6)
    assert sampled.spectral_radius(sampled.closed_loop(Phi, Gam, static(1 / T), 1)) == pytest.approx(1.0)
    assert sampled.spectral_radius(sampled.closed_loop(Phi, Gam, static(0.5 / T), 0)) == pytest.approx(0.5)
    pi = SmallSignal(np.array([[0.5 / T]]), np.array([[1 / 16 / T**2]]), np.eye(1), np.array([[T]]))
    assert sampled.spectral_radius(sampled.closed_loop(Phi, Gam, pi)) == pytest.approx(0.75, abs=1e-6)
    two = sampled.closed_loop(Phi, Gam, static(0.25 / T), 2)  # z³ − z² + kT = 0
    assert np.allclose(np.sort_complex(np.linalg.eigvals(two)), np.sort_complex(np.roots([1, -1, 0, 0.25])))


@pytest.mark.parametrize("name", ["h2", "h2smc", "smc", "pid", "ibsmc", "optimal_smc", "h2smc_discrete"])
def test_small_signal_law_is_the_controller_near_zero_error(name):
    """The controller's own law on a small random error sequence (‖s‖ ≪ δ) equals
    u_k = −K e_k − K_z z_k, z_{k+1} = F z_k + G e_k, to 1e-4 relative."""
    ctrl = controllers.make(name, A, B, DT)
    law = ctrl.small_signal()
    ctrl.reset()
    e = 1e-9 * np.random.default_rng(3).standard_normal((20, 6))
    z = np.zeros(law.F.shape[0])
    for ek in e:
        u = np.array(ctrl(0.0, ek, np.zeros(6)))
        expected = -law.K @ ek - law.K_z @ z
        assert np.allclose(u, expected, rtol=1e-4, atol=1e-6 * np.abs(expected).max())
        z = law.F @ z + law.G @ ek


def test_relay_has_no_small_signal_law():
    with pytest.raises(ValueError, match="relay"):
        controllers.make("h2smc", A, B, DT, boundary_layer=0.0).small_signal()


def test_h2_is_schur_on_every_corner_at_1khz_and_not_with_one_period_of_delay():
    bx = sampled.box(load("robustness"))
    law = controllers.make("h2", A, B, DT).small_signal()
    assert len(bx.corners) == 256
    assert sampled.analyse_law(law, bx, DT).schur
    delayed = sampled.analyse_law(law, bx, DT, delay=1)
    assert not delayed.schur and 0 < len(delayed.failing) < 256


def test_the_shipped_boundary_layer_is_the_sampling_aware_one():
    """Schur on all 256 corners with the switching gain doubled (δ/2), and no more than 5 %
    above the smallest such δ (it is rounded up); larger δ stay Schur (the bisection's premise)."""
    sc = load("robustness")
    law = sampled.boundary_layer_law(sc)
    bx = sampled.box(sc)
    assert make_controller(sc).boundary_layer == SAMPLING_AWARE_BOUNDARY_LAYER
    assert sampled.analyse_law(law(SAMPLING_AWARE_BOUNDARY_LAYER / sampled.GAIN_MARGIN), bx, DT).schur
    best = sampled.sampling_aware_boundary_layer(sc)
    assert best <= SAMPLING_AWARE_BOUNDARY_LAYER <= 1.05 * best
    assert not sampled.analyse_law(law(0.95 * best / sampled.GAIN_MARGIN), bx, DT).schur
    assert all(sampled.analyse_law(law(d), bx, DT).schur for d in np.geomspace(best / 2, 1.0, 8))
    paper = sampled.analyse_law(law(1e-3), bx, DT)
    assert not paper.schur and paper.nominal_rho < 1


def test_delay_in_the_loop_shifts_the_applied_torque_by_d_periods():
    sc = load("nominal", ["sim.duration=0.2", "sim.control_delay=3"])
    tr = simulate(sc)
    assert np.all(tr.u[:3] == 0.0)
    limit = sc.actuator.torque_limit
    assert np.allclose(tr.u[3:-1], np.clip(tr.u_cmd[:-4], -limit, limit))


@pytest.mark.parametrize("delay", [0, 1])
def test_mujoco_with_delay_follows_the_analysed_closed_loop(delay):
    """From a 0.5° tilt, the robot under H₂ with d periods of delay follows the analysis's
    augmented matrix (x_{k+1} = M x_k, the register empty at k = 0): x and φ within 3 % of
    their peak, the rates within 10 % after the first 5 ms (the first torque step excites the
    fast mode, where MuJoCo's contact and eq. 19 differ most)."""
    sc = load("nominal", ["controller.name=h2", "controller.params={}", "initial.phi=0.0087",
                          "sim.duration=0.3", f"sim.control_delay={delay}"])
    tr = simulate(sc)
    bx = sampled.box(sc)
    M = sampled.closed_loop(bx.nominal.Phi, bx.nominal.Gam, make_controller(sc).small_signal(), delay)
    x = np.zeros(M.shape[0])
    x[:6] = tr.state[0]
    pred = [x[:6]]
    for _ in range(len(tr.t) - 1):
        x = M @ x
        pred.append(x[:6])
    pred = np.array(pred)
    for i, tol, k0 in ((0, 0.03, 0), (4, 0.03, 0), (1, 0.1, 5), (5, 0.1, 5)):  # x, φ, ẋ, φ̇
        assert np.abs(tr.state[k0:, i] - pred[k0:, i]).max() < tol * np.abs(pred[:, i]).max()


def test_a_corner_the_analysis_calls_unstable_fails_on_mujoco_and_the_default_holds_it():
    """Corner #0 (every parameter −25 %): ρ > 1 for δ = 1e-3, and for H₂ with one period of
    delay; on the robot both chatter or fall, while the default δ holds it quietly."""
    sc = load("robustness", ["sim.duration=6"])
    bx = sampled.box(sc)
    params = sc.base_params().scaled(bx.corners[0].factors)

    def run(*sets):
        s = load("robustness", ["sim.duration=6", *sets])
        rho = sampled.analyse_law(make_controller(s).small_signal(), bx, DT, s.sim.control_delay).rho[0]
        tr = simulate(s, params)
        after = tr.t >= 1.0
        return rho, tr.status, total_variation_rate(tr.t[after], tr.u[after])

    for sets in (["controller.params.boundary_layer=0.001"],
                 ["controller.name=h2", "controller.params={}", "sim.control_delay=1"]):
        rho, status, tv = run(*sets)
        assert rho > 1 and (status != "ok" or tv > 10), (sets, rho, status, tv)
    rho, status, tv = run()
    assert rho < 1 and status == "ok" and tv < 5


def test_analyze_command_exit_codes_and_json(capsys):
    assert analyze.main(["robustness", "--set", "controller.params.boundary_layer=0.001", "--json"]) == 1
    rec = json.loads(capsys.readouterr().out)
    assert rec["failing"] and not rec["schur"] and len(rec["corners"]) == 256
    assert all(c["fails"] == (c["rho"] >= 1) for c in rec["corners"])
    assert analyze.main(["robustness"]) == 0
    assert "0/256 corners predicted to fail" in capsys.readouterr().out
    assert analyze.main(["nominal"]) == 0
    capsys.readouterr()
    assert analyze.main(["robustness", "--set", "controller.params.boundary_layer=0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "relay" in err and "\n" not in err
    assert analyze.main(["robustness", "--set", "sim.control_delay=-1"]) == 2
    assert "sim.control_delay" in capsys.readouterr().err


def test_episode_takes_no_negative_delay():
    with pytest.raises(Exception, match="control_delay"):
        Episode(load("nominal", ["sim.control_delay=-2"]))
