"""The board's estimators (mip_mj.controllers.estimators): the Kalman filter's covariance
against a simulation of the model it assumes, the complementary filter's tilt and bias
response, the linear form against the arithmetic, the start-up, and both on MuJoCo."""

import math

import mujoco
import numpy as np
import pytest
import scipy.linalg
from test_sensors import rest_sink

from mip_mj.controllers.estimators import ComplementaryFilter
from mip_mj.controllers.kalman import ESTIMATORS, SteadyKalman
from mip_mj.robot.linear import discretize, state_space
from mip_mj.robot.measurement import ACC_X, GYRO_PITCH, SensorsConfig, measurement_offset
from mip_mj.robot.params import NOMINAL
from mip_mj.robot.plant import StateMap, compile_model
from mip_mj.robot.state import PHI
from mip_mj.sim.sensors import SensorReader

DT = 0.005  # s: 200 Hz
CONFIG = SensorsConfig(1 / DT)


def dlqr(Phi, Gam):
    """A discrete LQR with the weights that reproduce the paper's K (MODEL-NOTES)."""
    Q, R = np.diag([2, 0.796, 1, 0.998, 4.501, 1.03]), 0.8 * np.eye(2)
    X = scipy.linalg.solve_discrete_are(Phi, Gam, Q, R)
    return np.linalg.solve(R + Gam.T @ X @ Gam, Gam.T @ X @ Phi)


def still_reading(phi0, g=NOMINAL.g):
    """The small-angle reading of a robot held still at tilt φ0, encoders at zero."""
    y = measurement_offset(NOMINAL)
    y[ACC_X] = -g * phi0
    return y


def test_registry_builds_both_from_the_same_arguments():
    for name, cls in ESTIMATORS.items():
        est = cls(DT, NOMINAL, CONFIG)
        assert est.name == name
    assert set(ESTIMATORS) == {"complementary", "kalman"}


def test_kalman_gain_is_dlqe():
    import control

    kf = SteadyKalman(DT, NOMINAL, CONFIG)
    L, P, _ = control.dlqe(kf.Phi, np.eye(6), kf.C, kf.Q, kf.R)
    # dlqe's L is the predictor's gain Φ M. P agrees to rounding; L to 1e-8 of its largest entry
    # (the two compute (C P Cᵀ + R)⁻¹ differently, and R spans 3e-7 … 2e-3).
    assert np.allclose(P, kf.P, rtol=1e-10, atol=1e-12 * np.abs(P).max())
    assert np.allclose(L, kf.Phi @ kf.M, rtol=1e-5, atol=1e-7 * np.abs(L).max())
    assert np.all(np.linalg.eigvalsh(kf.P_post) > 0)
    assert np.all(np.diag(kf.P_post) <= np.diag(kf.P))


@pytest.mark.parametrize("state_std", [1e-5, 3e-4])  # the default; one that leans on the accelerometer
def test_kalman_error_covariance_is_its_P(state_std):
    """On the model it assumes (process noise Q, measurement noise R, the accelerometer's D w
    with w the torque of the period just ended), x̂_k − x_k has covariance P_post: the mean
    NEES eᵀ P⁻¹ e is 6 (measured 5.95–6.08 over seeds; ±5 % fails P scaled by 1.1) and each
    variance is within 15 % (a filter that drops D w is 14–17× off at 3e-4)."""
    kf = SteadyKalman(DT, NOMINAL, CONFIG, state_std=state_std)
    K = dlqr(kf.Phi, kf.Gamma)  # closed loop on the estimate, so the run stays bounded
    rng = np.random.default_rng(2024)
    Lq, Lr = np.linalg.cholesky(kf.Q), np.linalg.cholesky(kf.R)
    x = kf.reset(still_reading(0.03))  # the truth starts at the estimate
    w = np.zeros(2)
    n, skip = 40000, 500
    err = np.empty((n, 6))
    for k in range(n):
        y = kf.C @ x + kf.D @ w + kf.offset + Lr @ rng.standard_normal(6)
        xh = kf.correct(y, w)
        err[k] = xh - x
        a = -K @ xh + 0.1 * rng.standard_normal(2)
        kf.predict(a)
        x = kf.Phi @ x + kf.Gamma @ a + Lq @ rng.standard_normal(6)
        w = a
    e = err[skip:]
    nees = np.einsum("ki,ij,kj->k", e, np.linalg.inv(kf.P_post), e).mean()
    assert 6 * 0.95 < nees < 6 * 1.05
    assert np.allclose(np.diag(e.T @ e) / len(e), np.diag(kf.P_post), rtol=0.15)


