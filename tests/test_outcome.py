"""Verdicts: the limit-cycle criterion, the robustness margin, plant ≠ model."""

import json
import math

import numpy as np
import pytest
from conftest import ROBUSTNESS

from mip_mj import run
from mip_mj.episode import make_controller
from mip_mj.outcome import bound_margin
from mip_mj.params import NOMINAL, TABLE1
from mip_mj.scenario import load

LIMIT_CYCLE_SEED = 2855298535  # a ±25 % draw on which δ = 1e-3 at 1 kHz limit-cycles after the pulse
QUIET = ["--json", "--no-mcap", "--no-rerun"]


def _run(capsys, tmp_path, *args):
    rc = run.main([*args, *QUIET, "--out", str(tmp_path)])
    return rc, json.loads(capsys.readouterr().out)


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
    assert rec["metrics"]["chattering"] > 100  # ... but the torque flips every step
    assert any(f.startswith("limit cycle: chattering") for f in rec["failures"])
    assert rec["nearest_criterion"] == "max_chattering"
    assert rec["margin"] == pytest.approx(10.0 / rec["metrics"]["chattering"] - 1)
    rc, rec = _run(capsys, tmp_path, ROBUSTNESS, "--set", "robot.randomize=null")
    assert rc == 0 and rec["metrics"]["chattering"] < 2 and 0 < rec["margin"] <= 1
    assert rec["margin"] == min(rec["margins"].values())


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
