"""One MCAP chunk's uncompressed records laid out in a few array operations (https://mcap.dev/spec).

The records of a chunk, in log-time order: the ``head`` records (already serialized: the
scene), then per sample one Message record per numeric channel, followed at the samples
that have a pose by one ``/tf`` Message record per frame. A numeric sample is a fixed
template (opcodes, lengths, channel ids, protobuf keys) with the sequence number, the two
log times and the doubles written in: every sample's records are one row of an (n, width)
byte block, filled column-wise. A ``/tf`` record is its header, the Timestamp field (two
varints, 1–10 bytes each) and a per-frame template with the frame's doubles written in:
every pose's records are built at their longest and the bytes in use taken with a mask
(:mod:`mip_mj.logs.mcap.tf`). The chunk is then the rows between two poses, the poses' records,
and so on, copied block by block. Byte for byte what the numpy layout of issue 13 wrote
(tests/test_mcap_layout.py). A compiled layout (numba) did the same in ~0.4 ms per 1 s chunk
against ~1 ms here, but cost its log writer numba's import, ≈0.2 s of every logged command's
start (docs/performance.md).

Integers and doubles are stored little-endian (the records are not aligned).
"""

from __future__ import annotations

import numpy as np

from mip_mj.logs.mcap.tf import stamps

MESSAGE = 0x05  # the Message record's opcode
HEADER_SIZE = 1 + 8 + 2 + 4 + 8 + 8  # opcode, record length, channel id, sequence, log and publish time
PREFIX = 9  # opcode + record length
SEQ, LOG_TIME, PUBLISH_TIME = 11, 15, 23  # where a Message record's fields start


def _le(values: np.ndarray, dtype: str) -> np.ndarray:
    """``values`` (n, ...) as little-endian bytes, one row per value row."""
    a = np.ascontiguousarray(values, dtype)
    return a.view(np.uint8).reshape(len(a), a.itemsize * int(np.prod(a.shape[1:])))


def _at(starts: np.ndarray, nbytes: int) -> np.ndarray:
    """The byte columns of ``nbytes``-byte fields starting at ``starts``, field by field."""
    return (np.asarray(starts, np.int64)[:, None] + np.arange(nbytes)).ravel()


