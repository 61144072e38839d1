"""Writing an episode's MCAP log while it runs (the format: :mod:`mip_mj.logs.mcap`)."""


from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import foxglove
import mujoco
import numpy as np
import orjson
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import FrameTransform, Quaternion, Vector3

from mip_mj.logs.foxglove_scene import scene_update, timestamp
from mip_mj.logs.mcap_schema import json_schema, metadata_records
from mip_mj.plant import WHEELS
from mip_mj.trajectory import DISTURBANCE_NAMES, STATE_NAMES, Trajectory, control_names

#: foxglove-sdk logs one line per message that fails to be written (a full disk: thousands);
#: the failure is raised by the chunk's flush and reported once, so these lines are dropped.
logging.getLogger("foxglove.log_sink_set").setLevel(logging.CRITICAL)


def _wheel_geometry(model: mujoco.MjModel) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    offsets = {w: model.body_pos[model.body(w).id].copy() for w in WHEELS}
    qadr = {w: int(model.jnt_qposadr[model.joint(w).id]) for w in WHEELS}
    return offsets, qadr


class McapSink:
    """Streams an episode into ``path`` while it runs (see the module docstring).

    Written with foxglove-sdk's MCAP writer (a Rust core: ~10x faster per message than the
    pure-Python ``mcap`` writer here, and it encodes Foxglove's protobuf schemas itself).
    """

    def __init__(self, path: Path, meta: dict[str, Any], with_disturbance: bool, pose_every: int = 1,
                 origin_ns: int | None = None) -> None:
        self.path, self.meta, self.with_disturbance = path, meta, with_disturbance
        self.origin_ns = origin_ns  # log time of t = 0 (ns, UTC); None: the wall clock at open()
        self.pose_every = max(1, pose_every)  # /tf on every pose_every-th sample
        self.tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
        if path.exists():
            raise FileExistsError(f"{path} exists; not overwriting")
        self.writer: foxglove.MCAPWriter | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Start the file once the episode's model exists (``simulate(on_model=...)``)."""
        self.ctx = foxglove.Context()
        opts = MCAPWriteOptions(chunk_size=1 << 20, compression=MCAPCompression.Zstd,
                                profile="", compression_threads=0)
        self.writer = foxglove.open_mcap(str(self.tmp), context=self.ctx, writer_options=opts)
        self.offsets, self.qadr = _wheel_geometry(model)
        self.model = model
        if self.origin_ns is None:
            self.origin_ns = time.time_ns()
        cnames = control_names(traj.signal_names)
        topics = [("/mip/state", "mip.State", STATE_NAMES, "state"),
                  ("/mip/control", "mip.Control", cnames, "control"),
                  ("/mip/reference", "mip.Reference", STATE_NAMES, "reference")]
        if self.with_disturbance:
            topics.append(("/mip/disturbance", "mip.Disturbance", DISTURBANCE_NAMES, "disturbance"))
        self.channels = []
        for topic, title, names, column in topics:
            schema = foxglove.Schema(name=title, encoding="jsonschema",
                                     data=json_schema(title, names, reference=column == "reference"))
            ch = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self.ctx)
            self.channels.append((ch, names, column))
        self.tf = FrameTransformChannel("/tf", context=self.ctx)
        self.scene = SceneUpdateChannel("/mip/scene", context=self.ctx)
        self._write_metadata(self.meta, first=True)
        self.writer.attach(log_time=self.origin_ns, create_time=time.time_ns(), name="model.xml",
                           media_type="application/xml", data=(traj.mjcf or "").encode())

    def __call__(self, chunk: Trajectory) -> None:
        """Log the samples of ``chunk`` (:meth:`Trajectory.piece`) and flush them to disk."""
        traj, i0, i1 = chunk, 0, chunk.n
        t = traj.t[i0:i1].tolist()
        ns = [self.origin_ns + round(v * 1e9) for v in t]
        if i1 > i0:  # the robot's shapes, again every flushed second: a seek or a cut log still has them
            self.scene.log(scene_update(self.model, ns[0]), log_time=ns[0])
        control = np.column_stack([traj.u[i0:i1], traj.u_cmd[i0:i1], traj.signals[i0:i1]])
        columns = {"state": traj.state[i0:i1], "reference": traj.reference[i0:i1],
                   "control": control, "disturbance": traj.disturbance[i0:i1]}
        for ch, names, column in self.channels:
            rows = columns[column].tolist()
            for tk, nk, row in zip(t, ns, rows, strict=True):
                ch.log(_encode(names, tk, row), log_time=nk)
        first = -(-chunk.start // self.pose_every) * self.pose_every - chunk.start  # poses on the episode's grid
        for i in range(first, i1, self.pose_every):
            for frame in frame_transforms(traj.qpos[i], ns[i - i0], self.offsets, self.qadr):
                self.tf.log(frame, log_time=ns[i - i0])
        self.writer.flush()  # close the chunk and hand it to the OS: a kill loses nothing before i1

    def close(self, meta: dict[str, Any] | None = None) -> Path:
        """Finish the file and move it to its final name."""
        assert self.writer is not None
        try:
            self._write_metadata(meta or {})
            writer, self.writer = self.writer, None
            writer.close()
            os.link(self.tmp, self.path)
        finally:
            self.tmp.unlink(missing_ok=True)
        return self.path

    def _write_metadata(self, meta: dict[str, Any], first: bool = False) -> None:
        """Metadata records as flat string maps; the first set also says where log time starts."""
        if first:
            iso = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(self.origin_ns // 1_000_000_000))
            meta = {**meta, "log_time": {"origin_ns": self.origin_ns, "origin_utc": f"{iso}Z",
                                         "meaning": "log time = origin_ns + simulation time t"}}
        for name, record in metadata_records(meta).items():
            self.writer.write_metadata(name, record)

    def abort(self) -> None:
        """Drop the unfinished file (after an error; closing may fail again on a full disk)."""
        writer, self.writer = self.writer, None
        try:
            if writer is not None:
                writer.close()
        except Exception:  # the error being handled is the one to report
            pass
        finally:
            self.tmp.unlink(missing_ok=True)


def _encode(names: tuple[str, ...], t: float, row: list[float]) -> bytes:
    """One JSON message (orjson: shortest round-trip floats, NaN as null)."""
    d = dict(zip(names, row, strict=True))
    d["t"] = t
    return orjson.dumps(d)


def frame_transforms(qpos: np.ndarray, ns: int, offsets: dict[str, np.ndarray],
                     qadr: dict[str, int]) -> Iterator[FrameTransform]:
    """The three FrameTransforms of one sample at log time ``ns``: world→chassis, chassis→each wheel."""
    ts = timestamp(ns)
    w, x, y, z = (float(v) for v in qpos[3:7])
    yield FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="chassis",
                         translation=Vector3(x=float(qpos[0]), y=float(qpos[1]), z=float(qpos[2])),
                         rotation=Quaternion(x=x, y=y, z=z, w=w))
    for name in WHEELS:
        th = float(qpos[qadr[name]])
        o = offsets[name]
        yield FrameTransform(timestamp=ts, parent_frame_id="chassis", child_frame_id=name,
                             translation=Vector3(x=float(o[0]), y=float(o[1]), z=float(o[2])),
                             rotation=Quaternion(x=0.0, y=math.sin(th / 2), z=0.0, w=math.cos(th / 2)))
