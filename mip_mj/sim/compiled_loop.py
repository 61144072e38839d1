"""The episode loop compiled (numba): the same steps as :class:`mip_mj.sim.episode.Episode`,
without Python between physics steps.

Each call of :func:`run_chunk` advances up to one chunk (one simulated second) of control
periods; between chunks Python hands finished samples to the log sink and sees Ctrl-C.
Per control step k, as in ``Episode.observe`` / ``Episode.act``: read the state
(:func:`mip_mj.robot.plant_kernel.read_state`), end on a fall or a non-finite state, add the
sensor noise, run the controller's kernel (:mod:`mip_mj.controllers.kernels`), end on a
non-finite or huge torque, saturate, delay by ``sim.control_delay`` periods (the torque
applied in period k is the command of k − d, zero for k < d), apply the disturbances at the
physics steps where they switch, ``mj_step`` ``ratio`` times, end when MuJoCo reset the data.

It runs when the controller has a kernel and every disturbance is a precomputed table
(wheel torques, yaw body torques: they do not depend on the state); otherwise, or with
``MIP_MJ_PYTHON_LOOP=1``, :func:`mip_mj.sim.episode.simulate` runs the Python loop.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from mip_mj.controllers import Controller, kernels
from mip_mj.controllers.base import Kernel
from mip_mj.numba_cache import cached_njit
from mip_mj.robot.plant_kernel import read_state
from mip_mj.sim import native
from mip_mj.sim.trajectory import Status

if TYPE_CHECKING:
    from collections.abc import Callable

    from mip_mj.sim.episode import Episode

#: Set to 1 to always run the Python loop (tests, debugging).
PYTHON_LOOP_ENV = "MIP_MJ_PYTHON_LOOP"

MAX_TORQUE = 1e10  # = mip_mj.sim.episode.MAX_TORQUE (MuJoCo's mjMAXVAL)
RUNNING, LAST_SAMPLE, FALLEN, BAD_TORQUE, UNSTABLE = range(5)  # run_chunk's outcomes


@cached_njit()
def run_chunk(k0, k1, w0, n_ctrl, ptrs, ratio, law, cparams, cstate, mj, log, noise, events, cur, delayed,
              limit_fall_half):
    """Control steps k0 … k1 − 1; returns (k, outcome). ``ptrs`` = (model, data) addresses;
    ``mj`` = MjData views (qpos, qvel, ctrl, qfrc_applied, xfrc_applied row of the chassis,
    time, wheel dof indices); ``log`` = the trajectory arrays: t, state and u indexed by the
    sample k, the others (and ``noise``) by the window row k − ``w0`` (the log-only ones of
    one row: row 0); ``events`` = (physics
    step, values, next index) of the disturbance table; ``cur`` the last applied disturbance;
    ``delayed`` the ring of saturated commands ((d, 2), d = control delay)."""
    qpos, qvel, ctrl, qfrc, xfrc, clock, dofs = mj
    t, state, measured, reference, u_cmd, u, dist, signals, qpos_log = log
    ev_step, ev_val, ev_next = events
    limit, fall, half = limit_fall_half
    n_delay = delayed.shape[0]
    full_log = qpos_log.shape[0] > 1  # else one row, overwritten (a verdict-only episode)
    for k in range(k0, k1):
        r = k - w0
        lr = r if full_log else 0
        x = state[k]
        read_state(qpos, qvel, x)
        qpos_log[lr, :] = qpos
        if not abs(x[4]) <= fall:  # also catches NaN
            return k, FALLEN
        meas = x
        if noise.shape[0]:
            meas = measured[r]
            for j in range(6):
                meas[j] = x[j] + noise[r, j]
        kernels.control(law, t[k], meas, reference[r], cparams, cstate, u_cmd[lr], signals[lr])
        if k == n_ctrl:  # the last sample: recorded, nothing more to simulate
            if k:
                u[k, 0], u[k, 1] = u[k - 1, 0], u[k - 1, 1]
            return k, LAST_SAMPLE
        T1, T2 = u_cmd[lr, 0], u_cmd[lr, 1]
        if not (abs(T1) <= MAX_TORQUE and abs(T2) <= MAX_TORQUE):
            return k, BAD_TORQUE
        T1, T2 = min(max(T1, -limit), limit), min(max(T2, -limit), limit)  # saturation
        if n_delay:
            slot = k % n_delay
            A1, A2 = (delayed[slot, 0], delayed[slot, 1]) if k >= n_delay else (0.0, 0.0)
            delayed[slot, 0], delayed[slot, 1] = T1, T2
            T1, T2 = A1, A2
        ctrl[0], ctrl[1] = T1, T2
        u[k, 0], u[k, 1] = T1, T2
        i0 = k * ratio
        begin = i0
        if not (ev_next[0] < ev_step.shape[0] and ev_step[ev_next[0]] == i0):
            dist[lr, :] = cur  # nothing switches at the start of this period
        while ev_next[0] < ev_step.shape[0] and ev_step[ev_next[0]] < i0 + ratio:
            e = ev_step[ev_next[0]]
            for _ in range(e - begin):
                native.mj_step(ptrs[0], ptrs[1])
            v = ev_val[ev_next[0]]
            for j in range(8):
                cur[j] = v[j]
            qfrc[dofs[0]], qfrc[dofs[1]] = v[0], v[1]
            xfrc[3], xfrc[4], xfrc[5], xfrc[0], xfrc[1], xfrc[2] = v[2], v[3], v[4], v[5], v[6], v[7]
            if e == i0:
                dist[lr, :] = v
            begin = e
            ev_next[0] += 1
        for _ in range(i0 + ratio - begin):
            native.mj_step(ptrs[0], ptrs[1])
        if clock[0] < t[k] + half:  # MuJoCo resets the data when it diverges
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


def tabulable(ep: Episode) -> bool:
    """Whether every disturbance is a function of time only (wheel torque, yaw body torque)."""
    return all(d.target == "wheel_torque" or (d.target == "body_torque" and d.axis == "yaw")
               for d in ep.dist.items)


def disturbance_table(ep: Episode, k0: int, k1: int,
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


def plan(ep: Episode, ctrl: Controller) -> Plan | None:
    """The compiled loop's inputs for this episode, or None when it must run in Python."""
    if os.environ.get(PYTHON_LOOP_ENV, "") not in ("", "0"):
        return None
    kern = ctrl.kernel()
    if kern is None or not tabulable(ep) or not native.available():
        return None
    return Plan(kern, AppliedForces.of(ep.model) if ep.dist else None)  # no disturbance: no table to compute


