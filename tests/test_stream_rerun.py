"""The Rerun recording streamed chunk by chunk: stepwise series sent only where they change,
the same points however the episode is cut, and the replay sending what the run sent."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mip_mj import replay
from mip_mj.errors import StopSignalError
from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import rerun as rerun_log
from mip_mj.logs.recording import Outputs, run_logged
from mip_mj.logs.rerun_series import ChangePoints, SeriesStream
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate

RERUN = str(Path(sys.executable).with_name("rerun"))
#: A position step and the 1 N·m pulse (4.5–5.5 s) in 7 s, chunks of 1 s.
SETS = ["sim.duration=7", "reference.x.value=0.2", "reference.x.start=1.0", "success.max_final_position_error=1"]


def kept(pushed):
    """The (times, rows) a one-group ChangePoints keeps of what push() or finish() gave."""
    t, v, keep = pushed
    return t[keep[:, 0]], v[keep[:, 0]]


def test_change_points_draw_the_same_line_and_do_not_depend_on_the_cuts(rng):
    t = np.arange(2000) * 1e-3
    steps = np.where(t >= 0.5, 1.0, 0.0) + np.where(t >= 1.2, -3.0, 0.0)  # two steps
    pinned = np.clip(rng.normal(size=2000).cumsum(), -2.5, 2.5)  # a random walk pinned at ±2.5
    noisy = rng.normal(size=2000)
    v = np.column_stack([steps, pinned, noisy])
    for k, col in enumerate(v.T):
        whole = kept(ChangePoints().push(t, col[:, None]))
        tail = ChangePoints()
        cuts = np.sort(rng.choice(np.arange(1, 2000), size=25, replace=False))
        parts = [kept(tail.push(t[a:b], col[a:b, None])) for a, b in zip([0, *cuts], [*cuts, 2000], strict=True)]
        parts.append(kept(tail.finish()))
        tk, vk = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])[:, 0]
        # the whole push keeps the last sample only at finish(); the chunked one the same
        tw, vw = np.concatenate([whole[0], [t[-1]]]), np.concatenate([whole[1][:, 0], [col[-1]]])
        if whole[0][-1] == t[-1]:
            tw, vw = whole[0], whole[1][:, 0]
        assert np.array_equal(tk, tw) and np.array_equal(vk, vw), k
        assert np.all(np.diff(tk) > 0) and tk[0] == 0.0 and tk[-1] == t[-1]
        assert np.array_equal(np.interp(t, tk, vk), col), k  # the line through them is every sample
    steps_kept = kept(ChangePoints().push(t, steps[:, None]))[0]
    assert np.allclose(steps_kept, [0.0, 0.499, 0.5, 1.199, 1.2])  # + the last sample at finish()


def test_a_zero_column_is_withheld_until_it_changes_and_an_all_zero_one_is_never_sent():
    sc = load("disturbance", ["sim.duration=7"])
    traj = simulate(sc)
    stream = SeriesStream(traj.signal_names)
    sent: dict[str, list] = {}
    for i in range(0, traj.n, 1000):
        for e, t, v in stream.push(traj.piece(i, min(i + 1000, traj.n))):
            sent.setdefault(e.path, []).append((t, v))
    for e, t, v in stream.finish():
        sent.setdefault(e.path, []).append((t, v))
    assert "/plots/m/x_ref" not in sent and "/plots/N_m/torque_x" not in sent  # zero throughout
    t = np.concatenate([p[0] for p in sent["/plots/N_m/wheel_T1"]])
    v = np.concatenate([p[1][:, 0] for p in sent["/plots/N_m/wheel_T1"]])
    assert np.allclose(t, [0.0, 4.499, 4.5, 5.499, 5.5, 7.0]) and np.array_equal(v, [0, 0, 0.5, 0.5, 0, 0])
    assert sum(len(p[0]) for p in sent["/plots/m"]) == traj.n  # the state: every sample
    assert [v.path for v in stream.views()] == ["/plots/m", "/plots/m_s", "/plots/rad", "/plots/rad_s",
                                                "/plots/N_m", "/plots/controller"]


class Spy:
    """Records what a RerunSink sends: per entity path, the (times, values) of each send."""

    def __init__(self, monkeypatch):
        self.sent: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        self.blueprints = []
        original = rerun_log.RerunSink._send

        def send(sink, points, rec):
            for e, t, v in points:
                self.sent.setdefault(e.path, []).append((np.array(t), np.array(v)))
            original(sink, points, rec)

        monkeypatch.setattr(rerun_log.RerunSink, "_send", send)

    def series(self, path):
        parts = self.sent[path]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    out = tmp_path_factory.mktemp("stream")
    with pytest.MonkeyPatch.context() as mp:
        spy = Spy(mp)
        traj, _outcome, record = run_logged(load("disturbance", SETS), Outputs(out))
    files = {Path(f).suffix: Path(f) for f in record["files"]}
    return traj, files, spy


def test_the_run_streams_stepwise_series_only_where_they_change(logged):
    traj, files, spy = logged
    assert traj.status == "ok" and not traj.whole  # streamed: only t, state, u kept
    t, v = spy.series("/plots/m/x_ref")
    assert np.allclose(t, [0.0, 0.999, 1.0, 7.0]) and np.array_equal(v[:, 0], [0, 0, 0.2, 0.2])
    assert len(spy.series("/plots/N_m/wheel_T2")[0]) == 6
    t, v = spy.series("/plots/m")
    assert np.array_equal(t, traj.t) and np.array_equal(v[:, 0], traj.state[:, 0])  # every sample, exactly
    t, v = spy.series("/plots/N_m")
    assert np.array_equal(v[:, :2], traj.u)
    assert subprocess.run([RERUN, "rrd", "verify", str(files[".rrd"])], capture_output=True).returncode == 0


def test_the_replay_sends_what_the_run_sent(logged, tmp_path, monkeypatch):
    _traj, files, run_spy = logged
    spy = Spy(monkeypatch)
    out = tmp_path / "replayed.rrd"
    assert replay.main([str(files[".mcap"]), "--save", str(out)]) == 0
    assert set(spy.sent) == set(run_spy.sent)
    for path in run_spy.sent:
        (ta, va), (tb, vb) = run_spy.series(path), spy.series(path)
        assert np.array_equal(ta, tb) and np.array_equal(va, vb, equal_nan=True), path


def test_the_replay_reads_the_log_chunk_by_chunk(logged):
    """What the replay rebuilds from: one piece per simulated second, the samples as run."""
    traj, files, _spy = logged
    log = mcap_log.McapLog()
    pieces = []
    for piece in mcap_log.iter_pieces(files[".mcap"], log):
        if not pieces:
            assert mcap_log.pose_every(log, piece) == 10
        pieces.append(piece)
    assert log.complete
    assert [p.start for p in pieces] == list(range(0, traj.n, 1000)) and max(p.n for p in pieces) == 1000
    assert np.array_equal(np.concatenate([p.t for p in pieces]), traj.t)
    assert np.array_equal(np.concatenate([p.state for p in pieces]), traj.state)
    qpos = np.concatenate([p.qpos for p in pieces])
    whole = simulate(load("disturbance", SETS))
    assert np.allclose(qpos[::10], whole.qpos[::10], atol=1e-12)  # the logged poses, held between


def test_a_stop_signal_part_way_through_the_replay_leaves_no_file(logged, tmp_path, monkeypatch):
    _traj, files, _spy = logged
    calls = 0
    original = rerun_log.RerunSink.__call__

    def stop_at_the_third(sink, chunk):
        nonlocal calls
        calls += 1
        if calls == 3:
            raise StopSignalError(15)
        original(sink, chunk)

    monkeypatch.setattr(rerun_log.RerunSink, "__call__", stop_at_the_third)
    with pytest.raises(StopSignalError):
        replay.rebuild(files[".mcap"], tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []
