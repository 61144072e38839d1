from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np

from mip_mj.controllers import Controller, kernels
from mip_mj.controllers.base import Kernel
from mip_mj.numba_cache import cached_njit
from mip_mj.robot.plant_kernel import read_state
from mip_mj.sim import native
from mip_mj.sim.step import (
    Events,
    Law,
    Log,
    MjViews,
    StepLimits,
    apply_forces_jit,
    copy_values_jit,
    delayed_jit,
    fallen_jit,
    reset_by_mujoco_jit,
    saturate_jit,
    torque_ok_jit,
)
from mip_mj.sim.trajectory import Status

if TYPE_CHECKING:
    from collections.abc import Callable

    from mip_mj.scenario import Sim
    from mip_mj.sim.disturbance import Disturbances
    from mip_mj.sim.trajectory import Trajectory

#: Set to 1 to always run the Python loop (tests, debugging).
PYTHON_LOOP_ENV = "MIP_MJ_PYTHON_LOOP"

RUNNING, LAST_SAMPLE, FALLEN, BAD_TORQUE, UNSTABLE = range(5)  # run_chunk's outcomes


class LoopEpisode(Protocol):
    """What the compiled loop reads of an episode (:class:`mip_mj.sim.episode.Episode` is one)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    traj: Trajectory
    dist: Disturbances
    sim: Sim
    apply_at: np.ndarray
    pending: np.ndarray
    noise: np.ndarray | None
    ratio: int
    n_ctrl: int
    rows: int
    log_rows: int
    w0: int
    k: int
    limit: float
    fall: float

    def observe(self) -> np.ndarray | None: ...

    def act(self, cmd: np.ndarray, signals: np.ndarray | None = None) -> bool: ...

    def end(self, status: Status, reason: str) -> None: ...


@cached_njit()
def run_chunk(k0, k1, w0, n_ctrl, ptrs, ratio, law, mj, log, noise, events, ring, limits):
    """Control steps k0 … k1 − 1 (:mod:`mip_mj.sim.step`, one period each); returns (k, outcome).
    ``ptrs`` = (model, data) addresses; ``mj`` :class:`MjViews`; ``log`` :class:`Log`; ``noise``
    the window's sensor noise (0 rows: none); ``events`` :class:`Events`; ``ring`` the delayed
    commands ((d, 2), d = control delay); ``limits`` :class:`StepLimits`; ``law`` :class:`Law`."""
    full_log = log.qpos.shape[0] > 1  # else one row, overwritten (a verdict-only episode)
    n_events = events.step.shape[0]
    for k in range(k0, k1):
        r = k - w0
        lr = r if full_log else 0
        x = log.state[k]
        read_state(mj.qpos, mj.qvel, x)
        copy_values_jit(log.qpos[lr], mj.qpos)
        if fallen_jit(x[4], limits.fall):
            return k, FALLEN
        meas = x
        if noise.shape[0]:
            meas = log.measured[r]
            for j in range(6):
                meas[j] = x[j] + noise[r, j]
        kernels.control(law.number, log.t[k], meas, log.reference[r], law.params, law.state, log.u_cmd[lr],
                        log.signals[lr])
        if k == n_ctrl:  # the last sample: recorded, nothing more to simulate
            if k:
                log.u[k, 0], log.u[k, 1] = log.u[k - 1, 0], log.u[k - 1, 1]
            return k, LAST_SAMPLE
        T1, T2 = log.u_cmd[lr, 0], log.u_cmd[lr, 1]
        if not torque_ok_jit(T1, T2):
            return k, BAD_TORQUE
        T1, T2 = delayed_jit(ring, k, saturate_jit(T1, limits.torque), saturate_jit(T2, limits.torque))
        mj.ctrl[0], mj.ctrl[1] = T1, T2
        log.u[k, 0], log.u[k, 1] = T1, T2
        i0 = k * ratio
        begin = i0
        if not (events.next[0] < n_events and events.step[events.next[0]] == i0):
            copy_values_jit(log.disturbance[lr], events.current)  # nothing switches at the start of this period
        while events.next[0] < n_events and events.step[events.next[0]] < i0 + ratio:
            e = events.step[events.next[0]]
            for _ in range(e - begin):
                native.mj_step(ptrs[0], ptrs[1])
            v = events.value[events.next[0]]
            copy_values_jit(events.current, v)
            apply_forces_jit(mj.qfrc_applied, mj.xfrc_chassis, mj.wheel_dofs, v)
            if e == i0:
                copy_values_jit(log.disturbance[lr], v)
            begin = e
            events.next[0] += 1
        for _ in range(i0 + ratio - begin):
            native.mj_step(ptrs[0], ptrs[1])
        if reset_by_mujoco_jit(mj.time[0], log.t[k], limits.half_period):
            return k, UNSTABLE
    return k1, RUNNING


@dataclass
class AppliedForces:
    """What :meth:`mip_mj.sim.disturbance.Disturbances.apply` writes of an MjData for the
    disturbances a table can express (they read nothing of the state): a scratch the table is
    computed on. A whole MjData cost 0.57 ms per sweep episode here."""

    qfrc_applied: np.ndarray  # (nv,)
    xfrc_applied: np.ndarray  # (nbody, 6)

    @classmethod
    def of(cls, model: mujoco.MjModel) -> AppliedForces:
        return cls(np.zeros(model.nv), np.zeros((model.nbody, 6)))


@dataclass
class Plan:
    """What the compiled loop needs beyond the Episode: the kernel, and the scratch the
    disturbance table is computed on (None when there is no disturbance)."""

    kernel: Kernel
    scratch: AppliedForces | None


def tabulable(ep: LoopEpisode) -> bool:
    """Whether every disturbance is a function of time only (wheel torque, yaw body torque)."""
    return all(d.target == "wheel_torque" or (d.target == "body_torque" and d.axis == "yaw")
               for d in ep.dist.items)


def disturbance_table(ep: LoopEpisode, k0: int, k1: int,
                      scratch: AppliedForces | None) -> tuple[np.ndarray, np.ndarray]:
    """Every ``Disturbances.apply`` the Python loop would make in control periods k0 … k1 − 1,
    in its order (the same noise draws from the same generator), applied to ``scratch``:
    (physics steps, values). Built chunk by chunk, in order: an hour of noise stays small."""
    dist, ratio = ep.dist, ep.ratio
    steps, values = [], []
    for k in k0 + np.flatnonzero(ep.apply_at[k0:k1]) if dist else ():
        i0 = int(k) * ratio
        for e in (i0, *dist.edges(i0, i0 + ratio).tolist()):
            steps.append(e)
            values.append(dist.apply(scratch, int(e)).copy())
    return np.array(steps, dtype=np.int64), np.array(values, dtype=float).reshape(len(steps), 8)


def plan(ep: LoopEpisode, ctrl: Controller) -> Plan | None:
    """The compiled loop's inputs for this episode, or None when it must run in Python (a
    Python controller, a robot with a board or DC motors: :mod:`mip_mj.sim.board`)."""
    kern = ctrl.kernel()
    board = getattr(ep, "board", None) is not None
    python_loop = os.environ.get(PYTHON_LOOP_ENV, "") not in ("", "0")
    if kern is None or board or python_loop or not tabulable(ep) or not native.available():
        return None
    return Plan(kern, AppliedForces.of(ep.model) if ep.dist else None)  # no disturbance: no table


def acted_on(ep: LoopEpisode) -> tuple[int, np.ndarray]:
    """Where the disturbance table acts: the chassis body (its ``xfrc_applied`` row) and the
    two wheel dofs (int64)."""
    body = ep.dist.body if ep.dist else int(ep.model.body("chassis").id)
    return body, np.array(ep.dist.dof if ep.dist else (0, 0), dtype=np.int64)


def stepper(ep: LoopEpisode, pl: Plan) -> Callable[[int], bool]:
    """``advance(k_stop)``: run ``ep`` through :func:`run_chunk` up to sample ``k_stop`` (or its
    end); False once it has ended, as the Python loop would have ended it. The caller
    (:func:`mip_mj.sim.loop.simulate`) calls its sink, and rolls a streamed episode's window,
    between chunks; a chunk never passes the window's end."""
    m, d, traj = ep.model, ep.data, ep.traj
    body, dofs = acted_on(ep)
    mj = MjViews(d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.xfrc_applied[body], native.time_view(d), dofs)
    log = Log(traj.t, traj.state, traj.measured, traj.reference, traj.u_cmd, traj.u, traj.disturbance,
              traj.signals, traj.qpos)
    noise = ep.noise if ep.noise is not None else np.zeros((0, 6))
    limits = StepLimits(float(ep.limit), float(ep.fall), 0.5 * ep.sim.control_period)
    current, ptrs = np.zeros(8), (m._address, d._address)
    law = Law(pl.kernel.law, pl.kernel.params, pl.kernel.state)

    def advance(k_stop: int) -> bool:
        k0, k1 = ep.k, min(k_stop, ep.n_ctrl + 1)
        if k1 - ep.w0 > ep.rows:
            raise IndexError(f"samples {k0}…{k1 - 1} pass the window {ep.w0}…{ep.w0 + ep.rows - 1}")
        events = Events(*disturbance_table(ep, k0, k1, pl.scratch), np.zeros(1, dtype=np.int64), current)
        with native.timers_off():
            end, outcome = run_chunk(k0, k1, ep.w0, ep.n_ctrl, ptrs, ep.ratio, law, mj, log, noise, events,
                                     ep.pending, limits)
        ep.k = int(end)
        traj.n = ep.k if outcome == RUNNING else ep.k + 1
        if outcome == RUNNING:
            return True
        lr = min(ep.k - ep.w0, ep.log_rows - 1)
        if outcome == LAST_SAMPLE:
            ep.end(traj.status, traj.reason)
        elif outcome == FALLEN:
            ep.observe()  # reads the same state again and ends with the Python loop's reason
        elif outcome == BAD_TORQUE:
            ep.act(traj.u_cmd[lr].copy(), traj.signals[lr].copy())  # ends with its reason
        else:
            ep.end(Status.DIVERGED, f"MuJoCo instability (bad qacc/qpos/qvel) after t = {float(traj.t[ep.k]):.3f} s")
        return False

    return advance
