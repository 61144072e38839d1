"""One MCAP chunk built with numpy from blocks of messages (https://mcap.dev/spec).

A :class:`Batch` is n messages of one channel as rows of payload bytes; :func:`build`
turns the batches of one chunk into the chunk's records (every Message record back to
back, in log-time order; batches given first come first among equal times), compresses
them, and gives the Message Index record of every channel (log time, offset in the
uncompressed records) — the spec's layout, without a Python call per message.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np
import zstandard
from mcap.opcode import Opcode

#: a Message record's fixed part: opcode, record length, then the Message fields (packed)
HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                   ("log_time", "<u8"), ("publish_time", "<u8")])
PREFIX = 9  # opcode + record length, before every record's content
INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
COMPRESSION = "zstd"
ZSTD_LEVEL = 1  # level 3 makes files ~10 % smaller and costs ~2x the compression time (measured here)


@dataclass
class Batch:
    """n messages of channel ``channel_id``: ``rows`` (n, w) payload bytes, of which only
    ``mask`` (n, w) is used when given (variable-length messages)."""

    channel_id: int
    log_time: np.ndarray  # (n,) int ns
    sequence: np.ndarray  # (n,) the channel's message counter
    rows: np.ndarray  # (n, w) uint8
    mask: np.ndarray | None = None

    def records(self) -> tuple[np.ndarray, np.ndarray]:
        """Every message as a Message record: (their bytes back to back, each one's length)."""
        n, width = self.rows.shape
        payload = np.full(n, width, np.int64) if self.mask is None else self.mask.sum(axis=1)
        head = np.empty(n, HEADER)
        head["opcode"] = Opcode.MESSAGE
        head["length"] = HEADER.itemsize - PREFIX + payload
        head["channel_id"] = self.channel_id
        head["sequence"] = self.sequence
        head["log_time"] = self.log_time
        head["publish_time"] = self.log_time
        full = np.hstack([head.view(np.uint8).reshape(n, HEADER.itemsize), self.rows])
        if self.mask is None:
            return full.reshape(-1), payload + HEADER.itemsize
        return full[np.hstack([np.ones((n, HEADER.itemsize), bool), self.mask])], payload + HEADER.itemsize


@dataclass
class Chunk:
    """A chunk ready to write: its compressed records and what its indexes need."""

    data: bytes  # compressed records
    uncompressed_size: int
    uncompressed_crc: int
    start_time: int  # ns, first and last log time
    end_time: int
    message_indexes: dict[int, bytes] = field(default_factory=dict)  # channel id → its Message Index record
    counts: dict[int, int] = field(default_factory=dict)  # channel id → messages

    def record(self) -> bytes:
        """The Chunk record (opcode, length, fields, compressed records)."""
        body = (np.array([self.start_time, self.end_time, self.uncompressed_size], "<u8").tobytes()
                + np.array([self.uncompressed_crc, len(COMPRESSION)], "<u4").tobytes() + COMPRESSION.encode()
                + np.array([len(self.data)], "<u8").tobytes())
        return bytes([Opcode.CHUNK]) + np.array([len(body) + len(self.data)], "<u8").tobytes() + body + self.data


def message_index(channel_id: int, log_time: np.ndarray, offset: np.ndarray) -> bytes:
    """The Message Index record of one channel of a chunk."""
    entries = np.empty(len(log_time), INDEX_ENTRY)
    entries["log_time"], entries["offset"] = log_time, offset
    body = np.array([channel_id], "<u2").tobytes() + np.array([entries.nbytes], "<u4").tobytes() + entries.tobytes()
    return bytes([Opcode.MESSAGE_INDEX]) + np.array([len(body)], "<u8").tobytes() + body


def build(batches: list[Batch], compressor: zstandard.ZstdCompressor) -> Chunk:
    """The chunk holding every message of ``batches`` (at least one message)."""
    parts = [b.records() for b in batches]
    flat = np.concatenate([p[0] for p in parts])
    lengths = np.concatenate([p[1] for p in parts])
    times = np.concatenate([b.log_time for b in batches]).astype(np.int64)
    channels = np.concatenate([np.full(len(b.log_time), b.channel_id) for b in batches])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    order = np.argsort(times, kind="stable")  # time order; ties keep the batches' order
    length = lengths[order]
    out_start = np.concatenate([[0], np.cumsum(length)[:-1]])
    # every output byte's source: the record's start there, shifted to its start in flat
    source = np.repeat(starts[order] - out_start, length) + np.arange(int(length.sum()))
    records = flat[source].tobytes()
    chunk = Chunk(data=compressor.compress(records), uncompressed_size=len(records),
                  uncompressed_crc=zlib.crc32(records), start_time=int(times.min()), end_time=int(times.max()))
    ch_sorted = channels[order]
    for b in batches:
        mine = ch_sorted == b.channel_id
        if b.channel_id not in chunk.message_indexes:
            chunk.message_indexes[b.channel_id] = message_index(b.channel_id, times[order][mine], out_start[mine])
            chunk.counts[b.channel_id] = int(mine.sum())
    return chunk