def _tf_records(ns: np.ndarray, tf_channel: int, tf_seq0: int, tails: np.ndarray, tail_len: np.ndarray,
                value_at: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The /tf records of poses at log times ``ns`` (poses,), frame by frame within each pose,
    back to back: (bytes, each record's length (poses, frames))."""
    poses, frames = len(ns), len(tail_len)
    stamp, stamp_mask = stamps(ns)  # (poses, 24): field 1 at its longest, and the bytes in use
    tail = np.broadcast_to(tails, (poses, *tails.shape)).copy()
    for f in range(frames):
        tail[:, f, _at(value_at[f], 8)] = _le(values[:, f], "<f8")
    length = HEADER_SIZE + stamp_mask.sum(axis=1)[:, None] + tail_len[None, :]  # (poses, frames)
    head = np.zeros((poses, frames, HEADER_SIZE), np.uint8)
    head[:, :, 0] = MESSAGE
    head[:, :, 1:PREFIX] = _le((length - PREFIX).ravel(), "<u8").reshape(poses, frames, 8)
    head[:, :, PREFIX:SEQ] = np.frombuffer(np.array(tf_channel, "<u2").tobytes(), np.uint8)
    seq = tf_seq0 + np.arange(poses * frames)
    head[:, :, SEQ:LOG_TIME] = _le(seq, "<u4").reshape(poses, frames, 4)
    head[:, :, LOG_TIME:PUBLISH_TIME] = head[:, :, PUBLISH_TIME:] = _le(ns, "<u8")[:, None, :]
    rows = np.concatenate([head, np.broadcast_to(stamp[:, None, :], (poses, frames, stamp.shape[1])), tail], axis=2)
    used = np.concatenate([np.ones((poses, frames, HEADER_SIZE), bool),
                           np.broadcast_to(stamp_mask[:, None, :], (poses, frames, stamp.shape[1])),
                           np.broadcast_to(np.arange(tails.shape[1]) < tail_len[:, None], (poses, *tails.shape))],
                          axis=2)
    return rows[used], length


def sample_dtype(width: int, channel_at: np.ndarray, value_at: np.ndarray) -> np.dtype:
    """One sample's records (``width`` bytes) as a structured dtype: each record's sequence
    number ``seq<c>``, log and publish times ``log<c>`` and ``pub<c>`` (record c at
    ``channel_at[c]``), and each double ``v<j>`` at ``value_at[j]``: filling a block of
    samples is then one strided copy per field."""
    fields = [(f"{name}{c}", fmt, int(at) + off) for c, at in enumerate(channel_at)
              for name, fmt, off in (("seq", "<u4", SEQ), ("log", "<u8", LOG_TIME), ("pub", "<u8", PUBLISH_TIME))]
    fields += [(f"v{j}", "<f8", int(at)) for j, at in enumerate(value_at)]
    names, formats, offsets = zip(*fields, strict=True)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": width})


def lay_out(head: np.ndarray, row: np.ndarray, sample: np.dtype, channel_at: np.ndarray, values: np.ndarray,
            ns: np.ndarray, seq: np.ndarray, pose_at: np.ndarray, tf_channel: int, tf_seq0: int, tf_tail: np.ndarray,
            tf_tail_len: np.ndarray, tf_value_at: np.ndarray, tf_values: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The chunk's records: ``head`` (uint8, serialized records), then for each sample i
    (log time ``ns[i]``, sequence ``seq[i]``) the template ``row`` (uint8, the sample's Message
    records back to back, record c at ``channel_at[c]``, laid out as ``sample``:
    :func:`sample_dtype`) with ``values[i, j]`` (float64) as its doubles, then if i is in
    ``pose_at`` (increasing sample indices) one FrameTransform record per frame f on channel
    ``tf_channel``: the Timestamp, then
    ``tf_tail[f, :tf_tail_len[f]]`` with ``tf_values[k, f, v]`` written at ``tf_value_at[f, v]``
    (sequence numbers from ``tf_seq0``, frame by frame, pose by pose).

    Returns (records uint8, each numeric record's offset (n, channels), each /tf record's
    offset (poses × frames), in file order)."""
    n, width = len(ns), len(row)
    ns, pose_at = np.asarray(ns, np.int64), np.asarray(pose_at, np.int64)
    rows = np.broadcast_to(row, (n, width)).copy()
    block = rows.view(sample).reshape(n)
    for c in range(len(channel_at)):
        block[f"seq{c}"], block[f"log{c}"], block[f"pub{c}"] = seq, ns, ns
    for j in range(values.shape[1]):
        block[f"v{j}"] = values[:, j]
    tf, length = _tf_records(ns[pose_at], tf_channel, tf_seq0, tf_tail, tf_tail_len, tf_value_at,
                             np.asarray(tf_values).reshape(len(pose_at), *tf_value_at.shape))
    group = length.sum(axis=1)  # each pose's /tf bytes
    before = np.concatenate([[0], np.cumsum(group)])  # /tf bytes before pose k
    flat = rows.reshape(-1)
    pieces, last = [head], 0
    for k, i in enumerate(pose_at.tolist()):  # the rows up to the pose's sample, then its /tf records
        pieces += [flat[last * width:(i + 1) * width], tf[before[k]:before[k + 1]]]
        last = i + 1
    pieces.append(flat[last * width:])
    row_start = len(head) + np.arange(n) * width + before[np.searchsorted(pose_at, np.arange(n))]
    tf_start = len(head) + (pose_at + 1) * width + before[:-1]
    within = np.cumsum(length, axis=1) - length  # a record's start within its pose's group
    return (np.concatenate(pieces), row_start[:, None] + channel_at[None, :],
            (tf_start[:, None] + within).reshape(-1))
