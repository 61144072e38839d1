"""The bulk MCAP encoding checked against independent decoders (google.protobuf, mcap's
readers) and against what was simulated: flat protobuf rows, varints, FrameTransforms,
chunk-at-a-time reading (also of a cut file), logs from other writers, reproducible bytes."""

import os

import numpy as np
import pytest
from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3
from google.protobuf.internal.encoder import _VarintBytes
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from mip_mj.logs import mcap as mcap_log
from mip_mj.logs.mcap import tf as mcap_tf
from mip_mj.logs.mcap.protobuf import FlatLayout, descriptor_set, varint
from mip_mj.logs.mcap.reader import protobuf_class
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate

EDGES = [0, 1, 127, 128, 300, 16383, 16384, 999_999_999, 1_797_134_349, 2**35, 2**63 - 1]


def test_varints_match_protobufs_encoder():
    rows, lengths = mcap_tf.varints(np.array(EDGES, np.uint64))
    for v, row, n in zip(EDGES, rows, lengths, strict=True):
        assert bytes(row[:n]) == varint(v) == _VarintBytes(v), v


def test_flat_rows_decode_with_google_protobuf_past_field_15():
    names = (*(f"sig_{i}" for i in range(20)), "a-b")  # fields 16.. have 2-byte keys; a non-identifier
    layout = FlatLayout(names)
    assert layout.size == 15 * 9 + 6 * 10
    rng = np.random.default_rng(1)
    values = rng.normal(size=(5, len(names)))
    values[0, :4] = [0.0, -0.0, np.inf, np.nan]
    rows = layout.encode(values)
    cls = protobuf_class("mip.Test", descriptor_set("mip.Test", names, tuple("doc" for _ in names)))
    fields = cls.DESCRIPTOR.fields
    assert [f.json_name for f in fields] == list(names) and fields[-1].name == "a_b"
    for row, expected in zip(rows, values, strict=True):
        m = cls.FromString(row.tobytes())
        np.testing.assert_array_equal([getattr(m, f.name) for f in fields], expected)
        assert cls.FromString(row.tobytes()).SerializeToString() != b""
    back = layout.decode(rows)
    np.testing.assert_array_equal(back, values)
    assert np.signbit(back[0, 1])  # -0.0 kept: the bytes are the doubles
    # another encoder's canonical bytes (zeros left out) are not this layout: the decoder says so
    canonical = cls(**{f.name: v for f, v in zip(fields, values[1], strict=True)})
    setattr(canonical, fields[0].name, 0.0)
    short = np.frombuffer(canonical.SerializeToString().ljust(layout.size, b"\0"), np.uint8)[None, :]
    assert layout.decode(short) is None


def test_frame_transforms_decode_with_foxglove_schema_and_back():
    stamps = np.array([0, 1, 999_999_999, 1_000_000_000, 1_797_134_349_668_040_824, 2**62], np.int64)
    rng = np.random.default_rng(2)
    tr, rot = rng.normal(size=(len(stamps), 3)), rng.normal(size=(len(stamps), 4))
    rows, mask = mcap_tf.encode(stamps, "chassis", "right_wheel", tr, rot)
    blob = rows[mask]
    ends = np.cumsum(mask.sum(axis=1))
    starts = ends - mask.sum(axis=1)
    schema = FrameTransform.get_schema()
    cls = protobuf_class(schema.name, schema.data)
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        m = cls.FromString(blob[a:b].tobytes())
        assert (m.parent_frame_id, m.child_frame_id) == ("chassis", "right_wheel")
        assert m.timestamp.seconds * 10**9 + m.timestamp.nanos == stamps[i]
        assert [m.translation.x, m.translation.y, m.translation.z] == list(tr[i])
        assert [m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w] == list(rot[i])
    back = mcap_tf.decode(blob, starts, ends)
    assert list(back["child"]) == ["right_wheel"] * len(stamps)
    np.testing.assert_array_equal(back["stamp_ns"], stamps)
    np.testing.assert_array_equal(back["translation"], tr)
    np.testing.assert_array_equal(back["quaternion"], rot)
    # foxglove-sdk's own encoding (zero fields left out) is not the fixed layout: None, decoded one by one
    sdk = np.frombuffer(FrameTransform(timestamp=Timestamp(sec=5, nsec=0), parent_frame_id="world",
                                       child_frame_id="chassis", translation=Vector3(x=1.0, y=0.0, z=0.0),
                                       rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)).encode(), np.uint8)
    assert mcap_tf.decode(sdk, np.array([0]), np.array([len(sdk)])) is None


@pytest.fixture(scope="module")
def run7(tmp_path_factory):
    """A 2.5 s disturbance episode logged with poses every 7 samples (chunks do not start on a pose)."""
    sc = load("disturbance", ["sim.duration=2.5", "disturbances.0.start=1.0"])
    out = tmp_path_factory.mktemp("m7")
    sinks = [mcap_log.McapSink(out / name, {"run": {"seed": 0}}, True, pose_every=7, origin_ns=1_800_000_000 * 10**9,
                               compression=kind) for name, kind in (("a.mcap", "lz4"), ("b.mcap", "lz4"),
                                                                    ("z.mcap", "zstd"))]
    traj = simulate(sc, sink=lambda chunk: [s(chunk) for s in sinks],
                    on_model=lambda model, traj: [s.open(model, traj) for s in sinks])
    return traj, *(s.close({"result": {"status": traj.status}}) for s in sinks)


def test_same_run_same_origin_same_bytes(run7):
    _traj, a, b, _z = run7
    assert a.read_bytes() == b.read_bytes()


