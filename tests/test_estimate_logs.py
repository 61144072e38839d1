"""What the controller was given (``measured``: the state with sensor noise, a board's
estimate) in the logs: the MCAP's /mip/estimate channel, read back as ``measured``; the
recording's ``<name>_est`` series beside the state; the Foxglove layout's plots; the log
writer carrying it. None of it where the controller saw the true state. The runs are
subprocesses (``python -m mip_mj.run``): a fresh process writes its logs in the log writer."""

import copy
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

from mip_mj import replay
from mip_mj.logs import chunk_ring
from mip_mj.logs import mcap as mcap_log
from mip_mj.logs.foxglove_scene import LAYOUT
from mip_mj.logs.recording import estimated
from mip_mj.logs.rerun_series import entities
from mip_mj.robot.state import STATE_NAMES
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate
from mip_mj.sim.trajectory import Trajectory

ROOT = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))
SETS = ["sim.duration=2.5", "disturbances.0.start=1.0", "success.max_final_position_error=1"]
NOISE = ["sensor_noise.std.phi_dot=0.05", "sensor_noise.std.x=0.002"]
#: the channels of a log without an estimate, as before it existed
PLAIN_TOPICS = {"/mip/state", "/mip/control", "/mip/reference", "/mip/disturbance", "/tf", "/mip/scene"}
STATE_VIEWS = [e for e in entities(()) if e.sources[0][0] == "state"]  # /plots/m, /plots/m_s, /plots/rad, ...


def _run(out: Path, sets: list[str]) -> tuple[dict[str, Path], Trajectory]:
    """The logs of ``disturbance`` with ``sets`` (suffix → path), and the episode simulated here."""
    argv = [sys.executable, "-m", "mip_mj.run", "disturbance", "--out", str(out)]
    r = subprocess.run([*argv, *(a for s in sets for a in ("--set", s))], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return {p.suffix: p for p in out.iterdir()}, simulate(load("disturbance", sets))


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("noisy"), SETS + NOISE)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("plain"), SETS)


def _topics(path: Path) -> set[str]:
    with open(path, "rb") as f:
        return {c.topic for c in make_reader(f).get_summary().channels.values()}


def _series(rrd: Path, path: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """An entity's legend names, times [ns] and values (samples, columns), as the .rrd holds them."""
    names, times, values = [], [], []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path != path:
            continue
        batch = chunk.to_record_batch()
        if "SeriesLines:names" in batch.schema.names:
            names = batch.column("SeriesLines:names")[0].as_py()
        if "Scalars:scalars" in batch.schema.names:
            times.append(batch.column("sim_time").cast(pa.int64()).to_numpy())
            values.append(np.array(batch.column("Scalars:scalars").to_pylist(), float))
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return names, t[order], np.concatenate(values)[order]


def test_the_estimate_channel_holds_what_the_controller_was_given(noisy):
    files, traj = noisy
    assert not np.array_equal(traj.measured, traj.state)  # the noise is there
    assert _topics(files[".mcap"]) == PLAIN_TOPICS | {"/mip/estimate"}
    log = mcap_log.read(files[".mcap"])
    est = log.topics["/mip/estimate"]
    assert np.array_equal(est["t"], traj.t)
    for i, k in enumerate(STATE_NAMES):  # doubles: to the bit
        assert np.array_equal(est[k], traj.measured[:, i]), k
    units = log.metadata["units"]
    assert units["/mip/estimate.phi_dot"] == "estimated pitch rate [rad/s]"
    assert units["/mip/state.phi_dot"] == "pitch rate [rad/s]"


def test_the_reader_gives_the_estimate_back_as_measured(noisy):
    files, traj = noisy
    rebuilt = mcap_log.trajectory(mcap_log.read(files[".mcap"]))
    assert np.array_equal(rebuilt.measured, traj.measured) and np.array_equal(rebuilt.state, traj.state)
    pieces = Trajectory.concatenate(list(mcap_log.iter_pieces(files[".mcap"])))
    assert np.array_equal(pieces.measured, traj.measured)


def test_without_noise_the_logs_are_as_before(plain):
    files, traj = plain
    assert _topics(files[".mcap"]) == PLAIN_TOPICS
    rebuilt = mcap_log.trajectory(mcap_log.read(files[".mcap"]))
    assert np.array_equal(rebuilt.measured, rebuilt.state) and np.array_equal(rebuilt.state, traj.state)
    for e in STATE_VIEWS:
        names, _t, values = _series(files[".rrd"], e.path)
        assert names == list(e.names) and values.shape[1] == len(e.names), e.path  # no _est


def test_the_rule_follows_the_scenario():
    assert not estimated(load("disturbance"))
    assert not estimated(load("disturbance", ["sensor_noise.std.phi=0.0"]))  # the episode adds no noise
    assert estimated(load("disturbance", NOISE))
    board = SimpleNamespace(sensor_noise=SimpleNamespace(std={}), sensors=SimpleNamespace(estimator="kalman"))
    assert estimated(board)


def test_the_recording_plots_the_estimate_beside_the_state(noisy):
    files, traj = noisy
    for e in STATE_VIEWS:
        idx = [i for _f, i in e.sources]
        names, t, values = _series(files[".rrd"], e.path)
        assert names == [*e.names, *(f"{n}_est" for n in e.names)], e.path
        assert np.array_equal(t, np.rint(traj.t * 1e9).astype(np.int64))
        assert np.array_equal(values, np.hstack([traj.state[:, idx], traj.measured[:, idx]])), e.path
    assert subprocess.run([RERUN, "rrd", "verify", str(files[".rrd"])], capture_output=True).returncode == 0


def test_the_replay_plots_the_estimate_as_the_run_did(noisy, tmp_path):
    files, _traj = noisy
    out = tmp_path / "replayed.rrd"
    assert replay.main([str(files[".mcap"]), "--save", str(out)]) == 0
    for e in STATE_VIEWS:
        (na, ta, va), (nb, tb, vb) = _series(files[".rrd"], e.path), _series(out, e.path)
        assert na == nb and np.array_equal(ta, tb) and np.array_equal(va, vb), e.path


def test_the_writer_gets_measured_only_when_the_logs_record_it():
    chunks = []
    simulate(load("disturbance", SETS + NOISE), sink=lambda c: chunks.append(copy.deepcopy(c)), stream=True)
    chunk, widths = chunks[0], []
    for fields, measured in ((chunk_ring.ESTIMATE_FIELDS, chunk.measured), (chunk_ring.FIELDS, chunk.state)):
        columns = chunk_ring.columns_of(chunk, fields)
        block = chunk_ring.pack(chunk, columns)
        widths.append(len(block) // chunk.n)
        piece = chunk_ring.unpack(chunk.start, chunk.n, block, chunk, columns)
        assert np.array_equal(piece.measured, measured[:chunk.n]) and np.array_equal(piece.state, chunk.state)
    assert not np.array_equal(chunk.measured, chunk.state) and widths[0] == widths[1] + 6  # 6 values a sample more


def test_the_shipped_layout_plots_the_estimate_beside_the_state(noisy):
    log = mcap_log.read(noisy[0][".mcap"])
    panels = json.loads(LAYOUT.read_text())["configById"]
    plotted = [[p["value"] for p in c["paths"]] for k, c in panels.items() if k.startswith("Plot!")]
    state = [v for values in plotted for v in values if v.startswith("/mip/state.")]
    assert state and all(v.replace("/mip/state.", "/mip/estimate.") in values for values in plotted for v in values
                         if v in state)
    for value in (v for values in plotted for v in values):
        topic, name = value.rsplit(".", 1)
        assert name in log.topics[topic], value
