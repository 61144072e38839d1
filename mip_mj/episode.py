"""The simulation loop: one episode of a scenario on the MuJoCo robot → Trajectory.

Physics runs at the model's timestep; the controller runs every ``sim.control_period``
with its torques held in between (zero-order hold) and clipped to the actuator limit; with
``sim.control_delay`` = d each command is applied d control periods late (zero torque before).
The episode is a pure function of (scenario, parameter set, seed).

(Over 250 lines because the loop's three parts stay side by side on purpose: the Episode
state machine, the chunked/interruptible driver, and the Python stepper the compiled loop
must match sample by sample.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from mip_mj import compiled_loop, controllers
from mip_mj.disturbance import Disturbances
from mip_mj.linear import state_space
from mip_mj.params import MipParams
from mip_mj.plant import MODEL_PATH, StateMap, model_spec
from mip_mj.scenario import Scenario
from mip_mj.trajectory import STATE_NAMES, Trajectory


@dataclass(frozen=True)
class Seeds:
    """The independent random streams of one episode, all spawned from one seed."""

    params: np.random.SeedSequence
    sensor: np.random.SeedSequence
    disturbance: np.random.SeedSequence

    @classmethod
    def from_seed(cls, seed: int) -> Seeds:
        return cls(*np.random.SeedSequence(seed).spawn(3))


def episode_params(scenario: Scenario, seed: int) -> MipParams:
    """The parameter set an episode runs with: the scenario's, randomized when asked."""
    base = scenario.base_params()
    rnd = scenario.robot.randomize
    if rnd is None:
        return base
    return base.randomized(Seeds.from_seed(seed).params, rnd.fraction, rnd.names)


