"""Controllers against theory, on the linear model and on the MuJoCo robot."""

import json

import control
import numpy as np
import pytest
import scipy.linalg
from conftest import registered

from mip_mj import controllers
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R, H2StateFeedback, h2_gain
from mip_mj.controllers.smc import UnitVectorSMC
from mip_mj.robot.linear import simulate_linear, state_space
from mip_mj.robot.paper import PAPER_K
from mip_mj.scenario import validate
from mip_mj.sim.loop import simulate

A, B = state_space()
DT = 0.001


def same_poles(a, b, rtol=1e-5):
    """Every pole of a has a partner in b (and vice versa) within rtol of its size."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    d = np.abs(a[:, None] - b[None, :])
    scale = np.maximum(np.abs(a)[:, None], 1.0)
    return a.shape == b.shape and np.all((d / scale).min(1) < rtol) and np.all((d / scale).min(0) < rtol)


def test_registry_lists_builtins_and_takes_user_controllers():
    assert {"h2", "h2smc", "smc", "pid", "ibsmc", "optimal_smc"} <= set(controllers.available())

    class Zero(controllers.Controller):
        def __call__(self, t, x, r):
            return np.zeros(2)

    with registered({"test_zero": Zero}):
        assert isinstance(controllers.make("test_zero", A, B, DT), Zero)
    assert "test_zero" not in controllers.available()
    assert isinstance(controllers.make("mip_mj.controllers.h2:H2StateFeedback", A, B, DT), H2StateFeedback)
    with pytest.raises(ValueError, match="unknown controller"):
        controllers.make("nope", A, B, DT)
    with pytest.raises(ValueError, match="h2"):
        controllers.make("h2", A, B, DT, wrong_param=1)


def test_h2_gain_is_lqr_and_reproduces_the_paper():
    ctrl = controllers.make("h2", A, B, DT)
    K_lqr, _, E = control.lqr(A, B, np.diag(PAPER_Q), PAPER_R * np.eye(2))
    assert np.allclose(ctrl.K, K_lqr, atol=1e-9)
    assert np.abs(ctrl.K - PAPER_K).max() < 1e-3
    assert same_poles(ctrl.closed_loop_poles(), E)


def test_h2_from_performance_output_and_cross_term():
    Q, R = np.diag(PAPER_Q), PAPER_R * np.eye(2)
    C1 = np.vstack([np.sqrt(Q), np.zeros((2, 6))])
    D12 = np.vstack([np.zeros((6, 2)), np.sqrt(R)])
    a = controllers.make("h2", A, B, DT, C1=C1.tolist(), D12=D12.tolist())
    assert np.allclose(a.K, controllers.make("h2", A, B, DT).K, atol=1e-9)
    N = 0.05 * np.ones((6, 2))
    K, _ = h2_gain(A, B, Q, R, N)
    K_lqr, _, _ = control.lqr(A, B, Q, R, N)
    assert np.allclose(K, K_lqr, atol=1e-9)


def test_h2syn_output_feedback_tends_to_the_state_feedback_gain():
    """control.h2syn (slycot) with process noise on every state and sensor noise ε·I on
    y = x: its dynamic controller's response tends to −K as ε → 0 (../shared/API-NOTES.md)."""
    K = controllers.make("h2", A, B, DT).K
    Q, R = np.diag(PAPER_Q), PAPER_R * np.eye(2)
    errs = []
    for eps in (1e-2, 1e-4):
        B1 = np.hstack([np.eye(6), np.zeros((6, 6))])
        C1 = np.vstack([np.sqrt(Q), np.zeros((2, 6))])
        D12 = np.vstack([np.zeros((6, 2)), np.sqrt(R)])
        D21 = np.hstack([np.zeros((6, 6)), eps * np.eye(6)])
        P = control.ss(
            A,
            np.hstack([B1, B]),
            np.vstack([C1, np.eye(6)]),
            np.block([[np.zeros((8, 12)), D12], [D21, np.zeros((6, 2))]]),
        )
        Kdyn = control.h2syn(P, 6, 2)
        resp = Kdyn(1j)  # frequency response at 1 rad/s, u = Kdyn y
        errs.append(np.abs(resp + K).max())
    assert errs[1] < errs[0] and errs[1] < 0.5


@pytest.mark.parametrize("name", ["smc", "h2smc"])
def test_sliding_mode_linear_part_has_the_designed_poles(name):
    ctrl = controllers.make(name, A, B, DT)
    poles = ctrl.closed_loop_poles()
    if name == "smc":
        assert same_poles(poles, ctrl.poles)
    else:
        assert same_poles(poles, controllers.make("h2", A, B, DT).closed_loop_poles())
    # P solves the Lyapunov equation of A_o (eq. 34) and s = 2BᵀPx
    assert np.allclose(ctrl.A_o.T @ ctrl.P + ctrl.P @ ctrl.A_o, -ctrl.Q_lyap, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(ctrl.P) > 0)


def test_pid_cascade_is_stable_on_the_linear_model():
    poles = controllers.make("pid", A, B, DT).closed_loop_poles()
    assert poles.shape == (7,) and poles.real.max() < 0


