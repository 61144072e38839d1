"""Verdicts: the limit-cycle criterion, the robustness margin, plant ≠ model."""

import json
import math

import numpy as np
import pytest
from conftest import ROBUSTNESS

from mip_mj import run
from mip_mj.robot.params import NOMINAL, TABLE1
from mip_mj.scenario import load
from mip_mj.sim.setup import make_controller
from mip_mj.verdict.outcome import bound_margin

LIMIT_CYCLE_SEED = 2855298535  # a ±25 % draw on which δ = 1e-3 at 1 kHz limit-cycles after the pulse
QUIET = ["--json", "--no-mcap", "--no-rerun"]


def _run(capsys, tmp_path, *args):
    rc = run.main([*args, *QUIET, "--out", str(tmp_path)])
    captured = capsys.readouterr()
    rec = json.loads(captured.out)
    rec["_stderr"] = captured.err
    return rc, rec


def test_bound_margin_is_one_minus_the_used_fraction_and_bounded_when_it_fails():
    assert bound_margin(0.0, 10.0) == 1.0
    assert bound_margin(2.5, 10.0) == pytest.approx(0.75)
    assert bound_margin(10.0, 10.0) == 0.0
    assert bound_margin(40.0, 10.0) == pytest.approx(-0.75)  # L/v − 1
    assert -1.0 < bound_margin(1e9, 10.0) < bound_margin(11.0, 10.0) < 0.0
    assert bound_margin(None, 8.0) == -1.0 and bound_margin(math.inf, 8.0) == -1.0


def test_a_limit_cycle_fails_and_the_nominal_robot_passes(capsys, tmp_path):
    rc, rec = _run(capsys, tmp_path, ROBUSTNESS, "--seed", str(LIMIT_CYCLE_SEED),
                   "--set", "controller.params={epsilon: 0.75, k: 0.05, boundary_layer: 0.001}")
    assert rc == 1 and rec["status"] == "ok"  # it stays up ...
    assert rec["metrics"]["oscillation_amplitude"] > 0.01  # ... but the torque flips every step to the end
    assert rec["metrics"]["oscillation_period"] == pytest.approx(0.002, rel=0.05)
    assert any(f.startswith("limit cycle: torque") for f in rec["failures"])
    assert not rec["requirements"]["oscillation"]["holds"] and not rec["requirements"]["stability"]["holds"]
    assert rec["nearest_criterion"] == "oscillation"
    assert rec["margin"] == pytest.approx(1e-3 / rec["metrics"]["oscillation_amplitude"] - 1)
    rc, rec = _run(capsys, tmp_path, ROBUSTNESS, "--set", "robot.randomize=null")
    assert rc == 0 and rec["metrics"]["oscillation_amplitude"] < 1e-4 and 0 < rec["margin"] <= 1
    assert rec["margin"] == min(rec["margins"].values())
    assert rec["controller_params"]["boundary_layer"] == 0.021 and rec["controller_params"]["alpha"] == 0.0


@pytest.mark.parametrize("noise", ["{phi_dot: 0.005}", "{phi_dot: 0.002, phi: 0.0005, x: 0.0005, x_dot: 0.002}",
                                   "{phi_dot: 0.05, phi: 0.01, x: 0.005, x_dot: 0.05, psi_dot: 0.05}"])
def test_sensor_noise_is_not_a_limit_cycle(capsys, tmp_path, noise):
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", f"sensor_noise.std={noise}")
    assert rc == 0, rec["failures"]
    m = rec["metrics"]
    assert m["oscillation_amplitude"] < 1e-4 and m["chattering"] > 10  # busy torques, but no oscillation
    assert m["oscillation_coherence"] < 2.0 and m["noise_torque_rms"] > 0


def test_a_limit_cycle_under_noise_is_still_found(capsys, tmp_path):
    corner = "robot.scale={M_b: 1.25, M_w: 1.25, h: 0.75, R: 0.75, l: 1.25, I_x: 1.25, I_z: 1.25, I_a: 1.25}"
    rc, rec = _run(capsys, tmp_path, ROBUSTNESS, "--set", "robot.randomize=null", "--set", "controller.design={}",
                   "--set", corner, "--set", "controller.params.boundary_layer=0.001",
                   "--set", "sensor_noise.std={phi_dot: 0.01, phi: 0.002}")
    assert rc == 1 and rec["metrics"]["oscillation_amplitude"] > 0.01
    assert any(f.startswith("limit cycle") for f in rec["failures"])


def test_a_fall_is_reported_as_a_fall_only(capsys, tmp_path):
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", "disturbances.0.magnitude=5")
    assert rc == 1 and rec["status"] == "fallen"
    assert len(rec["failures"]) == 1 and rec["failures"][0].startswith("fallen")
    assert set(rec["requirements"]) == {"fall", "tilt", "stability"}  # nothing read from the lost end


def test_a_spinning_robot_fails_its_heading_and_its_analysis(capsys, tmp_path):
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", "controller.name=pid",
                   "--set", "controller.params={k_ppsi: 0, k_dpsi: 0}", "--set", "initial.psi_dot=0.5")
    assert rc == 1 and rec["status"] == "ok"
    assert rec["metrics"]["heading_error"] > 1.0 and not rec["requirements"]["heading"]["holds"]
    assert not rec["requirements"]["stability"]["holds"]  # an uncontrolled heading: ρ = 1
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", "controller.name=pid", "--set", "controller.params={}",
                   "--set", "initial.psi_dot=0.5")
    assert rc == 0 and rec["metrics"]["heading_error"] < 0.01  # the same with its heading gains


