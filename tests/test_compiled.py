"""The compiled loop against the Python loop, sample by sample, and what it relies on."""

import mujoco
import numpy as np
import pytest
from conftest import registered

from mip_mj import controllers
from mip_mj.robot.plant import compile_model
from mip_mj.scenario import validate
from mip_mj.sim import compiled_loop, native
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import python_stepper, run, simulate
from mip_mj.sim.samples import KEPT_FIELDS, LOG_ONLY_FIELDS, WINDOW_FIELDS, Keep
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import ARRAY_FIELDS

BUILT_IN = ("h2", "h2smc", "smc", "pid", "ibsmc", "optimal_smc")


def both(sc, monkeypatch, sink=None):
    """(compiled, Python) trajectories of one scenario, and the sink calls of each."""
    calls = ([], [])
    ep = Episode(sc)
    assert compiled_loop.plan(ep, make_controller(sc)) is not None, "expected the compiled loop to apply"
    a = simulate(sc, sink=lambda c: calls[0].append((c.start, c.start + c.n)))
    with monkeypatch.context() as m:
        m.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
        b = simulate(sc, sink=lambda c: calls[1].append((c.start, c.start + c.n)))
    return a, b, calls


def assert_identical(a, b):
    assert (a.status, a.reason, a.n) == (b.status, b.reason, b.n)
    for f in ARRAY_FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), f"{f} differs"


def scenario(controller="h2smc", disturbances=(), **sim):
    return validate({"sim": {"duration": 2.5, **sim}, "controller": {"name": controller},
                     "initial": {"phi": 0.05}, "disturbances": list(disturbances),
                     "sensor_noise": {"std": {"phi": 1e-3, "x_dot": 1e-3}}})


MIXED = (  # every tabulated shape at once, with edges off the control grid
    {"target": "wheel_torque", "shape": "pulse", "magnitude": 0.3, "start": 0.2013, "duration": 0.3},
    {"target": "wheel_torque", "shape": "noise", "magnitude": 0.02, "start": 0.0},
    {"target": "body_torque", "shape": "impulse", "magnitude": 0.002, "start": 1.0005, "axis": "yaw"},
)


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_built_in_controller_is_bit_identical_on_both_loops(name, monkeypatch):
    """Sensor noise, 1 ms control periods over 0.5 ms physics steps, disturbances switching inside them."""
    a, b, calls = both(scenario(name, MIXED, timestep=0.0005), monkeypatch)
    assert a.status == "ok" or name in ("ibsmc", "optimal_smc")
    assert_identical(a, b)
    assert calls[0] == calls[1] and calls[0][0] == (0, min(1000, a.n))  # one simulated second per chunk


@pytest.mark.parametrize("dist", [
    {"target": "wheel_torque", "shape": "step", "magnitude": 0.2, "start": 0.5, "split": [0.7, 0.3]},
    {"target": "wheel_torque", "shape": "pulse", "magnitude": 1.0, "start": 0.5, "duration": 0.5},
    {"target": "wheel_torque", "shape": "impulse", "magnitude": 0.01, "start": 0.5},
    {"target": "wheel_torque", "shape": "noise", "magnitude": 0.05, "start": 0.3, "duration": 1.0},
    {"target": "body_torque", "shape": "step", "magnitude": 0.01, "start": 0.5, "axis": "yaw"},
    {"target": "body_torque", "shape": "noise", "magnitude": 0.01, "start": 0.5, "axis": "yaw"},
], ids=lambda d: f"{d['target']}-{d['shape']}")
def test_each_tabulated_disturbance_shape_is_bit_identical(dist, monkeypatch):
    a, b, _ = both(scenario("h2smc", [dist]), monkeypatch)
    assert a.status == "ok" and np.abs(a.disturbance).max() > 0
    assert_identical(a, b)


