"""The single env's fast path: ``env.step`` as one compiled call (:func:`mip_mj.gym.compiled.env_step`).

``Episode.act`` then ``Episode.observe`` in Python cost ≈ 8× the ``mj_step`` they wrap at
1 kHz (numpy temporaries, Python floats, a dozen calls); :class:`CompiledStep` takes the same
period, the same samples into the same trajectory arrays, and the reward's cost, in compiled
code, and ends the episode through the Episode's own methods wherever it ends (the same
status, reason and samples). :func:`compilable` says where it applies; elsewhere the env
steps the Episode in Python, as it always did.
"""

from __future__ import annotations

import ctypes
import os
from typing import TYPE_CHECKING

import numpy as np

from mip_mj.gym.compiled import FALLEN, N_EVENTS, OK, SLOTS, UNSTABLE, env_step, views
from mip_mj.sim import compiled_loop, native
from mip_mj.sim.samples import Keep
from mip_mj.sim.trajectory import Status

if TYPE_CHECKING:
    from mip_mj.sim.episode import Episode


def compilable(ep: Episode) -> bool:
    """Whether :class:`CompiledStep` can step ``ep``: where a run would take the compiled loop
    (:func:`mip_mj.sim.compiled_loop.plan`: no board, disturbances of time only, the native
    library found, ``MIP_MJ_PYTHON_LOOP`` unset), on an episode that keeps every sample."""
    return (os.environ.get(compiled_loop.PYTHON_LOOP_ENV, "") in ("", "0") and ep.board is None
            and ep.samples.keep is Keep.ALL and compiled_loop.tabulable(ep) and native.available())


