"""``foxglove.FrameTransform`` messages (the ``/tf`` channel) encoded and decoded in bulk.

One message, fields in order (every field written, also zeros)::

    1 timestamp  {1 seconds: varint, 2 nanos: varint}   (google.protobuf.Timestamp)
    2 parent_frame_id, 3 child_frame_id                  (strings)
    4 translation {1 x, 2 y, 3 z: double}                (foxglove.Vector3, 27 bytes)
    5 rotation    {1 x, 2 y, 3 z, 4 w: double}           (foxglove.Quaternion, 36 bytes)

Only the two varints change length (1–10 bytes each): every message is built as a row of
the longest possible length plus a mask of the bytes in use, and ``rows[mask]`` is the
messages back to back. The decoder checks every byte that is not a value against this
layout and returns None for anything else (then decode one message at a time).
"""

from __future__ import annotations

import numpy as np

from mip_mj.logs.mcap.protobuf import FlatLayout, varint

VARINT_MAX = 10  # bytes of a 64-bit varint
VECTOR3 = FlatLayout(("x", "y", "z"))
QUATERNION = FlatLayout(("x", "y", "z", "w"))
#: translation and rotation: key and length of each, then their doubles (fixed length)
TAIL = 2 + VECTOR3.size + 2 + QUATERNION.size