def _reaching_run(xi_scale, duration=0.4, reaching=True):
    """Unit-vector SMC (no boundary layer) on the linear model at 10 kHz with a constant
    matched disturbance. reaching=True: α set for reaching and ‖ξ‖ = xi_scale × the reaching
    bound; reaching=False: α = 0 and ‖ξ‖ = xi_scale × (ε + k)."""
    dt = 1e-4
    base = controllers.make("h2smc", A, B, dt, boundary_layer=0.0)
    alpha = 1.05 * base.reaching_alpha if reaching else 0.0
    ctrl = UnitVectorSMC(A, B, dt, base.K, alpha=alpha, boundary_layer=0.0)
    size = ctrl.reaching_bound() if reaching else ctrl.gain(0.0)
    xi = xi_scale * size * np.array([1.0, 0.3]) / np.hypot(1.0, 0.3)
    x0 = np.array([0.1, 0.0, 0.05, 0.0, 0.05, 0.0])
    t, xs, _ = simulate_linear(A, B, ctrl, x0, duration, dt, disturbance=lambda t, x: xi)
    s = np.linalg.norm(xs @ ctrl.S.T, axis=1)
    return ctrl, t, xs, s, dt


def test_sliding_mode_reaches_the_surface_in_finite_time_inside_the_bound():
    ctrl, t, xs, s, dt = _reaching_run(0.9)
    band = 5 * ctrl.gain(np.linalg.norm(xs, axis=1).max()) * dt  # discrete-time chattering band
    reached = np.flatnonzero(s < band)
    assert reached.size, "never reached the surface"
    k = reached[0]
    assert np.all(np.diff(s[: k + 1]) < 0)  # s·ṡ < 0 all the way to the surface
    # finite-time bound: d‖s‖/dt ≤ −η with η = λ_min(Γ)(ε + k) − λ_max(Γ)‖ξ‖
    ev = np.linalg.eigvalsh(ctrl.Gamma)
    eta = ev[0] * (ctrl.epsilon + ctrl.k) - ev[-1] * 0.9 * ctrl.reaching_bound()
    assert t[k] <= s[0] / eta + 2 * dt
    assert np.all(s[k:] < 2 * band)  # and stays there


def test_sliding_mode_holds_the_surface_only_while_gamma_covers_the_disturbance():
    """With α = 0 the switching gain is ε + k: a matched ξ inside it is rejected (s → 0 and
    V = eᵀPe decreasing), one twice as large pushes the state off the surface for good."""
    ctrl, _, xs, s, dt = _reaching_run(0.9, duration=3.0, reaching=False)
    band = 5 * ctrl.gain(0.0) * dt
    assert s[-1] < band
    V = np.einsum("ki,ij,kj->k", xs, ctrl.P, xs)
    assert np.all(np.diff(V) <= 1e-12 * V[0])  # V̇ < 0 (eq. 37-38)
    s_inside = s[-1]
    ctrl, _t, xs, s, dt = _reaching_run(2.0, duration=3.0, reaching=False)
    assert s[-10000:].min() > 10 * s_inside  # never back on the surface in the last second
    V = np.einsum("ki,ij,kj->k", xs, ctrl.P, xs)
    assert V[-1] > V[0]  # V grows: eq. 37's bound no longer holds
    assert np.abs(xs[-1, 0]) > 0.1  # and the robot is pushed away from its reference


def _mujoco_run(name, **extra):
    doc = {
        "controller": {"name": name},
        "initial": {"phi": np.radians(5.0)},
        "reference": {"x": {"value": 0.5, "start": 2.0}},
        "sim": {"duration": 15.0},
    }
    doc.update(extra)
    return simulate(validate(doc))


def test_optimal_smc_surface_is_the_reduced_lqr():
    """Utkin–Young: the sliding motion of the LQR surface has the reduced LQR's poles, and
    the surface minimises the cost: perturbing M raises ∫xᵀQx on the sliding motion."""
    from mip_mj.controllers.surface import reduced_system

    ctrl = controllers.make("optimal_smc", A, B, DT)
    T, A11, A12 = reduced_system(A, B)
    Q = T @ np.diag(PAPER_Q) @ T.T
    K, _, E = control.lqr(A11, A12, Q[:4, :4], Q[4:, 4:], Q[:4, 4:])
    assert same_poles(ctrl.sliding_poles(), E)
    assert same_poles(ctrl.closed_loop_poles(), np.concatenate([E, [-ctrl.k, -ctrl.k]]))

    def cost(M):
        Acl = A11 - A12 @ M
        W = np.block([[np.eye(4), -M.T]]) @ Q @ np.block([[np.eye(4)], [-M]])
        return np.trace(scipy.linalg.solve_continuous_lyapunov(Acl.T, -W))

    assert cost(K) < cost(K * 1.05) and cost(K) < cost(K * 0.95)