def test_lz4_and_zstd_chunks_hold_the_same_records(run7):
    _traj, a, _b, z = run7
    with open(a, "rb") as fa, open(z, "rb") as fz:
        ra, rz = make_reader(fa), make_reader(fz)
        assert {c.compression for c in ra.get_summary().chunk_indexes} == {"lz4"}
        assert {c.compression for c in rz.get_summary().chunk_indexes} == {"zstd"}
        for (_, ca, ma), (_, cz, mz) in zip(ra.iter_messages(), rz.iter_messages(), strict=True):
            assert (ca.topic, ma.log_time, ma.sequence, ma.data) == (cz.topic, mz.log_time, mz.sequence, mz.data)
    la, lz = mcap_log.read(a), mcap_log.read(z)
    for topic, fields in la.topics.items():
        for k, v in fields.items():
            np.testing.assert_array_equal(v, lz.topics[topic][k])
    assert os.path.getsize(z) < os.path.getsize(a)


def test_mcaps_readers_see_every_message(run7):
    traj, path, *_ = run7
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        seeking = sum(1 for _ in reader.iter_messages(log_time_order=True))
        f.seek(0)
        streamed = sum(1 for r in StreamReader(f).records if type(r).__name__ == "Message")
    per_channel = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    poses = len(range(0, traj.n, 7))
    assert per_channel == {"/mip/state": traj.n, "/mip/control": traj.n, "/mip/reference": traj.n,
                           "/mip/disturbance": traj.n, "/tf": 3 * poses, "/mip/scene": 3}
    assert seeking == streamed == summary.statistics.message_count == sum(per_channel.values())
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) == 3


def test_pieces_hold_poses_across_chunks_and_equal_the_whole(run7):
    traj, path, *_ = run7
    whole = mcap_log.trajectory(mcap_log.read(path))
    log = mcap_log.McapLog()
    pieces = list(mcap_log.iter_pieces(path, log))
    assert [(p.start, p.n) for p in pieces] == [(0, 1000), (1000, 1000), (2000, 501)]
    assert log.complete and log.metadata["result"]["status"] == traj.status
    for name in ("t", "state", "u", "signals", "disturbance", "qpos"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in pieces]), getattr(whole, name))
    np.testing.assert_array_equal(whole.state, traj.state)
    held = np.arange(traj.n) // 7 * 7  # sample-and-hold of the pose logged every 7 samples
    np.testing.assert_allclose(whole.qpos[:, :3], traj.qpos[held, :3], rtol=0, atol=0)
    assert pieces[1].qpos[0, 0] == traj.qpos[994, 0]  # chunk 2 starts between poses: held from chunk 1


def test_a_cut_file_yields_its_whole_chunks_and_a_corrupt_chunk_raises(run7, tmp_path):
    traj, path, *_ = run7
    data = path.read_bytes()
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    second = chunks[1]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:second.chunk_start_offset + second.chunk_length + 5])  # inside chunk 2's indexes
    log = mcap_log.read(cut)
    assert not log.complete and len(log.topics["/mip/state"]["t"]) == 2000
    pieces = list(mcap_log.iter_pieces(cut))
    assert [p.n for p in pieces] == [1000, 1000]
    np.testing.assert_array_equal(np.concatenate([p.state for p in pieces]), traj.state[:2000])
    flipped = bytearray(data)
    at = chunks[0].chunk_start_offset + chunks[0].chunk_length // 2
    flipped[at:at + 16] = bytes(b ^ 0xFF for b in flipped[at:at + 16])
    (tmp_path / "flipped.mcap").write_bytes(bytes(flipped))
    with pytest.raises(McapError, match="corrupt chunk"):
        mcap_log.read(tmp_path / "flipped.mcap")


def test_a_json_log_from_another_writer_is_still_read(tmp_path):
    """The format before the protobuf channels: JSON messages, Schema and Channel records inside
    the chunks (mcap's writer), FrameTransforms as foxglove-sdk encodes them (zeros left out)."""
    import json

    from mcap.writer import Writer

    schema = FrameTransform.get_schema()
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        state = w.register_channel("/mip/state", "json", w.register_schema("mip.State", "jsonschema", b"{}"))
        tf = w.register_channel("/tf", "protobuf", w.register_schema(schema.name, schema.encoding, schema.data))
        w.add_metadata("log_time", {"origin_ns": "1000000000"})
        for k in range(30):
            ns = 1_000_000_000 + k * 1_000_000
            row = dict(zip(STATE_NAMES, [k * 0.5, None, 0.0, 0.0, -k * 0.25, 1.0], strict=True))
            w.add_message(state, log_time=ns, publish_time=ns, data=json.dumps({**row, "t": k * 1e-3}).encode())
            msg = FrameTransform(timestamp=Timestamp(sec=ns // 10**9, nsec=ns % 10**9), parent_frame_id="world",
                                 child_frame_id="chassis", translation=Vector3(x=k * 0.5, y=0.0, z=0.1),
                                 rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
            w.add_message(tf, log_time=ns, publish_time=ns, data=msg.encode())
        w.finish()
    log = mcap_log.read(path)
    st = log.topics["/mip/state"]
    np.testing.assert_array_equal(st["x"], np.arange(30) * 0.5)
    assert np.isnan(st["x_dot"]).all() and log.origin_ns == 1_000_000_000
    np.testing.assert_allclose(log.tf["chassis"]["t"], np.arange(30) * 1e-3, atol=1e-12)
    np.testing.assert_array_equal(log.tf["chassis"]["translation"][:, 0], np.arange(30) * 0.5)
    np.testing.assert_array_equal(log.tf["chassis"]["quaternion"][-1], [0, 0, 0, 1])