def varints(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative integers (n,) as varints: (n, 10) bytes, padded, and each one's length."""
    v = values.astype(np.uint64)
    shifts = np.arange(VARINT_MAX, dtype=np.uint64) * np.uint64(7)
    groups = ((v[:, None] >> shifts) & np.uint64(0x7F)).astype(np.uint8)
    lengths = 1 + (v[:, None] >= (np.uint64(1) << shifts[1:])).sum(axis=1)
    more = np.arange(VARINT_MAX) < (lengths[:, None] - 1)  # continuation bit on all but the last
    return groups | (more * np.uint8(0x80)).astype(np.uint8), lengths


def _tail(translation: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    n = len(translation)
    return np.hstack([np.tile([0x22, VECTOR3.size], (n, 1)).astype(np.uint8), VECTOR3.encode(translation),
                      np.tile([0x2A, QUATERNION.size], (n, 1)).astype(np.uint8), QUATERNION.encode(rotation)])


def stamps(stamp_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Field 1 (the Timestamp) of each message: padded rows and the mask of the bytes in use."""
    n = len(stamp_ns)
    sec, sec_len = varints(stamp_ns // 1_000_000_000)
    nsec, nsec_len = varints(stamp_ns % 1_000_000_000)
    const = lambda *b: np.broadcast_to(np.array(b, np.uint8), (n, len(b)))  # noqa: E731
    rows = np.hstack([const(0x0A), (2 + sec_len + nsec_len).astype(np.uint8)[:, None], const(0x08), sec,
                      const(0x10), nsec])
    width = np.arange(VARINT_MAX)
    mask = np.hstack([np.ones((n, 3), bool), width < sec_len[:, None], np.ones((n, 1), bool),
                      width < nsec_len[:, None]])
    return rows, mask


def _ids(parent: str, child: str) -> bytes:
    """Fields 2 and 3: the parent and child frame ids."""
    p, c = parent.encode(), child.encode()
    return b"\x12" + varint(len(p)) + p + b"\x1a" + varint(len(c)) + c


def tails(frames: list[tuple[str, str]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What follows the Timestamp in each frame's (parent, child) messages, for
    :func:`mip_mj.logs.mcap.layout.lay_out`: the bytes (frames, longest) with zero doubles,
    each one's length, and where its 7 doubles (translation x, y, z, rotation x, y, z, w) go."""
    ids = [_ids(parent, child) for parent, child in frames]
    tail = _tail(np.zeros((1, 3)), np.zeros((1, 4)))[0]
    out = np.zeros((len(ids), max(map(len, ids), default=0) + TAIL), np.uint8)
    at = np.empty((len(ids), 7), np.int64)
    for f, head in enumerate(ids):
        out[f, :len(head) + TAIL] = np.concatenate([np.frombuffer(head, np.uint8), tail])
        at[f] = len(head) + np.concatenate([2 + VECTOR3.value_at, 4 + VECTOR3.size + QUATERNION.value_at])
    return out, np.array([len(h) + TAIL for h in ids], np.int64), at


def encode_frames(stamp_ns: np.ndarray, frames: list[tuple[str, str, np.ndarray, np.ndarray]]
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each frame (parent, child, ``translation`` (n, 3) m, ``rotation`` (n, 4) quaternion
    x, y, z, w), its n FrameTransforms at ``stamp_ns`` (n,) int ns: (rows, mask), ``rows[mask]``
    the messages back to back."""
    stamp, stamp_mask = stamps(stamp_ns)
    n, out = len(stamp_ns), []
    for parent, child, translation, rotation in frames:
        ids = _ids(parent, child)
        fixed = np.hstack([np.broadcast_to(np.frombuffer(ids, np.uint8), (n, len(ids))), _tail(translation, rotation)])
        out.append((np.hstack([stamp, fixed]), np.hstack([stamp_mask, np.ones(fixed.shape, bool)])))
    return out


def encode(stamp_ns: np.ndarray, parent: str, child: str, translation: np.ndarray,
           rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """n FrameTransforms ``parent → child`` (see :func:`encode_frames`)."""
    return encode_frames(stamp_ns, [(parent, child, translation, rotation)])[0]


def _read_varint(buf: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The varints starting at ``buf[at]``: (values, lengths), None if one is longer than 10 bytes."""
    window = buf[np.minimum(at[:, None] + np.arange(VARINT_MAX), len(buf) - 1)]
    last = (window & 0x80) == 0
    if not last.any(axis=1).all():
        return None
    lengths = last.argmax(axis=1) + 1
    used = np.arange(VARINT_MAX) < lengths[:, None]
    groups = (window & 0x7F).astype(np.uint64) * used
    return (groups << (np.arange(VARINT_MAX, dtype=np.uint64) * np.uint64(7))).sum(axis=1), lengths


def decode(buf: np.ndarray, start: np.ndarray, end: np.ndarray) -> dict[str, np.ndarray] | None:
    """The FrameTransforms at ``buf[start[i]:end[i]]`` (uint8 buffer): ``child`` (object array),
    ``stamp_ns`` (int64), ``translation`` (n, 3), ``quaternion`` (n, 4) x, y, z, w, or None
    unless every message has exactly the layout above."""
    if not len(start):
        return {"child": np.array([], object), "stamp_ns": np.zeros(0, np.int64),
                "translation": np.zeros((0, 3)), "quaternion": np.zeros((0, 4))}
    if (end - start < 4 + TAIL).any() or (buf[start] != 0x0A).any() or (buf[start + 2] != 0x08).any():
        return None
    sec = _read_varint(buf, start + 3)
    if sec is None or (buf[start + 3 + sec[1]] != 0x10).any():
        return None
    nsec = _read_varint(buf, start + 4 + sec[1])
    if nsec is None or (buf[start + 1] != 2 + sec[1] + nsec[1]).any():
        return None
    q = start + 2 + buf[start + 1]  # parent_frame_id
    if (buf[q] != 0x12).any() or (buf[q + 1] & 0x80).any():
        return None
    c = q + 2 + buf[q + 1]  # child_frame_id
    if (buf[np.minimum(c, len(buf) - 1)] != 0x1A).any() or (buf[c + 1] & 0x80).any() or \
            (c + 2 + buf[c + 1] != end - TAIL).any():
        return None
    tail = buf[(end - TAIL)[:, None] + np.arange(TAIL)]
    expect = _tail(np.zeros((1, 3)), np.zeros((1, 4)))[0]
    values = np.ones(TAIL, bool)
    values[[0, 1, 2 + VECTOR3.size, 3 + VECTOR3.size]] = False
    tr, rot = VECTOR3.decode(tail[:, 2:2 + VECTOR3.size]), QUATERNION.decode(tail[:, 4 + VECTOR3.size:])
    if tr is None or rot is None or (tail[:, ~values] != expect[~values]).any():
        return None
    child = np.array([bytes(buf[a + 2:a + 2 + buf[a + 1]]).decode() for a in c], object)
    return {"child": child, "stamp_ns": (sec[0] * 1_000_000_000 + nsec[0]).astype(np.int64),
            "translation": tr, "quaternion": rot}
