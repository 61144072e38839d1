"""The numpy chunk layout of issue 13 (``mip_mj/logs/mcap/chunk.py`` before the compiled
:mod:`mip_mj.logs.mcap.layout`), kept as the reference the layout is tested
against byte for byte (tests/test_mcap_layout.py). One change: merging index entries of
one channel kept the log times in int64 (main concatenated uint64 with int64, which numpy
makes float64: /tf index times off by up to 128 ns at today's epoch)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mcap.opcode import Opcode

from mip_mj.logs.foxglove_scene import scene_update
from mip_mj.logs.mcap import tf as mcap_tf
from mip_mj.logs.mcap.chunk import HEADER, INDEX_ENTRY, PREFIX, Chunk, message_index
from mip_mj.logs.mcap.writer import McapSink, frames
from mip_mj.sim.trajectory import Trajectory


@dataclass
class Batch:
    """n messages of channel ``channel_id``: ``rows`` (n, w) payload bytes, of which only
    ``mask`` (n, w) is used when given (variable-length messages)."""

    channel_id: int
    log_time: np.ndarray
    sequence: np.ndarray
    rows: np.ndarray
    mask: np.ndarray | None = None

    def records(self) -> tuple[np.ndarray, np.ndarray]:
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


def _offsets(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


def build(head: list[Batch], rows: list[Batch], extra: list[Batch], compressor) -> Chunk:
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
    chunk = Chunk(np.frombuffer(records, np.uint8), start_time=int(all_times.min()), end_time=int(all_times.max()))
    chunk.compress(compressor)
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
        log_time = np.concatenate([old["log_time"].astype(np.int64), log_time])
        offset = np.concatenate([old["offset"], offset])
        order = np.lexsort((offset, log_time))
        log_time, offset = log_time[order], offset[order]
    chunk.message_indexes[channel_id] = message_index(channel_id, log_time, offset)
    chunk.counts[channel_id] = len(log_time)


class NumpySink(McapSink):
    """:class:`McapSink` writing its chunks with the numpy layout above (issue 13's ``__call__``)."""

    def __call__(self, chunk: Trajectory) -> None:
        if chunk.n == 0:
            return
        ns = self.origin_ns + np.rint(chunk.t * 1e9).astype(np.int64)
        seq = chunk.start + np.arange(chunk.n)
        scene = np.frombuffer(scene_update(self.model, int(ns[0]), self.shapes).encode(), np.uint8)
        head = [Batch(self.scene_id, ns[:1], np.array([self.scenes]), scene[None, :])]
        self.scenes += 1
        t = chunk.t[:, None]
        values = {"state": np.hstack([t, chunk.state]), "reference": np.hstack([t, chunk.reference]),
                  "control": np.hstack([t, chunk.u, chunk.u_cmd, chunk.signals]),
                  "disturbance": np.hstack([t, chunk.disturbance])}
        rows = [Batch(cid, ns, seq, layout.encode(values[column])) for cid, layout, column in self.numeric]
        poses = []
        first = -(-chunk.start // self.pose_every) * self.pose_every - chunk.start
        at = np.arange(first, chunk.n, self.pose_every)
        tf = mcap_tf.encode_frames(ns[at], frames(self.model, chunk.qpos[at])) if len(at) else []
        for f, (tf_rows, mask) in enumerate(tf):
            poses.append(Batch(self.tf_id, ns[at], self.tf_count + len(tf) * np.arange(len(at)) + f, tf_rows, mask))
        self.tf_count += len(tf) * len(at)
        self.file.chunk(build(head, rows, poses, self.compressor))
        self.stream.flush()
