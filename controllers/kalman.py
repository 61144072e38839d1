"""The steady-state Kalman filter of the robot's board (:mod:`mip_mj.controllers.estimators`
has the contract it implements), with an optional disturbance observer."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from mip_mj import solvers
from mip_mj.controllers.estimators import ComplementaryFilter, Estimator, LinearForm
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.measurement import (
    ACC_X,
    ACC_Z,
    ENC_L,
    ENC_R,
    IMU_HEIGHT,
    SensorsConfig,
    linear_measurement,
    measurement_covariance,
)
from mip_mj.robot.params import MipParams

#: The accelerometer's rows of y (acc_x, acc_z), whose noise ``acc_std_scale`` scales.
ACC_ROWS = np.ix_([ACC_X, ACC_Z], [ACC_X, ACC_Z])
#: The encoders' rows of y, which the slip gate leaves out while a wheel slips.
ENCODERS = [ENC_R, ENC_L]


class SteadyKalman(Estimator):
    """The steady-state Kalman filter on eq. 19 sampled at ``dt``.

    Model: x_{k+1} = Φ x_k + Γ (a_k + d_k) + e_k, y_k − offset = C x_k + D w_k + v_k (Φ, Γ the
    ZOH of eq. 19; C, D :func:`mip_mj.robot.measurement.linear_measurement` at ``imu_height``).
    Process noise (a design choice): d_k a white torque disturbance on each wheel of std
    ``torque_std`` N·m per period — by default the gearmotor's friction torque
    (no-load over stall current × stall torque of the Pololu 37D 50:1, :mod:`mip_mj.robot.motor`:
    0.2/5.5 × 2.06 = 0.075 N·m), the largest torque the model leaves out — and e_k a small white
    term of std ``state_std`` on every state (SI units per period) that keeps Q positive
    definite and sets how far the filter trusts the model. It also sets how much the filter
    leans on the accelerometer, whose linear model is fragile: its tilt coefficient
    a1 + h_s a2 − g (−0.87 m/s² per rad on Table 1) and its torque term b1 − h_s b5 (−3.7 m/s²
    per N·m) are differences of nearly equal numbers that change sign within ±25 % of Table 1.
    The default 1e-5 lies inside the range (3e-6 … 2e-4, at 200 Hz) for which a discrete LQR on
    Table 1 with the weights that reproduce the paper's K (Q = diag(2, 0.796, 1, 0.998, 4.501,
    1.03), R = 0.8 I), fed by this filter, stays stable on all 256 corners of the ±25 % box;
    1e-6 and 3e-4 lose some corners, 5e-4 almost all. ``acc_std_scale`` multiplies the
    accelerometer's standard deviations in R (> 1: the filter leans on the gyro, the encoders and
    the model, and less on that fragile linear model; 1: the datasheet's). Measurement noise:
    :func:`mip_mj.robot.measurement.measurement_covariance` (biases are not modelled: they
    give a steady error), plus the torque disturbance's own effect on the accelerometer,
    ``torque_std² D Dᵀ`` (its cross-covariance with the process noise is left out).

    Gain: the steady-state a-priori covariance P solves the filter DARE (scipy), the filter
    gain is M = P Cᵀ (C P Cᵀ + R)⁻¹ (python-control's ``dlqe`` gives Φ M: the predictor
    form), and ``P_post`` = (I − M C) P is the covariance of x̂_k − x_k after ``correct``.
    Internal state ξ_k = the prediction x̂_{k|k−1}.

    Slip gate (``slip_gate`` > 0, in standard deviations; off by default): a wheel that slips
    turns its encoder without moving the robot, and the model above has no room for it. When an
    encoder's innovation is beyond ``slip_gate`` times its steady-state standard deviation
    (√ of C P Cᵀ + R's diagonal), the filter takes the wheels for slipping, for that period and
    the next ``slip_hold`` seconds: it corrects with the gain of the other four measurements
    (the IMU's, on the same P) and re-references the encoders on the corrected estimate (what
    they read beyond it was slip), so that they rejoin without a jump. The linear form
    (:meth:`linear_form`, the analysis) is the filter with the gate open, as it is without slip.
    """

    name: ClassVar[str] = "kalman"

    def __init__(self, dt: float, params: MipParams, config: SensorsConfig, torque_std: float = 0.075,
                 state_std: float = 1e-5, imu_height: float = IMU_HEIGHT, disturbance_std: float = 0.0,
                 acc_std_scale: float = 1.0, slip_gate: float = 0.0, slip_hold: float = 0.1) -> None:
        super().__init__(dt, params)
        if not (torque_std >= 0 and state_std > 0 and disturbance_std >= 0 and acc_std_scale > 0):
            raise ValueError(f"torque_std and disturbance_std must be >= 0, state_std and acc_std_scale > 0, got "
                             f"{torque_std}, {disturbance_std}, {state_std}, {acc_std_scale}")
        if not (slip_gate >= 0 and slip_hold >= 0):
            raise ValueError(f"slip_gate and slip_hold must be >= 0, got {slip_gate}, {slip_hold}")
        self.config = config
        self.torque_std, self.state_std, self.imu_height = float(torque_std), float(state_std), float(imu_height)
        self.disturbance_std = float(disturbance_std)
        A, B = state_space(params)
        self.Phi, self.Gamma = discretize(A, B, self.dt)
        self.C, self.D = linear_measurement(params, imu_height)
        self.Q = torque_std**2 * self.Gamma @ self.Gamma.T + state_std**2 * np.eye(6)
        # an unknown torque moves the state (through Γ, above) and, at once, what the accelerometer
        # reads (through D): the latter as measurement noise of its own (its correlation with the
        # process noise left out). Without it, a 0.5 N·m push reads as a tilt of several radians.
        self.R = measurement_covariance(config) + torque_std**2 * self.D @ self.D.T
        self.acc_std_scale = float(acc_std_scale)
        self.R[ACC_ROWS] *= self.acc_std_scale**2  # how little the filter trusts the accelerometer
        if np.any(np.diag(self.R) <= 0):
            raise ValueError("the Kalman filter needs every measurement noisy (R positive definite); "
                             f"got variances {np.diag(self.R)}")
        # with a disturbance observer: the matched wheel torques d as two random-walk states
        # (eq. 36's δ(t)), x_{k+1} = Φ x + Γ (a + d), d_{k+1} = d_k + η (std disturbance_std per
        # period), y = C x + D (w + d): the model is z = [x; d] (8 states)
        nd = 2 if disturbance_std > 0 else 0
        n = 6 + nd
        self.Phi_z, self.Gamma_z, self.C_z = np.eye(n), np.zeros((n, 2)), np.zeros((6, n))
        self.Phi_z[:6, :6], self.Gamma_z[:6], self.C_z[:, :6] = self.Phi, self.Gamma, self.C
        Q_z = np.zeros((n, n))
        Q_z[:6, :6] = self.Q
        if nd:
            self.Phi_z[:6, 6:], self.C_z[:, 6:] = self.Gamma, self.D
            Q_z[6:, 6:] = disturbance_std**2 * np.eye(2)
        self.P_z = solvers.solve_discrete_are(self.Phi_z.T, self.C_z.T, Q_z, self.R)
        S = self.C_z @ self.P_z @ self.C_z.T + self.R
        self.M_z = np.linalg.solve(S, self.C_z @ self.P_z).T  # S symmetric
        self.P, self.M = self.P_z[:6, :6], self.M_z[:6]
        self.P_post = ((np.eye(n) - self.M_z @ self.C_z) @ self.P_z)[:6, :6]
        self.slip_gate, self.slip_hold = float(slip_gate), float(slip_hold)
        self._shut_periods = 1 + round(self.slip_hold / self.dt)  # this period and slip_hold after it
        self.innovation_std = np.sqrt(np.diag(S))  # the steady-state innovation's, per measurement
        imu = [i for i in range(6) if i not in ENCODERS]
        C_imu = self.C_z[imu]
        self.M_imu = np.zeros_like(self.M_z)  # the gain of the IMU's rows alone (the encoders' columns zero)
        self.M_imu[:, imu] = np.linalg.solve(C_imu @ self.P_z @ C_imu.T + self.R[np.ix_(imu, imu)], C_imu @ self.P_z).T
        self.disturbance = np.zeros(2)
        self._start(0.0)

    def _start(self, phi0: float) -> None:
        self._xi = np.zeros(self.Phi_z.shape[0])
        self._xi[:6] = self.x_hat
        self.disturbance = np.zeros(2)
        self.slipping_for = 0  # sample periods the slip gate stays shut (0: open)
        self.slipped = 0  # periods it has been shut, over the episode
        self.gate_shut = False  # whether the last correction ran on the IMU alone

    def correct(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        d = np.asarray(y, dtype=float) - self.offset
        Dw = self.D @ np.asarray(w, dtype=float)
        innovation = d - self.C_z @ self._xi - Dw
        if self.slip_gate > 0 and np.any(np.abs(innovation[ENCODERS]) > self.slip_gate * self.innovation_std[ENCODERS]):
            self.slipping_for = self._shut_periods
        self.gate_shut = self.slipping_for > 0
        if self.gate_shut:
            self.slipping_for -= 1
            self.slipped += 1
            self._post = self._xi + self.M_imu @ innovation
            self.offset[ENCODERS] += (d - self.C_z @ self._post - Dw)[ENCODERS]  # the slip, off the encoders
        else:
            self._post = self._xi + self.M_z @ innovation
        self.x_hat = self._post[:6].copy()
        if self._post.shape[0] > 6:
            self.disturbance = self._post[6:].copy()
        return self.x_hat.copy()

    def predict(self, a: np.ndarray) -> None:
        self._xi = self.Phi_z @ self._post + self.Gamma_z @ np.asarray(a, dtype=float)

    def _forms(self) -> tuple[np.ndarray, ...]:
        IMC = np.eye(self.Phi_z.shape[0]) - self.M_z @ self.C_z
        MD = self.M_z @ self.D
        return IMC, MD

    def linear_form(self) -> LinearForm:
        IMC, MD = self._forms()
        P = self.Phi_z
        return LinearForm(P @ IMC, P @ self.M_z, -P @ MD, self.Gamma_z, IMC[:6], self.M_z[:6], -MD[:6])

    def disturbance_form(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """d̂_k = C_d ξ_k + D_dy (y_k − offset) + D_dw w_k (the matched torques it estimates, N·m per
        wheel), or None without a disturbance observer."""
        if self.Phi_z.shape[0] == 6:
            return None
        IMC, MD = self._forms()
        return IMC[6:], self.M_z[6:], -MD[6:]


#: The estimators a scenario picks from (``sensors.estimator``), by name.
ESTIMATORS: dict[str, type[Estimator]] = {cls.name: cls for cls in (ComplementaryFilter, SteadyKalman)}
