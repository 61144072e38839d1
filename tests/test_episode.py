"""The simulation loop: disturbance timing, saturation, control rate, falls, divergence."""

import json

import mujoco
import numpy as np
import pytest
from conftest import registered

from mip_mj import controllers, run
from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import npz as npz_log
from mip_mj.robot.plant import compile_model
from mip_mj.scenario import validate
from mip_mj.sim.disturbance import Disturbances
from mip_mj.sim.loop import simulate


class NanController(controllers.Controller):
    def __call__(self, t, x, r):
        return np.full(2, np.nan) if t >= 0.5 else np.zeros(2)


class ZeroController(controllers.Controller):
    def __call__(self, t, x, r):
        return np.zeros(2)


@pytest.fixture(autouse=True, scope="module")
def _test_controllers():
    with registered({"test_nan": NanController, "test_zero_torque": ZeroController, "test_huge": HugeController}):
        yield


def test_pulse_acts_exactly_from_start_for_its_duration():
    """Pulse edges off the control grid: applied on exactly the physics steps in [start, end)."""
    d = validate({"sim": {"duration": 1.0, "control_period": 0.005},
                  "disturbances": [{"target": "wheel_torque", "shape": "pulse", "magnitude": 0.4,
                                    "start": 0.2013, "duration": 0.0304}]}).disturbances
    m = compile_model()
    data = mujoco.MjData(m)
    dist = Disturbances(d, m, 1000, np.random.default_rng(0))
    on = [i for i in range(1000) if dist.apply(data, i)[0] != 0]
    assert on == list(range(201, 231))  # 0.2013 s → step 201, 30 steps of 1 ms
    assert set(dist.edges(200, 205)) == {201} and set(dist.edges(230, 235)) == {231}


def test_matched_pulse_delivers_its_impulse():
    """Total wheel-torque impulse in the episode equals magnitude × duration."""
    sc = validate({"sim": {"duration": 2.0, "control_period": 0.002}, "controller": {"name": "h2"},
                   "disturbances": [{"target": "wheel_torque", "shape": "pulse", "magnitude": 1.0,
                                     "start": 0.5, "duration": 0.25}]})
    tr = simulate(sc)
    impulse = tr.disturbance[:-1, :2].sum() * 0.002
    assert impulse == pytest.approx(0.25, rel=1e-9)
    active = tr.t[np.abs(tr.disturbance[:, 0]) > 0]
    assert active.min() == pytest.approx(0.5) and active.max() == pytest.approx(0.748)


def test_body_torque_about_pitch_accelerates_the_body_forward():
    sc = validate({"sim": {"duration": 0.02}, "controller": {"name": "test_zero_torque"},
                   "disturbances": [{"target": "body_torque", "shape": "impulse", "magnitude": 0.01,
                                     "start": 0.0, "axis": "pitch"}]})
    tr = simulate(sc)
    assert tr.state[-1, 5] > 0  # a positive pitch torque leans the body forward


def test_saturation_clips_the_applied_torque():
    sc = validate({"sim": {"duration": 2.0}, "controller": {"name": "h2"}, "initial": {"phi": 0.15},
                   "actuator": {"torque_limit": 0.4}})
    tr = simulate(sc)
    assert np.abs(tr.u).max() <= 0.4 + 1e-12
    assert np.abs(tr.u_cmd).max() > 0.4  # the command asked for more
    sat = np.abs(tr.u_cmd[:-1]) > 0.4
    assert np.allclose(np.abs(tr.u[:-1][sat]), 0.4)
    # and the model's motors are limited to the same range (a larger limit is not capped by the XML's)
    assert np.allclose(tr.model.actuator_ctrlrange, [[-0.4, 0.4], [-0.4, 0.4]])
    wide = simulate(validate({"sim": {"duration": 0.01}, "actuator": {"torque_limit": 4.0}}))
    assert np.allclose(wide.model.actuator_ctrlrange, [[-4.0, 4.0], [-4.0, 4.0]])


def test_control_rate_holds_the_torque_between_updates():
    """The paper's gain has a fast closed-loop mode at −780 1/s: under zero-order hold it
    balances at 500 Hz and must lose it when the hold is far longer than 1/780 s."""
    def run_at(period):
        sc = validate({"sim": {"duration": 3.0, "timestep": 0.001, "control_period": period},
                       "controller": {"name": "h2"}, "initial": {"phi": 0.05}})
        return simulate(sc)

    tr = run_at(0.002)
    assert len(tr.t) == 1501 and np.allclose(np.diff(tr.t), 0.002)
    assert tr.status == "ok" and abs(tr.state[-1, 4]) < 0.005
    assert run_at(0.01).status == "fallen"


def test_fall_ends_the_episode_with_a_reason_and_a_valid_log(tmp_path, capsys):
    p = tmp_path / "fall.yaml"
    p.write_text("controller: {name: test_zero_torque}\ninitial: {phi: 0.05}\nsim: {duration: 5}\n")
    rc = run.main([str(p), "--out", str(tmp_path / "o"), "--json", "--npz"])
    rec = json.loads(capsys.readouterr().out)
    assert rc == 1 and rec["status"] == "fallen" and "fall_angle" in rec["reason"]
    assert rec["duration"] < 5.0
    files = {f.rsplit(".", 1)[1]: f for f in rec["files"]}
    saved, meta = npz_log.read(files["npz"])
    assert saved.t[-1] == pytest.approx(rec["duration"]) and meta["status"] == "fallen"
    log = mcap_log.read(files["mcap"])  # the MCAP of a fallen run is complete and readable
    assert log.complete and log.metadata["result"]["status"] == "fallen"
    assert log.topics["/mip/state"]["t"][-1] == pytest.approx(rec["duration"])


class HugeController(controllers.Controller):
    def __call__(self, t, x, r):
        return np.full(2, 1e9) if t >= 0.3 else np.zeros(2)


def test_mujoco_instability_is_detected_and_reported():
    """A finite but absurd torque makes MuJoCo reset the data (bad qacc): the loop notices."""
    sc = validate({"sim": {"duration": 2.0}, "controller": {"name": "test_huge"},
                   "actuator": {"torque_limit": 1e9}})
    tr = simulate(sc)
    assert tr.status == "diverged" and "MuJoCo instability" in tr.reason
    assert tr.t[-1] == pytest.approx(0.3)


def test_divergence_is_reported_not_raised():
    sc = validate({"sim": {"duration": 2.0}, "controller": {"name": "test_nan"}})
    tr = simulate(sc)  # a non-finite torque is a controller fault (issue 13): status error, not a raise
    assert tr.status == "error" and tr.t[-1] < 1.0 and "torque nan" in tr.reason
    assert np.all(np.isfinite(tr.state))


def test_same_seed_same_episode_with_noise_and_randomization():
    doc = {"sim": {"duration": 1.0}, "robot": {"randomize": {"fraction": 0.25}},
           "sensor_noise": {"std": {"phi": 0.002}}, "initial": {"phi": 0.05},
           "disturbances": [{"target": "wheel_torque", "shape": "noise", "magnitude": 0.05, "start": 0.2}]}
    a, b = simulate(validate(doc), seed=3), simulate(validate(doc), seed=3)
    c = simulate(validate(doc), seed=4)
    assert np.array_equal(a.state, b.state) and a.params == b.params
    assert not np.array_equal(a.state, c.state) and a.params != c.params