def test_an_unexcited_unstable_loop_is_not_a_silent_pass(capsys, tmp_path):
    corner = "robot.scale={M_b: 0.75, M_w: 0.75, h: 0.75, R: 0.75, l: 0.75, I_x: 0.75, I_z: 0.75, I_a: 0.75}"
    rc, rec = _run(capsys, tmp_path, ROBUSTNESS, "--set", "robot.randomize=null", "--set", "controller.design={}",
                   "--set", corner, "--set", "controller.params.boundary_layer=0.001", "--set", "disturbances=[]")
    assert rc == 1 and rec["metrics"]["oscillation_amplitude"] == 0.0  # nothing moved ...
    assert rec["failures"] == [f for f in rec["failures"] if f.startswith("sampled loop unstable")]
    assert rec["metrics"]["sampled_rho"] > 2 and rec["margin"] == pytest.approx(1 / rec["metrics"]["sampled_rho"] - 1)
    assert rec["_stderr"].startswith("warning: ") and "analysis predicts an unstable" in rec["_stderr"]


def test_a_pulse_that_ends_late_leaves_its_transient_out_of_the_tail(capsys, tmp_path):
    # 2.5 s: the pulse ends at 2.0 s, half a second before the end: too short a tail to judge
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", "sim.duration=2.5", "--set", "disturbances.0.start=1.0",
                   "--set", "success.max_final_position_error=1")
    assert rc == 0 and not {"oscillation", "heading"} & set(rec["requirements"])
    assert rec["metrics"]["oscillation_amplitude"] is None
    # the same pulse at 1.5-2.5 s in a 12 s run: judged from 6.75 s on, nothing left of it
    rc, rec = _run(capsys, tmp_path, "disturbance", "--set", "disturbances.0.start=1.5",
                   "--set", "disturbances.0.magnitude=2.0")
    assert rc == 0 and rec["requirements"]["oscillation"]["robustness"] > 0.9


def test_the_tilt_robustness_is_signal_temporal_logic_robustness_normalized():
    rtamt = pytest.importorskip("rtamt")
    from mip_mj.sim.loop import simulate
    from mip_mj.verdict.outcome import evaluate

    for magnitude in (1.0, 3.0):  # holds at 20 deg, and a bound of 6 deg that fails
        sc = load("disturbance", [f"disturbances.0.magnitude={magnitude}", "success.max_abs_phi=0.1047"])
        traj = simulate(sc)
        spec = rtamt.StlDiscreteTimeSpecification()
        spec.declare_var("phi", "float")
        spec.spec = f"always(abs(phi) <= {math.degrees(0.1047)})"
        spec.parse()
        phi = np.degrees(traj.column("phi"))
        stl = spec.evaluate({"time": list(range(len(phi))), "phi": phi.tolist()})[0][1]  # L − max|φ|
        req = evaluate(sc, traj).requirements["tilt"]
        L = math.degrees(0.1047)
        assert (req.robustness >= 0) == (stl >= 0)
        expected = stl / L if stl >= 0 else L / (L - stl) - 1  # 1 − v/L, or L/v − 1 beyond it
        assert req.robustness == pytest.approx(expected, rel=1e-9)


def test_a_fall_has_the_most_negative_margin(capsys, tmp_path):
    # H2 at 100 Hz falls (its fast mode is −780 s⁻¹); margin = −1 − the fraction of the episode lost
    rc, rec = _run(capsys, tmp_path, "nominal", "--set", "controller.name=h2", "--set", "controller.params={}",
                   "--set", "sim.control_period=0.01")
    assert rc == 1 and rec["status"] == "fallen"
    lost = 1 - rec["duration"] / load("nominal").sim.duration
    assert rec["margin"] == pytest.approx(-1 - lost) and rec["margin"] < -1
    assert rec["margin"] <= min(rec["margins"].values())


def test_the_controller_is_designed_on_controller_design_not_on_the_robot():
    nominal_k = make_controller(load(ROBUSTNESS)).K
    bigger = ["robot.params={M_b: 0.7, h: 0.25}"]
    on_robot = make_controller(load(ROBUSTNESS, bigger)).K  # no design: the robot's params (today's meaning)
    assert not np.allclose(on_robot, nominal_k)
    table1 = "controller.design={params: {" + ", ".join(f"{k}: {getattr(NOMINAL, k)!r}" for k in TABLE1) + "}}"
    assert np.array_equal(make_controller(load(ROBUSTNESS, [*bigger, table1])).K, nominal_k)
    scaled = make_controller(load(ROBUSTNESS, ["controller.design={scale: {M_b: 1.3944223107569722}}"])).K
    assert np.allclose(scaled, make_controller(load(ROBUSTNESS, ["robot.params={M_b: 0.7}"])).K)


def test_a_bad_design_is_refused(capsys, tmp_path):
    assert run.main([ROBUSTNESS, "--set", "controller.design={params: {M_x: 1}}", *QUIET]) == 2
    assert "controller.design.params.M_x" in capsys.readouterr().err
