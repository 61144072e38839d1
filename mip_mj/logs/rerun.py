"""Episode recordings for the Rerun viewer (``.rrd``), logged in bulk with ``send_columns``.

Entities: ``/world`` holds the robot in 3D, its shapes taken from the compiled model's
visual geoms (a changed model shows changed), posed by ``/world/chassis`` and its wheel
children over the ``sim_time`` timeline. Time series, one view per unit: ``/plots/m`` (x),
``/plots/m_s`` (ẋ), ``/plots/rad`` (φ, ψ), ``/plots/rad_s`` (φ̇, ψ̇), ``/plots/N_m``
(wheel torques and torque disturbances), ``/plots/N`` (force disturbances, when any),
``/plots/controller`` (the controller's internals); a reference column is drawn where it is
not zero throughout. Each view's y range leaves a band above the data, a row per legend
entry, for the legend in its top-right corner (so it covers no curve), and a row below the
data where the disturbance windows are thick grey bars; the window edges are also
``/events`` text-log entries on the timeline.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mip_mj.logs import rrd_flush
from mip_mj.plant import WHEELS
from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory
from mip_mj.windows import Window

COLLISION_GROUP = 3  # collision-only geoms (the narrow tyres) are not drawn
LEGEND_ROW = 0.12  # of a view's data span: the row below the data that holds the disturbance bars
LEGEND_SHARE = 19 / 220  # a legend row's share of a plot's height (19 px rows in a ~220 px plot, 1800×1000 window)


@dataclass
class UnitView:
    """One time-series view: entity path, title (with the unit), and its named columns."""

    path: str
    title: str
    names: list[str]
    values: np.ndarray  # (n, len(names))

    @property
    def band(self) -> float:
        """Free space above the data, in data spans, for the legend (its entries + the bars' entry)."""
        share = min(0.7, LEGEND_SHARE * (len(self.names) + 1.5))  # of the plot's height
        return share * (1 + 1.5 * LEGEND_ROW) / (1 - share)

    def _span(self) -> tuple[float, float, float]:
        finite = self.values[np.isfinite(self.values)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        return lo, hi, max(hi - lo, 1e-6 * max(abs(lo), abs(hi)), 1e-9)

    def y_range(self) -> tuple[float, float]:
        """The data, a row below it for the disturbance bars, the legend's band above it."""
        lo, hi, span = self._span()
        return lo - 1.5 * LEGEND_ROW * span, hi + self.band * span

    def bar_level(self) -> float:
        """Where the disturbance bars go: the row below the data."""
        lo, _hi, span = self._span()
        return lo - 0.75 * LEGEND_ROW * span


def unit_views(traj: Trajectory) -> list[UnitView]:
    """The time series grouped by unit; empty groups and all-zero references are left out."""
    n, s, r, d = traj.n, traj.state[:traj.n], traj.reference[:traj.n], traj.disturbance[:traj.n]

    def cols(pairs):
        kept = [(name, v) for name, v, always in pairs if always or np.any(v != 0)]
        return [k for k, _ in kept], (np.column_stack([v for _, v in kept]) if kept else np.zeros((n, 0)))

    def state(idx):
        return [(STATE_NAMES[i], s[:, i], True) for i in idx] + [(f"{STATE_NAMES[i]}_ref", r[:, i], False) for i in idx]

    groups = [("/plots/m", "position x [m]", state([0])), ("/plots/m_s", "velocity ẋ [m/s]", state([1])),
              ("/plots/rad", "angles φ, ψ [rad]", state([4, 2])), ("/plots/rad_s", "rates φ̇, ψ̇ [rad/s]", state([5, 3])),
              ("/plots/N_m", "torques [N·m]", [(k, traj.u[:n, i], True) for i, k in enumerate(TORQUE_NAMES)]
               + [(k, traj.u_cmd[:n, i], True) for i, k in enumerate(COMMAND_NAMES)]
               + [(k, d[:, i], False) for i, k in enumerate(DISTURBANCE_NAMES[:5])]),
              ("/plots/N", "disturbance forces [N]",
               [(k, d[:, 5 + i], False) for i, k in enumerate(DISTURBANCE_NAMES[5:])]),
              ("/plots/controller", "controller internals (u_eq, u_sw [N·m]; s; γ [N·m])",
               [(k, traj.signals[:n, i], True) for i, k in enumerate(traj.signal_names)])]
    views = [UnitView(path, title, *cols(pairs)) for path, title, pairs in groups]
    return [v for v in views if v.names]


def blueprint(views: list[UnitView] | None = None, events: bool = False) -> rrb.Blueprint:
    """The robot beside one plot per unit, each y range leaving the legend its own band."""
    plots = [rrb.TimeSeriesView(origin=v.path, name=v.title, plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop),
                                axis_y=rrb.ScalarAxis(range=v.y_range(), zoom_lock=False)) for v in views or []]
    left = [rrb.Spatial3DView(origin="/world", name="robot")]
    if events:
        left.append(rrb.TextLogView(origin="/events", name="disturbance windows"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=[4, 1][:len(left)]), rrb.Grid(*plots, grid_columns=2),
                       column_shares=[2, 3]),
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
          pose_every: int = 1, windows: list[Window] = ()) -> Path:
    """Write ``traj`` as an .rrd at ``path`` (atomically: a temporary name, then renamed)."""
    if path.exists():
        raise FileExistsError(f"{path} exists; not overwriting")
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    rec = rr.RecordingStream("mip-mj", recording_id=recording_id or path.stem)
    try:
        rec.save(str(tmp), default_blueprint=blueprint(unit_views(traj), events=bool(windows)))
        log_recording(rec, traj, model, pose_every, windows)
        rrd_flush.flush(rec, tmp)  # raises, not hangs, on a full disk
        rec.disconnect()
        os.link(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def log_recording(rec: rr.RecordingStream, traj: Trajectory, model: mujoco.MjModel, pose_every: int = 1,
                  windows: list[Window] = ()) -> None:
    """Everything of one episode into an open recording; 3D poses every ``pose_every`` samples;
    ``windows``: the disturbance windows to mark."""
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
    views = unit_views(traj)
    for v in views:
        _series(rec, v.path, v.names, times, v.values)
    _mark_windows(rec, views, windows)


def _mark_windows(rec: rr.RecordingStream, views: list[UnitView], windows: list[Window]) -> None:
    """Each window as a grey bar below the data of every view, and its edges as text-log entries."""
    for k, w in enumerate(windows):
        end = max(w.end, w.start + 1e-3)  # an impulse: a 1 ms mark
        for v in views:
            y = v.bar_level()
            path = f"{v.path}/disturbance_{k}"
            rec.log(path, rr.SeriesLines(names=[f"disturbance: {w.label}"], colors=[[150, 150, 150]], widths=[6.0]),
                    static=True)
            rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=[w.start, end])],
                             columns=rr.Scalars.columns(scalars=[y, y]))
        for t, edge in ((w.start, "starts"), (end, "ends")):
            rec.set_time("sim_time", duration=t)
            rec.log("/events", rr.TextLog(f"disturbance {k}: {w.label} {edge} (t = {t:.3f} s)", level="INFO"))
    rec.reset_time()
