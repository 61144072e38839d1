"""The log writer process (mip_mj/logs/log_process.py): what crosses the pipe is the chunk,
exactly; the MCAP and the recording it writes hold what the sinks in the run's process write;
Ctrl-C to the whole process group, a SIGKILL of the run and a failing writer each end as they
should. The writer needs a run's process that has not imported rerun (this one has), so the
runs are subprocesses."""

import copy
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

from mip_mj.logs import chunk_ring
from mip_mj.logs import mcap as mcap_log
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate

ROOT = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))
RUN = [sys.executable, "-m", "mip_mj.run", "disturbance"]


def _stats(rrd: Path) -> tuple[set[str], str]:
    """The entities of a recording and its row count (``rerun rrd stats``)."""
    txt = subprocess.run([RERUN, "rrd", "stats", str(rrd)], capture_output=True, text=True).stdout
    entities = {w.rstrip(":") for w in txt.split() if w.startswith(("/world", "/plots", "/events"))}
    return entities, re.search(r"num_rows = ([^\n]+)", txt).group(1)


def _verifies(rrd: Path) -> bool:
    return subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True).returncode == 0


def _wait_for(predicate, timeout=60.0):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out waiting"
        time.sleep(0.05)


def test_a_chunk_crosses_the_pipe_exactly():
    chunks = []
    sc = load("disturbance", ["sim.duration=2.5", "disturbances.0.start=1", "sensor_noise.std={phi: 0.001}"])
    simulate(sc, sink=lambda c: chunks.append(copy.deepcopy(c)), stream=True)
    template = chunks[0]
    columns = chunk_ring.columns_of(template)
    ring = chunk_ring.Ring(columns["qpos"].stop, 1000, slots=2)
    for i, chunk in enumerate(chunks):  # 1000, 1000 and the last 501 samples; through the pipe and a slot
        piped = np.frombuffer(chunk_ring.pack(chunk, columns).tobytes(), np.float64)
        slotted = chunk_ring.pack(chunk, columns, ring.view(i % 2, chunk.n))
        for block in (piped, slotted):
            piece = chunk_ring.unpack(chunk.start, chunk.n, block, template, columns)
            assert (piece.n, piece.start, piece.signal_names) == (chunk.n, chunk.start, chunk.signal_names)
            for f in chunk_ring.FIELDS:
                assert np.array_equal(getattr(piece, f), getattr(chunk, f)[:chunk.n]), f
    assert [c.start for c in chunks] == [0, 1000, 2000]


def test_a_fresh_run_process_uses_the_writer():
    code = "import mip_mj.run, mip_mj.logs.log_process as p; print(p.available())"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "True"
    env = {**os.environ, "MIP_MJ_LOGS_IN_PROCESS": "1"}
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout.strip() == \
        "False"
    threaded = "import threading, time; threading.Thread(target=time.sleep, args=(60,), daemon=True).start(); " + code
    assert subprocess.run([sys.executable, "-c", threaded], capture_output=True, text=True).stdout.strip() == "False"


def test_the_writers_logs_are_the_in_process_sinks(tmp_path):
    """Also the first run after an install (empty caches): the run compiles its loop and solves
    its design while its writer, forked ahead, starts."""
    first_run = {"NUMBA_CACHE_DIR": str(tmp_path / "empty_cache"), "MIP_MJ_SOLVER_CACHE": str(tmp_path / "solvers")}
    runs = (("writer", {}), ("in_process", {"MIP_MJ_LOGS_IN_PROCESS": "1"}), ("first_run", first_run))
    for name, extra in runs:
        r = subprocess.run([*RUN, "--set", "sim.duration=12", "--out", str(tmp_path / name)], capture_output=True,
                           text=True, env={**os.environ, **extra})
        assert r.returncode == 0, r.stderr
    c, cl = next((tmp_path / "first_run").glob("*.rrd")), mcap_log.read(next((tmp_path / "first_run").glob("*.mcap")))
    a, b = (next((tmp_path / name).glob("*.rrd")) for name in ("writer", "in_process"))
    assert _verifies(c) and _stats(c) == _stats(a)
    assert _verifies(a) and _verifies(b)
    assert _stats(a) == _stats(b)
    assert len(_stats(a)[0]) > 20
    la, lb = (mcap_log.read(next((tmp_path / name).glob("*.mcap"))) for name in ("writer", "in_process"))
    assert la.complete and lb.complete and set(la.topics) == set(lb.topics)
    for other in (lb, cl):
        assert other.complete and set(other.topics) == set(la.topics)
        for topic in la.topics:  # every message, exactly (the files differ in their wall-clock origin)
            assert la.topics[topic].keys() == other.topics[topic].keys()
            for k in la.topics[topic]:
                assert np.array_equal(la.topics[topic][k], other.topics[topic][k], equal_nan=True), (topic, k)
        assert la.metadata["result"] == other.metadata["result"] and la.attachments == other.attachments


