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
    """Byte layout of a flat all-double message with fields 1..k (see the module docstring)."""

    names: tuple[str, ...]

    @cached_property
    def keys(self) -> tuple[bytes, ...]:
        return tuple(field_key(i + 1) for i in range(len(self.names)))

    @cached_property
    def dtype(self) -> np.dtype:
        """A packed record: for field i, ``k{i}`` its key bytes and ``v{i}`` the double."""
        parts = []
        for i, key in enumerate(self.keys):
            parts += [(f"k{i}", np.uint8, (len(key),)), (f"v{i}", "<f8")]
        return np.dtype(parts)

    @cached_property
    def size(self) -> int:
        return self.dtype.itemsize

    @cached_property
    def _key_arrays(self) -> tuple[np.ndarray, ...]:
        return tuple(np.frombuffer(k, np.uint8) for k in self.keys)

    def fill(self, records: np.ndarray, values: np.ndarray) -> None:
        """Write ``values`` (n, k) into the structured ``records`` (n,) of :attr:`dtype`."""
        for i, key in enumerate(self._key_arrays):
            records[f"k{i}"] = key
            records[f"v{i}"] = values[:, i]

    def encode(self, values: np.ndarray) -> np.ndarray:
        """n messages of ``values`` (n, k) as an (n, size) uint8 array, one message per row."""
        records = np.empty(len(values), self.dtype)
        self.fill(records, values)
        return records.view(np.uint8).reshape(len(values), self.size)

    def decode(self, rows: np.ndarray) -> np.ndarray | None:
        """The (n, k) values of messages ``rows`` (n, size) uint8, or None unless every row has
        exactly this layout's keys (another encoder's bytes: decode those one by one)."""
        records = np.ascontiguousarray(rows).view(self.dtype).reshape(len(rows))
        for i, key in enumerate(self._key_arrays):
            if (records[f"k{i}"] != key).any():
                return None
        out = np.empty((len(rows), len(self.names)))
        for i in range(len(self.names)):
            out[:, i] = records[f"v{i}"]
        return out
