"""Faults injected and their outcome checked (issue 13): each command's exit code, what stays on
disk, no traceback. Tiny scenarios (≤ 1 s simulated); signals and crashes in subprocesses."""

import fcntl
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import registered
from mcap.reader import make_reader

from mip_mj import controllers, replay, run, sweep
from mip_mj.logs import mcap as mcap_log
from mip_mj.scenario import load
from mip_mj.scenario.loading import parse_value
from mip_mj.sim import compiled_loop, loop
from mip_mj.sweep import command as sweep_command
from mip_mj.sweep.results import COLUMNS

ROOT = Path(__file__).resolve().parent.parent
TINY = """name: tiny
sim: {duration: 0.5}
controller: {name: h2smc, params: {epsilon: 0.75, k: 0.05, boundary_layer: 0.001}}
disturbances: [{target: wheel_torque, shape: pulse, magnitude: 0.5, start: 0.1, duration: 0.1}]
sweep: {episodes: 4, keep_worst: 1}
"""

#: The plug-in module of faulty controllers (tests/faultplug.py), copied where a test imports it.
PLUGIN = (Path(__file__).parent / "faultplug.py").read_text()


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """faultplug.py importable by subprocesses (PYTHONPATH) and FAULT_DIR its token folder."""
    (tmp_path / "faultplug.py").write_text(PLUGIN)
    (tmp_path / "tokens").mkdir()
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "FAULT_DIR": str(tmp_path / "tokens")}
    return env


