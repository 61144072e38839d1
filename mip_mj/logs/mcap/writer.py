"""Writing an episode's MCAP log while it runs (the format: :mod:`mip_mj.logs.mcap`).

Each sink call (one simulated second) becomes one MCAP chunk laid out in a few array
operations (:mod:`mip_mj.logs.mcap.chunk`, :mod:`mip_mj.logs.mcap.layout`): the numeric
channels as fixed-layout protobuf rows (:mod:`mip_mj.logs.mcap.protobuf`), ``/tf`` as
``foxglove.FrameTransform`` messages (:mod:`mip_mj.logs.mcap.tf`), one ``/mip/scene``
message encoded by foxglove-sdk. The per-message path (foxglove-sdk's ``Channel.log``, ~6 µs
a message from Python) cost 43 ms per simulated second here; this one about 2 ms with lz4
(2.4 ms with zstd) (README, "Why the chunks are built by hand", "Performance").
"""


from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, BinaryIO

import mujoco
import numpy as np
from foxglove.messages import FrameTransform, SceneUpdate

import mip_mj
from mip_mj.logs.foxglove_scene import scene_update, shapes
from mip_mj.logs.mcap.chunk import ChunkLayout, Compressor, message_record
from mip_mj.logs.mcap.file import McapFile
from mip_mj.logs.mcap.protobuf import FlatLayout, descriptor_set
from mip_mj.logs.mcap.schema import field_doc, metadata_records, units_record
from mip_mj.robot.state import DISTURBANCE_NAMES, STATE_NAMES, WHEELS
from mip_mj.sim.trajectory import Trajectory, control_names

#: numeric channels: topic, protobuf message name, Trajectory columns it holds (the last two
#: only in a log that has them: ``with_disturbance``, ``with_estimate`` of :class:`McapSink`)
NUMERIC = (("/mip/state", "mip.State", "state"), ("/mip/control", "mip.Control", "control"),
           ("/mip/reference", "mip.Reference", "reference"), ("/mip/disturbance", "mip.Disturbance", "disturbance"),
           ("/mip/estimate", "mip.Estimate", "measured"))


def _columns(chunk: Trajectory, columns: list[str]) -> np.ndarray:
    """The numeric channels' values side by side (n, fields), each channel ``t`` first."""
    parts = {"state": [chunk.state], "reference": [chunk.reference], "control": [chunk.u, chunk.u_cmd, chunk.signals],
             "disturbance": [chunk.disturbance], "measured": [chunk.measured]}
    return np.hstack([a for column in columns for a in (chunk.t[:, None], *parts[column])])


def frames(model: mujoco.MjModel, qpos: np.ndarray) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """The /tf frames of poses ``qpos`` (n, nq): (parent, child, translation (n, 3) m,
    rotation (n, 4) x, y, z, w) for world→chassis (the free joint) and chassis→each wheel."""
    out = [("world", "chassis", qpos[:, 0:3], qpos[:, [4, 5, 6, 3]])]  # MuJoCo quaternions are w, x, y, z
    for name in WHEELS:
        th = qpos[:, int(model.jnt_qposadr[model.joint(name).id])] / 2
        zero = np.zeros_like(th)
        offset = np.broadcast_to(model.body_pos[model.body(name).id], (len(th), 3))
        out.append(("chassis", name, offset, np.column_stack([zero, np.sin(th), zero, np.cos(th)])))
    return out