def test_a_fall_and_a_bad_torque_end_both_loops_alike(monkeypatch):
    fall = validate({"sim": {"duration": 3.0}, "controller": {"name": "ibsmc"},
                     "disturbances": [{"target": "wheel_torque", "shape": "pulse", "magnitude": 1.0,
                                       "start": 0.5, "duration": 1.0}]})
    a, b, _ = both(fall, monkeypatch)
    assert a.status == "fallen" and a.n < 3001
    assert_identical(a, b)
    huge = validate({"sim": {"duration": 1.0}, "initial": {"phi": 0.05},
                     "controller": {"name": "pid", "params": {"k_pphi": 1e12}}})
    a, b, _ = both(huge, monkeypatch)
    assert a.status == "diverged" and "controller returned torque" in a.reason
    assert_identical(a, b)


VERDICT_CASES = {
    "disturbances, noise, delay": lambda: scenario("h2smc", MIXED, control_delay=2),
    "a fall": lambda: validate({"sim": {"duration": 3.0}, "controller": {"name": "ibsmc"},
                                "disturbances": [{"target": "wheel_torque", "shape": "pulse", "magnitude": 1.0,
                                                  "start": 0.5, "duration": 1.0}]}),
    "a bad torque": lambda: validate({"sim": {"duration": 1.0}, "initial": {"phi": 0.05},
                                      "controller": {"name": "pid", "params": {"k_pphi": 1e12}}}),
}


@pytest.mark.parametrize("python_loop", [False, True])
@pytest.mark.parametrize("case", VERDICT_CASES)
def test_a_verdict_only_episode_keeps_what_its_verdict_reads_bit_for_bit(case, python_loop, monkeypatch):
    """A sweep's episodes keep one overwritten row of the commands, disturbances, signals and
    poses: their t, state, u, status and reason are the whole episode's, on both loops."""
    if python_loop:
        monkeypatch.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
    sc = VERDICT_CASES[case]()
    whole = simulate(sc)
    ep = Episode(sc, keep=Keep.VERDICT)
    lean = run(ep, make_controller(sc))
    assert (lean.status, lean.reason, lean.n) == (whole.status, whole.reason, whole.n)
    for f in KEPT_FIELDS:
        assert np.array_equal(getattr(lean, f), getattr(whole, f), equal_nan=True), f
    assert all(len(getattr(lean, f)) == 0 for f in WINDOW_FIELDS)
    assert all(len(getattr(ep.traj, f)) == 1 for f in LOG_ONLY_FIELDS)
    with pytest.raises(ValueError, match="verdict-only"):
        run(Episode(sc, keep=Keep.VERDICT), make_controller(sc), sink=lambda chunk: None)


def test_controller_state_after_the_compiled_episode_equals_the_python_one(monkeypatch):
    sc = scenario("pid", control_period=0.001)
    ctrl = [make_controller(sc), make_controller(sc)]
    simulate(sc, controller=ctrl[0])
    monkeypatch.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
    simulate(sc, controller=ctrl[1])
    assert ctrl[0]._z[0] != 0 and ctrl[0]._z[0] == ctrl[1]._z[0]


class Overridden(controllers.lookup("h2")):
    """A user's subclass with its own law: must run on the Python path."""

    def __call__(self, t, x, r):
        return 0.5 * super().__call__(t, x, r)


class Inherited(controllers.lookup("h2smc")):
    """A subclass that keeps the built-in law: compiled."""


class Plain(controllers.Controller):
    def __call__(self, t, x, r):
        return np.array([3.0 * (x[4] - r[4]) + 0.5 * x[5], 3.0 * (x[4] - r[4]) + 0.5 * x[5]])


def test_user_controllers_run_on_the_python_path_and_subclasses_keep_the_kernel(monkeypatch):
    with registered({"test_overridden": Overridden, "test_inherited": Inherited, "test_plain": Plain}):
        for name in ("test_overridden", "test_plain"):
            sc = scenario(name)
            assert make_controller(sc).kernel() is None
            assert compiled_loop.plan(Episode(sc), make_controller(sc)) is None
            assert simulate(sc).n > 100
        a, b, _ = both(scenario("test_inherited", MIXED), monkeypatch)
        assert_identical(a, b)