def test_ibsmc_places_its_sliding_motion_and_integrates_position():
    ctrl = controllers.make("ibsmc", A, B, DT)
    assert same_poles(ctrl.sliding_poles(), ctrl.poles)
    assert same_poles(ctrl.closed_loop_poles(), np.concatenate([ctrl.poles, [-ctrl.k, -ctrl.k]]))
    # a constant matched torque leaves no steady position error (integral action)
    xi = np.array([0.05, 0.05])
    _, xs, _ = simulate_linear(A, B, ctrl, np.zeros(6), 30.0, DT, disturbance=lambda t, x: xi)
    assert abs(xs[-1, 0]) < 1e-3


@pytest.mark.parametrize("name", ["h2", "h2smc", "smc", "pid", "ibsmc", "optimal_smc"])
def test_every_controller_balances_the_robot_and_tracks_a_step(name):
    tr = _mujoco_run(name)
    assert tr.status == "ok", tr.reason
    assert abs(tr.state[-1, 0] - 0.5) < 0.05
    assert np.abs(tr.state[-500:, 4]).max() < np.radians(0.5)
    assert np.abs(tr.state[:, 4]).max() < np.radians(15)


def test_h2smc_rejects_a_covered_matched_pulse_better_than_h2_alone():
    """On the nominal robot: the paper's δ = 1e-3 by more than 20 %, the sampling-aware default
    δ (a weaker switching gain γ/δ, chosen for the ±25 % box) by less, but still better."""
    pulse = {"target": "wheel_torque", "shape": "pulse", "magnitude": 1.0, "start": 4.5, "duration": 1.0}
    runs = {n: _mujoco_run(n, disturbances=[pulse], reference={}) for n in ("h2", "h2smc")}
    runs["paper"] = _mujoco_run("h2smc", disturbances=[pulse], reference={},
                                controller={"name": "h2smc", "params": {"boundary_layer": 0.001}})
    smc = controllers.make("h2smc", A, B, DT)
    assert smc.gain(0.0) > np.hypot(0.5, 0.5)  # ε + k covers the 1 N·m (0.5 per wheel) pulse
    for tr in runs.values():
        assert tr.status == "ok", tr.reason
        assert abs(tr.state[-1, 0]) < 0.05  # recovers its position after the pulse
    dev = {n: np.abs(tr.state[:, 0]).max() for n, tr in runs.items()}
    assert dev["paper"] < 0.8 * dev["h2"]
    assert dev["paper"] < dev["h2smc"] < dev["h2"]


PLUGIN_PYPROJECT = """
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "mip-mj-test-plugin"
version = "0.0.1"

[project.entry-points."mip_mj.controllers"]
test_plugin_zero = "mip_plugin_zero:ZeroTorque"
"""

PLUGIN_MODULE = '''
import numpy as np
from mip_mj.controllers import Controller


class ZeroTorque(Controller):
    """Applies no torque: an installed package's controller."""

    def __init__(self, A, B, dt, bias: float = 0.0):
        super().__init__(A, B, dt)
        self.bias = bias

    def __call__(self, t, x, r):
        return np.full(2, self.bias)
'''


def test_an_installed_package_offers_controllers_by_entry_point(tmp_path, monkeypatch, capsys):
    """A package built and installed (pip --target) with a ``mip_mj.controllers`` entry point:
    its controller is named in a scenario like a built-in one, parameters validated."""
    import subprocess
    import sys

    from mip_mj import run

    src, site = tmp_path / "plugin", tmp_path / "site"
    src.mkdir()
    (src / "pyproject.toml").write_text(PLUGIN_PYPROJECT)
    (src / "mip_plugin_zero.py").write_text(PLUGIN_MODULE)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(src)], check=True, capture_output=True)
    monkeypatch.syspath_prepend(str(site))
    assert "test_plugin_zero" in controllers.available()
    scenario = tmp_path / "plugin.yaml"
    scenario.write_text("controller: {name: test_plugin_zero, params: {bias: 0.0}}\nsim: {duration: 0.3}\n")
    rc = run.main([str(scenario), "--json", "--no-mcap", "--no-rerun", "--out", str(tmp_path / "out")])
    record = json.loads(capsys.readouterr().out)
    assert record["controller"] == "test_plugin_zero" and record["duration"] == pytest.approx(0.3)
    assert rc in (0, 1)  # zero torque: whatever the verdict, the plug-in ran
    assert record["metrics"]["peak_torque"] == 0.0
    scenario.write_text("controller: {name: test_plugin_zero, params: {bias: nope}}\n")
    assert run.main([str(scenario), "--out", str(tmp_path / "out2")]) == 2
    assert "controller.params.bias" in capsys.readouterr().err


def test_the_readme_controller_example_balances_the_robot():
    """The README's "bring your own controller" block, run as a user would paste it: registered,
    named in a scenario, it holds the disturbance scenario on the MuJoCo robot."""
    import re
    from pathlib import Path

    from mip_mj.scenario import load
    from mip_mj.sim.loop import simulate
    from mip_mj.verdict.outcome import evaluate

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    try:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
        sc = load("disturbance", ["controller.name=mine", "controller.params={effort: 1.0}"])
        traj = simulate(sc)
        assert evaluate(sc, traj).success, evaluate(sc, traj).failures
    finally:
        controllers.unregister("mine")
