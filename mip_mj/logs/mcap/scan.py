"""An MCAP file read front to back, one chunk at a time (bounded memory).

:func:`scan` walks the records in file order and yields each chunk, decompressed, with
where its messages are (per channel: log times and record offsets, from the chunk's
Message Index records; a chunk without them, or holding its own Schema and Channel records
as foxglove-sdk writes them, is walked record by record). Schemas, channels, metadata and
attachments are collected into the :class:`Scan` as they come. A file cut short (a killed
writer) ends the walk at the last whole record with ``complete = False``; a whole chunk that
fails its CRC or decompression is corruption and raises :class:`McapError`.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Metadata, Schema
from mcap.records import Chunk as ChunkRecord
from mcap.writer import MCAP0_MAGIC

from mip_mj.logs.mcap.chunk import HEADER, INDEX_ENTRY, PREFIX, crc32

MAX_RECORD = 1 << 32  # bytes; a longer record length is a corrupt file, not a reason to allocate


@dataclass
class ChunkView:
    """One decompressed chunk: ``data`` its records, and per channel id the (log times, record
    offsets into ``data``) of its messages."""

    data: np.ndarray  # uint8
    messages: dict[int, tuple[np.ndarray, np.ndarray]]

    def lengths(self, offsets: np.ndarray) -> np.ndarray:
        """The record lengths (after opcode and length) of the records at ``offsets``."""
        raw = self.data[(offsets + 1)[:, None] + np.arange(8)]
        return np.ascontiguousarray(raw).view("<u8").reshape(-1).astype(np.int64)


@dataclass
class Scan:
    """What the walk has met so far."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False  # reached the Data End record


def _records(f: IO[bytes]) -> Iterator[tuple[int, bytes]]:
    """(opcode, content) of every whole record after the magic; stops at a cut."""
    magic = f.read(len(MCAP0_MAGIC))
    if magic != MCAP0_MAGIC:
        raise McapError(f"not an MCAP file (magic {magic[:8]!r})")
    while True:
        head = f.read(PREFIX)
        if len(head) < PREFIX:
            return
        opcode, length = struct.unpack("<BQ", head)
        if length > MAX_RECORD:
            raise McapError(f"record length {length} at offset {f.tell() - PREFIX}: corrupt file")
        body = f.read(length)
        if len(body) < length:
            return
        yield opcode, body


def _decompress(rec: ChunkRecord) -> bytes:
    try:
        if rec.compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(rec.data, max_output_size=rec.uncompressed_size)
        elif rec.compression == "lz4":
            data = lz4.frame.decompress(rec.data)
        elif rec.compression == "":
            data = rec.data
        else:
            raise McapError(f"chunk compression {rec.compression!r} not supported")
    except (zstandard.ZstdError, RuntimeError) as e:  # lz4.frame raises RuntimeError
        raise McapError(f"corrupt chunk: {e}") from None
    if len(data) != rec.uncompressed_size or (rec.uncompressed_crc and crc32(data) != rec.uncompressed_crc):
        raise McapError("corrupt chunk: its size or CRC does not match")
    return data


def _walk(data: bytes, scan: Scan) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Every message of a chunk found record by record (registering its schemas and channels)."""
    found: dict[int, tuple[list[int], list[int]]] = {}
    pos = 0
    while pos + PREFIX <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        body = lambda: ReadDataStream(io.BytesIO(data[pos + PREFIX:pos + PREFIX + length]))  # noqa: B023, E731
        if opcode == Opcode.MESSAGE:
            channel, _seq, log_time = struct.unpack_from("<HIQ", data, pos + PREFIX)
            times, offsets = found.setdefault(channel, ([], []))
            times.append(log_time)
            offsets.append(pos)
        elif opcode == Opcode.SCHEMA:
            s = Schema.read(body())
            scan.schemas[s.id] = s
        elif opcode == Opcode.CHANNEL:
            c = Channel.read(body())
            scan.channels[c.id] = c
        pos += PREFIX + length
    return {c: (np.array(t, np.int64), np.array(o, np.int64)) for c, (t, o) in found.items()}


def _view(rec: ChunkRecord, indexes: list[bytes], scan: Scan) -> ChunkView:
    data = _decompress(rec)
    buf = np.frombuffer(data, np.uint8)
    messages = {}
    for body in indexes:
        channel, size = struct.unpack_from("<HI", body)
        entries = np.frombuffer(body, INDEX_ENTRY, count=size // INDEX_ENTRY.itemsize, offset=6)
        messages[channel] = (entries["log_time"].astype(np.int64), entries["offset"].astype(np.int64))
    offsets = np.concatenate([o for _t, o in messages.values()]) if messages else np.zeros(0, np.int64)
    if not messages or set(messages) - set(scan.channels) or (offsets + HEADER.itemsize > len(buf)).any() \
            or (buf[offsets] != Opcode.MESSAGE).any():
        messages = _walk(data, scan)  # no usable index, or channels defined inside the chunk
    return ChunkView(buf, messages)


def scan(f: IO[bytes], into: Scan) -> Iterator[ChunkView]:
    """Yield every chunk of ``f`` (at its start) in file order, filling ``into`` as records come."""
    pending: tuple[ChunkRecord, list[bytes]] | None = None
    for opcode, body in _records(f):
        if opcode == Opcode.MESSAGE_INDEX and pending is not None:
            pending[1].append(body)
            continue
        if pending is not None:  # the chunk's message indexes are complete
            yield _view(*pending, into)
            pending = None
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.CHUNK:
            pending = (ChunkRecord.read(stream), [])
        elif opcode == Opcode.SCHEMA:
            s = Schema.read(stream)
            into.schemas[s.id] = s
        elif opcode == Opcode.CHANNEL:
            c = Channel.read(stream)
            into.channels[c.id] = c
        elif opcode == Opcode.METADATA:
            m = Metadata.read(stream)
            into.metadata[m.name] = m.metadata
        elif opcode == Opcode.ATTACHMENT:
            a = Attachment.read(stream)
            into.attachments[a.name] = a.data
        elif opcode == Opcode.DATA_END:
            into.complete = True
            break
    if pending is not None:  # the last chunk of a cut file: its indexes may be cut too, so walk it
        yield _view(pending[0], pending[1] if into.complete else [], into)