def test_complementary_recovers_a_tilt_and_rejects_a_gyro_bias():
    tau = 0.4
    cf = ComplementaryFilter(DT, NOMINAL, CONFIG, tau=tau)
    alpha = tau / (tau + DT)
    cf.reset(still_reading(0.0))
    phi = 0.02  # held still at this tilt from now on: the estimate converges as α^k
    steps = round(tau / DT)
    for _ in range(steps):
        xh = cf.correct(still_reading(phi), np.zeros(2))
        cf.predict(np.zeros(2))
    assert xh[PHI] == pytest.approx(phi * (1 - alpha**steps), rel=1e-9)
    assert 1 - alpha**steps == pytest.approx(1 - math.exp(-1), abs=0.01)  # time constant τ
    for _ in range(40 * steps):
        xh = cf.correct(still_reading(phi), np.zeros(2))
    assert xh[PHI] == pytest.approx(phi, abs=1e-12)
    bias = math.radians(0.2)  # the residual gyro bias bound
    biased = still_reading(phi)
    biased[GYRO_PITCH] = bias
    for _ in range(60 * steps):
        xh = cf.correct(biased, np.zeros(2))
    assert xh[PHI] - phi == pytest.approx(bias * tau, rel=1e-9)  # bounded: τ·b, not ∫ b dt


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_linear_form_is_the_arithmetic(name):
    rng = np.random.default_rng(5)
    est = ESTIMATORS[name](DT, NOMINAL, CONFIG)
    start = still_reading(0.04) + rng.normal(size=6) * [0.01, 0.02, 0, 0, 0, 0.1]  # offsets not zero
    est.reset(start)
    A_e, B_y, B_w, B_a, C_e, D_y, D_w = est.linear_form()
    xi = est.state
    for _ in range(300):
        y = est.offset + rng.normal(size=6) * [0.05, 0.05, 0.3, 0.3, 1.0, 1.0]
        w, a = rng.normal(size=2), rng.normal(size=2)
        d = y - est.offset
        xh = est.correct(y, w)
        expect = C_e @ xi + D_y @ d + D_w @ w
        assert np.allclose(xh, expect, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(xh).max()))
        est.predict(a)
        xi = A_e @ xi + B_y @ d + B_w @ w + B_a @ a
        assert np.allclose(est.state, xi, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(xi).max()))


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_reset_from_a_tilted_start(name):
    model = compile_model()
    data = mujoco.MjData(model)
    phi = 0.1
    StateMap(model).write(data, np.array([0.0, 0, 0.7, 0, phi, 0]))  # anywhere, any heading
    y0 = SensorReader(model, SensorsConfig.ideal(1 / DT), np.random.default_rng(0)).read_still(data)
    est = ESTIMATORS[name](DT, NOMINAL, CONFIG)
    x0 = est.reset(y0)
    assert np.array_equal(x0, [0, 0, 0, 0, -y0[ACC_X] / NOMINAL.g, 0])
    assert x0[PHI] == pytest.approx(math.sin(phi), rel=1e-9)  # −acc_x/g = sin φ at rest
    # The encoders read 0 at the start while the body is tilted: their offset is the tilt, so a
    # reading consistent with x̂0 (the model's, for the Kalman filter) gives x̂0 back.
    C = est.C if isinstance(est, SteadyKalman) else None
    consistent = y0 if C is None else C @ x0 + est.offset
    assert np.allclose(est.correct(consistent, np.zeros(2)), x0, atol=1e-15)