class CompiledStep:
    """``env.step``'s period, samples and reward cost for episode ``ep``, in one compiled call
    from its second sample on (the first period runs on the Python stepper: a MuJoCo reset there
    shows in its counters only, which ``Episode.act`` reads). ``w``: the reward's weights
    (:meth:`~mip_mj.gym.reward.RewardWeights.vector`); ``obs``: MipMj-v0's observation to
    write, or (0,) for an env that encodes its own. The disturbance table
    (:func:`~mip_mj.sim.compiled_loop.disturbance_table`) is built one simulated second at a
    time, in order, as the compiled loop builds it."""

    def __init__(self, ep: Episode, w: np.ndarray, obs: np.ndarray) -> None:
        self.ep, self.traj, self.w, self.obs = ep, ep.traj, np.asarray(w, dtype=np.float64), obs
        self.encodes = obs.shape[0] == 12
        self.chunk = max(1, round(1.0 / ep.sim.control_period))
        self.scratch = compiled_loop.AppliedForces.of(ep.model) if ep.dist else None
        # The table's progress: the next event, the vector applied last, the end of its periods.
        self.ev_next, self.current, self.table_end, self.started = np.zeros(1, dtype=np.int64), np.zeros(8), 0, False
        self.ev_step, self.ev_value = np.zeros(0, dtype=np.int64), np.zeros((0, 8))
        self._point()

    def _point(self) -> None:
        """``self.a``: the addresses and sizes :func:`~mip_mj.gym.compiled.env_step` reads, of
        this episode's arrays, which ``self.held`` keeps alive."""
        ep, t = self.ep, self.traj
        mj, dofs, ptrs = views(ep)
        noise = ep.noise if ep.noise is not None else np.zeros((0, 6))
        limits = np.array([ep.limit, ep.fall, 0.5 * ep.sim.control_period])
        self.a, self.held = np.zeros(len(SLOTS), dtype=np.int64), {}
        for name, arr in zip(SLOTS[2:26], (*mj, dofs, ep.pending, self.ev_step, self.ev_value, self.ev_next,
                                           self.current, t.t, t.state, t.measured, t.reference, t.u_cmd, t.u,
                                           t.disturbance, t.qpos, noise, self.w, self.obs, limits), strict=True):
            self._hold(name, arr)
        m, rows = ep.model, len(t.t)
        shapes = {"state": (rows, 6), "measured": (rows, 6), "reference": (rows, 6), "u_cmd": (rows, 2),
                  "u": (rows, 2), "disturbance": (rows, 8), "qpos_log": (rows, m.nq), "w": (8,), "limits": (3,),
                  "noise": (rows if len(noise) else 0, 6), "qpos": (m.nq,), "qvel": (m.nv,), "ctrl": (m.nu,)}
        wrong = [name for name, shape in shapes.items() if self.held[name].shape != shape]
        if wrong or self.obs.shape not in ((0,), (12,)):  # the kernel indexes through raw pointers
            raise ValueError(f"CompiledStep: unexpected shapes of {wrong or ['obs']}")
        sizes = {"model": ptrs[0], "data": ptrs[1], "nq": m.nq, "nv": m.nv, "nu": m.nu, "rows": rows,
                 "noise_rows": len(noise), "obs_n": len(self.obs), "ratio": ep.ratio, "delay": len(ep.pending),
                 "n_events": len(self.ev_step)}
        for name, value in sizes.items():
            self.a[SLOTS.index(name)] = value
        slot = native._timer_callback() if os.environ.get(native.TIMERS_ENV, "") in ("", "0") else None
        if slot is None:  # MuJoCo's timers stay on (MIP_MJ_MUJOCO_TIMERS=1): the kernel zeroes a scratch
            self._hold("timer", np.zeros(1, dtype=np.int64))
        else:
            self.a[SLOTS.index("timer")] = ctypes.addressof(slot)

    def _hold(self, name: str, arr: np.ndarray) -> None:
        if not arr.flags.c_contiguous:
            raise ValueError(f"CompiledStep: {name} is not C-contiguous")
        self.held[name] = arr
        self.a[SLOTS.index(name)] = arr.ctypes.data

    def __getstate__(self) -> dict:
        """A copy (``copy.deepcopy``, pickle) points at its own episode's arrays, never at these."""
        return {k: v for k, v in self.__dict__.items() if k not in ("a", "held")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._point()

    def _table(self, k0: int) -> None:
        """The disturbance table of periods k0 … k0 + chunk − 1."""
        if not self.started:  # what the Python stepper's first period applied last
            self.current[:], self.started = self.ep.dist.value, True
        k1 = self.table_end = min(k0 + self.chunk, self.ep.n_ctrl)
        self.ev_step, self.ev_value = compiled_loop.disturbance_table(self.ep, k0, k1, self.scratch)
        self._hold("ev_step", self.ev_step)
        self._hold("ev_value", self.ev_value)
        self.a[N_EVENTS], self.ev_next[0] = len(self.ev_step), 0

    def measured(self, k: int) -> np.ndarray:
        """What the controller sees at sample k (the state, with the sensor noise when there is some)."""
        traj = self.traj
        return traj.measured[k] if self.ep.noise is not None else traj.state[k]

    def __call__(self, cmd: np.ndarray, info: np.ndarray) -> tuple[int, float, float] | None:
        """A step from sample k = ``ep.k`` ≥ 1 with torques ``cmd`` ((2,) float64, N·m): the
        episode advanced to k + 1, ``info`` (8,) = its state then the torque applied, and
        (OK, the reward's cost, t s); None when the episode ended there (as ``Episode.act`` /
        ``observe`` end it: the same status, reason and samples)."""
        ep = self.ep
        k = ep.k
        if k >= self.table_end:
            self._table(k)
        r = env_step(k, cmd, self.a, info)
        if r[0] == OK:
            ep.k, self.traj.n = k + 1, k + 2
            return r
        if r[0] == FALLEN:
            ep.k = k + 1
            ep.observe()  # reads the same state again and ends with its reason
        elif r[0] == UNSTABLE:
            t = float(self.traj.t[k])
            ep.end(Status.DIVERGED, f"MuJoCo instability (bad qacc/qpos/qvel) after t = {t:.3f} s")
        else:
            ep.act(cmd)  # a torque no motor gives: ends with its reason
        return None
