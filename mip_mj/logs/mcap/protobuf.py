"""Flat protobuf messages of doubles, encoded and decoded in bulk with numpy.

A numeric channel (``/mip/state`` ...) is one protobuf message type whose fields are all
``double`` (wire type 1, fixed64): field k (1-based) is its key ``(k << 3) | 1`` as a varint
(1 byte up to field 15, 2 bytes up to 2047) and 8 little-endian bytes. Every field is always
written (also 0.0, which a canonical proto3 encoder would leave out: decoders read both the
same), so every message of a channel has the same length and byte layout, and a block of n
messages is one packed numpy record array. :class:`FlatLayout` holds that layout; the
schema is a ``FileDescriptorSet`` (what Foxglove and ``google.protobuf`` decode with).

Protobuf carries no units: each field's unit and description go into the descriptor's
``SourceCodeInfo`` as the field's comment (kept by protobuf tooling) and into the log's
``units`` metadata record (what Foxglove's metadata panel shows). The field names stay the
column names (``x``, ``phi``, ``T1`` ...), so message paths such as ``/mip/state.phi`` of the
shipped Foxglove layout keep working.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from google.protobuf import descriptor_pb2

FIXED64 = 1  # protobuf wire type of a double


def varint(value: int) -> bytes:
    """The protobuf varint of a non-negative integer."""
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def field_key(number: int, wire_type: int = FIXED64) -> bytes:
    """The key (tag) bytes of field ``number``."""
    return varint(number << 3 | wire_type)


def proto_name(name: str) -> str:
    """A column name as a protobuf field identifier (plug-in signals may hold other characters;
    the column name itself is kept as the field's ``json_name``)."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII)
    return ident if ident[:1].isalpha() else "f_" + ident


def descriptor_set(full_name: str, names: tuple[str, ...], comments: tuple[str, ...]) -> bytes:
    """The serialized ``FileDescriptorSet`` of message ``full_name`` (``package.Message``):
    one ``double`` field per name, numbered from 1, each commented with ``comments[i]``."""
    package, _, message = full_name.rpartition(".")
    fd = descriptor_pb2.FileDescriptorProto(name=f"{full_name.replace('.', '/')}.proto", package=package,
                                            syntax="proto3")
    msg = fd.message_type.add(name=message)
    taken: set[str] = set()
    for i, (name, comment) in enumerate(zip(names, comments, strict=True)):
        ident = proto_name(name)
        while ident in taken:  # two names that differ only in the replaced characters
            ident += "_"
        taken.add(ident)
        msg.field.add(name=ident, number=i + 1, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                      label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL, json_name=name)
        # path: FileDescriptorProto.message_type (4) [0] .field (2) [i]
        fd.source_code_info.location.add(path=[4, 0, 2, i], span=[0, 0, 0], leading_comments=f" {comment}\n")
    return descriptor_pb2.FileDescriptorSet(file=[fd]).SerializeToString(deterministic=True)


def descriptor_fields(full_name: str, data: bytes) -> tuple[str, ...] | None:
    """The column names (``json_name``) of a flat all-double message in order of field number,
    or None when the schema's message is not one (then decode message by message)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    package, _, message = full_name.rpartition(".")
    for fd in fds.file:
        for msg in fd.message_type if fd.package == package else ():
            if msg.name != message:
                continue
            fields = sorted(msg.field, key=lambda f: f.number)
            if any(f.type != f.TYPE_DOUBLE or f.label == f.LABEL_REPEATED for f in fields) or \
                    [f.number for f in fields] != list(range(1, len(fields) + 1)):
                return None
            return tuple(f.json_name or f.name for f in fields)
    return None


@dataclass(frozen=True)
class FlatLayout:
    """Byte layout of a flat all-double message with fields 1..k (see the module docstring):
    runs of fields whose keys have the same length (1 byte: fields 1–15, 2 bytes: 16–2047,
    ...), each run a block of (key, 8 bytes) pairs, encoded and decoded as one array."""

    names: tuple[str, ...]

    @cached_property
    def keys(self) -> tuple[bytes, ...]:
        return tuple(field_key(i + 1) for i in range(len(self.names)))

    @cached_property
    def runs(self) -> tuple[tuple[int, int, int, np.ndarray], ...]:
        """(first field index, end, byte offset in the message, keys (fields, key length)) per run."""
        out, start, offset = [], 0, 0
        for i in range(1, len(self.keys) + 1):
            if i == len(self.keys) or len(self.keys[i]) != len(self.keys[start]):
                keys = np.frombuffer(b"".join(self.keys[start:i]), np.uint8).reshape(i - start, -1)
                out.append((start, i, offset, keys))
                offset += (i - start) * (keys.shape[1] + 8)
                start = i
        return tuple(out)

    @cached_property
    def size(self) -> int:
        """Bytes of one message."""
        return sum(len(k) + 8 for k in self.keys)

    @cached_property
    def value_at(self) -> np.ndarray:
        """Byte offset of each field's 8 bytes in a message (k,)."""
        return np.concatenate([offset + np.arange(b - a) * (keys.shape[1] + 8) + keys.shape[1]
                               for a, b, offset, keys in self.runs]).astype(np.int64)

    def _blocks(self, rows: np.ndarray):
        for a, b, offset, keys in self.runs:
            width = keys.shape[1] + 8
            yield a, b, keys, rows[:, offset:offset + (b - a) * width].reshape(len(rows), b - a, width)

    def encode(self, values: np.ndarray) -> np.ndarray:
        """n messages of ``values`` (n, k) as an (n, size) uint8 array, one message per row."""
        n = len(values)
        rows = np.empty((n, self.size), np.uint8)
        for a, b, keys, block in self._blocks(rows):
            block[:, :, :keys.shape[1]] = keys
            block[:, :, keys.shape[1]:] = np.ascontiguousarray(values[:, a:b], "<f8").view(np.uint8).reshape(
                n, b - a, 8)
        return rows

    def decode(self, rows: np.ndarray) -> np.ndarray | None:
        """The (n, k) values of messages ``rows`` (n, size) uint8, or None unless every row has
        exactly this layout's keys (another encoder's bytes: decode those one by one)."""
        out = np.empty((len(rows), len(self.names)))
        for a, b, keys, block in self._blocks(rows):
            if not (block[:, :, :keys.shape[1]] == keys).all():
                return None
            out[:, a:b] = np.ascontiguousarray(block[:, :, keys.shape[1]:]).view("<f8").reshape(len(rows), b - a)
        return out
