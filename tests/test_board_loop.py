"""The sampled-data analysis of the robot as built (analysis/board_loop.py) against its parts
and against MuJoCo: with nothing on board it is the ideal sampled loop; with the DC motors,
the sensors and the Kalman filter it predicts, one configuration at a time, whether the MuJoCo
robot holds or falls."""

from __future__ import annotations

import numpy as np
import pytest

from mip_mj.analysis.board_loop import BoardLoop, BoardModel, board_of, robot_loop
from mip_mj.analysis.stability import SampledLoop
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import Status
from mip_mj.verdict.outcome import evaluate

NOMINAL_ROBOT = ["robot.randomize=null", "actuator.motor.randomize=null", "disturbances=[]"]


def realistic(*sets: str):
    """realistic.yaml on its nominal robot; another ``controller.name`` with its own defaults,
    designed on Table 1 (the shipped design's params and design point are lqr_integral's)."""
    renamed = any(s.startswith("controller.name=") for s in sets)
    other = ["controller.params={}", "controller.design=null"] if renamed else []
    return load("realistic", overrides=[*NOMINAL_ROBOT, *other, *sets])


@pytest.mark.parametrize("period, delay", [(0.001, 0), (0.005, 1), (0.002, 2)])
def test_with_nothing_on_board_it_is_the_ideal_sampled_loop(period, delay):
    sc = load("robustness", overrides=[f"sim.control_period={period}", f"sim.control_delay={delay}",
                                       "controller.name=h2", "controller.params={}"])
    law, p = make_controller(sc).small_signal(), sc.base_params()
    ideal = BoardModel(None, None, np.eye(6), (1.0, 0.0), 0.31)
    a = SampledLoop.of(law, p, period, delay)
    b = BoardLoop.of(law, p, period, delay, ideal)
    assert b.modes().rho == pytest.approx(a.modes().rho, rel=1e-9)
    assert b.modes().rho_fast == pytest.approx(a.modes().rho_fast, rel=1e-9)
    std = np.full(6, 1e-3)
    if a.modes().stable:
        np.testing.assert_allclose(_rms(b, std), a.noise_torque_rms(std),
                                   rtol=1e-6)


def _rms(loop: BoardLoop, std: np.ndarray) -> np.ndarray:
    """The board form's noise RMS with state noise of ``std`` (its covariance replaced)."""
    return BoardLoop(loop.law, loop.M, loop.E, loop.C_u, loop.D_u, np.diag(std**2), loop.dt,
                     loop.delay).noise_torque_rms()


def test_the_motor_and_the_estimator_are_in_the_loop():
    sc = realistic("controller.name=h2")
    board = board_of(sc)
    gain, damping = board.drive
    assert gain == pytest.approx(1.0) and damping > 0  # the firmware's own motor; the gearbox friction
    assert board.estimator is not None and board.noise_cov.shape == (6, 6)
    law, p = make_controller(sc).small_signal(), sc.base_params()
    assert robot_loop(sc, law, p).M.shape[0] > SampledLoop.of(law, p, 0.005, 1).M.shape[0]


@pytest.mark.parametrize("period, delay", [(0.005, 0), (0.005, 1), (0.01, 1)])
def test_the_analysis_predicts_the_mujoco_robot_as_built(period, delay):
    """H₂ (the paper's LQR gain, no switching term) on the robot with DC motors, IMU and encoders
    into the Kalman filter: where the board loop is Schur the MuJoCo robot holds for 4 s; where
    it is not, the verdict fails it: it falls, or (at a 0.1 ms step, which integrates the saturated
    motors' back-EMF) stays up only by saturating its motors, spinning on the spot."""
    sc = realistic("controller.name=h2", f"sim.control_period={period}", f"sim.control_delay={delay}",
                   "sim.duration=4.0", "initial.phi=0.02")
    predicted = robot_loop(sc, make_controller(sc).small_signal(), sc.base_params()).modes()
    traj = simulate(sc)
    out = evaluate(sc, traj)
    if predicted.stable:
        assert traj.status == Status.OK and out.metrics["peak_torque"] < sc.actuator.torque_limit, (predicted, out)
    else:
        assert not out.success, (predicted, out)
        assert traj.status != Status.OK or out.metrics["peak_torque"] == pytest.approx(sc.actuator.torque_limit)


def test_a_sustained_wheel_torque_is_held_by_the_motors_with_the_robot_back_at_rest():
    """W is how a matched wheel torque enters the board loop: under a constant d the shipped design
    (integral action on the position) settles with the commanded torque −d and the position at 0."""
    sc = realistic()
    law, p = make_controller(sc).small_signal(), sc.base_params()
    loop = robot_loop(sc, law, p)
    d = np.array([0.3, 0.3])
    steady = np.linalg.solve(np.eye(loop.M.shape[0]) - loop.M, loop.W @ d)
    np.testing.assert_allclose(loop.C_u @ steady, -d, atol=1e-9)
    assert abs(steady[0]) < 1e-9