def test_both_track_mujoco():
    """Noise-free sensors on MuJoCo, a discrete LQR on the true state with a torque dither; each
    estimator runs beside it, started from the still reading. After 1 s the errors stay within
    a few times what was measured (KF: x 6e-5 m, ẋ 4e-4 m/s, ψ 9e-5 rad, ψ̇ 3e-5 rad/s, φ 2e-4 rad,
    φ̇ 6e-6 rad/s; CF: its accelerometer leak, φ 6e-3 rad, ẋ its lag, 1.5e-2 m/s)."""
    model = compile_model()
    data = mujoco.MjData(model)
    smap = StateMap(model)
    smap.write(data, np.array([0, 0, 0, 0, 0.05, 0]))
    data.qpos[2] -= rest_sink(model)  # in resting contact (StateMap.write leaves the wheels above it)
    Phi, Gam = discretize(*state_space(NOMINAL), DT)
    K = dlqr(Phi, Gam)
    reader = SensorReader(model, SensorsConfig.ideal(1 / DT), np.random.default_rng(0))
    ests = {name: cls(DT, NOMINAL, CONFIG) for name, cls in ESTIMATORS.items()}
    y0 = reader.read_still(data)
    for est in ests.values():
        est.reset(y0)
    ratio = round(DT / model.opt.timestep)
    w = np.zeros(2)
    worst = {name: np.zeros(6) for name in ests}
    x = np.zeros(6)
    for k in range(400):
        y = reader.read(data)  # after stepping: ctrl still holds w
        smap.read(data, x)
        for name, est in ests.items():
            err = np.abs(est.correct(y, w) - x)
            if k >= 200:
                worst[name] = np.maximum(worst[name], err)
        u = -K @ x + 0.05 * np.array([math.sin(0.05 * k), math.cos(0.03 * k)])
        for est in ests.values():
            est.predict(u)
        data.ctrl[:] = u
        for _ in range(ratio):
            mujoco.mj_step(model, data)
        w = u
    assert np.all(worst["kalman"] < [2e-4, 1.5e-3, 3e-4, 1e-4, 7e-4, 2e-5]), worst["kalman"]
    assert np.all(worst["complementary"] < [1.5e-3, 5e-2, 3e-4, 1e-4, 1.5e-2, 1e-6]), worst["complementary"]


def test_the_disturbance_observer_is_its_linear_form_and_finds_a_matched_torque():
    """With ``disturbance_std`` the Kalman filter estimates the matched wheel torques (eq. 36's δ):
    its correct/predict are the linear form with the disturbance rows, and on the linear model
    a constant push of 0.2 / 0.3 N·m (no noise) is found to 1 % within 2 s."""
    rng = np.random.default_rng(9)
    kf = SteadyKalman(DT, NOMINAL, CONFIG, disturbance_std=0.03)
    kf.reset(still_reading(0.0))
    A_e, B_y, B_w, B_a, *_ = kf.linear_form()
    C_d, D_dy, D_dw = kf.disturbance_form()
    xi = kf.state
    for _ in range(50):
        y = kf.offset + rng.normal(size=6) * [0.05, 0.05, 0.3, 0.3, 1.0, 1.0]
        w, a = rng.normal(size=2), rng.normal(size=2)
        d = y - kf.offset
        kf.correct(y, w)
        assert np.allclose(kf.disturbance, C_d @ xi + D_dy @ d + D_dw @ w, rtol=1e-12, atol=1e-12)
        kf.predict(a)
        xi = A_e @ xi + B_y @ d + B_w @ w + B_a @ a
    assert SteadyKalman(DT, NOMINAL, CONFIG).disturbance_form() is None
    kf = SteadyKalman(DT, NOMINAL, CONFIG, disturbance_std=0.03)
    kf.reset(still_reading(0.0))
    Phi, Gam = discretize(*state_space(NOMINAL), DT)
    C, D = kf.C, kf.D
    K = dlqr(Phi, Gam)
    push = np.array([0.2, 0.3])
    x, w = np.zeros(6), np.zeros(2)
    for _ in range(int(2.0 / DT)):
        y = kf.offset + C @ x + D @ (w + push)
        xh = kf.correct(y, w)
        a = -K @ xh - kf.disturbance  # the board takes the estimate off
        kf.predict(a)
        x, w = Phi @ x + Gam @ (a + push), a
    assert kf.disturbance == pytest.approx(push, rel=1e-2)


