"""One chunk's messages decoded into arrays, per topic.

Fast path (what :mod:`mip_mj.logs.mcap.writer` writes): a channel whose schema is a flat
all-double protobuf message, and whose records all have the fixed length and keys of
:class:`~mip_mj.logs.mcap.protobuf.FlatLayout`, is one numpy view; ``/tf`` is decoded in
bulk by :mod:`mip_mj.logs.mcap.tf`. Anything else is decoded message by message: protobuf
with the class built from the schema's ``FileDescriptorSet``, JSON (logs written before the
protobuf channels) with ``json.loads``.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from mcap.records import Channel, Schema

from mip_mj.logs.mcap import tf as mcap_tf
from mip_mj.logs.mcap.chunk import HEADER, PREFIX
from mip_mj.logs.mcap.protobuf import FlatLayout, descriptor_fields
from mip_mj.logs.mcap.scan import ChunkView

FRAME, SCENE = "foxglove.FrameTransform", "foxglove.SceneUpdate"


@dataclass
class Decoded:
    """The messages of one chunk (or of a whole log, concatenated)."""

    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # topic → column → (n,)
    tf: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # child → stamp_ns, translation, quaternion
    scene: list[tuple[int, Any]] = field(default_factory=list)  # (log time ns, foxglove.SceneUpdate)
    first_json: tuple[int, float] | None = None  # (log time ns, t) of a JSON message: an old log's origin


@functools.cache
def protobuf_class(name: str, descriptor: bytes) -> type:
    """The protobuf message class ``name`` built from a schema record's FileDescriptorSet
    (what Foxglove decodes the channel with)."""
    from google.protobuf import descriptor_pool, message_factory
    from google.protobuf.descriptor_pb2 import FileDescriptorSet

    pool = descriptor_pool.DescriptorPool()
    for fd in FileDescriptorSet.FromString(descriptor).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


@functools.cache
def _flat(name: str, descriptor: bytes) -> FlatLayout | None:
    names = descriptor_fields(name, descriptor)
    return FlatLayout(names) if names else None


def _payloads(view: ChunkView, offsets: np.ndarray) -> list[bytes]:
    lengths = view.lengths(offsets)
    data = view.data
    return [data[o + HEADER.itemsize:o + PREFIX + n].tobytes() for o, n in zip(offsets, lengths, strict=True)]


def _numeric(view: ChunkView, offsets: np.ndarray, schema: Schema) -> dict[str, np.ndarray]:
    layout = _flat(schema.name, schema.data)
    if layout is not None and (view.lengths(offsets) == HEADER.itemsize - PREFIX + layout.size).all():
        values = layout.decode(view.data[(offsets + HEADER.itemsize)[:, None] + np.arange(layout.size)])
        if values is not None:
            return {n: values[:, i] for i, n in enumerate(layout.names)}
    cls = protobuf_class(schema.name, schema.data)
    fields = cls.DESCRIPTOR.fields
    rows = [cls.FromString(p) for p in _payloads(view, offsets)]
    return {f.json_name or f.name: np.array([getattr(m, f.name) for m in rows], float) for f in fields}


def _json(view: ChunkView, offsets: np.ndarray) -> dict[str, np.ndarray]:
    rows = [json.loads(p) for p in _payloads(view, offsets)]
    if not rows:
        return {}
    return {k: np.array([np.nan if r[k] is None else r[k] for r in rows], float) for k in rows[0]}


def _frames(view: ChunkView, offsets: np.ndarray, schema: Schema) -> dict[str, np.ndarray]:
    start = offsets + HEADER.itemsize
    try:
        bulk = mcap_tf.decode(view.data, start, offsets + PREFIX + view.lengths(offsets))
    except IndexError:  # a length byte pointing past the message: not this layout
        bulk = None
    if bulk is not None:
        return bulk
    cls = protobuf_class(schema.name, schema.data)
    ms = [cls.FromString(p) for p in _payloads(view, offsets)]
    return {"child": np.array([m.child_frame_id for m in ms], object),
            "stamp_ns": np.array([m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos for m in ms], np.int64),
            "translation": np.array([(m.translation.x, m.translation.y, m.translation.z) for m in ms]).reshape(-1, 3),
            "quaternion": np.array([(m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w)
                                    for m in ms]).reshape(-1, 4)}


def decode(view: ChunkView, schemas: dict[int, Schema], channels: dict[int, Channel]) -> Decoded:
    """Every message of ``view`` on the channels this project writes (others are left out)."""
    out = Decoded()
    for cid, (times, offsets) in view.messages.items():
        ch = channels[cid]
        schema = schemas.get(ch.schema_id)
        order = np.argsort(times, kind="stable")  # log-time order within the chunk
        times, offsets = times[order], offsets[order]
        if ch.message_encoding == "json":
            out.topics[ch.topic] = _json(view, offsets)
            if len(offsets) and "t" in out.topics[ch.topic]:
                out.first_json = (int(times[0]), float(out.topics[ch.topic]["t"][0]))
        elif ch.message_encoding != "protobuf" or schema is None:
            continue
        elif schema.name == FRAME:
            tf = _frames(view, offsets, schema)
            for child in dict.fromkeys(tf["child"]):
                mine = tf["child"] == child
                out.tf[child] = {k: v[mine] for k, v in tf.items() if k != "child"}
        elif schema.name == SCENE:
            cls = protobuf_class(schema.name, schema.data)
            out.scene += [(int(t), cls.FromString(p)) for t, p in zip(times, _payloads(view, offsets), strict=True)]
        else:
            out.topics[ch.topic] = _numeric(view, offsets, schema)
    return out


def concatenate(parts: list[Decoded]) -> Decoded:
    """The chunks' messages as one (a topic or frame missing from a chunk is skipped there)."""
    out = Decoded(first_json=next((p.first_json for p in parts if p.first_json), None))
    for attr in ("topics", "tf"):
        keys = dict.fromkeys(k for p in parts for k in getattr(p, attr))
        for key in keys:
            pieces = [getattr(p, attr)[key] for p in parts if key in getattr(p, attr)]
            getattr(out, attr)[key] = {c: np.concatenate([q[c] for q in pieces if c in q]) for c in pieces[0]}
    out.scene = [s for p in parts for s in p.scene]
    return out
