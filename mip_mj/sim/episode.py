"""The simulation loop: one episode of a scenario on the MuJoCo robot → Trajectory.

Physics runs at the model's timestep; the controller runs every ``sim.control_period``
with its torques held in between (zero-order hold) and clipped to the actuator limit; with
``sim.control_delay`` = d each command is applied d control periods late (zero torque before).
The episode is a pure function of (scenario, parameter set, seed).

A streamed episode holds the per-sample arrays for one chunk window that rolls along, but
t, the state and u for every sample (:func:`simulate` ``stream``). What an episode is built
from (seeds, parameters, reference, controller) is :mod:`mip_mj.sim.setup`.

(Over 250 lines because the loop's three parts stay side by side on purpose: the Episode
state machine, the chunked/interruptible driver, and the Python stepper the compiled loop
must match sample by sample.)
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from mip_mj import controllers
from mip_mj.robot.params import MipParams
from mip_mj.robot.plant import MODEL_PATH, StateMap, model_spec
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import Scenario
from mip_mj.scenario.draws import Seeds, episode_params
from mip_mj.sim import compiled_loop, native, step
from mip_mj.sim.disturbance import Disturbances
from mip_mj.sim.setup import DataCache, make_controller, reference_table
from mip_mj.sim.trajectory import WINDOW_FIELDS, Status, Trajectory

__all__ = ["ChunkSink", "DataCache", "Episode", "Seeds", "episode_params", "make_controller", "python_stepper",
           "reference_table", "run", "simulate"]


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
    ``window``: rows of the per-sample arrays but t, state and u (a streamed episode);
    ``verdict_only``: the commands, disturbances, signals and poses
    (:data:`mip_mj.sim.trajectory.LOG_ONLY_FIELDS`) get one row, overwritten every sample, and
    the result holds t, state and u (what the verdict reads: a sweep's episodes).
    """

    def __init__(self, scenario: Scenario, params: MipParams | None = None, seed: int | None = None,
                 keep_mjcf: bool = False, window: int | None = None, data_cache: DataCache | None = None,
                 verdict_only: bool = False) -> None:
        seed = scenario.seed if seed is None else seed
        params = episode_params(scenario, seed) if params is None else params
        seeds = Seeds.from_seed(seed)
        self.scenario, self.sim = scenario, scenario.sim
        sim = self.sim
        spec = model_spec(params, scenario.model_path() or MODEL_PATH)
        spec.option.timestep = sim.timestep
        for actuator in spec.actuators:  # the model's motors saturate where the loop does
            actuator.ctrlrange = [-scenario.actuator.torque_limit, scenario.actuator.torque_limit]
        self.model = model = spec.compile()
        self.data = mujoco.MjData(model) if data_cache is None else data_cache.take(model)
        self.smap = StateMap(model)
        self.ratio = round(sim.control_period / sim.timestep)
        self.n_ctrl = n_ctrl = round(sim.duration / sim.control_period)
        self.dist = Disturbances(scenario.disturbances, model, n_ctrl * self.ratio,
                                 np.random.default_rng(seeds.disturbance))
        self.limit = scenario.actuator.torque_limit
        #: The delayed commands of sim.control_delay = d periods (k − d … k − 1, slot k mod d; :func:`step.delayed`).
        self.pending = np.zeros((sim.control_delay, 2))
        self.fall = scenario.success.fall_angle
        self.signal_names: tuple[str, ...] = ()
        #: Rows of the window (the per-sample arrays but t, state, u): all samples unless streamed.
        self.rows = n_ctrl + 1 if window is None else max(1, min(int(window), n_ctrl + 1))
        if verdict_only and window is not None:
            raise ValueError("a verdict-only episode is not streamed")
        self.verdict_only = verdict_only
        #: Rows of the LOG_ONLY_FIELDS: the window's, or 1 (overwritten each sample) for an
        #: episode that keeps only what its verdict reads (t, state, u: a sweep's).
        self.log_rows = 1 if verdict_only else self.rows
        self.traj = Trajectory.allocate(n_ctrl + 1, model.nq, (), window=self.rows, log_rows=self.log_rows,
                                        seed=seed, params=params,
                                        controller=scenario.controller.name, model=model,
                                        mjcf=spec.to_xml() if keep_mjcf else None)
        self.traj.t[:] = np.arange(n_ctrl + 1) * sim.control_period
        self.apply_at = self.dist.blocks(n_ctrl, self.ratio) if self.dist else np.zeros(n_ctrl, dtype=bool)
        self.noise_std = np.array([scenario.sensor_noise.std.get(k, 0.0) for k in STATE_NAMES])
        # One generator drawn window by window: numpy gives the same values as one whole-episode draw.
        self.noise_rng = np.random.default_rng(seeds.sensor) if self.noise_std.any() else None
        self.noise = np.zeros((self.rows, 6)) if self.noise_rng is not None else None
        self.w0 = 0  # the episode sample of the window's row 0
        self._fill_window()
        self.k = 0
        self.ended = False
        initial = np.array([getattr(scenario.initial, k) for k in STATE_NAMES])
        self.smap.write(self.data, initial)

    @property
    def streamed(self) -> bool:
        return self.rows < self.n_ctrl + 1

    def _fill_window(self) -> None:
        """The reference and the sensor noise of the window's samples w0 … w0 + rows − 1."""
        w0, m = self.w0, min(self.rows, self.n_ctrl + 1 - self.w0)
        reference_table(self.scenario, self.traj.t[w0:w0 + m], self.traj.reference[:m])
        if self.noise_rng is not None:
            self.noise[:m] = self.noise_std * self.noise_rng.standard_normal((m, 6))

    def roll(self) -> None:
        """Start the window at sample k (every earlier sample handed on): zero it, then fill in
        the reference and the noise of its samples."""
        traj = self.traj
        for name in WINDOW_FIELDS:
            getattr(traj, name)[:] = 0.0
        self.w0 = traj.window_offset = self.k
        self._fill_window()

    def chunk(self, i0: int, i1: int) -> Trajectory:
        """Samples ``i0 … i1 − 1`` (all in the window) as a :meth:`Trajectory.piece` of views;
        ``measured`` is the state where there is no noise (the controller saw the true state)."""
        traj = self.traj
        if self.noise is None:
            traj.measured[i0 - self.w0:i1 - self.w0] = traj.state[i0:i1]
        return traj.piece(i0, i1)

    def record_signals(self, names: tuple[str, ...]) -> None:
        """Make room for a controller's internals (before the first step)."""
        self.signal_names = self.traj.signal_names = tuple(names)
        self.traj.signals = np.zeros((self.log_rows, len(names)))

    def end(self, status: Status, reason: str) -> None:
        self.traj.status, self.traj.reason, self.ended = status, reason, True

    def observe(self) -> np.ndarray | None:
        """Record sample k (true state, MuJoCo pose) and return the measured state, or None
        when the episode has ended (a fall ends it here)."""
        if self.ended:
            return None
        k, traj = self.k, self.traj
        r = k - self.w0  # the sample's row in the window
        x = self.smap.read(self.data, traj.state[k])
        traj.qpos[min(r, self.log_rows - 1)] = self.data.qpos
        traj.n = k + 1
        phi = x[4]
        if step.fallen(phi, self.fall):  # also catches NaN
            t = float(traj.t[k])
            if math.isfinite(phi):
                self.end(Status.FALLEN, f"|phi| = {abs(phi):.3f} rad > fall_angle {self.fall} at t = {t:.3f} s")
            else:
                self.end(Status.DIVERGED, f"non-finite state at t = {t:.3f} s")
            return None
        if self.noise is None:
            return x
        meas = traj.measured[r]
        np.add(x, self.noise[r], out=meas)
        return meas

    def act(self, cmd: np.ndarray, signals: np.ndarray | None = None) -> bool:
        """Apply torques ``cmd`` [T1, T2] (N·m) from sample k to k + 1 (with a
        ``sim.control_delay`` of d, apply the command of sample k − d, zero for k < d);
        False once ended."""
        k, traj = self.k, self.traj
        r = min(k - self.w0, self.log_rows - 1)  # the sample's row of the log-only fields
        traj.u_cmd[r] = cmd
        if signals is not None:
            traj.signals[r] = signals
        if k == self.n_ctrl:  # the last sample: recorded, nothing more to simulate
            traj.u[k] = traj.u[k - 1] if k else 0.0
            self.end(traj.status, traj.reason)
            return False
        t = float(traj.t[k])
        T1, T2 = float(cmd[0]), float(cmd[1])
        if not step.torque_ok(T1, T2):  # NaN fails too
            status = Status.DIVERGED if math.isfinite(T1 + T2) else Status.ERROR  # NaN/inf: a controller fault
            self.end(status, f"controller returned torque {T1:g}, {T2:g} at t = {t:.3f} s")
            return False
        limit = self.limit
        T1, T2 = step.delayed(self.pending, k, step.saturate(T1, limit), step.saturate(T2, limit))
        data, model, ratio, dist = self.data, self.model, self.ratio, self.dist
        data.ctrl[0], data.ctrl[1] = T1, T2
        traj.u[k] = (T1, T2)
        i0 = k * ratio
        mj_step = mujoco.mj_step
        if self.apply_at[k]:  # a disturbance switches, or varies, inside this control period
            traj.disturbance[r] = dist.apply(data, i0)
            begin = i0
            for e in dist.edges(i0, i0 + ratio):
                mj_step(model, data, int(e - begin))
                dist.apply(data, int(e))
                begin = int(e)
            mj_step(model, data, i0 + ratio - begin)
        else:
            if dist:
                traj.disturbance[r] = dist.value
            mj_step(model, data, ratio)
        if step.reset_by_mujoco(data.time, t, 0.5 * self.sim.control_period):
            self.end(Status.DIVERGED, f"MuJoCo instability (bad qacc/qpos/qvel) after t = {t:.3f} s")
            return False
        self.k = k + 1
        return True

    def result(self, share: bool = False) -> Trajectory:
        """The valid part of the trajectory (``measured`` = the state where there is no noise);
        of a streamed or a verdict-only episode, only its :meth:`Trajectory.kept` fields.
        ``share``: when every sample is valid, the episode's own arrays, not a copy (for a
        caller that drops the Episode, as :func:`simulate` does: a sweep episode saves ~1 ms)."""
        traj = self.traj
        if self.streamed or self.verdict_only:
            return traj.kept()
        if self.noise is None:
            traj.measured[: traj.n] = traj.state[: traj.n]  # the controller saw the true state
        return traj if share and traj.n == len(traj.t) else traj.truncated()


