"""Stability of the sampled loop: modes split slow/fast, the noise floor against a simulation
of the same linear loop, the robust margin against a brute-force scan, and the analysis
command's margins."""

import json

import numpy as np
import pytest

from mip_mj import analyze, controllers
from mip_mj.analysis import sampled_loop as sampled
from mip_mj.analysis.robust_margin import Scaled, robust_margin
from mip_mj.analysis.stability import SCHUR_TOL, closed_loop, modes, noise_torque_rms, robot_modes
from mip_mj.controllers import SmallSignal
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.params import NOMINAL
from mip_mj.scenario import load

DT = 1e-3
A, B = state_space(NOMINAL)


def test_modes_split_the_slow_integrators_from_the_fast_ones():
    M = np.diag([0.999, 0.998, 0.5, -0.9])  # slow: 1 and 2 s⁻¹; fast: |ln 0.5|/T, a mode near z = −1
    m = modes(M, DT)
    assert m.rho == 0.999 and m.rho_slow == 0.999 and m.rho_fast == 0.9
    assert m.stable and m.fast_degree == pytest.approx(0.1) and m.robustness == pytest.approx(0.1)
    unstable = modes(np.diag([0.999, -1.05]), DT)
    assert not unstable.stable and unstable.robustness == pytest.approx(1 / 1.05 - 1)
    marginal = modes(np.array([[1.0, DT], [0.0, 1.0]]), DT)  # an uncontrolled heading: a double 1
    assert not marginal.stable and marginal.rho >= 1 - SCHUR_TOL


def test_the_paper_designs_slow_and_fast_modes():
    law = controllers.make("h2smc", A, B, DT).small_signal()
    m = robot_modes(law, NOMINAL, DT)
    assert 0.998 < m.rho_slow < 1 and m.rho == m.rho_slow  # the slow modes set ρ ...
    assert 0.3 < m.rho_fast < 0.8  # ... the fast ones say how far instability is


def test_the_noise_floor_is_the_linear_loops_torque_rms():
    """Simulate x_{k+1} = Φx + Γu, u = −K(x + n) with white n: the sample RMS of u matches."""
    law = controllers.make("h2", A, B, DT).small_signal()
    std = np.array([0.001, 0.0, 0.0, 0.01, 0.001, 0.01])
    predicted = noise_torque_rms(law, NOMINAL, DT, 0, std)
    Phi, Gam = discretize(A, B, DT)
    rng = np.random.default_rng(0)
    x, us = np.zeros(6), []
    for _ in range(60_000):
        u = -law.K @ (x + std * rng.standard_normal(6))
        x = Phi @ x + Gam @ u
        us.append(u)
    measured = np.std(np.array(us)[5000:], axis=0)
    assert measured == pytest.approx(predicted, rel=0.05)
    delayed = noise_torque_rms(law, NOMINAL, DT, 1, std)
    assert delayed is not None and np.all(delayed > 0)
    unstable = SmallSignal.static(np.zeros((2, 6)))  # open loop: no steady state
    assert noise_torque_rms(unstable, NOMINAL, DT, 0, std) is None


def test_the_robust_margin_matches_a_scan_of_the_corners():
    sc = load("robustness")
    law = controllers.make("h2smc", *state_space(sc.base_params()), DT).small_signal()
    names = ("M_b", "h", "R")  # three parameters: a scan is cheap
    rm = robust_margin(law, sc.base_params(), names, 0.25, DT)
    box = Scaled(law, sc.base_params(), names, 0.25, DT, 0)
    if not rm.capped:
        assert box.worst_corner(rm.scale + 2e-3).robustness <= 0 < box.worst_corner(rm.scale - 2e-3).robustness
    inside = [box.value(v, 1.0) for v in np.random.default_rng(1).uniform(-1, 1, (200, 3))]
    assert rm.worst_interior.robustness <= min(inside) + 1e-9  # the global search beats random points
    assert rm.worst_corner.corner and rm.worst_is_corner == (rm.worst_interior.robustness >= rm.worst_corner.robustness
                                                             - 1e-9)


def test_a_box_that_fails_at_its_corners_has_a_margin_under_one():
    sc = load("robustness", ["controller.params.boundary_layer=0.001"])
    law = controllers.make("h2smc", A, B, DT, boundary_layer=0.001).small_signal()
    rm = robust_margin(law, sc.base_params(), ("M_b", "h", "R", "l"), 0.25, DT)
    assert 0 < rm.scale < 1 and rm.worst_corner.robustness < 0


def test_analyze_prints_the_fast_mode_degree_and_the_robust_margin(capsys):
    assert analyze.main(["robustness"]) == 0
    out = capsys.readouterr().out
    assert "fast-mode stability degree" in out and "robust margin  stable up to ×" in out
    assert analyze.main(["robustness", "--json", "--set", "controller.params.boundary_layer=0.001"]) == 1
    rec = json.loads(capsys.readouterr().out)
    rm = rec["robust_margin"]
    assert rm["scale"] < 1 and rm["worst_corner"]["robustness"] < 0
    assert rec["params"]["boundary_layer"] == 0.001 and rec["params"]["epsilon"] == 0.75  # effective, defaults in
    assert all(c["fails"] == (c["rho"] >= 1 - SCHUR_TOL) for c in rec["corners"])


def test_the_boundary_layer_search_designs_on_controller_design():
    """A design on a model 1.1× the robot's h: the search's δ is that design's, not the robot's;
    designed on 1.5× h no δ holds the box (32 corners fail at the default), and it says so."""
    on_robot = sampled.sampling_aware_boundary_layer(load("robustness"))
    with pytest.raises(ValueError, match="leaves the sampled loop unstable"):
        sampled.sampling_aware_boundary_layer(load("robustness", ["controller.design={scale: {h: 1.5}}"]))
    sc = load("robustness", ["controller.design={scale: {h: 1.1}}"])
    law = sampled.boundary_layer_law(sc)
    designed = controllers.make("h2smc", *state_space(sc.design_params()), DT, epsilon=0.75, k=0.05,
                                boundary_layer=0.05).small_signal()
    assert np.allclose(law(0.05).K, designed.K)
    assert sampled.sampling_aware_boundary_layer(sc) != pytest.approx(on_robot, rel=1e-3)


def test_closed_loop_with_delay_holds_the_register():
    Phi, Gam = discretize(A, B, DT)
    law = controllers.make("h2", A, B, DT).small_signal()
    M = closed_loop(Phi, Gam, law, 2)
    assert M.shape == (10, 10) and np.allclose(M[:6, 8:], Gam)  # applied: u_{k−2}


def test_the_analysis_corners_are_the_corner_sweeps_in_its_order():
    from mip_mj.scenario import Sweep
    from mip_mj.sweep import design

    sc = load("robustness")
    factors = design(Sweep(method="corners", fraction=0.25, names=sc.sweep.names, episodes=256), 0, 256)
    assert [c.factors for c in sampled.box(sc).corners] == factors