def one_error_line(err: str, *words: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    assert all(w in err for w in words), err


@pytest.mark.parametrize("overrides, words", [
    (["robot.model=/etc/passwd"], ["robot", "/etc/passwd"]),
    (["robot.params.I_x=1e-300"], ["robot", "mass and inertia"]),
    (["sim.duration=1e7"], ["MiB of memory", "--max-memory"]),
    (["sim.timestep=1e-300", "sim.control_period=1e-300"], ["--max-memory"]),
    (["disturbances.3.magnitude=1"], ["no list item"]),
    (["controller.name=h2", "controller.params={epsilon: 1}"], ["controller.params.epsilon", "it takes: Q, R"]),
    (["controller.params.boundary_layer=nan"], ["controller.params.boundary_layer"]),
    (["sim.duration=-1", "sim.timestep=x"], ["sim.duration", "sim.timestep"]),  # two problems, one line
    (["controller.name=nosuch_module:X"], ["--plugin nosuch_module"]),
    (["robot.params=[&a [1,1,1,1,1,1,1,1,1,1], &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a],"
      " &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b], &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c], [*d,*d,*d,*d,*d]]"],
     ["alias expansion"]),
])
def test_bad_input_is_exit_2_with_one_line_and_nothing_written(tiny, tmp_path, capsys, monkeypatch, overrides,
                                                               words):
    monkeypatch.chdir(tmp_path)  # nothing written here either (MuJoCo's MUJOCO_LOG.TXT)
    out = tmp_path / "out"
    args = [str(tiny), "--out", str(out)] + [a for o in overrides for a in ("--set", o)]
    assert run.main(args) == 2
    one_error_line(capsys.readouterr().err, *words)
    assert not out.exists()
    assert sweep.main([*args[:1], "--out", str(out / "s"), *args[3:]]) == 2
    one_error_line(capsys.readouterr().err, *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_empty_scenario_is_bad_input_and_1e_3_is_a_number(tmp_path, capsys):
    for text in ("", "  \n\t\n"):
        (tmp_path / "empty.yaml").write_text(text)
        assert run.main([str(tmp_path / "empty.yaml"), "--out", str(tmp_path / "o")]) == 2
        one_error_line(capsys.readouterr().err, "empty scenario file")
    sc = load("disturbance", ["controller.params.boundary_layer=1e-3", "sim.duration=2e1"])
    assert sc.controller.params["boundary_layer"] == 0.001 and parse_value("1e-3") == 0.001
    assert sc.sim.duration == 20.0


def test_a_scenario_imports_no_module_the_command_line_did_not_name(tiny, plugin, tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(tmp_path))  # faultplug.py is importable, as a file in the current folder is
    monkeypatch.setenv("FAULT_DIR", plugin["FAULT_DIR"])
    args = [str(tiny), "--set", "controller.name=faultplug:Plain", "--set", "controller.params={}",
            "--set", "sim.duration=0.2", "--no-mcap", "--no-rerun", "--out", str(tmp_path / "o")]
    assert run.main(args) == 2
    one_error_line(capsys.readouterr().err, "--plugin faultplug")
    assert not (tmp_path / "tokens" / "imported").exists() and "faultplug" not in sys.modules  # never imported
    try:
        assert run.main([*args, "--plugin", "faultplug"]) in (0, 1)
        assert (tmp_path / "tokens" / "imported").exists()
    finally:
        sys.modules.pop("faultplug", None)


class Raises(controllers.Controller):
    def __call__(self, t, x, r):
        if t >= 0.2:
            raise RuntimeError("boom")
        return np.zeros(2)


class WrongShape(controllers.Controller):
    def __call__(self, t, x, r):
        return np.zeros(3) if t >= 0.2 else np.zeros(2)


class NotFinite(controllers.Controller):
    def __call__(self, t, x, r):
        return np.array([np.inf, 0.0]) if t >= 0.2 else np.zeros(2)


@pytest.mark.parametrize("cls, words", [(Raises, "RuntimeError"), (WrongShape, "shape (3,)"),
                                        (NotFinite, "torque inf")])
def test_a_controller_fault_is_status_error_exit_3_with_the_logs_up_to_there(tiny, tmp_path, capsys, cls, words):
    with registered({"test_fault": cls}):
        rc = run.main([str(tiny), "--set", "controller.name=test_fault", "--set", "controller.params={}",
                       "--out", str(tmp_path)])
    assert rc == 3
    assert words in capsys.readouterr().err
    record = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert record["status"] == "error" and words in record["reason"]
    log = mcap_log.read(next(tmp_path.glob("*.mcap")))
    assert log.complete and log.metadata["result"]["status"] == "error"
    assert log.topics["/mip/state"]["t"][-1] == pytest.approx(0.2)
    assert next(tmp_path.glob("*.rrd")).stat().st_size > 0 and not list(tmp_path.glob(".*part*"))


def _wait_for(predicate, timeout=60.0):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out waiting"
        time.sleep(0.05)


def test_an_interrupted_run_keeps_finalized_logs_and_exits_130(tmp_path):
    procs = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = tmp_path / sig.name
        cmd = [sys.executable, "-m", "mip_mj.run", "disturbance", "--set", "sim.duration=3000", "--out", str(out)]
        procs[sig] = out, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for sig, (out, proc) in procs.items():
        _wait_for(lambda out=out: any(p.stat().st_size > 50_000 for p in out.glob(".*.mcap.part-*")))  # 1st chunk
        proc.send_signal(sig)
    for out, proc in procs.values():
        err = proc.communicate(timeout=120)[1]
        assert proc.returncode == 130, err
        assert "Traceback" not in err and "interrupted" in err
        record = json.loads(next(out.glob("*.json")).read_text())
        assert record["status"] == "interrupted"
        with open(next(out.glob("*.mcap")), "rb") as f:  # finalized: the seeking reader has its summary
            summary = make_reader(f).get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        t = mcap_log.read(next(out.glob("*.mcap"))).topics["/mip/state"]["t"]
        assert np.allclose(np.diff(t), 0.001) and t[-1] == pytest.approx(record["duration"])  # every sample
        assert next(out.glob("*.rrd")).exists() and not list(out.glob(".*part*"))


def test_an_interrupt_before_the_first_sample_keeps_the_initial_state(tiny, tmp_path, monkeypatch, capsys):
    def interrupted(ep, ctrl):
        def advance(k_stop):
            raise KeyboardInterrupt  # as a SIGTERM arriving just as the loop starts

        return advance

    monkeypatch.setattr(loop, "python_stepper", interrupted)
    monkeypatch.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
    assert run.main([str(tiny), "--out", str(tmp_path)]) == 130
    assert "Traceback" not in capsys.readouterr().err
    record = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert record["status"] == "interrupted" and "t = 0.000 s" in record["reason"]
    state = mcap_log.read(next(tmp_path.glob("*.mcap"))).topics["/mip/state"]
    assert list(state["t"]) == [0.0] and not list(tmp_path.glob(".*part*"))


def test_concurrent_runs_into_one_folder_all_succeed(tiny, tmp_path):
    cmd = [sys.executable, "-m", "mip_mj.run", str(tiny), "--set", "sim.duration=0.2", "--no-rerun",
           "--out", str(tmp_path / "o")]
    procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    # in the same second: the second takes -2. Both run to a verdict (this 0.1 s window after the
    # pulse counts its transient as chattering, 10.2 N·m/s: exit 1), neither is refused (2) or fails (3)
    codes = [p.wait(timeout=120) for p in procs]
    assert codes[0] == codes[1] and codes[0] in (0, 1)
    assert len(list((tmp_path / "o").glob("*.json"))) == 2 and len(list((tmp_path / "o").glob("*.mcap"))) == 2
    assert not list((tmp_path / "o").glob(".*"))  # reservations released


@pytest.mark.parametrize("extra", [[], ["--no-mcap"]])
def test_a_full_disk_is_exit_3_and_leaves_no_part_file(tmp_path, extra):
    def small_files():  # every write past 1 MiB fails (EFBIG), as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))

    r = subprocess.run([sys.executable, "-m", "mip_mj.run", "disturbance", "--set", "sim.duration=6",
                        "--out", str(tmp_path), *extra], preexec_fn=small_files, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 3, r.stderr
    one_error_line(r.stderr, "cannot write logs")
    assert not list(tmp_path.glob("*part*")) and not list(tmp_path.glob(".*"))


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_a_sweep_with_a_hanging_and_a_dying_episode_finishes_with_every_row(tiny, plugin, tmp_path, executor):
    if executor == "ray":
        pytest.importorskip("ray")
    out = tmp_path / "s"
    r = subprocess.run([sys.executable, "-m", "mip_mj.sweep", str(tiny), "-n", "3", "--workers", "2",
                        "--executor", executor,
                        "--plugin", "faultplug", "--set", "controller.name=faultplug:Faulty",
                        "--set", "sweep.keep_worst=0", "--set", "controller.params={}", "--episode-timeout", "3",
                        "--out", str(out)],
                       env=plugin, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr  # the two unfinished episodes fail the success rate
    rows = [line.split(",") for line in (out / "results.csv").read_text().splitlines()[1:]]
    status = sorted(row[COLUMNS.index("status")] for row in rows)
    assert len(rows) == 3 and status == ["crashed", "ok", "timeout"]
    assert json.loads((out / "summary.json").read_text())["episodes"] == 3


def _sweep_rows(tiny, plugin, tmp_path, controller, n, workers):
    out = tmp_path / "s"
    r = subprocess.run([sys.executable, "-m", "mip_mj.sweep", str(tiny), "-n", str(n), "--workers", str(workers),
                        "--plugin", "faultplug", "--set", f"controller.name=faultplug:{controller}",
                        "--set", "sweep.keep_worst=0", "--set", "controller.params={}", "--episode-timeout", "3",
                        "--out", str(out)],
                       env=plugin, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr
    rows = [line.split(",") for line in (out / "results.csv").read_text().splitlines()[1:]]
    return [(row[COLUMNS.index("status")], row[COLUMNS.index("reason")]) for row in rows]


def test_a_worker_s_batch_pins_a_hang_and_a_crash_on_the_episodes_that_ran_them(tiny, plugin, tmp_path):
    """One worker gets the five episodes as one batch (set up together, then run in order):
    episode 0 hangs, then, in the new worker's batch, episode 1 dies; the others are ok."""
    rows = _sweep_rows(tiny, plugin, tmp_path, "Faulty", 5, 1)
    assert [s for s, _ in rows] == ["timeout", "crashed", "ok", "ok", "ok"], rows
    assert "exit code 7" in rows[1][1]


def test_a_crash_while_a_batch_is_set_up_is_each_episode_s_own_crashed_row(tiny, plugin, tmp_path):
    """A worker that dies setting up its batch cannot say which episode killed it: the batch's
    episodes run again one per batch, each giving its own row."""
    rows = _sweep_rows(tiny, plugin, tmp_path, "DiesInDesign", 3, 1)
    assert rows == [("crashed", "worker process died (exit code 9)")] * 3, rows


def _children(pid):
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(c) for c in f.read().split()]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG and /proc are Linux")
def test_sweep_workers_die_with_their_parent_and_ctrl_c_ends_a_hanging_sweep(tiny, plugin, tmp_path):
    cmd = [sys.executable, "-m", "mip_mj.sweep", str(tiny), "-n", "2", "--workers", "2", "--plugin", "faultplug",
           "--set", "controller.name=faultplug:Faulty", "--set", "controller.params={}", "--set", "sweep.keep_worst=0",
           "--out"]
    killed = subprocess.Popen([*cmd, str(tmp_path / "k")], env=plugin, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(_children(killed.pid)) == 2 and (tmp_path / "tokens" / "hang").exists())
    workers = _children(killed.pid)
    killed.kill()
    killed.wait()
    _wait_for(lambda: not any(Path(f"/proc/{w}").exists() and "zombie" not in Path(f"/proc/{w}/status").read_text()
                              for w in workers), timeout=10)
    (tmp_path / "tokens" / "die").touch()  # the next sweep: one episode hangs, the other runs
    (tmp_path / "tokens" / "hang").unlink()
    hung = subprocess.Popen([*cmd, str(tmp_path / "h")], env=plugin, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: (tmp_path / "tokens" / "hang").exists() and (tmp_path / "h" / "episodes.jsonl").exists()
              and (tmp_path / "h" / "episodes.jsonl").read_text().count("\n") == 1)
    hung.send_signal(signal.SIGINT)
    err = hung.communicate(timeout=90)[1]  # a loaded CI machine: the bound is on hanging, not on speed
    assert hung.returncode == 130 and "Traceback" not in err
    assert len((tmp_path / "h" / "results.csv").read_text().splitlines()) == 2  # header + the finished episode


def test_resume_is_idempotent_locked_and_redoes_a_torn_journal_line(tiny, tmp_path, capsys):
    out = tmp_path / "s"
    args = [str(tiny), "-n", "3", "--workers", "2", "--out", str(out)]
    rc = sweep.main(args)
    first = (out / "results.csv").read_text()
    worst_files = sorted(p.name for p in (out / "worst").iterdir())
    assert len(worst_files) == 4  # .json, .mcap, .rrd and the standalone .yaml of the worst episode
    assert sweep.main([*args, "--resume"]) == rc  # nothing left to run; worst/ not logged again
    assert sorted(p.name for p in (out / "worst").iterdir()) == worst_files
    journal = out / "episodes.jsonl"
    lines = journal.read_text().splitlines()
    journal.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])  # a kill cut the last line
    capsys.readouterr()
    assert sweep.main([*args, "--resume"]) == rc
    assert "torn" in capsys.readouterr().err
    assert (out / "results.csv").read_text() == first and len(journal.read_text().splitlines()) == 3
    with open(out / ".sweep.lock", "a") as held:  # another sweep holds the folder
        fcntl.flock(held, fcntl.LOCK_EX)
        assert sweep.main([*args, "--resume"]) == 2
    one_error_line(capsys.readouterr().err, "another sweep is running")


def test_ctrl_c_during_the_figures_still_writes_the_summary(tiny, tmp_path, monkeypatch):
    def interrupted(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_command, "write_figures", interrupted)
    out = tmp_path / "s"
    assert sweep.main([str(tiny), "-n", "2", "--workers", "1", "--out", str(out)]) == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["episodes"] == 2


def test_sweep_size_bounds_are_bad_input(tiny, tmp_path, capsys):
    assert sweep.main([str(tiny), "-n", "10000000", "--out", str(tmp_path / "s")]) == 2
    assert sweep.main([str(tiny), "--set", "sim.duration=1e6", "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "s").exists()


@pytest.fixture(scope="module")
def good_mcap(tmp_path_factory):
    out = tmp_path_factory.mktemp("good")
    assert run.main(["disturbance", "--set", "sim.duration=2", "--set", "disturbances=[]", "--no-rerun",
                     "--out", str(out)]) in (0, 1)
    return next(out.glob("*.mcap"))


def test_replay_refuses_every_corrupt_or_foreign_input_in_one_line(good_mcap, tmp_path, capsys):
    data = good_mcap.read_bytes()
    flipped = bytearray(data)
    for i in range(len(data) // 3, len(data) // 3 + 64):  # bit flips inside a compressed chunk
        flipped[i] ^= 0xFF
    cases = {"four.mcap": data[:4], "empty.mcap": b"", "flipped.mcap": bytes(flipped),
             "foreign.mcap": b"\x89PNG\r\n\x1a\n" + bytes(200), "garbage.rrd": os.urandom(500)}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    for name in [*cases, "."]:
        src = tmp_path / name
        assert replay.main([str(src), "--save", str(tmp_path / f"{name}.out.rrd")]) == 2, name
        one_error_line(capsys.readouterr().err, str(src))
        assert not (tmp_path / f"{name}.out.rrd").exists()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])  # truncated but recoverable
    assert replay.main([str(tmp_path / "cut.mcap"), "--save", str(tmp_path / "cut.rrd")]) == 0
    assert "truncated" in capsys.readouterr().err


def test_a_stop_while_a_chunk_is_handed_on_loses_no_sample():
    """A Ctrl-C that arrives as the loop hands a chunk to its sink, before the sink could hold it
    off itself, is held by the loop: the chunk is delivered, then the episode ends interrupted,
    and the sink has every sample simulated, each once."""
    sc = load("disturbance", overrides=["sim.duration=5"])
    got = []

    def sink(chunk):
        if not got:
            os.kill(os.getpid(), signal.SIGINT)  # as the first chunk is handed on
        got.append(chunk.t[: chunk.n].copy())

    traj = loop.simulate(sc, sink=sink, keep_on_interrupt=True)
    assert traj.status == "interrupted" and traj.n == 1000, (traj.status, traj.n)  # after the first chunk
    assert len(got) == 1
    np.testing.assert_array_equal(np.concatenate(got), traj.t[: traj.n])
