"""An MCAP episode log read piece by piece, for the replay to rebuild its recording in
bounded memory: the log's records first (:class:`PieceReader`: metadata, attachments, the
compiled model), then the episode as Trajectory pieces of about a simulated second each.

A stand-in over the current log format (JSON topics, ``/tf`` poses) written for the replay
until the MCAP reader offers its own iterator over a log's pieces; the replay reads only
:class:`PieceReader`'s ``log``, ``model``, ``pose_every`` and :meth:`PieceReader.pieces`.
As :func:`mip_mj.logs.mcap.read` does, a log without its summary (a killed writer) is read
record by record up to where it is cut, and so is one whose chunks stop being readable
part-way (``complete`` is then False); other decoding errors are raised.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import mujoco
import numpy as np
import orjson
from mcap.exceptions import McapError
from mcap.reader import make_reader

from mip_mj.logs.mcap_reader import McapLog, _decode_frame, protobuf_class
from mip_mj.logs.mcap_schema import decode_metadata
from mip_mj.params import NOMINAL, MipParams
from mip_mj.plant import WHEELS
from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory

#: What a summary-less or cut log raises where it ends (as mcap_log.read treats it).
CUT = (McapError, EOFError, ValueError, AssertionError, KeyError)
JSON_TOPICS = {"/mip/state": STATE_NAMES, "/mip/reference": STATE_NAMES, "/mip/disturbance": DISTURBANCE_NAMES}


class PieceReader:
    """An open MCAP episode log: ``log`` (its metadata, attachments, ``complete`` once the
    pieces are read), ``model`` (from the ``model.xml`` attachment), then :meth:`pieces`."""

    def __init__(self, path: str | Path) -> None:
        self.file: IO[bytes] = open(path, "rb")
        self.log = McapLog()
        self.pose_every = 1
        try:
            self._open()
        except BaseException:
            self.file.close()
            raise

    def _open(self) -> None:
        try:
            reader = make_reader(self.file)
            if reader.get_summary() is None:
                raise EOFError("no summary")
            self.log.metadata = {m.name: decode_metadata(m.metadata) for m in reader.iter_metadata()}
            self.log.attachments = {a.name: a.data for a in reader.iter_attachments()}
            self._messages, self._first = self._seeking(reader), None
        except CUT:
            self.log.complete = False
            self.file.seek(0)
            self._messages = self._streaming(self.file)
            self._first = next(self._messages, None)  # the records before the first message are read now
        if "model.xml" not in self.log.attachments:
            raise ValueError("not a mip-mj episode log (no model.xml attachment)")
        self.model = mujoco.MjModel.from_xml_string(self.log.attachments["model.xml"].decode())
        self.log.origin_ns = int(self.log.metadata.get("log_time", {}).get("origin_ns", -1))

    def close(self) -> None:
        self.file.close()

    def _seeking(self, reader: Any) -> Iterator[tuple]:
        try:
            # In file order: the writer logs each sample's messages, then the next sample's (and the
            # library's heap merge for log-time order cost 60 % of the reading).
            yield from reader.iter_messages(log_time_order=False)
        except CUT:  # a chunk that cannot be read: what came before it is kept, as in a cut log
            self.log.complete = False

    def _streaming(self, f: IO[bytes]) -> Iterator[tuple]:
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
                    yield schemas.get(ch.schema_id), ch, rec
                elif isinstance(rec, Metadata):
                    self.log.metadata[rec.name] = decode_metadata(rec.metadata)
                elif isinstance(rec, Attachment):
                    self.log.attachments[rec.name] = rec.data
        except Exception:  # whatever the cut breaks (EOF, CRC, zstd, struct): keep what was read
            pass

    def pieces(self, samples: int = 1000) -> Iterator[Trajectory]:
        """The episode, ``samples`` at a time (the last piece: the rest), as Trajectory pieces
        with ``start`` set; poses held from the last ``/tf`` sample (logged every few samples)."""
        rows: dict[str, list[dict]] = {}
        tf: dict[str, list[tuple]] = {w: [] for w in ("chassis", *WHEELS)}
        held: dict[str, tuple | None] = dict.fromkeys(tf)
        start = 0
        messages = self._messages if self._first is None else _chain(self._first, self._messages)
        for schema, channel, message in messages:
            if channel.message_encoding == "json":
                row = orjson.loads(message.data)
                if self.log.origin_ns < 0:
                    self.log.origin_ns = message.log_time - round(row["t"] * 1e9)
                topic_rows = rows.setdefault(channel.topic, [])
                if channel.topic == "/mip/state" and len(topic_rows) == samples:  # all messages before it are in
                    yield self._piece(rows, tf, held, samples, start)
                    start += samples
                topic_rows.append(row)
            elif schema is not None and schema.name == "foxglove.FrameTransform":
                m = _decode_frame(protobuf_class(schema.name, schema.data).FromString(message.data))
                tf.setdefault(m[0], []).append(m[1:])
        n = min((len(r) for r in rows.values()), default=0)
        if n:
            yield self._piece(rows, tf, held, n, start)

    def _piece(self, rows: dict[str, list[dict]], tf: dict[str, list[tuple]], held: dict[str, tuple | None],
               n: int, start: int) -> Trajectory:
        """The first ``n`` rows of every topic (removed from ``rows``) as one piece."""
        take = {topic: r[:n] for topic, r in rows.items()}
        for r in rows.values():
            del r[:n]
        control = take.get("/mip/control", [])
        names = tuple(k for k in (control[0] if control else {}) if k not in ("t", *TORQUE_NAMES, *COMMAND_NAMES))
        log = self.log
        traj = Trajectory.allocate(n, self.model.nq, names, model=self.model, seed=log.seed, start=start,
                                   params=MipParams(**log.params) if "params" in log.metadata else NOMINAL,
                                   controller=log.scenario.get("controller", {}).get("name", ""))
        traj.n = n
        traj.t[:] = [r["t"] for r in take["/mip/state"]]
        for topic, field in (("/mip/state", "state"), ("/mip/reference", "reference"),
                             ("/mip/disturbance", "disturbance")):
            if topic in take:
                getattr(traj, field)[:] = _table(take[topic], JSON_TOPICS[topic])
        traj.measured[:] = traj.state
        if control:
            traj.u[:] = _table(control, TORQUE_NAMES)
            traj.u_cmd[:] = _table(control, COMMAND_NAMES)
            traj.signals[:] = _table(control, names)
        if start == 0 and len(tf["chassis"]) > 1 and n > 1:  # how many samples apart the poses are
            step = (tf["chassis"][1][0] - tf["chassis"][0][0]) * 1e-9
            self.pose_every = max(1, round(step / (traj.t[1] - traj.t[0])))
        self._poses(traj, tf, held)
        return traj

    def _poses(self, traj: Trajectory, tf: dict[str, list[tuple]], held: dict[str, tuple | None]) -> None:
        """qpos of each sample from the last pose at or before it (the first pose before any)."""
        end_ns = self.log.origin_ns + round(float(traj.t[-1]) * 1e9) + 1
        for child in ("chassis", *WHEELS):
            entries = tf.get(child, [])
            cut = next((i for i, e in enumerate(entries) if e[0] > end_ns), len(entries))
            poses = ([held[child]] if held[child] is not None else []) + entries[:cut]
            del entries[:cut]
            if not poses:
                continue
            held[child] = poses[-1]
            t = np.array([(p[0] - self.log.origin_ns) * 1e-9 for p in poses])
            hold = np.clip(np.searchsorted(t, traj.t + 1e-9, side="right") - 1, 0, None)
            if child == "chassis":
                traj.qpos[:, 0:3] = np.array([p[1] for p in poses])[hold]
                traj.qpos[:, 3:7] = np.array([p[2] for p in poses])[hold][:, [3, 0, 1, 2]]
            else:
                q = np.array([p[2] for p in poses])[hold]
                traj.qpos[:, int(self.model.jnt_qposadr[self.model.joint(child).id])] = 2 * np.arctan2(q[:, 1], q[:, 3])


def _table(rows: list[dict], names: tuple[str, ...]) -> np.ndarray:
    """Rows of JSON objects as an (n, len(names)) array (null → NaN)."""
    return np.array([[r[k] for k in names] for r in rows], dtype=float).reshape(len(rows), len(names))


def _chain(first: tuple, rest: Iterator[tuple]) -> Iterator[tuple]:
    yield first
    yield from rest