def reference_table(scenario: Scenario, t: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The reference state at times ``t`` (N,) into ``out`` (N, 6): position and heading
    steps, zero rates and tilt."""
    ref = scenario.reference
    out[:] = 0.0
    out[:, 0] = np.where(t >= ref.x.start, ref.x.value, 0.0)
    out[:, 2] = np.where(t >= ref.psi.start, ref.psi.value, 0.0)
    return out


def make_controller(scenario: Scenario) -> controllers.Controller:
    """The scenario's controller, designed on the linear model of ``controller.design``, else
    of the *nominal* robot (the scenario's parameters before randomization: a controller
    never knows the draw)."""
    A, B = state_space(scenario.design_params())
    spec = scenario.controller
    return controllers.make(spec.name, A, B, scenario.sim.control_period, **spec.params)


#: MuJoCo's mjMAXVAL: a larger control is zeroed by MuJoCo with a warning, so the loop stops first.
MAX_TORQUE = 1e10

#: Called as ``sink(chunk)`` with each chunk of final samples (:meth:`Trajectory.piece`: its
#: ``n`` rows are the episode's samples ``start … start + n − 1``).
ChunkSink = Callable[[Trajectory], None]


class Episode:
    """One episode on the MuJoCo robot, advanced one control period at a time.

    Everything that does not depend on the state (the compiled model, references,
    disturbance switching, sensor noise) is fixed at construction from (scenario, params,
    seed). Each control step k: :meth:`observe` records sample k and returns what the
    controller sees (None once the episode has ended: a fall, a divergence, the end), then
    :meth:`act` applies the torques [T1, T2] (N·m, saturated at the torque limit) and steps
    the physics to sample k + 1. :func:`simulate` and the Gymnasium environment both drive it.
    """

    def __init__(self, scenario: Scenario, params: MipParams | None = None, seed: int | None = None,
                 keep_mjcf: bool = False) -> None:
        seed = scenario.seed if seed is None else seed
        params = episode_params(scenario, seed) if params is None else params
        seeds = Seeds.from_seed(seed)
        sim = self.sim = scenario.sim
        spec = model_spec(params, scenario.model_path() or MODEL_PATH)
        spec.option.timestep = sim.timestep
        for actuator in spec.actuators:  # the model's motors saturate where the loop does
            actuator.ctrlrange = [-scenario.actuator.torque_limit, scenario.actuator.torque_limit]
        self.model = model = spec.compile()
        self.data = mujoco.MjData(model)
        self.smap = StateMap(model)
        self.ratio = round(sim.control_period / sim.timestep)
        self.n_ctrl = n_ctrl = round(sim.duration / sim.control_period)
        self.dist = Disturbances(scenario.disturbances, model, n_ctrl * self.ratio,
                                 np.random.default_rng(seeds.disturbance))
        self.limit = scenario.actuator.torque_limit
        self.delay = sim.control_delay
        self.pending = np.zeros((self.delay, 2))  # commands k − d … k − 1, slot k mod d
        self.fall = scenario.success.fall_angle
        self.signal_names: tuple[str, ...] = ()
        self.traj = Trajectory.allocate(n_ctrl + 1, model.nq, (), seed=seed, params=params,
                                        controller=scenario.controller.name, model=model,
                                        mjcf=spec.to_xml() if keep_mjcf else None)
        self.traj.t[:] = np.arange(n_ctrl + 1) * sim.control_period
        reference_table(scenario, self.traj.t, self.traj.reference)
        self.apply_at = self.dist.blocks(n_ctrl, self.ratio) if self.dist else [False] * n_ctrl
        noise_std = np.array([scenario.sensor_noise.std.get(k, 0.0) for k in STATE_NAMES])
        self.noise = (noise_std * np.random.default_rng(seeds.sensor).standard_normal((n_ctrl + 1, 6))
                      if noise_std.any() else None)
        self.k = 0
        self.ended = False
        initial = np.array([getattr(scenario.initial, k) for k in STATE_NAMES])
        self.smap.write(self.data, initial)

    def record_signals(self, names: tuple[str, ...]) -> None:
        """Make room for a controller's internals (before the first step)."""
        self.signal_names = self.traj.signal_names = tuple(names)
        self.traj.signals = np.zeros((self.n_ctrl + 1, len(names)))

    def end(self, status: str, reason: str) -> None:
        self.traj.status, self.traj.reason, self.ended = status, reason, True

    def observe(self) -> np.ndarray | None:
        """Record sample k (true state, MuJoCo pose) and return the measured state, or None
        when the episode has ended (a fall ends it here)."""
        if self.ended:
            return None
        k, traj = self.k, self.traj
        x = self.smap.read(self.data, traj.state[k])
        traj.qpos[k] = self.data.qpos
        traj.n = k + 1
        phi = x[4]
        if not abs(phi) <= self.fall:  # also catches NaN
            t = float(traj.t[k])
            if math.isfinite(phi):
                self.end("fallen", f"|phi| = {abs(phi):.3f} rad > fall_angle {self.fall} at t = {t:.3f} s")
            else:
                self.end("diverged", f"non-finite state at t = {t:.3f} s")
            return None
        if self.noise is None:
            return x
        meas = traj.measured[k]
        np.add(x, self.noise[k], out=meas)
        return meas

    def act(self, cmd: np.ndarray, signals: np.ndarray | None = None) -> bool:
        """Apply torques ``cmd`` [T1, T2] (N·m) from sample k to k + 1 (with a
        ``sim.control_delay`` of d, apply the command of sample k − d, zero for k < d);
        False once ended."""
        k, traj = self.k, self.traj
        traj.u_cmd[k] = cmd
        if signals is not None:
            traj.signals[k] = signals
        if k == self.n_ctrl:  # the last sample: recorded, nothing more to simulate
            traj.u[k] = traj.u[k - 1] if k else 0.0
            self.end(traj.status, traj.reason)
            return False
        t = float(traj.t[k])
        T1, T2 = float(cmd[0]), float(cmd[1])
        if not (abs(T1) <= MAX_TORQUE and abs(T2) <= MAX_TORQUE):  # NaN fails too
            status = "diverged" if math.isfinite(T1 + T2) else "error"  # NaN/inf: a controller fault
            self.end(status, f"controller returned torque {T1:g}, {T2:g} at t = {t:.3f} s")
            return False
        if self.delay:
            slot = self.pending[k % self.delay]  # holds the command of sample k − d
            held = slot.tolist()
            slot[:] = (T1, T2)
            T1, T2 = held
        limit = self.limit
        T1, T2 = min(max(T1, -limit), limit), min(max(T2, -limit), limit)  # saturation
        data, model, ratio, dist = self.data, self.model, self.ratio, self.dist
        data.ctrl[0], data.ctrl[1] = T1, T2
        traj.u[k] = (T1, T2)
        i0 = k * ratio
        step = mujoco.mj_step
        if self.apply_at[k]:  # a disturbance switches, or varies, inside this control period
            traj.disturbance[k] = dist.apply(data, i0)
            begin = i0
            for e in dist.edges(i0, i0 + ratio):
                step(model, data, int(e - begin))
                dist.apply(data, int(e))
                begin = int(e)
            step(model, data, i0 + ratio - begin)
        else:
            if dist:
                traj.disturbance[k] = dist.value
            step(model, data, ratio)
        if data.time < t + 0.5 * self.sim.control_period:  # MuJoCo resets the data when it diverges
            self.end("diverged", f"MuJoCo instability (bad qacc/qpos/qvel) after t = {t:.3f} s")
            return False
        self.k = k + 1
        return True

    def result(self) -> Trajectory:
        """The valid part of the trajectory (``measured`` = the state where there is no noise)."""
        traj = self.traj
        if self.noise is None:
            traj.measured[: traj.n] = traj.state[: traj.n]  # the controller saw the true state
        return traj.truncated()


def simulate(scenario: Scenario, params: MipParams | None = None, seed: int | None = None,
             sink: ChunkSink | None = None, chunk_seconds: float = 1.0,
             on_model: Callable[[mujoco.MjModel, Trajectory], None] | None = None,
             controller: controllers.Controller | None = None, keep_on_interrupt: bool = False) -> Trajectory:
    """Run one episode. ``params`` defaults to :func:`episode_params`; ``seed`` to the
    scenario's; ``controller`` to :func:`make_controller` (pass one already built to build it
    only once). Falls and divergence end the episode early with ``status``/``reason``.

    ``on_model(model, traj)`` is called once the model is compiled (a logger opens its file);
    ``sink`` receives each ``chunk_seconds`` of finished samples while the episode runs.
    Built-in controllers run on the compiled loop (:mod:`mip_mj.compiled_loop`, the same
    samples bit for bit) unless ``MIP_MJ_PYTHON_LOOP=1`` or a disturbance needs the state.

A controller that raises or returns a bad value ends it with status ``error``; with
    ``keep_on_interrupt``, Ctrl-C (KeyboardInterrupt) ends it with status ``interrupted``."""
    ep = Episode(scenario, params, seed, keep_mjcf=on_model is not None)
    ctrl = make_controller(scenario) if controller is None else controller
    ctrl.reset()
    ep.record_signals(ctrl.signal_names)
    traj = ep.traj
    if on_model is not None:
        on_model(ep.model, traj)
    every = max(1, round(chunk_seconds / scenario.sim.control_period))
    compiled = compiled_loop.plan(ep, ctrl)  # a built-in controller and tabulated disturbances
    advance = python_stepper(ep, ctrl) if compiled is None else compiled_loop.stepper(ep, compiled)
    written = 0
    try:
        while True:
            k = ep.k
            if k - written >= every:  # a chunk of `every` samples is final
                i0, written = written, k  # before the call: an interrupt after it must not log i0:k twice
                if sink is not None:
                    sink(traj.piece(i0, k))
            if not advance(written + every):
                break
        if sink is not None and traj.n > written:
            i0, written = written, traj.n
            sink(traj.piece(i0, traj.n))
    except KeyboardInterrupt:  # Ctrl-C / SIGTERM: keep what ran when the caller asks to
        if not keep_on_interrupt:
            raise
        if traj.n == 0:  # before the first sample: record the initial state (nothing was simulated)
            ep.observe()
        ep.end("interrupted", f"interrupted at t = {traj.t[max(traj.n - 1, 0)]:.3f} s")
        if sink is not None and traj.n > written:
            sink(traj.piece(written, traj.n))
    return ep.result()


def python_stepper(ep: Episode, ctrl: controllers.Controller) -> Callable[[int], bool]:
    """``advance(k_stop)``: observe and act up to sample ``k_stop`` (or the end) with a Python
    controller; False once the episode has ended. A controller that raises or returns a bad
    value (or MuJoCo refusing it) ends the episode with status ``error``."""
    t, ref, signals = ep.traj.t, ep.traj.reference, ctrl.signals
    observe, act = ep.observe, ep.act

    def advance(k_stop: int) -> bool:
        while ep.k < k_stop:
            k = ep.k
            meas = observe()
            if meas is None:
                return False
            try:
                if not act(ctrl(float(t[k]), meas, ref[k]), signals):
                    return False
            except Exception as e:
                ep.end("error", f"{type(e).__name__} at t = {t[k]:.3f} s: {' '.join(str(e).split())}")
                return False
        return True

    return advance
