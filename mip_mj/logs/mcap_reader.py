"""Reading an episode's MCAP log back: arrays per topic, and the Trajectory it recorded
(a truncated log left by a killed writer yields every finished chunk)."""


from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import mujoco
import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from mip_mj.logs.mcap_schema import decode_metadata, number
from mip_mj.params import NOMINAL, MipParams
from mip_mj.plant import WHEELS
from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory


@dataclass
class McapLog:
    """What an MCAP episode log holds, as arrays (JSON topics) and records."""

    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    tf: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # child → t, translation, quat xyzw
    metadata: dict[str, Any] = field(default_factory=dict)  # record name → its string → string map
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = True
    scene: list[tuple[float, Any]] = field(default_factory=list)  # (t [s], decoded foxglove.SceneUpdate)
    origin_ns: int = 0  # log time of t = 0, ns (the log_time record; else from the first JSON message)

    @property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario the run used (from the ``scenario`` record's JSON)."""
        sc = self.metadata.get("scenario", {})
        return json.loads(sc["json"]) if "json" in sc else sc

    @property
    def params(self) -> dict[str, float]:
        """The Table 1 parameter values the robot ran on."""
        return {k: float(v) for k, v in self.metadata.get("params", {}).items()}

    @property
    def seed(self) -> int:
        return int(number(str(self.metadata.get("run", {}).get("seed", 0))))


def read(path: str | Path) -> McapLog:
    """Read a log; a truncated file (killed writer) yields every finished chunk and
    ``complete=False``."""
    rows: dict[str, list[dict]] = {}
    tf: dict[str, list[tuple]] = {}
    scene: list[tuple[int, Any]] = []
    log = McapLog()

    origins: list[int] = []

    def take(schema, channel, message) -> None:
        if channel.message_encoding == "json":
            row = json.loads(message.data)
            rows.setdefault(channel.topic, []).append(row)
            if not origins:
                origins.append(message.log_time - round(row["t"] * 1e9))
        elif schema is not None and schema.name == "foxglove.FrameTransform":
            m = _decode_frame(protobuf_class(schema.name, schema.data).FromString(message.data))
            tf.setdefault(m[0], []).append(m[1:])
        elif schema is not None and schema.name == "foxglove.SceneUpdate":
            scene.append((message.log_time, protobuf_class(schema.name, schema.data).FromString(message.data)))

    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                take(schema, channel, message)
            log.metadata = {m.name: decode_metadata(m.metadata) for m in reader.iter_metadata()}
            log.attachments = {a.name: a.data for a in reader.iter_attachments()}
        except (McapError, EOFError, ValueError, AssertionError, KeyError):
            rows.clear()
            tf.clear()
            scene.clear()
            log.complete = False
            f.seek(0)
            _read_truncated(f, take, log)
    log.origin_ns = int(log.metadata.get("log_time", {}).get("origin_ns", origins[0] if origins else 0))
    for topic, items in rows.items():
        keys = items[0].keys()
        log.topics[topic] = {k: np.array([np.nan if r[k] is None else r[k] for r in items]) for k in keys}
    for child, items in tf.items():  # stamps are origin + t, in integer ns
        log.tf[child] = {"t": np.array([(i[0] - log.origin_ns) * 1e-9 for i in items]),
                         "translation": np.array([i[1] for i in items]),
                         "quaternion": np.array([i[2] for i in items])}
    log.scene = [((ns - log.origin_ns) * 1e-9, m) for ns, m in scene]
    return log


def _read_truncated(f: IO[bytes], take, log: McapLog) -> None:
    from mcap.records import Attachment, Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels = {}, {}
    try:
        for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels[rec.channel_id]
                take(schemas.get(ch.schema_id), ch, rec)
            elif isinstance(rec, Metadata):
                log.metadata[rec.name] = decode_metadata(rec.metadata)
            elif isinstance(rec, Attachment):
                log.attachments[rec.name] = rec.data
    except Exception:  # whatever the cut breaks (EOF, CRC, zstd, struct): keep what was read
        pass


@functools.cache
def protobuf_class(name: str, descriptor: bytes) -> type:
    """The protobuf message class ``name`` built from a schema record's FileDescriptorSet
    (what Foxglove decodes the channel with)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _decode_frame(m: Any) -> tuple[str, int, tuple, tuple]:
    """(child frame, stamp [ns], translation, quaternion xyzw) of one decoded FrameTransform."""
    t = m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos
    tr, q = m.translation, m.rotation
    return m.child_frame_id, t, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)


def trajectory(log: McapLog) -> Trajectory:
    """Rebuild the episode's Trajectory (with its compiled model) from an MCAP log."""
    if "model.xml" not in log.attachments or "/mip/state" not in log.topics:
        raise ValueError("not a mip-mj episode log (no model.xml attachment or /mip/state topic)")
    model = mujoco.MjModel.from_xml_string(log.attachments["model.xml"].decode())
    st, ctl = log.topics["/mip/state"], log.topics.get("/mip/control", {})
    n = min(len(st["t"]), len(ctl.get("t", st["t"])))
    names = tuple(k for k in ctl if k not in ("t", *TORQUE_NAMES, *COMMAND_NAMES))
    meta = log.metadata
    traj = Trajectory.allocate(n, model.nq, names, model=model, seed=log.seed,
                               params=MipParams(**log.params) if "params" in meta else NOMINAL,
                               controller=log.scenario.get("controller", {}).get("name", ""))
    traj.n = n
    traj.t[:] = st["t"][:n]
    traj.state[:] = np.column_stack([st[k][:n] for k in STATE_NAMES])
    traj.measured[:] = traj.state
    if ctl:
        traj.u[:] = np.column_stack([ctl[k][:n] for k in TORQUE_NAMES])
        traj.u_cmd[:] = np.column_stack([ctl[k][:n] for k in COMMAND_NAMES])
        for j, k in enumerate(names):
            traj.signals[:, j] = ctl[k][:n]
    if "/mip/reference" in log.topics:
        ref = log.topics["/mip/reference"]
        traj.reference[:] = np.column_stack([ref[k][:n] for k in STATE_NAMES])
    if "/mip/disturbance" in log.topics:
        d = log.topics["/mip/disturbance"]
        traj.disturbance[:] = np.column_stack([d[k][:n] for k in DISTURBANCE_NAMES])
    # Poses are logged every few samples: hold each until the next (sample-and-hold).
    ch = log.tf["chassis"]
    hold = np.clip(np.searchsorted(ch["t"], traj.t + 1e-9, side="right") - 1, 0, None)
    traj.qpos[:, 0:3] = ch["translation"][hold]
    traj.qpos[:, 3:7] = ch["quaternion"][hold][:, [3, 0, 1, 2]]
    for w in WHEELS:
        q = log.tf[w]["quaternion"][hold]
        traj.qpos[:, int(model.jnt_qposadr[model.joint(w).id])] = 2 * np.arctan2(q[:, 1], q[:, 3])
    result = log.metadata.get("result", {})
    traj.status = result.get("status", "ok" if log.complete else "truncated")
    traj.reason = result.get("reason", "" if log.complete else "log truncated (writer killed)")
    return traj


def pose_every(log: McapLog, traj: Trajectory) -> int:
    """How many samples apart the log's poses are."""
    tf_t = log.tf["chassis"]["t"]
    if len(tf_t) < 2 or traj.n < 2:
        return 1
    return max(1, round((tf_t[1] - tf_t[0]) / (traj.t[1] - traj.t[0])))
