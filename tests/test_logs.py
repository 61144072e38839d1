"""MCAP and Rerun logs read back and compared with what was simulated; crash recovery."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mip_mj import replay, run
from mip_mj.logs import mcap as mcap_log
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate

ROOT = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    out = tmp_path_factory.mktemp("logs")
    argv = [str(ROOT / "scenarios" / "disturbance.yaml"), "--out", str(out), "--json", "--set", "sim.duration=6",
            "--set", "success.max_final_position_error=0.5"]
    rc = run.main(argv)
    files = sorted(out.iterdir())
    sc = load(ROOT / "scenarios" / "disturbance.yaml", ["sim.duration=6"])
    return rc, {p.suffix: p for p in files}, simulate(sc)


def test_mcap_states_equal_the_simulation(logged):
    rc, files, traj = logged
    assert rc == 0 and set(files) == {".json", ".mcap", ".rrd"}
    log = mcap_log.read(files[".mcap"])
    assert log.complete
    st = log.topics["/mip/state"]
    assert np.array_equal(st["t"], traj.t)
    assert np.array_equal(np.column_stack([st[k] for k in STATE_NAMES]), traj.state)
    ctl = log.topics["/mip/control"]
    assert np.array_equal(ctl["T1"], traj.u[:, 0]) and np.array_equal(ctl["s_1"], traj.signals[:, 4])
    dist = log.topics["/mip/disturbance"]
    on = dist["t"][dist["wheel_T1"] != 0]
    assert on.min() == pytest.approx(4.5) and on.max() == pytest.approx(5.499)
    assert set(log.tf) == {"chassis", "right_wheel", "left_wheel"}
    # poses every 10 ms (logging.pose_period), from the first sample
    assert np.allclose(log.tf["chassis"]["t"], traj.t[::10])
    assert np.allclose(log.tf["chassis"]["translation"], traj.qpos[::10, :3])
    # metadata (flat string → string records, as Foxglove shows them) and attachment
    assert log.params["M_b"] == 0.502 and log.seed == 0
    assert log.scenario["disturbances"][0]["magnitude"] == 1.0
    assert b"<mujoco" in log.attachments["model.xml"]


def test_mcap_messages_decode_with_the_descriptor_in_the_file(logged):
    """What Foxglove does: each channel's messages decoded by google.protobuf with the
    schema record's FileDescriptorSet, equal to what was simulated; units in the schema."""
    from google.protobuf.descriptor_pb2 import FileDescriptorSet
    from mcap.reader import make_reader

    from mip_mj.logs.mcap.reader import protobuf_class

    _rc, files, traj = logged
    expected = {"/mip/state": np.column_stack([traj.t, traj.state]),
                "/mip/reference": np.column_stack([traj.t, traj.reference]),
                "/mip/control": np.column_stack([traj.t, traj.u, traj.u_cmd, traj.signals]),
                "/mip/disturbance": np.column_stack([traj.t, traj.disturbance])}
    seen = {}
    origin = mcap_log.read(files[".mcap"]).origin_ns
    with open(files[".mcap"], "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == channel.message_encoding == "protobuf"
            cls = protobuf_class(schema.name, schema.data)
            decoded = cls.FromString(message.data)
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic in expected:
                k = message.sequence  # the episode's sample index
                row = [getattr(decoded, fd.name) for fd in cls.DESCRIPTOR.fields]
                assert np.array_equal(row, expected[channel.topic][k]), (channel.topic, k)
                assert message.log_time == origin + round(traj.t[k] * 1e9)
        counts = reader.get_summary().statistics.channel_message_counts
    assert {t: n for t, n in seen.items() if t in expected} == {t: traj.n for t in expected}
    assert seen["/tf"] == 3 * len(traj.t[::10]) and seen["/mip/scene"] == 7
    assert sum(counts.values()) == sum(seen.values())
    with open(files[".mcap"], "rb") as f:
        summary = make_reader(f).get_summary()
    units = mcap_log.read(files[".mcap"]).metadata["units"]
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        if not schema.name.startswith("mip."):
            continue
        (fd,) = FileDescriptorSet.FromString(schema.data).file
        comments = {tuple(loc.path): loc.leading_comments for loc in fd.source_code_info.location}
        for i, field in enumerate(fd.message_type[0].field):  # unit and description, in the schema and the metadata
            assert field.type == field.TYPE_DOUBLE and field.number == i + 1
            assert comments[(4, 0, 2, i)].strip() == units[f"{ch.topic}.{field.json_name}"]
            assert units[f"{ch.topic}.{field.json_name}"].endswith("]") or field.name.startswith("s_")
    assert units["/mip/state.phi_dot"] == "pitch rate [rad/s]"
    assert units["/mip/reference.x"] == "reference position of the axle centre along the heading (eq. 13) [m]"


def test_rerun_checks_the_mcap_and_turns_tf_into_transforms(logged, tmp_path):
    mcap_file = str(logged[1][".mcap"])
    r = subprocess.run([RERUN, "mcap", "check", "--full", mcap_file], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.startswith(("ok", "warn", "error", "fail"))]
    assert sorted(row[3] for row in rows) == sorted(["/mip/state", "/mip/control", "/mip/reference",
                                                     "/mip/disturbance", "/tf", "/mip/scene"])
    assert all(row[0] == "ok" for row in rows), r.stdout
    out = tmp_path / "converted.rrd"
    r = subprocess.run([RERUN, "mcap", "convert", mcap_file, "-o", str(out), "--timeline-type", "duration"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    stats = subprocess.run([RERUN, "rrd", "stats", str(out)], capture_output=True, text=True).stdout
    assert "Transform3D:translation" in stats and "Transform3D:quaternion" in stats  # /tf as 3D transforms
    assert "mip.State:message" in stats  # decoded from the embedded descriptor


def test_rerun_verifies_the_rrd(logged):
    r = subprocess.run([RERUN, "rrd", "verify", str(logged[1][".rrd"])], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_replay_of_the_mcap_rebuilds_the_same_series(logged, tmp_path):
    _rc, files, traj = logged
    rebuilt = mcap_log.trajectory(mcap_log.read(files[".mcap"]))
    for name in ("t", "state", "u", "u_cmd", "reference", "disturbance", "signals"):
        assert np.array_equal(getattr(rebuilt, name), getattr(traj, name)), name
    assert rebuilt.signal_names == traj.signal_names
    assert np.allclose(rebuilt.qpos[::10], traj.qpos[::10], atol=1e-12)  # the logged poses
    out = tmp_path / "replayed.rrd"
    assert replay.main([str(files[".mcap"]), "--save", str(out)]) == 0
    r = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # the same entities (series and 3D) as the direct recording
    def entities(p):
        txt = subprocess.run([RERUN, "rrd", "stats", str(p)], capture_output=True, text=True).stdout
        return {w for w in txt.split() if w.startswith(("/world", "/plots", "/events"))}
    assert entities(out) == entities(files[".rrd"])
    assert replay.main([str(files[".mcap"]), "--save", str(out)]) == 2  # never overwrites


def test_replay_without_display_says_what_to_do(logged, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert replay.main([str(logged[1][".mcap"])]) == 2
    assert "--save" in capsys.readouterr().err


KILLED = textwrap.dedent("""
    import sys
    from pathlib import Path
    from mip_mj.sim.loop import simulate
    from mip_mj.logs.mcap import McapSink
    from mip_mj.scenario import load
    sc = load(sys.argv[1], ["sim.duration=60"])
    sink = McapSink(Path(sys.argv[2]), {"run": {"seed": 0}}, True)
    def chunk(piece):
        sink(piece)
        print(f"{piece.t[-1]:.6f}", flush=True)
    simulate(sc, sink=chunk, on_model=sink.open)
""")


def test_killed_run_loses_at_most_one_second(tmp_path):
    target = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(ROOT / "scenarios" / "disturbance.yaml"),
                             str(target)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    last = 0.0
    for line in proc.stdout:
        last = float(line)
        if last >= 3.0:
            break
    os.kill(proc.pid, signal.SIGKILL)  # somewhere inside the next simulated second
    proc.wait()
    assert not target.exists()  # never renamed: incomplete
    parts = list(tmp_path.glob(".killed.mcap.part-*"))
    assert len(parts) == 1
    log = mcap_log.read(parts[0])
    assert not log.complete
    t = log.topics["/mip/state"]["t"]
    assert t[0] == 0.0 and np.allclose(np.diff(t), 0.001)
    assert t[-1] >= last - 1e-9  # everything up to the last flush survived: < 1 s lost
    ref = simulate(load(ROOT / "scenarios" / "disturbance.yaml", ["sim.duration=60"]))
    n = len(t)
    assert np.array_equal(np.column_stack([log.topics["/mip/state"][k] for k in STATE_NAMES]), ref.state[:n])
    rebuilt = mcap_log.trajectory(log)
    assert rebuilt.status == "truncated" and rebuilt.n == n
    out = tmp_path / "recovered.rrd"
    assert replay.main([str(parts[0]), "--save", str(out)]) == 0  # the replay command recovers it too
    assert subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True).returncode == 0


def test_the_logs_page_matplotlib_example_runs(logged, tmp_path, monkeypatch):
    import re

    import matplotlib

    matplotlib.use("Agg")
    code = re.search(r"```python\n(.*?)```", (ROOT / "docs" / "logs.md").read_text(), re.S).group(1)
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "disturbance_test.mcap").write_bytes(logged[1][".mcap"].read_bytes())
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/logs.md", "exec"), {})
    assert (tmp_path / "disturbance.png").stat().st_size > 5000


def test_rerun_views_hold_one_unit_each_and_mark_the_disturbance(logged):
    from mip_mj.logs import rerun as rerun_log
    from mip_mj.logs.mcap.schema import field_unit
    from mip_mj.logs.rerun_series import SeriesStream
    from mip_mj.robot.state import COMMAND_NAMES, DISTURBANCE_NAMES, TORQUE_NAMES
    from mip_mj.scenario.windows import disturbance_windows

    _rc, files, traj = logged
    stream = SeriesStream(traj.signal_names)
    for i in range(0, traj.n, 700):  # the ranges are kept chunk by chunk
        stream.push(traj.piece(i, min(i + 700, traj.n)))
    views = stream.views()
    data = {**{k: traj.state[:, i] for i, k in enumerate(STATE_NAMES)},
            **{f"{k}_ref": traj.reference[:, i] for i, k in enumerate(STATE_NAMES)},
            **{k: traj.u[:, i] for i, k in enumerate(TORQUE_NAMES)},
            **{k: traj.u_cmd[:, i] for i, k in enumerate(COMMAND_NAMES)},
            **{k: traj.disturbance[:, i] for i, k in enumerate(DISTURBANCE_NAMES)},
            **{k: traj.signals[:, i] for i, k in enumerate(traj.signal_names)}}
    assert [v.path for v in views] == ["/plots/m", "/plots/m_s", "/plots/rad", "/plots/rad_s", "/plots/N_m",
                                       "/plots/controller"]  # no force disturbance here: no N view
    for v in views[:-1]:
        assert len({field_unit(n.removesuffix("_ref"))[0] for n in v.names}) == 1, v.names
        lo, hi = v.y_range()
        values = np.column_stack([data[n] for n in v.names])
        assert (v.lo, v.hi) == (values.min(), values.max())
        rows = min(0.7, rerun_log.LEGEND_SHARE * (len(v.names) + 1.5))  # the legend's height share
        assert hi - values.max() >= (rows - 1e-9) * (hi - lo)  # its band above every curve
        assert lo < v.bar_level() < values.min()  # the disturbance bars below the data
    assert "wheel_T1" in views[4].names and "x_ref" not in views[0].names  # all-zero reference left out
    sc = load(ROOT / "scenarios" / "disturbance.yaml")
    assert [(w.start, w.end) for w in disturbance_windows(sc.disturbances, 12.0)] == [(4.5, 5.5)]
    txt = subprocess.run([RERUN, "rrd", "stats", str(files[".rrd"])], capture_output=True, text=True).stdout
    assert "/events" in txt and "/plots/rad/disturbance_0" in txt
