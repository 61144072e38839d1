"""Episode logs in MCAP (readable by Foxglove, and by Rerun's ``rerun mcap convert``).

Topics (log time = simulation time, ns; every control step):

- ``/mip/state`` (JSON): ``t, x, x_dot, psi, psi_dot, phi, phi_dot`` — paper state, SI, rad.
- ``/mip/control`` (JSON): ``t, T1, T2`` applied after saturation (N·m), ``T1_cmd, T2_cmd``
  as commanded, and the controller's internals by name (e.g. ``u_eq_1, u_sw_1, s_1``).
- ``/mip/reference`` (JSON): ``t`` and the reference state (same names as the state).
- ``/mip/disturbance`` (JSON, when the scenario has any): ``t`` and what is applied:
  ``wheel_T1, wheel_T2`` (N·m), ``torque_x..z`` (N·m), ``force_x..z`` (N), world frame.
- ``/tf`` (protobuf ``foxglove.FrameTransform``): ``world → chassis`` (the axle centre) and
  ``chassis → right_wheel``, ``chassis → left_wheel``, every ``logging.pose_period``
  (default 10 ms: the picture needs no more, and poses are half the cost of a log).

Every JSON channel has a JSON Schema (``jsonschema`` encoding). Metadata records
``scenario`` (the resolved scenario as JSON), ``params`` (the values used), ``run`` (seed,
status, versions); the compiled MJCF is the attachment ``model.xml``.

Crash safety: the writer streams while the episode runs, closing a chunk and flushing the
file every simulated second, under a temporary name that is renamed when complete. A
killed run leaves ``.<name>.part-<pid>``; :func:`read` recovers every finished chunk.
"""

from __future__ import annotations

import functools
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import foxglove
import mujoco
import numpy as np
import orjson
from foxglove.channels import FrameTransformChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3
from mcap.exceptions import McapError
from mcap.reader import make_reader

from mip_mj.params import NOMINAL, MipParams
from mip_mj.plant import WHEELS
from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory, control_names


def _schema(title: str, names: tuple[str, ...]) -> bytes:
    props = {"t": {"type": "number", "description": "simulation time, s"}}
    props.update({n: {"type": "number"} for n in names})
    return json.dumps({"title": title, "type": "object", "properties": props,
                       "required": ["t", *names], "additionalProperties": False}).encode()


def _wheel_geometry(model: mujoco.MjModel) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    offsets = {w: model.body_pos[model.body(w).id].copy() for w in WHEELS}
    qadr = {w: int(model.jnt_qposadr[model.joint(w).id]) for w in WHEELS}
    return offsets, qadr


def _ts(t: float) -> Timestamp:
    sec = math.floor(t)
    return Timestamp(sec=int(sec), nsec=round((t - sec) * 1e9) % 1_000_000_000)


