"""One MCAP chunk of a log sink's messages (https://mcap.dev/spec).

A :class:`ChunkLayout` holds what is fixed for a sink (its numeric channels' record
template, its /tf frames); :meth:`ChunkLayout.build` lays one chunk's records out (every
Message record back to back, in log-time order) with
:func:`mip_mj.logs.mcap.layout.lay_out` and gives the Message Index record
of every channel (log time, offset in the uncompressed records) — the spec's layout,
without a Python call per message.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import lz4.frame
import numpy as np
import zstandard
from mcap.opcode import Opcode
from zlib_ng.zlib_ng import crc32  # the stdlib zlib's values, ~10x as fast here (README, "Performance")

from mip_mj.logs.mcap import layout as mcap_layout
from mip_mj.logs.mcap import tf as mcap_tf
from mip_mj.logs.mcap.protobuf import FlatLayout

#: a Message record's fixed part: opcode, record length, then the Message fields (packed)
HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                   ("log_time", "<u8"), ("publish_time", "<u8")])
PREFIX = 9  # opcode + record length, before every record's content
INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
ZSTD_LEVEL = 1  # level 3: files 2 % smaller for 1.3-2x the compression time (measured here, README)
#: The chunk compressions a sink writes (``logging.mcap_compression``); the default, lz4,
#: compresses a simulated second's 479 kB of records in 0.35 ms to 184 kB, zstd level 1 in
#: 1.0 ms to 149 kB (measured here; README, "Performance").
COMPRESSIONS = ("lz4", "zstd")


class Compressor:
    """One sink's chunk compressor: ``name`` as the MCAP Chunk record states it."""

    def __init__(self, name: str) -> None:
        if name not in COMPRESSIONS:
            raise ValueError(f"MCAP chunk compression {name!r} is not one of {COMPRESSIONS}")
        self.name = name
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL) if name == "zstd" else None

    def compress(self, data: memoryview) -> bytes:
        """The compressed bytes."""
        return self._zstd.compress(data) if self._zstd is not None else lz4.frame.compress(data)


@dataclass
class Chunk:
    """A chunk laid out (:meth:`ChunkLayout.build`), then compressed (:meth:`compress`) and
    written."""

    records: np.ndarray  # the uncompressed records (uint8)
    start_time: int  # ns, first and last log time
    end_time: int
    message_indexes: dict[int, bytes] = field(default_factory=dict)  # channel id → its Message Index record
    counts: dict[int, int] = field(default_factory=dict)  # channel id → messages
    data: bytes = b""  # compressed records (:meth:`compress`)
    uncompressed_crc: int = 0
    compression: str = ""  # as the Chunk record states it

    @property
    def uncompressed_size(self) -> int:
        return len(self.records)

    def compress(self, compressor: Compressor) -> Chunk:
        """Compress the records and take their CRC-32."""
        self.data, self.uncompressed_crc = compressor.compress(self.records.data), crc32(self.records.data)
        self.compression = compressor.name
        return self

    def record(self) -> bytes:
        """The Chunk record (opcode, length, fields, compressed records)."""
        body = (np.array([self.start_time, self.end_time, self.uncompressed_size], "<u8").tobytes()
                + np.array([self.uncompressed_crc, len(self.compression)], "<u4").tobytes() + self.compression.encode()
                + np.array([len(self.data)], "<u8").tobytes())
        return bytes([Opcode.CHUNK]) + np.array([len(body) + len(self.data)], "<u8").tobytes() + body + self.data


def message_index(channel_id: int, log_time: np.ndarray, offset: np.ndarray) -> bytes:
    """The Message Index record of one channel of a chunk."""
    entries = np.empty(len(log_time), INDEX_ENTRY)
    entries["log_time"], entries["offset"] = log_time, offset
    body = np.array([channel_id], "<u2").tobytes() + np.array([entries.nbytes], "<u4").tobytes() + entries.tobytes()
    return bytes([Opcode.MESSAGE_INDEX]) + np.array([len(body)], "<u8").tobytes() + body


class ChunkLayout:
    """How one sink's chunks are laid out: its numeric channels (id, :class:`FlatLayout`) as
    the template of one sample's records, and the ``/tf`` channel's frames (parent, child)."""

    def __init__(self, numeric: list[tuple[int, FlatLayout]], tf_channel: int, frames: list[tuple[str, str]]) -> None:
        self.channels = [cid for cid, _ in numeric]
        parts, value_at, channel_at, pos = [], [], [], 0
        for cid, layout in numeric:
            parts.append(message_record(cid, 0, 0, layout.encode(np.zeros((1, len(layout.names))))[0].tobytes()))
            channel_at.append(pos)
            value_at.append(pos + HEADER.itemsize + layout.value_at)
            pos += HEADER.itemsize + layout.size
        self.row, self.channel_at = np.frombuffer(b"".join(parts), np.uint8), np.array(channel_at, np.int64)
        self.sample = mcap_layout.sample_dtype(len(self.row), self.channel_at, np.concatenate(value_at))
        self.tf_channel = tf_channel
        self.tails, self.tail_len, self.tail_value_at = mcap_tf.tails(frames)

    def build(self, head: bytes, head_channel: int, head_time: int, ns: np.ndarray, seq: np.ndarray,
              values: np.ndarray, pose_at: np.ndarray, tf_seq0: int, tf_values: np.ndarray) -> Chunk:
        """The chunk of: ``head`` (one Message record of ``head_channel`` at ``head_time`` ns, at
        or before ``ns[0]``), then per sample (log time ``ns`` (n,) int ns, sequence ``seq``) the
        numeric channels' messages of ``values`` (n, every channel's fields in order), then at
        samples ``pose_at`` the /tf messages of ``tf_values`` (poses, frames, 7: translation m,
        rotation x, y, z, w), their sequence numbers from ``tf_seq0``. Not compressed yet
        (:meth:`Chunk.compress`)."""
        records, row_at, tf_at = mcap_layout.lay_out(
            np.frombuffer(head, np.uint8), self.row, self.sample, self.channel_at, values, ns, seq, pose_at,
            self.tf_channel, tf_seq0, self.tails, self.tail_len, self.tail_value_at, tf_values)
        chunk = Chunk(records, start_time=min(head_time, int(ns[0])), end_time=max(head_time, int(ns[-1])))
        _add(chunk, head_channel, np.array([head_time]), np.zeros(1, np.int64))
        for c, cid in enumerate(self.channels):
            _add(chunk, cid, ns, row_at[:, c])
        if len(pose_at):
            _add(chunk, self.tf_channel, np.repeat(ns[pose_at], len(self.tail_len)), tf_at)
        return chunk


def message_record(channel_id: int, sequence: int, log_time: int, payload: bytes) -> bytes:
    """One Message record (log and publish time the same)."""
    head = np.zeros(1, HEADER)
    head["opcode"], head["channel_id"] = Opcode.MESSAGE, channel_id
    head["length"] = HEADER.itemsize - PREFIX + len(payload)
    head["sequence"], head["log_time"], head["publish_time"] = sequence, log_time, log_time
    return head.tobytes() + payload


def _add(chunk: Chunk, channel_id: int, log_time: np.ndarray, offset: np.ndarray) -> None:
    """Index the messages of ``channel_id`` (in file order, which is log-time order)."""
    chunk.message_indexes[channel_id] = message_index(channel_id, log_time, offset)
    chunk.counts[channel_id] = len(log_time)