def test_ctrl_c_to_the_whole_process_group_ends_the_run_and_its_recording(tmp_path):
    """A terminal's Ctrl-C reaches the writer too: it ignores it, and finishes the logs once the run closes them."""
    proc = subprocess.Popen([*RUN, "--set", "sim.duration=3000", "--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for(lambda: any(p.stat().st_size > 50_000 for p in tmp_path.glob(".*.mcap.part-*")))
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    rrd = next(tmp_path.glob("*.rrd"))
    assert _verifies(rrd) and not list(tmp_path.glob(".*part*"))
    log = mcap_log.read(next(tmp_path.glob("*.mcap")))
    assert log.complete and log.metadata["result"]["status"] == "interrupted"


def test_a_killed_run_leaves_the_recording_of_what_it_handed_on(tmp_path):
    proc = subprocess.Popen([*RUN, "--set", "sim.duration=3000", "--out", str(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: any(p.stat().st_size > 500_000 for p in tmp_path.glob(".*.mcap.part-*")))
    proc.kill()  # the run only: its writer sees the pipe close
    proc.wait()
    _wait_for(lambda: list(tmp_path.glob("*.rrd")))  # the writer finishes the recording of what it has
    rrd = next(tmp_path.glob("*.rrd"))
    assert _verifies(rrd)
    assert not list(tmp_path.glob(".*.rrd.part-*"))
    part = next(tmp_path.glob(".*.mcap.part-*"))  # the MCAP stays the unfinished, recoverable log it was
    log = mcap_log.read(part)
    assert not log.complete and log.topics["/mip/state"]["t"][-1] > 1.0
    assert not list(tmp_path.glob("*.mcap"))


FAILING = textwrap.dedent("""
    import sys
    import mip_mj.logs.log_process as lp
    from mip_mj import run
    write = lp._write

    def failing(*args):  # runs in the writer: its Rerun sink fails at the third chunk, as on a full disk
        import mip_mj.logs.rerun as rerun_log
        call, calls = rerun_log.RerunSink.__call__, []

        def full(sink, chunk):
            calls.append(1)
            if len(calls) == 3:
                raise OSError(28, "No space left on device")
            call(sink, chunk)

        rerun_log.RerunSink.__call__ = full
        write(*args)

    lp._write = failing
    sys.exit(run.main(sys.argv[1:]))
""")


def test_a_failing_writer_fails_the_run_and_leaves_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-c", FAILING, "disturbance", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 3, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "[Errno 28] No space left on device" in lines[0], r.stderr
    assert list((tmp_path / "o").iterdir()) == []


SLOW_CLOSE = textwrap.dedent("""
    import sys, time
    import mip_mj.logs.log_process as lp
    from mip_mj import run
    close = lp.LogProcess.close

    def slow(self, result):  # the logs take a while to close, as a long run's do
        print("closing", file=sys.stderr, flush=True)
        time.sleep(2.0)
        close(self, result)

    lp.LogProcess.close = slow
    sys.exit(run.main(sys.argv[1:]))
""")


def test_a_stop_while_the_logs_close_waits_until_every_file_is_written(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SLOW_CLOSE, "disturbance", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stderr.readline().strip() == "closing"
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert {p.suffix for p in tmp_path.iterdir()} == {".json", ".mcap", ".rrd"}  # whole, none a .part
    assert _verifies(next(tmp_path.glob("*.rrd")))
    log = mcap_log.read(next(tmp_path.glob("*.mcap")))
    assert log.complete and log.metadata["result"]["status"] == "ok"  # the episode had ended


AHEAD = textwrap.dedent("""
    import os, sys, time
    from mip_mj.logs import log_process
    cancelled = log_process.fork_writer()
    cancelled.cancel()  # while it imports: it ends at once
    print(cancelled.proc.exitcode is not None)
    left = log_process.fork_writer()  # never handed a job: it ends when this process does
    print(left.proc.pid, flush=True)
    os._exit(0)
""")


def test_a_writer_forked_ahead_ends_when_its_run_logs_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-c", AHEAD], capture_output=True, text=True, cwd=ROOT)
    cancelled, pid = r.stdout.split()
    assert r.returncode == 0 and cancelled == "True", r.stderr

    def gone() -> bool:
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return True
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"  # a zombie, reaped by init
    _wait_for(gone)
    # the command: bad input after the fork is still one line and exit 2, with nothing written
    bad = subprocess.run([*RUN, "--set", "sim.duration=-1", "--out", str(tmp_path / "o")], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert not (tmp_path / "o").exists() or not list((tmp_path / "o").iterdir())