class McapSink:
    """Streams an episode into ``path`` while it runs (see the module docstring).

    Written with foxglove-sdk's MCAP writer (a Rust core: ~10x faster per message than the
    pure-Python ``mcap`` writer here, and it encodes Foxglove's protobuf schemas itself).
    """

    def __init__(self, path: Path, meta: dict[str, Any], with_disturbance: bool, pose_every: int = 1) -> None:
        self.path, self.meta, self.with_disturbance = path, meta, with_disturbance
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
        cnames = control_names(traj.signal_names)
        topics = [("/mip/state", "mip.State", STATE_NAMES, "state"),
                  ("/mip/control", "mip.Control", cnames, "control"),
                  ("/mip/reference", "mip.Reference", STATE_NAMES, "reference")]
        if self.with_disturbance:
            topics.append(("/mip/disturbance", "mip.Disturbance", DISTURBANCE_NAMES, "disturbance"))
        self.channels = []
        for topic, title, names, column in topics:
            schema = foxglove.Schema(name=title, encoding="jsonschema", data=_schema(title, names))
            ch = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self.ctx)
            self.channels.append((ch, names, column))
        self.tf = FrameTransformChannel("/tf", context=self.ctx)
        for name, record in self.meta.items():
            self.writer.write_metadata(name, {"json": json.dumps(record)})
        self.writer.attach(log_time=0, create_time=time.time_ns(), name="model.xml",
                           media_type="application/xml", data=(traj.mjcf or "").encode())

    def __call__(self, traj: Trajectory, i0: int, i1: int) -> None:
        """Log samples ``i0:i1`` of ``traj`` and flush them to disk."""
        t = traj.t[i0:i1].tolist()
        ns = [round(v * 1e9) for v in t]
        control = np.column_stack([traj.u[i0:i1], traj.u_cmd[i0:i1], traj.signals[i0:i1]])
        columns = {"state": traj.state[i0:i1], "reference": traj.reference[i0:i1],
                   "control": control, "disturbance": traj.disturbance[i0:i1]}
        for ch, names, column in self.channels:
            rows = columns[column].tolist()
            for tk, nk, row in zip(t, ns, rows, strict=True):
                ch.log(_encode(names, tk, row), log_time=nk)
        first = -(-i0 // self.pose_every) * self.pose_every
        for i in range(first, i1, self.pose_every):
            for frame in frame_transforms(traj.qpos[i], t[i - i0], self.offsets, self.qadr):
                self.tf.log(frame, log_time=ns[i - i0])
        self.writer.flush()  # close the chunk and hand it to the OS: a kill loses nothing before i1

    def close(self, meta: dict[str, Any] | None = None) -> Path:
        """Finish the file and move it to its final name."""
        assert self.writer is not None
        for name, record in (meta or {}).items():
            self.writer.write_metadata(name, {"json": json.dumps(record)})
        self.writer.close()
        try:
            os.link(self.tmp, self.path)
        finally:
            self.tmp.unlink(missing_ok=True)
        return self.path

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.tmp.unlink(missing_ok=True)


def _encode(names: tuple[str, ...], t: float, row: list[float]) -> bytes:
    """One JSON message (orjson: shortest round-trip floats, NaN as null)."""
    d = dict(zip(names, row, strict=True))
    d["t"] = t
    return orjson.dumps(d)


def frame_transforms(qpos: np.ndarray, t: float, offsets: dict[str, np.ndarray],
                     qadr: dict[str, int]) -> Iterator[FrameTransform]:
    """The three FrameTransforms of one sample: world→chassis, chassis→each wheel."""
    ts = _ts(t)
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


# --- reading ---------------------------------------------------------------------------
@dataclass
class McapLog:
    """What an MCAP episode log holds, as arrays (JSON topics) and records."""

    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    tf: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # child → t, translation, quat xyzw
    metadata: dict[str, Any] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = True


def read(path: str | Path) -> McapLog:
    """Read a log; a truncated file (killed writer) yields every finished chunk and
    ``complete=False``."""
    rows: dict[str, list[dict]] = {}
    tf: dict[str, list[tuple]] = {}
    log = McapLog()

    def take(schema, channel, message) -> None:
        if channel.message_encoding == "json":
            rows.setdefault(channel.topic, []).append(json.loads(message.data))
        elif schema is not None and schema.name == "foxglove.FrameTransform":
            m = _decode_frame(message.data)
            tf.setdefault(m[0], []).append(m[1:])

    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                take(schema, channel, message)
            log.metadata = {m.name: json.loads(m.metadata["json"]) for m in reader.iter_metadata()}
            log.attachments = {a.name: a.data for a in reader.iter_attachments()}
        except (McapError, EOFError, ValueError, AssertionError, KeyError):
            rows.clear()
            tf.clear()
            log.complete = False
            f.seek(0)
            _read_truncated(f, take, log)
    for topic, items in rows.items():
        keys = items[0].keys()
        log.topics[topic] = {k: np.array([np.nan if r[k] is None else r[k] for r in items]) for k in keys}
    for child, items in tf.items():
        log.tf[child] = {"t": np.array([i[0] for i in items]), "translation": np.array([i[1] for i in items]),
                         "quaternion": np.array([i[2] for i in items])}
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
                log.metadata[rec.name] = json.loads(rec.metadata["json"])
            elif isinstance(rec, Attachment):
                log.attachments[rec.name] = rec.data
    except Exception:  # whatever the cut breaks (EOF, CRC, zstd, struct): keep what was read
        pass


@functools.cache
def _frame_class() -> type:
    """The protobuf message class of foxglove.FrameTransform, from the schema it is logged with."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(FrameTransform.get_schema().data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.FrameTransform"))


def _decode_frame(data: bytes) -> tuple[str, float, tuple, tuple]:
    """(child frame, t, translation, quaternion xyzw) of one logged FrameTransform."""
    m = _frame_class().FromString(data)
    t = m.timestamp.seconds + m.timestamp.nanos * 1e-9
    tr, q = m.translation, m.rotation
    return m.child_frame_id, t, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)


# --- the episode back from its log ---------------------------------------------------
def trajectory(log: McapLog) -> Trajectory:
    """Rebuild the episode's Trajectory (with its compiled model) from an MCAP log."""
    if "model.xml" not in log.attachments or "/mip/state" not in log.topics:
        raise ValueError("not a mip-mj episode log (no model.xml attachment or /mip/state topic)")
    model = mujoco.MjModel.from_xml_string(log.attachments["model.xml"].decode())
    st, ctl = log.topics["/mip/state"], log.topics.get("/mip/control", {})
    n = min(len(st["t"]), len(ctl.get("t", st["t"])))
    names = tuple(k for k in ctl if k not in ("t", *TORQUE_NAMES, *COMMAND_NAMES))
    meta = log.metadata
    traj = Trajectory.allocate(n, model.nq, names, model=model, seed=meta.get("run", {}).get("seed", 0),
                               params=MipParams(**meta["params"]) if "params" in meta else NOMINAL,
                               controller=meta.get("scenario", {}).get("controller", {}).get("name", ""))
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
