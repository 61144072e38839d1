"""Episode recordings for the Rerun viewer (``.rrd``), logged in bulk with ``send_columns``.

Entities: ``/world`` holds the robot in 3D, its shapes taken from the compiled model's
visual geoms (a changed model shows changed), posed by ``/world/chassis`` and its wheel
children over the ``sim_time`` timeline; ``/state/*``, ``/control/*``, ``/disturbance`` and
``/reference`` are time series. A blueprint lays them out.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mip_mj.logs import rrd_flush
from mip_mj.plant import WHEELS
from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory

COLLISION_GROUP = 3  # collision-only geoms (the narrow tyres) are not drawn


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="robot"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/state/position", name="x, ψ (m, rad)"),
                rrb.TimeSeriesView(origin="/state/pitch", name="φ (rad)"),
                rrb.TimeSeriesView(origin="/control/torque", name="torques (N·m)"),
                rrb.TimeSeriesView(origin="/control/sliding", name="controller internals"),
                rrb.TimeSeriesView(origin="/disturbance", name="disturbance"),
            ),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline="sim_time"),
    )


def _geoms(rec: rr.RecordingStream, model: mujoco.MjModel, body: int, path: str) -> None:
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or model.geom_group[g] == COLLISION_GROUP:
            continue
        name = model.geom(g).name or f"geom{g}"
        size, rgba = model.geom_size[g], (model.geom_rgba[g] * 255).astype(np.uint8)
        q = model.geom_quat[g]
        gpath = f"{path}/{name}"
        rec.log(gpath, rr.Transform3D(translation=model.geom_pos[g], quaternion=[q[1], q[2], q[3], q[0]]),
                static=True)
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            rec.log(gpath, rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid"), static=True)
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            rec.log(gpath, rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba],
                                          fill_mode="solid"), static=True)
        elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
            rec.log(gpath, rr.Boxes3D(half_sizes=[[2.0, 2.0, 0.001]], colors=[rgba]), static=True)
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            rec.log(gpath, rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba]), static=True)


def _series(rec: rr.RecordingStream, path: str, names: list[str], times: rr.TimeColumn, values: np.ndarray) -> None:
    if values.shape[1] == 0:
        return
    rec.log(path, rr.SeriesLines(names=names), static=True)
    rec.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=values))


def write(path: Path, traj: Trajectory, model: mujoco.MjModel, recording_id: str | None = None,
          pose_every: int = 1) -> Path:
    """Write ``traj`` as an .rrd at ``path`` (atomically: a temporary name, then renamed)."""
    if path.exists():
        raise FileExistsError(f"{path} exists; not overwriting")
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    rec = rr.RecordingStream("mip-mj", recording_id=recording_id or path.stem)
    try:
        rec.save(str(tmp), default_blueprint=blueprint())
        log_recording(rec, traj, model, pose_every)
        rrd_flush.flush(rec, tmp)  # raises, not hangs, on a full disk
        rec.disconnect()
        os.link(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def log_recording(rec: rr.RecordingStream, traj: Trajectory, model: mujoco.MjModel, pose_every: int = 1) -> None:
    """Everything of one episode into an open recording; 3D poses every ``pose_every`` samples."""
    n = traj.n
    times = rr.TimeColumn("sim_time", duration=traj.t[:n])
    pose_idx = np.arange(0, n, max(1, pose_every))
    pose_times = rr.TimeColumn("sim_time", duration=traj.t[pose_idx])
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _geoms(rec, model, 0, "/world")
    chassis = model.body("chassis").id
    _geoms(rec, model, chassis, "/world/chassis")
    q = traj.qpos[pose_idx]
    rec.send_columns("/world/chassis", indexes=[pose_times], columns=rr.Transform3D.columns(
        translation=q[:, 0:3], quaternion=q[:, [4, 5, 6, 3]]))
    for w in WHEELS:
        b = model.body(w).id
        wpath = f"/world/chassis/{w}"
        _geoms(rec, model, b, wpath)
        th = q[:, int(model.jnt_qposadr[model.joint(w).id])]
        z = np.zeros(len(th))
        quat = np.column_stack([z, np.sin(th / 2), z, np.cos(th / 2)])
        rec.send_columns(wpath, indexes=[pose_times], columns=rr.Transform3D.columns(
            translation=np.repeat(model.body_pos[b][None, :], len(th), axis=0), quaternion=quat))
    s = traj.state[:n]
    _series(rec, "/state/position", ["x", "psi"], times, s[:, [0, 2]])
    _series(rec, "/state/velocity", ["x_dot", "psi_dot"], times, s[:, [1, 3]])
    _series(rec, "/state/pitch", ["phi", "phi_dot"], times, s[:, [4, 5]])
    _series(rec, "/reference", [f"{k}_ref" for k in STATE_NAMES], times, traj.reference[:n])
    _series(rec, "/control/torque", [*TORQUE_NAMES, *COMMAND_NAMES], times,
            np.column_stack([traj.u[:n], traj.u_cmd[:n]]))
    _series(rec, "/control/sliding", list(traj.signal_names), times, traj.signals[:n])
    _series(rec, "/disturbance", list(DISTURBANCE_NAMES), times, traj.disturbance[:n])
