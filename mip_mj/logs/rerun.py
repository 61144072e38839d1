"""Episode recordings for the Rerun viewer (``.rrd``), streamed chunk by chunk while the
episode runs (:class:`RerunSink`, a chunk sink of :func:`mip_mj.sim.loop.simulate`).

Entities: ``/world`` holds the robot in 3D, its shapes taken from the compiled model's
visual geoms (a changed model shows changed), posed by ``/world/chassis`` and its wheel
children over the ``sim_time`` timeline. Time series, one view per unit: ``/plots/m`` (x),
``/plots/m_s`` (ẋ), ``/plots/rad`` (φ, ψ), ``/plots/rad_s`` (φ̇, ψ̇), ``/plots/N_m``
(wheel torques and torque disturbances), ``/plots/N`` (force disturbances, when any),
``/plots/controller`` (the controller's internals), each column its own entity below its
view, sent where it changes (:mod:`mip_mj.logs.rerun_series`); a reference column is drawn
where it is not zero throughout, and what the controller was given (``x_est`` ...) beside the
state where that is not the true state. Each view's y range leaves a band above the data, a row
per legend entry, for the legend in its top-right corner (so it covers no curve), and a row
below the data where the disturbance windows are thick grey bars; the window edges are also
``/events`` text-log entries on the timeline. The ranges need the whole episode: the
blueprint, the bars and the events are sent when the recording closes.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from mip_mj.logs import rrd_flush
from mip_mj.logs.rerun_series import LEGEND_ROW, LEGEND_SHARE, Entity, SeriesStream, UnitView
from mip_mj.robot.state import WHEELS
from mip_mj.scenario.windows import Window
from mip_mj.sim.trajectory import Trajectory

__all__ = ["LEGEND_ROW", "LEGEND_SHARE", "RerunSink", "UnitView", "blueprint"]
COLLISION_GROUP = 3  # collision-only geoms (the narrow tyres) are not drawn
#: Samples held before they are sent: each send of an entity costs ~0.3 ms and ~1.4 KiB of
#: schema, which per 1 s chunk at 1 kHz was ~20 B a sample; 10 s of samples is ~3 MB held.
BATCH = 10_000


class SimTime:
    """The ``sim_time`` timeline of a send (Rerun's ``TimeColumnLike``): times ``t`` [s] as
    durations rounded to the nanosecond. ``rr.TimeColumn(duration=t)`` truncates instead (1 ms
    became 999,999 ns) and converts through a per-element path that cost ~0.4 ms per 10,000
    samples here, about 40 % of a send."""

    def __init__(self, t: np.ndarray | list[float]) -> None:
        self.ns = np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)

    def timeline_name(self) -> str:
        return "sim_time"

    def as_arrow_array(self) -> pa.Array:
        return pa.array(self.ns, pa.int64()).view(pa.duration("ns"))


class RerunSink:
    """Streams an episode into the .rrd ``path`` while it runs: :meth:`open` once the model
    exists (``simulate(on_model=...)``), then each chunk (:meth:`Trajectory.piece`) as it is
    final, then :meth:`close` (or :meth:`abort`). Written under ``.<name>.part-<pid>`` and
    linked to ``path`` when complete; never over an existing file. Poses every ``pose_every``
    samples of the episode; ``windows``: the disturbance windows to mark; ``estimate``: whether
    to plot ``measured`` beside the state (None: where the first chunk's differs from its state)."""

    def __init__(self, path: Path, pose_every: int = 1, windows: list[Window] = (),
                 recording_id: str | None = None, estimate: bool | None = None) -> None:
        if path.exists():
            raise FileExistsError(f"{path} exists; not overwriting")
        self.path, self.pose_every, self.windows = path, max(1, pose_every), list(windows)
        self.recording_id = recording_id or path.stem
        self.estimate = estimate
        self.tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
        self.rec: rr.RecordingStream | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Start the file and log the robot's shapes (static)."""
        self.rec = rec = rr.RecordingStream("mip-mj", recording_id=self.recording_id)
        rec.save(str(self.tmp))
        self.signal_names = traj.signal_names
        self.series = None if self.estimate is None else SeriesStream(traj.signal_names, self.estimate)
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _geoms(rec, model, 0, "/world")
        _geoms(rec, model, model.body("chassis").id, "/world/chassis")
        self.wheels = []  # (entity path, qpos address, offset from the chassis)
        for w in WHEELS:
            b = model.body(w).id
            self.wheels.append((f"/world/chassis/{w}", int(model.jnt_qposadr[model.joint(w).id]),
                                model.body_pos[b].copy()))
            _geoms(rec, model, b, self.wheels[-1][0])
        self.declared: set[str] = set()
        self.poses: list[tuple[np.ndarray, np.ndarray]] = []  # (times, qpos) taken, not yet sent
        self.held: list[tuple[np.ndarray, np.ndarray]] = []  # (times, the series' block) taken, not yet sent
        self.n_held = 0

    def __call__(self, chunk: Trajectory) -> None:
        """Take the poses and the series' columns of ``chunk`` (copies: a streamed episode reuses
        its rows); they are sent once :data:`BATCH` samples are held."""
        first = -(-chunk.start // self.pose_every) * self.pose_every - chunk.start  # on the episode's grid
        idx = np.arange(first, chunk.n, self.pose_every)
        if len(idx):
            self.poses.append((chunk.t[idx], chunk.qpos[idx]))
        self.held.append((chunk.t[: chunk.n].copy(), self._series(chunk).block(chunk)))
        self.n_held += chunk.n
        if self.n_held >= BATCH:
            self._send_held()

    def _series(self, chunk: Trajectory | None = None) -> SeriesStream:
        """The series, made with the first chunk where :attr:`estimate` is to be decided by it."""
        if self.series is None:
            differs = chunk is not None and not np.array_equal(chunk.measured[:chunk.n], chunk.state[:chunk.n])
            self.series = SeriesStream(self.signal_names, differs)
        return self.series

    def _send_held(self) -> None:
        """The poses and the series' points held, one send per entity (the points chosen from
        all the samples held at once: :meth:`SeriesStream.push_block`)."""
        rec = self.rec
        if self.poses:
            t, q = (np.concatenate(a) for a in zip(*self.poses, strict=True))
            times = SimTime(t)
            rec.send_columns("/world/chassis", indexes=[times], columns=rr.Transform3D.columns(
                translation=q[:, 0:3], quaternion=q[:, [4, 5, 6, 3]]))
            for path, adr, offset in self.wheels:
                th, z = q[:, adr], np.zeros(len(t))
                rec.send_columns(path, indexes=[times], columns=rr.Transform3D.columns(
                    translation=np.repeat(offset[None, :], len(t), axis=0),
                    quaternion=np.column_stack([z, np.sin(th / 2), z, np.cos(th / 2)])))
        if self.held:
            t, block = (np.concatenate(a) for a in zip(*self.held, strict=True))
            self._send(self.series.push_block(t, block), rec)
        self.poses, self.held, self.n_held = [], [], 0

    def _send(self, points: list[tuple[Entity, np.ndarray, np.ndarray]], rec: rr.RecordingStream) -> None:
        for e, t, v in points:
            if e.path not in self.declared:  # its legend entries, once
                rec.log(e.path, rr.SeriesLines(names=list(e.names)), static=True)
                self.declared.add(e.path)
            rec.send_columns(e.path, indexes=[SimTime(t)],
                             columns=rr.Scalars.columns(scalars=v))

    def close(self) -> Path:
        """The last samples, the disturbance windows and the blueprint (now that the ranges are
        known); then flush (raises, not hangs, on a full disk) and link the file into place."""
        try:
            self._send_held()
            series = self._series()
            self._send(series.finish(), self.rec)
            views = series.views()
            _mark_windows(self.rec, views, self.windows)
            self.rec.send_blueprint(blueprint(views, events=bool(self.windows)), make_active=True,
                                    make_default=True)
            rec, self.rec = self.rec, None  # abort() must not flush it again
            rrd_flush.flush(rec, self.tmp)
            rec.disconnect()
            os.link(self.tmp, self.path)
        finally:
            self.tmp.unlink(missing_ok=True)
        return self.path

    def abort(self) -> None:
        """Drop the unfinished file (after an error elsewhere). The recording is flushed first so
        that its writer is done with the file; on a full disk that raises WriterStalledError
        (the command then ends at once) instead of hanging at exit."""
        rec, self.rec = self.rec, None
        try:
            if rec is not None:
                rrd_flush.flush(rec, self.tmp)
                rec.disconnect()
        finally:
            self.tmp.unlink(missing_ok=True)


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


def _mark_windows(rec: rr.RecordingStream, views: list[UnitView], windows: list[Window]) -> None:
    """Each window as a grey bar below the data of every view, and its edges as text-log entries."""
    for k, w in enumerate(windows):
        end = max(w.end, w.start + 1e-3)  # an impulse: a 1 ms mark
        for v in views:
            y = v.bar_level()
            path = f"{v.path}/disturbance_{k}"
            rec.log(path, rr.SeriesLines(names=[f"disturbance: {w.label}"], colors=[[150, 150, 150]], widths=[6.0]),
                    static=True)
            rec.send_columns(path, indexes=[SimTime([w.start, end])],
                             columns=rr.Scalars.columns(scalars=[y, y]))
        for t, edge in ((w.start, "starts"), (end, "ends")):
            rec.set_time("sim_time", duration=np.timedelta64(int(SimTime([t]).ns[0]), "ns"))  # as the series
            rec.log("/events", rr.TextLog(f"disturbance {k}: {w.label} {edge} (t = {t:.3f} s)", level="INFO"))
    rec.reset_time()