def test_state_dependent_disturbances_fall_back_to_the_python_loop():
    for d in ({"target": "body_force", "shape": "step", "magnitude": 0.2, "start": 0.5},
              {"target": "body_torque", "shape": "step", "magnitude": 0.01, "start": 0.5, "axis": "pitch"}):
        sc = scenario("h2smc", [d])
        assert compiled_loop.plan(Episode(sc), make_controller(sc)) is None
        assert simulate(sc).status == "ok"


def test_control_delay_applies_the_command_of_d_periods_before(monkeypatch):
    """``sim.control_delay`` (read with getattr): torque in period k = saturated command of k − d."""
    sc = scenario("h2")
    delayed = sc.model_copy(update={"sim": sc.sim.model_copy(update={"control_delay": 2})})
    a = simulate(delayed)
    ep, ctrl, cmds = Episode(sc), make_controller(sc), []  # the same by hand on the Python Episode
    ctrl.reset()
    while (meas := ep.observe()) is not None:
        cmds.append(ctrl(float(ep.traj.t[ep.k]), meas, ep.traj.reference[ep.k]).copy())
        if not ep.act(cmds[-3] if len(cmds) > 2 else np.zeros(2)):  # act saturates
            break
    b = ep.result()
    assert a.status == b.status == "ok" and np.abs(a.u[:2]).max() == 0 and np.abs(a.u[2]).max() > 0
    assert np.array_equal(a.state, b.state) and np.array_equal(a.u, b.u)
    assert np.array_equal(a.u_cmd, np.array(cmds))  # what the controller computed, undelayed


@pytest.mark.parametrize("name", ("h2", "pid"))
def test_both_loops_delay_the_command_the_same_way(name, monkeypatch):
    """``sim.control_delay`` in Episode.act (Python) and in the compiled loop: same samples."""
    a, b, _ = both(scenario(name, MIXED, control_delay=2), monkeypatch)
    assert_identical(a, b)
    assert np.abs(a.u[:2]).max() == 0 and np.array_equal(a.u[2:50], np.clip(a.u_cmd[:48], -2.5, 2.5))


def test_private_mujoco_pointers_and_the_clock_view_behave_as_the_compiled_loop_needs():
    """MjModel/MjData._address are stable integer addresses; time_view aliases data.time."""
    assert native.available()
    m = compile_model()
    d = mujoco.MjData(m)
    assert isinstance(m._address, int) and isinstance(d._address, int) and d._address == d._address
    clock = native.time_view(d)
    mujoco.mj_step(m, d, 7)
    assert clock[0] == d.time == pytest.approx(0.007)
    d.time = 3.25
    assert clock[0] == 3.25
    mujoco.mj_resetData(m, d)
    assert clock[0] == 0.0


@pytest.mark.parametrize("python_loop", [False, True])
def test_mujoco_s_timers_are_off_while_the_loops_step_and_the_samples_do_not_change(python_loop, monkeypatch):
    """native.timers_off clears MuJoCo's mjcb_time while a loop steps (no stage is timed: the
    episode's mjData.timer counts steps but no time) and puts the bindings' callback back after; with the
    timers kept (MIP_MJ_MUJOCO_TIMERS=1) every sample is the same bit for bit."""
    if python_loop:
        monkeypatch.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
    slot = native._timer_callback()
    assert slot is not None and slot.value  # the bindings time mj_step by default
    before = slot.value
    sc = scenario("h2smc", MIXED)
    ep, ctrl = Episode(sc), make_controller(sc)
    ctrl.reset()
    ep.record_signals(ctrl.signal_names)
    plan = compiled_loop.plan(ep, ctrl)
    assert (plan is None) == python_loop
    advance = python_stepper(ep, ctrl) if python_loop else compiled_loop.stepper(ep, plan)
    advance(100)
    step = mujoco.mjtTimer.mjTIMER_STEP
    assert slot.value == before and ep.data.time > 0.099
    assert ep.data.timer[step].number == 100 and ep.data.timer[step].duration == 0.0
    mujoco.mj_step(ep.model, ep.data)  # outside the loop: the bindings' timers again
    assert ep.data.timer[step].duration > 0.0
    a = simulate(sc)
    monkeypatch.setenv(native.TIMERS_ENV, "1")
    assert_identical(a, simulate(sc))