def simulate(scenario: Scenario, params: MipParams | None = None, seed: int | None = None,
             sink: ChunkSink | None = None, chunk_seconds: float = 1.0,
             on_model: Callable[[mujoco.MjModel, Trajectory], None] | None = None,
             controller: controllers.Controller | None = None, keep_on_interrupt: bool = False,
             stream: bool = False, data_cache: DataCache | None = None) -> Trajectory:
    """Run one episode. ``params`` defaults to :func:`episode_params`; ``seed`` to the
    scenario's; ``controller`` to :func:`make_controller` (pass one already built to build it
    only once). Falls and divergence end the episode early with ``status``/``reason``.

    ``on_model(model, traj)`` is called once the model is compiled (a logger opens its file);
    ``sink`` receives each ``chunk_seconds`` of finished samples while the episode runs.
    With ``stream``, memory stays bounded: the per-sample arrays but t, state and u are held
    for one chunk only, and the result holds only those three (:meth:`Trajectory.kept`: what
    the verdict and the summary need); the chunks the sink receives are the same samples.
    ``data_cache``: where a process that runs one episode at a time keeps its MjData between
    episodes (:class:`mip_mj.sim.setup.DataCache`; a sweep worker).
    Asked for, not implied by a sink: a caller that watches the chunks may still want the
    whole trajectory back. Built-in controllers run on the compiled loop
    (:mod:`mip_mj.sim.compiled_loop`, the same samples bit for bit) unless ``MIP_MJ_PYTHON_LOOP=1``
    or a disturbance needs the state.

    A controller that raises or returns a bad value ends it with status ``error``; with
    ``keep_on_interrupt``, Ctrl-C (KeyboardInterrupt) ends it with status ``interrupted``."""
    every = max(1, round(chunk_seconds / scenario.sim.control_period))
    ep = Episode(scenario, params, seed, keep_mjcf=on_model is not None, window=every if stream else None,
                 data_cache=data_cache)
    return run(ep, controller, sink, every, on_model, keep_on_interrupt, data_cache)


