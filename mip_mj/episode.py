"""The simulation loop: one episode of a scenario on the MuJoCo robot → Trajectory.

Physics runs at the model's timestep; the controller runs every ``sim.control_period``
with its torques held in between (zero-order hold) and clipped to the actuator limit.
The episode is a pure function of (scenario, parameter set, seed).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

import controllers
from mip_mj.disturbance import Disturbances
from mip_mj.linear import state_space
from mip_mj.params import MipParams
from mip_mj.plant import MODEL_PATH, STATE_NAMES, StateMap, model_spec
from mip_mj.scenario import Scenario
from mip_mj.trajectory import Trajectory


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


def reference_at(scenario: Scenario, t: float, out: np.ndarray) -> np.ndarray:
    """The reference state at time t: position and heading steps, zero rates and tilt."""
    ref = scenario.reference
    out[:] = 0.0
    out[0] = ref.x.value if t >= ref.x.start else 0.0
    out[2] = ref.psi.value if t >= ref.psi.start else 0.0
    return out


def make_controller(scenario: Scenario, params: MipParams) -> controllers.Controller:
    """The scenario's controller, designed on the linear model of the *nominal* robot
    (the scenario's parameters before randomization: a controller never knows the draw)."""
    A, B = state_space(scenario.base_params())
    spec = scenario.controller
    return controllers.make(spec.name, A, B, scenario.sim.control_period, **spec.params)


_BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADCTRL)


#: Called as ``sink(traj, i0, i1)`` when samples i0:i1 of the (preallocated) trajectory are final.
ChunkSink = Callable[[Trajectory, int, int], None]


def simulate(scenario: Scenario, params: MipParams | None = None, seed: int | None = None,
             sink: ChunkSink | None = None, chunk_seconds: float = 1.0,
             on_model: Callable[[mujoco.MjModel, Trajectory], None] | None = None) -> Trajectory:
    """Run one episode. ``params`` defaults to :func:`episode_params`; ``seed`` to the
    scenario's. Falls and divergence end the episode early with ``status``/``reason``.

    ``on_model(model, traj)`` is called once the model is compiled (a logger opens its file);
    ``sink`` receives each ``chunk_seconds`` of finished samples while the episode runs."""
    seed = scenario.seed if seed is None else seed
    params = episode_params(scenario, seed) if params is None else params
    seeds = Seeds.from_seed(seed)
    sim = scenario.sim
    spec = model_spec(params, scenario.model_path() or MODEL_PATH)
    spec.option.timestep = sim.timestep
    model = spec.compile()
    data = mujoco.MjData(model)
    smap = StateMap(model)
    ctrl = make_controller(scenario, params)
    ctrl.reset()

    ratio = round(sim.control_period / sim.timestep)
    n_ctrl = round(sim.duration / sim.control_period)
    dist = Disturbances(scenario.disturbances, model, n_ctrl * ratio, np.random.default_rng(seeds.disturbance))
    noise_std = np.array([scenario.sensor_noise.std.get(k, 0.0) for k in STATE_NAMES])
    sensor_rng = np.random.default_rng(seeds.sensor) if noise_std.any() else None
    limit = scenario.actuator.torque_limit
    fall = scenario.success.fall_angle

    traj = Trajectory.allocate(n_ctrl + 1, model.nq, ctrl.signal_names)
    traj.meta.update(seed=seed, params=params.as_dict(), controller=ctrl.name, mjcf=spec.to_xml())
    initial = np.array([getattr(scenario.initial, k) for k in STATE_NAMES])
    smap.write(data, initial)
    if on_model is not None:
        on_model(model, traj)
    every = max(1, round(chunk_seconds / sim.control_period))
    written = 0

    x, r, meas = np.zeros(6), np.zeros(6), np.zeros(6)
    u = np.zeros(2)
    dvec = np.zeros(8)
    for k in range(n_ctrl + 1):
        if sink is not None and k - written >= every:
            sink(traj, written, k)
            written = k
        t = k * sim.control_period
        smap.read(data, x)
        traj.t[k] = t
        traj.state[k] = x
        traj.qpos[k] = data.qpos
        traj.n = k + 1
        if not all(map(math.isfinite, x)):
            traj.status, traj.reason = "diverged", f"non-finite state at t = {t:.3f} s"
            break
        if abs(x[4]) > fall:
            traj.status, traj.reason = "fallen", f"|phi| = {abs(x[4]):.3f} rad > fall_angle {fall} at t = {t:.3f} s"
            break
        if sensor_rng is not None:
            np.add(x, noise_std * sensor_rng.standard_normal(6), out=meas)
        else:
            meas[:] = x
        reference_at(scenario, t, r)
        cmd = ctrl(t, meas, r)
        traj.measured[k] = meas
        traj.reference[k] = r
        traj.u_cmd[k] = cmd
        traj.signals[k] = ctrl.signals
        if k == n_ctrl:
            traj.u[k] = traj.u[k - 1] if k else 0.0
            break
        if not (math.isfinite(cmd[0]) and math.isfinite(cmd[1])):
            traj.status, traj.reason = "diverged", f"controller returned non-finite torque at t = {t:.3f} s"
            break
        np.clip(cmd, -limit, limit, out=u)
        data.ctrl[:] = u
        traj.u[k] = u
        i0 = k * ratio
        if dist:
            dvec[:] = dist.apply(data, i0)
            traj.disturbance[k] = dvec
            start = i0
            for e in dist.edges(i0, i0 + ratio):
                mujoco.mj_step(model, data, int(e - start))
                dist.apply(data, int(e))
                start = int(e)
            mujoco.mj_step(model, data, int(i0 + ratio - start))
        else:
            mujoco.mj_step(model, data, ratio)
        if any(data.warning[w].number for w in _BAD):
            traj.status = "diverged"
            traj.reason = f"MuJoCo instability warning near t = {data.time:.3f} s"
            break
    if sink is not None and traj.n > written:
        sink(traj, written, traj.n)
    out = traj.truncated()
    out.meta["model"] = model
    return out