def test_the_kernels_compute_the_documented_laws(rng):
    """Against the equations in numpy (different summation order: agreement to rounding)."""
    sc = scenario("h2smc")
    A, B, dt = make_controller(sc).A, make_controller(sc).B, 0.001
    h2, smc, ib = (controllers.make(n, A, B, dt) for n in ("h2", "h2smc", "ibsmc"))
    for _ in range(20):
        x, r = rng.normal(size=6) * 0.1, rng.normal(size=6) * 0.1
        e = x - r
        assert np.allclose(h2(0.0, x, r), -h2.K @ e, rtol=1e-13, atol=1e-15)  # eq. 45
        s = smc.S @ e
        gamma = (smc.alpha * np.linalg.norm(e) + smc.epsilon + smc.k) / (1 - smc.beta)  # eq. 38
        want = -smc.K @ e - gamma * s / (np.linalg.norm(s) + smc.boundary_layer)  # eqs. 33, 39
        assert np.allclose(smc(0.0, x, r), want, rtol=1e-12, atol=1e-15)
        assert np.allclose(smc.signals[4:], [*s, gamma], rtol=1e-12, atol=1e-15)
        z = ib._z.copy()
        xa = np.concatenate([z, e])
        s = ib.S @ xa
        want = -ib.SB_inv @ (ib.S @ ib.Aa @ xa + ib.k * s + ib.eta * s / (np.linalg.norm(s) + ib.boundary_layer))
        assert np.allclose(ib(0.0, x, r), want, rtol=1e-12, atol=1e-15)
        assert np.allclose(ib._z, z + dt * e[[0, 2]], rtol=1e-13, atol=1e-18)  # ∫e_x, ∫e_ψ


def test_without_the_native_bridge_the_python_loop_runs(monkeypatch):
    """If MuJoCo's private pointers or the clock cannot be used, simulate() still works."""
    sc = scenario("h2smc", MIXED)
    want = simulate(sc)
    monkeypatch.setattr(native, "available", lambda: False)
    assert compiled_loop.plan(Episode(sc), make_controller(sc)) is None
    assert_identical(simulate(sc), want)


@pytest.mark.parametrize(("name", "sets"), [("disturbance", []),
                                           ("disturbance", ["sim.timestep=0.0005", "sim.duration=6"]),
                                           ("nominal", ["sim.duration=3"])])
def test_the_bench_replay_of_an_episodes_physics_ends_where_the_episode_did(name, sets):
    """mip_mj.bench's physics floor replays an episode's own mj_steps: its applied torques and
    its disturbance table (a 1 N·m pulse; two physics steps per control period in the second
    case; none in the third) on a fresh copy reach the episode's final state bit for bit."""
    from mip_mj.bench.replay import replay
    from mip_mj.scenario import load
    from mip_mj.scenario.draws import episode_params

    sc = load(name, sets)
    params = episode_params(sc, sc.seed)
    ep, ctrl = Episode(sc, params, sc.seed), make_controller(sc)
    ctrl.reset()
    ep.record_signals(ctrl.signal_names)
    compiled_loop.stepper(ep, compiled_loop.plan(ep, ctrl))(ep.n_ctrl + 1)
    _, again = replay(sc, params, sc.seed, ep.traj)
    assert again.data.time == ep.data.time and np.array_equal(again.data.qpos, ep.data.qpos)
    assert np.array_equal(again.data.qvel, ep.data.qvel)


def test_a_mujoco_reset_in_the_first_period_is_a_divergence_on_both_loops(monkeypatch):
    """MuJoCo resets a diverging simulation itself; in the first period its clock then ends where
    it would have been, so only its warning counters show it: both loops end there, alike."""
    sc = validate({"sim": {"duration": 2.0}, "initial": {"phi": 0.087}, "actuator": {"torque_limit": 1e9},
                   "controller": {"name": "pid", "params": {"k_pphi": 1e9}}})
    a, b, _ = both(sc, monkeypatch)
    assert a.status == "diverged" and "MuJoCo reset its state" in a.reason and a.n == 1
    assert_identical(a, b)
