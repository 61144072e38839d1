"""Where and how disturbances act on the MuJoCo robot (shape × target).

Each scenario disturbance becomes an on/off window in physics-step indices, so it acts
exactly from its start for its duration whatever the control period. The simulation loop
asks :meth:`Disturbances.edges` where to split its ``mj_step`` blocks, and calls
:meth:`Disturbances.apply` at each block start.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mip_mj.robot.state import BODY_FORCE, BODY_TORQUE, DISTURBANCE_NAMES, WHEEL_TORQUE
from mip_mj.scenario import Disturbance
from mip_mj.sim.step import apply_forces


class Disturbances:
    """All of a scenario's disturbances on one compiled model."""

    def __init__(
        self, items: tuple[Disturbance, ...], model: mujoco.MjModel, n_steps: int, rng: np.random.Generator
    ) -> None:
        dt = model.opt.timestep
        self.items = items
        self.model = model
        self.rng = rng
        self.body = model.body("chassis").id
        self.dof = (int(model.jnt_dofadr[model.joint("right_wheel").id]),
                    int(model.jnt_dofadr[model.joint("left_wheel").id]))
        self.windows: list[tuple[int, int, float]] = []  # (on, off, amplitude) in physics steps
        for d in items:
            on, lasts = round(d.start / dt), d.lasts()
            if lasts is None:  # to the end
                off, amp = n_steps + 1, d.magnitude
            elif lasts == 0:  # an impulse: its momentum over one physics step
                off, amp = on + 1, d.magnitude / dt
            else:
                off, amp = on + max(1, round(lasts / dt)), d.magnitude
            self.windows.append((on, off, amp))
        self._edges = np.array(sorted({e for w in self.windows for e in w[:2]}), dtype=np.int64)
        self.value = np.zeros(len(DISTURBANCE_NAMES))  # last applied

    def __bool__(self) -> bool:
        return bool(self.items)

    def blocks(self, n_ctrl: int, ratio: int) -> np.ndarray:
        """(n_ctrl,) bool: for each control period k (physics steps k·ratio … (k+1)·ratio − 1), whether the
        applied disturbance must be (re)computed in it: a window opens or closes there, or
        an active disturbance varies in time (noise; body-frame torques and forces, whose
        world direction turns with the body)."""
        touch = np.zeros(n_ctrl * ratio + 1, dtype=bool)
        for d, (on, off, _) in zip(self.items, self.windows, strict=True):
            touch[min(on, len(touch) - 1)] = True
            touch[min(off, len(touch) - 1)] = True
            varies = d.shape == "noise" or d.target == "body_force" or (
                d.target == "body_torque" and d.axis != "yaw")
            if varies:
                touch[on:off] = True
        touch[0] = True
        return touch[: n_ctrl * ratio].reshape(n_ctrl, ratio).any(axis=1)

    def edges(self, i0: int, i1: int) -> np.ndarray:
        """Switching step indices strictly inside (i0, i1)."""
        e = self._edges
        return e[(e > i0) & (e < i1)]

    def apply(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """Set ``data.xfrc_applied``/``qfrc_applied`` for physics step ``step``; returns the
        applied values (DISTURBANCE_NAMES order, world frame)."""
        v = self.value
        v[:] = 0.0
        for d, (on, off, amp) in zip(self.items, self.windows, strict=True):
            if not on <= step < off:
                continue
            a = amp * self.rng.standard_normal() if d.shape == "noise" else amp
            if d.target == "wheel_torque":
                v[WHEEL_TORQUE] += a * np.asarray(d.split)
            elif d.target == "body_torque":
                v[BODY_TORQUE] += a * self._axis(data, d.axis)
            else:
                direction = np.asarray(d.direction) / math.hypot(*d.direction)
                force = a * direction
                xmat = data.xmat[self.body].reshape(3, 3)
                point = data.xpos[self.body] + xmat @ np.asarray(d.point)
                v[BODY_FORCE] += force
                v[BODY_TORQUE] += np.cross(point - data.xipos[self.body], force)  # moment about the COM
        apply_forces(data.qfrc_applied, data.xfrc_applied[self.body], self.dof, v)
        return v

    def _axis(self, data: mujoco.MjData, axis: str) -> np.ndarray:
        if axis == "yaw":  # reads nothing of the state (the compiled loop tabulates it)
            return np.array([0.0, 0.0, 1.0])
        xmat = data.xmat[self.body].reshape(3, 3)
        if axis == "pitch":
            return xmat[:, 1].copy()  # the axle
        f = np.array([xmat[0, 0], xmat[1, 0], 0.0])  # roll: about the heading
        return f / np.linalg.norm(f)