class McapSink:
    """Streams an episode into ``path`` while it runs, one chunk per call (see the module
    docstring). ``with_disturbance``: a ``/mip/disturbance`` channel; ``with_estimate``: a
    ``/mip/estimate`` channel, the state the controller was given (``measured``)."""

    def __init__(self, path: Path, meta: dict[str, Any], with_disturbance: bool, pose_every: int = 1,
                 origin_ns: int | None = None, compression: str = "lz4", with_estimate: bool = False) -> None:
        self.path, self.meta, self.with_disturbance = path, meta, with_disturbance
        self.with_estimate = with_estimate
        self.origin_ns = origin_ns  # log time of t = 0 (ns, UTC); None: the wall clock at open()
        self.pose_every = max(1, pose_every)  # /tf on every pose_every-th sample
        self.compressor = Compressor(compression)  # of the chunks: "lz4" or "zstd"
        self.tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
        if path.exists():
            raise FileExistsError(f"{path} exists; not overwriting")
        self.stream: BinaryIO | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Start the file once the episode's model exists (``simulate(on_model=...)``)."""
        self.stream = open(self.tmp, "xb")
        self.file = McapFile(self.stream, library=f"mip-mj {mip_mj.__version__}")
        self.model = model
        self.shapes = shapes(model)
        if self.origin_ns is None:
            self.origin_ns = time.time_ns()
        names = {"state": STATE_NAMES, "control": control_names(traj.signal_names), "reference": STATE_NAMES,
                 "disturbance": DISTURBANCE_NAMES, "measured": STATE_NAMES}
        logged = {"disturbance": self.with_disturbance, "measured": self.with_estimate}
        self.numeric: list[tuple[int, FlatLayout, str]] = []  # channel id, layout, column
        units = {}
        for topic, message, column in (c for c in NUMERIC if logged.get(c[2], True)):
            fields = ("t", *names[column])
            docs = tuple(field_doc(n, column) for n in fields)
            sid = self.file.schema(message, "protobuf", descriptor_set(message, fields, docs))
            self.numeric.append((self.file.channel(topic, "protobuf", sid), FlatLayout(fields), column))
            units[topic] = (fields, column)
        tf, scene = FrameTransform.get_schema(), SceneUpdate.get_schema()
        self.tf_id = self.file.channel("/tf", "protobuf", self.file.schema(tf.name, tf.encoding, tf.data))
        self.scene_id = self.file.channel("/mip/scene", "protobuf", self.file.schema(scene.name, scene.encoding,
                                                                                      scene.data))
        self.layout = ChunkLayout([(cid, layout) for cid, layout, _ in self.numeric], self.tf_id,
                                  [(parent, child) for parent, child, _, _ in frames(model, traj.qpos[:0])])
        self.tf_count = self.scenes = 0  # messages so far on /tf and /mip/scene (their sequence numbers)
        self._write_metadata({**self.meta, "units": units_record(units)}, first=True)
        # created when the log opened: a given origin_ns gives the same bytes for the same run
        self.file.attachment("model.xml", "application/xml", (traj.mjcf or "").encode(), log_time=self.origin_ns,
                             create_time=self.origin_ns)
        self.stream.flush()

    def __call__(self, chunk: Trajectory) -> None:
        """Log the samples of ``chunk`` (:meth:`Trajectory.piece`) as one chunk and flush it to disk."""
        if chunk.n == 0:
            return
        ns = self.origin_ns + np.rint(chunk.t * 1e9).astype(np.int64)
        seq = chunk.start + np.arange(chunk.n)
        # the robot's shapes, again in every chunk: a seek or a cut log still has them
        scene = message_record(self.scene_id, self.scenes, int(ns[0]),
                               scene_update(self.model, int(ns[0]), self.shapes).encode())
        self.scenes += 1
        values = _columns(chunk, [column for _, _, column in self.numeric])
        first = -(-chunk.start // self.pose_every) * self.pose_every - chunk.start  # poses on the episode's grid
        at = np.arange(first, chunk.n, self.pose_every)
        tf = frames(self.model, chunk.qpos[at])
        poses = np.empty((len(at), len(tf), 7))
        for f, (_parent, _child, translation, rotation) in enumerate(tf):
            poses[:, f, :3], poses[:, f, 3:] = translation, rotation
        built = self.layout.build(scene, self.scene_id, int(ns[0]), ns, seq, values, at, self.tf_count, poses)
        self.tf_count += len(tf) * len(at)
        self.file.chunk(built.compress(self.compressor))
        self.stream.flush()  # hand the chunk to the OS: a kill loses nothing before this chunk's end

    def close(self, meta: dict[str, Any] | None = None) -> Path:
        """Finish the file and move it to its final name."""
        assert self.stream is not None
        try:
            self._write_metadata(meta or {})
            self.file.finish()
            stream, self.stream = self.stream, None
            stream.close()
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
            self.file.metadata(name, record)

    def abort(self) -> None:
        """Drop the unfinished file (after an error; closing may fail again on a full disk)."""
        stream, self.stream = self.stream, None
        try:
            if stream is not None:
                stream.close()
        except Exception:  # the error being handled is the one to report
            pass
        finally:
            self.tmp.unlink(missing_ok=True)
