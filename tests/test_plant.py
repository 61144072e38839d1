"""The MuJoCo robot against the parameter set and the paper's linear analysis."""

import mujoco
import numpy as np
import pytest

from mip_mj.robot import plant
from mip_mj.robot.fidelity import PULSE, growth_rate, pulse_response
from mip_mj.robot.linear import coefficients
from mip_mj.robot.params import NOMINAL
from mip_mj.robot.plant import StateMap, compile_model, model_spec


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


def _model_bytes(m):
    buf = np.zeros(mujoco.mj_sizeModel(m), dtype=np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


@pytest.mark.parametrize("seed", [0, 7])
def test_a_spec_copied_from_the_shared_parse_is_a_fresh_parse(seed):
    """model_spec copies one parse of the XML (a sweep compiles a model per episode): the copy
    compiles and writes exactly as a spec parsed afresh, and the parameters still tell apart."""
    params = NOMINAL.randomized(seed)
    plant._parsed.cache_clear()
    fresh = model_spec(params)  # the first call parses the file
    copied = model_spec(params)  # later ones copy that parse
    assert copied.to_xml() == fresh.to_xml()
    assert _model_bytes(copied.compile()) == _model_bytes(fresh.compile())
    assert _model_bytes(model_spec(NOMINAL).compile()) != _model_bytes(fresh.compile())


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
    assert growth_rate(params) == pytest.approx(np.sqrt(coefficients(params).a2), rel=0.01)


def test_torque_pulse_matches_b1_b5(params):
    """T1 + T2 > 0 drives forward (b1) and pitches the body back (−b5)."""
    T = 0.01
    mj, lin = pulse_response(params, (T, T))
    assert mj[1] > 0 and mj[5] < 0
    assert lin[1] > 0 and lin[5] < 0
    assert mj[1] == pytest.approx(lin[1], rel=0.05)
    assert mj[5] == pytest.approx(lin[5], rel=0.05)
    # and the linear response itself is b1, −b5 times the impulse, to first order
    c = coefficients(params)
    assert lin[1] == pytest.approx(c.b1 * 2 * T * PULSE, rel=0.1)


def test_torque_difference_turns_as_eq18(params):
    """T1 > T2 (right wheel harder) turns counter-clockwise: ψ̈ = b3 (T1 − T2)."""
    T = 0.01
    mj, _ = pulse_response(params, (T, -T))
    c = coefficients(params)
    assert mj[3] > 0
    assert mj[3] == pytest.approx(c.b3 * 2 * T * PULSE, rel=0.05)
    assert abs(mj[1]) < 1e-3 * abs(mj[3])  # no net drive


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