def run(ep: Episode, controller: controllers.Controller | None = None, sink: ChunkSink | None = None,
        every: int | None = None, on_model: Callable[[mujoco.MjModel, Trajectory], None] | None = None,
        keep_on_interrupt: bool = False, data_cache: DataCache | None = None) -> Trajectory:
    """Drive the episode ``ep`` (built beforehand: a sweep worker builds a batch of them
    first) to its end, handing ``every`` control periods at a time to ``sink`` (None: the
    whole episode in one chunk); its MjData then goes back to ``data_cache``. Arguments as
    in :func:`simulate`."""
    if sink is not None and ep.verdict_only:
        raise ValueError("a verdict-only episode keeps no samples to log")
    try:
        return _run(ep, ep.scenario, sink, every or ep.n_ctrl + 1, on_model, controller, keep_on_interrupt)
    finally:
        if data_cache is not None:
            data_cache.give(ep.data)


def _run(ep: Episode, scenario: Scenario, sink: ChunkSink | None, every: int,
         on_model: Callable[[mujoco.MjModel, Trajectory], None] | None,
         controller: controllers.Controller | None, keep_on_interrupt: bool) -> Trajectory:
    """:func:`run`'s episode ``ep`` driven to its end, chunk by chunk."""
    ctrl = make_controller(scenario) if controller is None else controller
    ctrl.reset()
    ep.record_signals(ctrl.signal_names)
    traj = ep.traj
    if on_model is not None:
        on_model(ep.model, traj)
    compiled = compiled_loop.plan(ep, ctrl)  # a built-in controller and tabulated disturbances
    advance = python_stepper(ep, ctrl) if compiled is None else compiled_loop.stepper(ep, compiled)
    written = 0

    def hand_on(i1: int) -> None:
        nonlocal written
        chunk = ep.chunk(written, i1) if sink is not None else None  # an interrupt here: handed on below
        written = i1  # just before the call: an interrupt the sink defers to its end must not log them twice
        if chunk is not None:
            sink(chunk)

    try:
        while True:
            if ep.k - written >= every:  # a chunk of `every` samples is final
                hand_on(ep.k)
                if ep.streamed:
                    ep.roll()
            if not advance(written + every):
                break
        if traj.n > written:
            hand_on(traj.n)
    except KeyboardInterrupt:  # Ctrl-C / SIGTERM: keep what ran when the caller asks to
        if not keep_on_interrupt:
            raise
        if traj.n == 0:  # before the first sample: record the initial state (nothing was simulated)
            ep.observe()
        ep.end(Status.INTERRUPTED, f"interrupted at t = {traj.t[max(traj.n - 1, 0)]:.3f} s")
        if traj.n > written:
            hand_on(traj.n)
    return ep.result(share=True)


def python_stepper(ep: Episode, ctrl: controllers.Controller) -> Callable[[int], bool]:
    """``advance(k_stop)``: observe and act up to sample ``k_stop`` (or the end) with a Python
    controller; False once the episode has ended. A controller that raises or returns a bad
    value (or MuJoCo refusing it) ends the episode with status ``error``."""
    t, ref, signals = ep.traj.t, ep.traj.reference, ctrl.signals
    observe, act = ep.observe, ep.act

    def steps(k_stop: int) -> bool:
        while ep.k < k_stop:
            k = ep.k
            meas = observe()
            if meas is None:
                return False
            try:
                if not act(ctrl(float(t[k]), meas, ref[k - ep.w0]), signals):
                    return False
            except Exception as e:
                ep.end(Status.ERROR, f"{type(e).__name__} at t = {t[k]:.3f} s: {' '.join(str(e).split())}")
                return False
        return True

    def advance(k_stop: int) -> bool:
        with native.timers_off():  # as the compiled loop steps (mip_mj.sim.native)
            return steps(k_stop)

    return advance