def acted_on(ep: Episode) -> tuple[int, np.ndarray]:
    """Where the disturbance table acts: the chassis body (its ``xfrc_applied`` row) and the
    two wheel dofs (int64)."""
    body = ep.dist.body if ep.dist else int(ep.model.body("chassis").id)
    return body, np.array(ep.dist.dof if ep.dist else (0, 0), dtype=np.int64)


def stepper(ep: Episode, pl: Plan) -> Callable[[int], bool]:
    """``advance(k_stop)``: run ``ep`` through :func:`run_chunk` up to sample ``k_stop`` (or its
    end); False once it has ended, as the Python loop would have ended it. The caller
    (:func:`mip_mj.sim.episode.simulate`) calls its sink, and rolls a streamed episode's window,
    between chunks; a chunk never passes the window's end."""
    m, d, traj = ep.model, ep.data, ep.traj
    body, dofs = acted_on(ep)
    mj = (d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.xfrc_applied[body], native.time_view(d), dofs)
    log = (traj.t, traj.state, traj.measured, traj.reference, traj.u_cmd, traj.u, traj.disturbance,
           traj.signals, traj.qpos)
    noise = ep.noise if ep.noise is not None else np.zeros((0, 6))
    delay = int(getattr(ep.sim, "control_delay", 0) or 0)
    consts = (float(ep.limit), float(ep.fall), 0.5 * ep.sim.control_period)
    cur, delayed, ptrs = np.zeros(8), np.zeros((delay, 2)), (m._address, d._address)
    kern = pl.kernel

    def advance(k_stop: int) -> bool:
        k0, k1 = ep.k, min(k_stop, ep.n_ctrl + 1)
        if k1 - ep.w0 > ep.rows:
            raise IndexError(f"samples {k0}…{k1 - 1} pass the window {ep.w0}…{ep.w0 + ep.rows - 1}")
        events = (*disturbance_table(ep, k0, k1, pl.scratch), np.zeros(1, dtype=np.int64))
        with native.timers_off():
            end, outcome = run_chunk(k0, k1, ep.w0, ep.n_ctrl, ptrs, ep.ratio, kern.law, kern.params, kern.state,
                                     mj, log, noise, events, cur, delayed, consts)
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
