"""The chunk layout (mip_mj/logs/mcap/layout.py) against issue 13's numpy layout
(tests/mcap_numpy_chunk.py): the same file bytes for pose grids that chunks do and do not
start on, chunks without a pose, one-sample chunks, with and without the disturbance
channel, a control channel with more than 15 fields (2-byte protobuf keys) and NaN/inf
values; and every message index entry's time is its message's log time."""

import dataclasses
import itertools

import lz4.frame
import numpy as np
import pytest
from mcap.stream_reader import StreamReader
from mcap_numpy_chunk import NumpySink  # tests/ is on sys.path (pytest, rootdir-less tests folder)

from mip_mj.logs.mcap.writer import McapSink
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate

#: an origin that float64 cannot hold to the nanosecond (as a wall-clock origin is)
ORIGIN_NS = 1_800_000_000 * 10**9 + 123


@pytest.fixture(scope="module")
def trajs():
    traj = simulate(load("disturbance", ["sim.duration=2.5", "disturbances.0.start=1.0"]), on_model=lambda m, t: None)
    rng = np.random.default_rng(3)
    extra = rng.normal(size=(len(traj.t), 14)) * 1e3
    extra[5, -1], extra[6, -2], extra[7, 0] = np.nan, -np.inf, 0.0
    wide = dataclasses.replace(traj, signals=np.hstack([traj.signals, extra]),
                               signal_names=traj.signal_names + tuple(f"extra{i}" for i in range(14)))
    return {"plain": traj, "wide": wide}


def _write(sink_class, path, traj, with_disturbance, pose_every, bounds):
    sink = sink_class(path, {"run": {"seed": 0}}, with_disturbance, pose_every=pose_every, origin_ns=ORIGIN_NS)
    sink.open(traj.model, traj)
    for a, b in itertools.pairwise(bounds):
        sink(traj.piece(a, b))
    return sink.close({"result": {"status": traj.status}})


CASES = {  # trajectory, with /mip/disturbance, pose_every, chunk length (0: uneven chunks)
    "every-sample": ("plain", True, 1, 1000),
    "grid-7": ("plain", True, 7, 1000),
    "grid-10-no-disturbance": ("plain", False, 10, 700),
    "wide-control": ("wide", True, 7, 333),
    "chunks-without-pose": ("plain", True, 500, 250),
    "uneven-chunks": ("wide", False, 3, 0),
}


@pytest.mark.parametrize("case", CASES)
def test_layout_writes_the_reference_layouts_bytes(trajs, tmp_path, case):
    name, with_disturbance, pose_every, step = CASES[case]
    traj = trajs[name]
    bounds = [0, 1, 2, 5, 17, 400, 401, traj.n] if step == 0 else [*range(0, traj.n, step), traj.n]
    new = _write(McapSink, tmp_path / "compiled.mcap", traj, with_disturbance, pose_every, bounds)
    ref = _write(NumpySink, tmp_path / "numpy.mcap", traj, with_disturbance, pose_every, bounds)
    assert new.read_bytes() == ref.read_bytes()


def test_index_times_are_the_messages_log_times(trajs, tmp_path):
    path = _write(McapSink, tmp_path / "a.mcap", trajs["plain"], True, 7, [0, 1000, 2000, trajs["plain"].n])
    checked = 0
    with open(path, "rb") as f:
        records = list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)
    for i, rec in enumerate(records):
        if type(rec).__name__ != "Chunk":
            continue
        assert rec.compression == "lz4"  # the default
        data = np.frombuffer(lz4.frame.decompress(rec.data), np.uint8)
        j = i + 1
        while j < len(records) and type(records[j]).__name__ == "MessageIndex":
            for log_time, offset in records[j].records:
                assert data[offset] == 0x05  # a Message record starts there
                assert int(data[offset + 15:offset + 23].view("<u8")[0]) == log_time
                checked += 1
            j += 1
    n = trajs["plain"].n  # 4 numeric channels, 3 frames per pose, a scene per chunk
    assert checked == 4 * n + 3 * len(range(0, n, 7)) + 3


def test_the_crc_is_the_standard_librarys():
    """zlib-ng's crc32 (the writer's and the reader's) gives zlib's CRC-32, whole and chained."""
    import zlib

    from mip_mj.logs.mcap.chunk import crc32

    data = np.random.default_rng(0).integers(0, 256, 480_001, dtype=np.uint8).tobytes()
    assert crc32(data) == zlib.crc32(data)
    assert crc32(data[1000:], crc32(data[:1000])) == zlib.crc32(data)
    assert crc32(b"") == zlib.crc32(b"") == 0