def test_acc_std_scale_makes_the_kalman_filter_lean_less_on_the_accelerometer():
    """acc_std_scale multiplies the accelerometer's noise in the filter's model: its gain on the
    accelerometer falls, and its predicted tilt error grows (it knows it is told less)."""
    base = SteadyKalman(DT, NOMINAL, CONFIG, disturbance_std=0.002)
    less = SteadyKalman(DT, NOMINAL, CONFIG, disturbance_std=0.002, acc_std_scale=8.0)
    np.testing.assert_allclose(less.R[4:, 4:], 64 * base.R[4:, 4:])
    assert np.abs(less.M_z[:, 4:]).max() < 0.2 * np.abs(base.M_z[:, 4:]).max()
    assert less.P_post[4, 4] > base.P_post[4, 4]
    with pytest.raises(ValueError, match="acc_std_scale"):
        SteadyKalman(DT, NOMINAL, CONFIG, acc_std_scale=0.0)


def test_the_slip_gate_stays_open_on_its_model_and_keeps_the_position_through_a_wheel_slip():
    """``slip_gate``: on the model it assumes (noise as in R, no slip) the gate never shuts, and the
    estimate is the ungated filter's to the bit. When both wheels spin 20 rad/s faster than the
    robot rolls for 0.2 s (4 rad of slip, R·4 = 0.26 m of false odometry), the ungated filter
    keeps all of it as position error; the gated one shuts for the slip and ``slip_hold`` after
    it, dead-reckons on the IMU and takes the slip off the encoders: half a second later its
    error is 0.3 mm (measured)."""
    from mip_mj.robot.measurement import ENC_L, ENC_R, measurement_covariance

    kw = dict(disturbance_std=0.0014, acc_std_scale=3.6)
    gated, plain = SteadyKalman(DT, NOMINAL, CONFIG, slip_gate=5.0, **kw), SteadyKalman(DT, NOMINAL, CONFIG, **kw)
    K = dlqr(gated.Phi, gated.Gamma)
    rng = np.random.default_rng(7)
    Lq, Lr = np.linalg.cholesky(gated.Q), np.linalg.cholesky(measurement_covariance(CONFIG))
    x = gated.reset(still_reading(0.02))
    plain.reset(still_reading(0.02))
    y0 = gated.offset.copy()  # what the sensors read at the start state, beyond C x
    w, slip = np.zeros(2), 0.0
    quiet, slipping, after = int(10.0 / DT), int(0.2 / DT), int(0.5 / DT)
    errors = []
    for k in range(quiet + slipping + after):
        if quiet <= k < quiet + slipping:
            slip += 20.0 * DT
        y = gated.C @ x + gated.D @ w + y0 + Lr @ rng.standard_normal(6)
        y[[ENC_R, ENC_L]] += slip
        xh, xp = gated.correct(y, w), plain.correct(y, w)
        if k < quiet:
            assert np.array_equal(xh, xp)
        errors.append((xh[0] - x[0], xp[0] - x[0]))
        a = -K @ xh
        gated.predict(a)
        plain.predict(a)
        x = gated.Phi @ x + gated.Gamma @ a + Lq @ rng.standard_normal(6)
        w = a
    assert slipping <= gated.slipped <= slipping + 1 + round(gated.slip_hold / DT) and plain.slipped == 0
    gated_error, plain_error = np.abs(errors[-1])
    assert gated_error < 0.005 and plain_error > 0.2
    with pytest.raises(ValueError, match="slip_gate"):
        SteadyKalman(DT, NOMINAL, CONFIG, slip_gate=-1.0)
