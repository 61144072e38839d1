"""The MuJoCo robot against the parameter set and the paper's linear analysis."""

import mujoco
import numpy as np
import pytest
import scipy.linalg

from mip_mj.linear import coefficients, state_space
from mip_mj.plant import StateMap, compile_model


def _sim(params, x0, torque=(0.0, 0.0), pulse=0.0, t_end=0.6):
    """Simulate from paper state x0 with a torque pulse; returns (t, states)."""
    m = compile_model(params)
    d = mujoco.MjData(m)
    sm = StateMap(m)
    sm.write(d, np.asarray(x0, float))
    n = round(t_end / m.opt.timestep)
    t, xs, x = np.zeros(n), np.zeros((n, 6)), np.zeros(6)
    for i in range(n):
        d.ctrl[:] = torque if d.time < pulse - 1e-12 else (0.0, 0.0)
        mujoco.mj_step(m, d)
        t[i], xs[i] = d.time, sm.read(d, x)
    return t, xs


def test_compiled_model_matches_parameters(params):
    m = compile_model(params)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("upright").id)
    mujoco.mj_forward(m, d)
    ch, rw, lw = (m.body(n).id for n in ("chassis", "right_wheel", "left_wheel"))
    assert m.body_mass[ch] == pytest.approx(params.M_b)
    assert m.body_mass[rw] == m.body_mass[lw] == pytest.approx(params.M_w)
    # body inertia about its COM: roll (heading), pitch (axle), yaw (vertical)
    assert np.allclose(m.body_inertia[ch], [params.roll_inertia, params.I_x, params.I_z], rtol=1e-9)
    assert m.body_inertia[rw][1] == pytest.approx(params.I_a)
    # principal axes aligned with the body frame, COM at h above the axle
    assert np.allclose(m.body_iquat[ch], [1, 0, 0, 0])
    assert d.xipos[ch][2] - d.xpos[ch][2] == pytest.approx(params.h)
    assert m.geom_size[m.geom("right_wheel").id][0] == pytest.approx(params.R)
    assert d.xpos[lw][1] == pytest.approx(params.l) and d.xpos[rw][1] == pytest.approx(-params.l)
    # the keyframe stands the robot on the floor: axle at R, wheels touching
    assert d.xpos[ch][2] == pytest.approx(params.R)
    assert m.opt.gravity[2] == -params.g


def test_robot_rests_on_its_wheels():
    m = compile_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for _ in range(200):
        mujoco.mj_step(m, d)
    floor = m.geom("floor").id
    touching = {m.geom(c.geom[1] if c.geom[0] == floor else c.geom[0]).name for c in d.contact[: d.ncon]}
    assert touching == {"right_wheel", "left_wheel"}
    assert abs(d.qpos[2] - 0.065) < 5e-4  # sinks less than half a millimetre


def test_tilt_grows_at_sqrt_a2(params):
    """Zero torque, released from 1e-4 rad: fit log|phi| after the fast stable mode is gone."""
    t, xs = _sim(params, [0, 0, 0, 0, 1e-4, 0])
    k = (t >= 0.3) & (t <= 0.6)
    rate = np.polyfit(t[k], np.log(np.abs(xs[k, 4])), 1)[0]
    expected = np.sqrt(coefficients(params).a2)
    assert rate == pytest.approx(expected, rel=0.01)


def _linear_pulse(params, torque, tau, t_end):
    """Exact response of eq. 19 to a torque pulse of length tau, read at t_end."""
    A, B = state_space(params)
    M = np.zeros((8, 8))
    M[:6, :6], M[:6, 6:] = A, B
    x_tau = scipy.linalg.expm(M * tau)[:6, 6:] @ np.asarray(torque)
    return scipy.linalg.expm(A * (t_end - tau)) @ x_tau


# Read the response 15 ms after a 5 ms pulse: the soft wheel contacts take a few ms to
# carry the load, after which the rates follow the rolling model.
PULSE, READ = 0.005, 0.02


def test_torque_pulse_matches_b1_b5(params):
    """T1 + T2 > 0 drives forward (b1) and pitches the body back (−b5)."""
    T = 0.01
    _, xs = _sim(params, np.zeros(6), torque=(T, T), pulse=PULSE, t_end=READ)
    lin = _linear_pulse(params, (T, T), PULSE, READ)
    assert xs[-1, 1] > 0 and xs[-1, 5] < 0
    assert lin[1] > 0 and lin[5] < 0
    assert xs[-1, 1] == pytest.approx(lin[1], rel=0.05)
    assert xs[-1, 5] == pytest.approx(lin[5], rel=0.05)
    # and the linear response itself is b1, −b5 times the impulse, to first order
    c = coefficients(params)
    assert lin[1] == pytest.approx(c.b1 * 2 * T * PULSE, rel=0.1)


def test_torque_difference_turns_as_eq18(params):
    """T1 > T2 (right wheel harder) turns counter-clockwise: ψ̈ = b3 (T1 − T2)."""
    T = 0.01
    _, xs = _sim(params, np.zeros(6), torque=(T, -T), pulse=PULSE, t_end=READ)
    c = coefficients(params)
    assert xs[-1, 3] > 0
    assert xs[-1, 3] == pytest.approx(c.b3 * 2 * T * PULSE, rel=0.05)
    assert abs(xs[-1, 1]) < 1e-3 * abs(xs[-1, 3])  # no net drive


@pytest.mark.parametrize(
    "state",
    [[0.3, 0.2, 0.4, -0.5, 0.1, 0.3], [-1.0, -0.4, -2.5, 1.0, -0.2, -0.7], [0, 0, 3.0, 0, 0.05, 0]],
)
def test_state_mapping_round_trips(state):
    m = compile_model()
    d = mujoco.MjData(m)
    sm = StateMap(m)
    sm.write(d, np.array(state))
    assert np.allclose(sm.read(d, np.zeros(6)), state, atol=1e-12)
    # and the wheels roll without slip at the written state: contact points at rest
    for name, _side in (("right_wheel", -1), ("left_wheel", 1)):
        bid = m.body(name).id
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, bid, vel, 0)  # world frame
        w, v = vel[:3], vel[3:]
        contact_v = v + np.cross(w, [0, 0, -m.geom_size[m.geom(name).id][0]])
        assert np.allclose(contact_v, 0, atol=1e-9), name
