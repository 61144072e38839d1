"""The sampled-data loop of the robot as built: the plant with its DC motors, the board's
sensors and estimator, the controller's small-signal law and the computation delay.

One control period k (T = ``dt``), all linear about upright rest (eq. 19 on one parameter set):

- the board reads y_k = C x_k + D τ(t_k) + n_k (:func:`mip_mj.robot.measurement.linear_measurement`:
  the accelerometer sees the joint torques τ acting at the sample, those of the period just
  ended), n_k its noise;
- the estimator gives x̂_k = C_e ξ_k + D_y y_k + D_w a_{k−1} and moves on with
  ξ_{k+1} = A_e ξ_k + B_y y_k + B_w a_{k−1} + B_a a_k (its ``linear_form``; a the torque commands
  the board sent to the motors);
- the law gives u_k = −K x̂_k − K_z z_k − d̂_k, z_{k+1} = F z_k + G x̂_k
  (:class:`mip_mj.controllers.SmallSignal`; d̂_k the matched torque a disturbance observer
  estimates, ``disturbance_form``, which the board takes off); the motors get a_k = u_{k−d};
- the motors' current-loop driver gives τ(t) = v_k − c S x(t): v_k = g a_k held over the period,
  g the true torque constant over the firmware's, c the gearbox friction
  (:func:`mip_mj.robot.motor.wheel_torque_terms`), S the wheel hinge rates
  (:func:`mip_mj.robot.motor.hinge_rates_matrix`);
- the plant moves on exactly under the hold: ẋ = (A − B c S) x + B v (ZOH at T).

Without sensors the controller sees x̂_k = x_k + n_k; with ideal motors g = 1, c = 0.
The augmented state is [x; ξ; z; u_{k−1} … u_{k−d}; a_{k−1}; v_{k−1}]; its matrix is built
block by block from these maps, its modes say whether the loop is stable, and the discrete
Lyapunov equation gives the torque the sensor noise drives through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mip_mj import solvers
from mip_mj.analysis.stability import SCHUR_TOL, Modes, SampledLoop, modes, spectral_radius
from mip_mj.controllers import SmallSignal
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.motor import MotorParams
from mip_mj.robot.params import MipParams
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import Scenario
from mip_mj.scenario.board import board_motor, has_board, make_estimator, sensors_config


@dataclass(frozen=True)
class BoardModel:
    """What the robot's board and motors add to the loop (fixed for an episode or a corner sweep).

    ``estimator``: the estimator's (A_e, B_y, B_w, B_a, C_e, D_y, D_w), None when the controller
    sees the state itself; ``disturbance``: its disturbance observer's (C_d, D_dy, D_dw), or None.
    ``noise_cov``: the per-sample covariance of n_k (of y, or of the state without sensors).
    ``drive``: (g, c) of the motors (g = 1, c = 0: ideal). ``imu_height``: m above the axle."""

    estimator: tuple[np.ndarray, ...] | None
    disturbance: tuple[np.ndarray, ...] | None  # (C_d, D_dy, D_dw) of a disturbance observer
    noise_cov: np.ndarray
    drive: tuple[float, float]
    imu_height: float


class _Blocks:
    """Index ranges of the augmented state, and a builder of maps on it."""

    def __init__(self, n_xi: int, n_z: int, delay: int) -> None:
        sizes = {"x": 6, "xi": n_xi, "z": n_z, "reg": 2 * delay, "a": 2, "v": 2}
        self.slices, at = {}, 0
        for name, size in sizes.items():
            self.slices[name] = slice(at, at + size)
            at += size
        self.N = at

    def pick(self, name: str, rows: slice | None = None) -> np.ndarray:
        """The map s ↦ s[name] (or a slice of it), (size, N)."""
        sl = self.slices[name]
        idx = np.arange(sl.start, sl.stop)[rows] if rows is not None else np.arange(sl.start, sl.stop)
        out = np.zeros((len(idx), self.N))
        out[np.arange(len(idx)), idx] = 1.0
        return out


@dataclass(frozen=True)
class BoardLoop:
    """``law`` in closed loop with the robot as built (module docstring) on one parameter set:
    the augmented matrix ``M``, how the noise enters (``E``), the commanded torque's map
    on state and noise (``C_u``, ``D_u``) and how a matched wheel torque d_k [N·m per wheel, held
    over the period] enters (``W``: through the plant, and through the accelerometer at the next
    sample). Read as :class:`mip_mj.analysis.stability.SampledLoop` is."""

    law: SmallSignal
    M: np.ndarray
    E: np.ndarray
    C_u: np.ndarray
    D_u: np.ndarray
    noise_cov: np.ndarray
    dt: float
    delay: int
    W: np.ndarray | None = None  # (N, 2): s_{k+1} = M s_k + E n_k + W d_k

    @classmethod
    def of(cls, law: SmallSignal, params: MipParams, dt: float, delay: int, board: BoardModel) -> BoardLoop:
        from mip_mj.robot.measurement import linear_measurement
        from mip_mj.robot.motor import hinge_rates_matrix

        A, B = state_space(params)
        g, c = board.drive
        S = hinge_rates_matrix(params)
        Phi, Gam = discretize(A - c * B @ S, B, dt)
        est = board.estimator
        n_xi = 0 if est is None else est[0].shape[0]
        bl = _Blocks(n_xi, law.F.shape[0], delay)
        X, Z, Ap, Vp = bl.pick("x"), bl.pick("z"), bl.pick("a"), bl.pick("v")
        nn = board.noise_cov.shape[0]
        if est is None:  # the controller sees the state and its noise
            Y, Yn = X, np.eye(6)
            Xh, Xhn = Y, Yn
        else:
            C, D = linear_measurement(params, board.imu_height)
            Y = C @ X + D @ (Vp - c * S @ X)  # τ(t_k) = v_{k−1} − c S x_k
            Yn = np.eye(nn)
            A_e, B_y, B_w, B_a, C_e, D_y, D_w = est
            Xi = bl.pick("xi")
            Xh, Xhn = C_e @ Xi + D_y @ Y + D_w @ Ap, D_y @ Yn
        U, Un = -law.K @ Xh - law.K_z @ Z, -law.K @ Xhn
        if board.disturbance is not None:  # the board takes the estimated disturbance off
            C_d, D_dy, D_dw = board.disturbance
            U, Un = U - (C_d @ Xi + D_dy @ Y + D_dw @ Ap), Un - D_dy @ Yn
        if delay:
            reg = bl.slices["reg"]
            last = bl.pick("reg", slice(2 * delay - 2, 2 * delay))
            Acmd, Acmdn = last, np.zeros((2, nn))
        else:
            Acmd, Acmdn = U, Un
        V, Vn = g * Acmd, g * Acmdn
        M = np.zeros((bl.N, bl.N))
        E = np.zeros((bl.N, nn))

        def put(name: str, s_map: np.ndarray, n_map: np.ndarray) -> None:
            M[bl.slices[name]], E[bl.slices[name]] = s_map, n_map

        put("x", Phi @ X + Gam @ V, Gam @ Vn)
        if est is not None:
            put("xi", A_e @ Xi + B_y @ Y + B_w @ Ap + B_a @ Acmd, B_y @ Yn + B_a @ Acmdn)
        put("z", law.F @ Z + law.G @ Xh, law.G @ Xhn)
        if delay:
            shifted = np.vstack([U] + [bl.pick("reg", slice(2 * j, 2 * j + 2)) for j in range(delay - 1)])
            M[reg] = shifted
            E[reg] = np.vstack([Un] + [np.zeros((2, nn))] * (delay - 1))
        put("a", Acmd, Acmdn)
        put("v", V, Vn)
        W = np.zeros((bl.N, 2))
        W[bl.slices["x"]], W[bl.slices["v"]] = Gam, np.eye(2)  # τ(t_k) the accelerometer sees includes d
        return cls(law, M, E, U, Un, board.noise_cov, dt, delay, W)

    def modes(self) -> Modes:
        return modes(self.M, self.dt)

    def noise_torque_rms(self, std: np.ndarray | None = None) -> np.ndarray | None:
        """The steady-state RMS (N·m) of each commanded torque that the board's sensor noise
        (``noise_cov``; ``std`` is ignored: the board's noise is its parts') drives through the
        loop: X = M X Mᵀ + E N Eᵀ, Cov u = C_u X C_uᵀ + D_u N D_uᵀ. None when not stable."""
        if spectral_radius(self.M) >= 1.0 - SCHUR_TOL:
            return None
        N = self.noise_cov
        X = solvers.solve_discrete_lyapunov(self.M, self.E @ N @ self.E.T)
        cov = self.C_u @ X @ self.C_u.T + self.D_u @ N @ self.D_u.T
        return np.sqrt(np.maximum(np.diag(cov), 0.0))


def board_of(sc: Scenario, motor: MotorParams | None = None) -> BoardModel | None:
    """The scenario's board as the analysis sees it (None: ideal motors fed the true state).
    ``motor``: the motors' own constants (an episode's draw); the firmware's when None."""
    from mip_mj.robot.measurement import IMU_HEIGHT, measurement_covariance
    from mip_mj.robot.motor import wheel_torque_terms

    if not has_board(sc):
        return None
    firmware = board_motor(sc)
    drive = (1.0, 0.0) if firmware is None else wheel_torque_terms(firmware if motor is None else motor, firmware)
    estimator = make_estimator(sc)
    config = sensors_config(sc)
    if estimator is None:
        std = np.array([sc.sensor_noise.std.get(k, 0.0) for k in STATE_NAMES])
        form, dist, cov, height = None, None, np.diag(std**2), 0.0
    else:
        form, dist = tuple(estimator.linear_form()), estimator.disturbance_form()
        cov, height = measurement_covariance(config), IMU_HEIGHT
    return BoardModel(form, dist, cov, drive, height)


def robot_loop(sc: Scenario, law: SmallSignal, params: MipParams, motor: MotorParams | None = None
               ) -> SampledLoop | BoardLoop:
    """The robot's own sampled small-signal loop: :class:`mip_mj.analysis.stability.SampledLoop`
    for ideal motors fed the (noisy) state, :class:`BoardLoop` for a robot with a board."""
    board = board_of(sc, motor)
    dt, delay = sc.sim.control_period, sc.sim.control_delay
    return SampledLoop.of(law, params, dt, delay) if board is None else BoardLoop.of(law, params, dt, delay, board)
