"""One MCAP chunk built with numpy from blocks of messages (https://mcap.dev/spec).

A :class:`Batch` is n messages of one channel as rows of payload bytes; :func:`build`
turns the batches of one chunk into the chunk's records (every Message record back to
back, in log-time order), compresses them, and gives the Message Index record of every
channel (log time, offset in the uncompressed records) — the spec's layout, without a
Python call per message.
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
ZSTD_LEVEL = 1  # level 3: files 2 % smaller for 1.3-2x the compression time (measured here, README)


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


def _offsets(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


def build(head: list[Batch], rows: list[Batch], extra: list[Batch], compressor: zstandard.ZstdCompressor) -> Chunk:
    """The chunk holding, in log-time order: the ``head`` messages (at or before the first
    sample), then per sample the ``rows`` batches' message (fixed-length, one per sample, all at
    the same times, in the order given) followed, at samples that have them, by the ``extra``
    batches' messages (all at the same times, a subset of the samples' times).

    The bytes are laid out by slicing whole blocks (rows between two extra times, then the
    extra messages of that time), never message by message in Python.
    """
    times = rows[0].log_time.astype(np.int64)
    n = len(times)
    row_parts = [b.records() for b in rows]
    row_size = int(sum(p[1][0] for p in row_parts))
    sample = np.hstack([p[0].reshape(n, -1) for p in row_parts])  # (n, row_size): each sample's messages
    head_parts = [b.records() for b in head]
    head_bytes = b"".join(p[0].data for p in head_parts)
    pieces, extra_bytes, at = [head_bytes], np.zeros(0, np.int64), np.zeros(0, np.int64)
    if extra:
        at = np.searchsorted(times, extra[0].log_time)  # the sample each extra time belongs to
        assert (times[at] == extra[0].log_time).all(), "extra messages off the samples' times"
        parts = [b.records() for b in extra]
        flat = _interleave([p[1] for p in parts], [p[0] for p in parts])
        extra_bytes = np.sum([p[1] for p in parts], axis=0)  # bytes of each time's block
        ends = np.cumsum(extra_bytes)
        for k, i in enumerate(at.tolist()):  # rows up to sample i, then the extra messages of that time
            lo = 0 if k == 0 else int(at[k - 1]) + 1
            pieces += [sample[lo:i + 1].data, flat[ends[k] - extra_bytes[k]:ends[k]].data]
        pieces.append(sample[at[-1] + 1:].data)
    else:
        pieces.append(sample.data)
    records = b"".join(pieces)
    all_times = np.concatenate([b.log_time for b in (*head, *rows, *extra)]).astype(np.int64)
    chunk = Chunk(data=compressor.compress(records), uncompressed_size=len(records),
                  uncompressed_crc=zlib.crc32(records), start_time=int(all_times.min()), end_time=int(all_times.max()))
    # where each message landed: after the head, its sample's rows, and every extra block before it
    extra_before = np.concatenate([[0], np.cumsum(extra_bytes)])[np.searchsorted(at, np.arange(n), side="left")]
    row_start = len(head_bytes) + np.arange(n) * row_size + extra_before
    pos = 0
    for b, (_data, lengths) in zip(head, head_parts, strict=True):
        _add(chunk, b.channel_id, b.log_time, pos + _offsets(lengths))
        pos += int(lengths.sum())
    col = 0
    for b, (_data, lengths) in zip(rows, row_parts, strict=True):
        _add(chunk, b.channel_id, times, row_start + col)
        col += int(lengths[0])
    if extra:
        block_start = len(head_bytes) + (at + 1) * row_size + np.concatenate([[0], np.cumsum(extra_bytes)[:-1]])
        within = np.zeros(len(at), np.int64)
        for b, (_data, lengths) in zip(extra, parts, strict=True):
            _add(chunk, b.channel_id, b.log_time, block_start + within)
            within += lengths
    return chunk


def _interleave(lengths: list[np.ndarray], flats: list[np.ndarray]) -> np.ndarray:
    """Messages of several batches at the same times, time by time: batch 0's message of time
    k, batch 1's, ... (each ``flats[j]`` the batch's messages back to back)."""
    m = len(lengths[0])
    width = max(int(lg.max()) for lg in lengths)
    grid = np.zeros((m, len(flats), width), np.uint8)
    used = np.arange(width) < np.stack(lengths, axis=1)[:, :, None]
    for j, flat in enumerate(flats):
        grid[:, j][used[:, j]] = flat
    return grid[used]


def _add(chunk: Chunk, channel_id: int, log_time: np.ndarray, offset: np.ndarray) -> None:
    """Index messages of ``channel_id`` (several batches of one channel are merged, time-ordered)."""
    if channel_id in chunk.message_indexes:
        old = np.frombuffer(chunk.message_indexes[channel_id], INDEX_ENTRY, offset=PREFIX + 6)
        log_time = np.concatenate([old["log_time"], log_time])
        offset = np.concatenate([old["offset"], offset])
        order = np.lexsort((offset, log_time))
        log_time, offset = log_time[order], offset[order]
    chunk.message_indexes[channel_id] = message_index(channel_id, log_time, offset)
    chunk.counts[channel_id] = len(log_time)
