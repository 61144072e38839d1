"""Episode logs in MCAP (readable by Foxglove, and by Rerun's ``rerun mcap convert``).

Topics (log time = simulation time, ns; every control step):

- ``/mip/state`` (JSON): ``t, x, x_dot, psi, psi_dot, phi, phi_dot`` — paper state, SI, rad.
- ``/mip/control`` (JSON): ``t, T1, T2`` applied after saturation (N·m), ``T1_cmd, T2_cmd``
  as commanded, and the controller's internals by name (e.g. ``u_eq_1, u_sw_1, s_1``).
- ``/mip/reference`` (JSON): ``t`` and the reference state (same names as the state).
- ``/mip/disturbance`` (JSON, when the scenario has any): ``t`` and what is applied:
  ``wheel_T1, wheel_T2`` (N·m), ``torque_x..z`` (N·m), ``force_x..z`` (N), world frame.
- ``/tf`` (protobuf ``foxglove.FrameTransform``): ``world → chassis`` (the axle centre) and
  ``chassis → right_wheel``, ``chassis → left_wheel``.

Every JSON channel has a JSON Schema (``jsonschema`` encoding). Metadata records
``scenario`` (the resolved scenario as JSON), ``params`` (the values used), ``run`` (seed,
status, versions); the compiled MJCF is the attachment ``model.xml``.

Crash safety: the writer streams while the episode runs, closing a chunk and flushing the
file every simulated second, under a temporary name that is renamed when complete. A
killed run leaves ``.<name>.part-<pid>``; :func:`read` recovers every finished chunk.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import mujoco
import numpy as np
from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import mip_mj
from mip_mj.plant import STATE_NAMES
from mip_mj.trajectory import DISTURBANCE_NAMES, Trajectory

WHEELS = ("right_wheel", "left_wheel")


def _schema(title: str, names: tuple[str, ...]) -> bytes:
    props = {"t": {"type": "number", "description": "simulation time, s"}}
    props.update({n: {"type": "number"} for n in names})
    return json.dumps({"title": title, "type": "object", "properties": props,
                       "required": ["t", *names], "additionalProperties": False}).encode()


def control_names(signal_names: tuple[str, ...]) -> tuple[str, ...]:
    return ("T1", "T2", "T1_cmd", "T2_cmd", *signal_names)


def _wheel_geometry(model: mujoco.MjModel) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    offsets = {w: model.body_pos[model.body(w).id].copy() for w in WHEELS}
    qadr = {w: int(model.jnt_qposadr[model.joint(w).id]) for w in WHEELS}
    return offsets, qadr


def _ts(t: float) -> Timestamp:
    sec = math.floor(t)
    return Timestamp(sec=int(sec), nsec=int(round((t - sec) * 1e9)) % 1_000_000_000)


class McapSink:
    """Streams an episode into ``path`` while it runs (see the module docstring)."""

    def __init__(self, path: Path, meta: dict[str, Any], with_disturbance: bool) -> None:
        self.path, self.meta, self.with_disturbance = path, meta, with_disturbance
        self.tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
        if path.exists():
            raise FileExistsError(f"{path} exists; not overwriting")

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Start the file once the episode's model exists (``simulate(on_model=...)``)."""
        meta, signal_names, with_disturbance = self.meta, traj.signal_names, self.with_disturbance
        path = self.path
        self.f: IO[bytes] = open(self.tmp, "xb")  # noqa: SIM115  (closed in close())
        self.w = Writer(self.f, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        self.w.start(profile="", library=f"mip-mj {mip_mj.__version__}")
        self.offsets, self.qadr = _wheel_geometry(model)
        self.signal_names = signal_names
        ch = {}
        for topic, title, names in [
            ("/mip/state", "mip.State", STATE_NAMES),
            ("/mip/control", "mip.Control", control_names(signal_names)),
            ("/mip/reference", "mip.Reference", STATE_NAMES),
        ] + ([("/mip/disturbance", "mip.Disturbance", DISTURBANCE_NAMES)] if with_disturbance else []):
            sid = self.w.register_schema(title, "jsonschema", _schema(title, names))
            ch[topic] = self.w.register_channel(topic, "json", sid)
        fs = FrameTransform.get_schema()
        ch["/tf"] = self.w.register_channel("/tf", "protobuf",
                                            self.w.register_schema(fs.name, fs.encoding, fs.data))
        self.ch = ch
        self.seq = 0
        for name, record in meta.items():
            self.w.add_metadata(name, {"json": json.dumps(record)})
        self.w.add_attachment(create_time=time.time_ns(), log_time=0, name="model.xml",
                              media_type="application/xml", data=traj.meta["mjcf"].encode())

    def _msg(self, topic: str, t_ns: int, data: bytes) -> None:
        self.w.add_message(self.ch[topic], log_time=t_ns, data=data, publish_time=t_ns, sequence=self.seq)
        self.seq += 1

    def __call__(self, traj: Trajectory, i0: int, i1: int) -> None:
        """Log samples ``i0:i1`` of ``traj`` and flush them to disk."""
        cnames = control_names(self.signal_names)
        dist = "/mip/disturbance" in self.ch
        for i in range(i0, i1):
            t = float(traj.t[i])
            ns = int(round(t * 1e9))
            self._msg("/mip/state", ns, _json(t, STATE_NAMES, traj.state[i]))
            ctrl = np.concatenate([traj.u[i], traj.u_cmd[i], traj.signals[i]])
            self._msg("/mip/control", ns, _json(t, cnames, ctrl))
            self._msg("/mip/reference", ns, _json(t, STATE_NAMES, traj.reference[i]))
            if dist:
                self._msg("/mip/disturbance", ns, _json(t, DISTURBANCE_NAMES, traj.disturbance[i]))
            for frame in frame_transforms(traj.qpos[i], t, self.offsets, self.qadr):
                self._msg("/tf", ns, frame.encode())
        self.w.flush()  # close the chunk ...
        self.f.flush()  # ... and hand it to the OS: a kill now loses nothing before i1

    def close(self, meta: dict[str, Any] | None = None) -> Path:
        """Finish the file and move it to its final name."""
        for name, record in (meta or {}).items():
            self.w.add_metadata(name, {"json": json.dumps(record)})
        self.w.finish()
        self.f.close()
        try:
            os.link(self.tmp, self.path)
        finally:
            self.tmp.unlink(missing_ok=True)
        return self.path

    def abort(self) -> None:
        self.f.close()
        self.tmp.unlink(missing_ok=True)


def _json(t: float, names: tuple[str, ...], values: np.ndarray) -> bytes:
    d = {"t": t}
    d.update(zip(names, (float(v) if math.isfinite(v) else None for v in values), strict=True))
    return json.dumps(d).encode()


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
    except Exception:  # noqa: BLE001  (any decode error at the cut: keep what was read)
        pass


def _decode_frame(data: bytes) -> tuple[str, float, tuple, tuple]:
    """Decode a foxglove.FrameTransform protobuf (fields: 1 timestamp, 2 parent, 3 child,
    4 translation, 5 rotation) with the protobuf runtime."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    global _FT_CLASS
    if _FT_CLASS is None:
        fds = descriptor_pb2.FileDescriptorSet.FromString(FrameTransform.get_schema().data)
        pool = descriptor_pool.DescriptorPool()
        for fd in fds.file:
            pool.Add(fd)
        _FT_CLASS = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.FrameTransform"))
    m = _FT_CLASS.FromString(data)
    t = m.timestamp.seconds + m.timestamp.nanos * 1e-9
    tr, q = m.translation, m.rotation
    return m.child_frame_id, t, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)


_FT_CLASS = None
