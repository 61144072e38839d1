"""``replay --web``: serves on localhost, prints the recording's URL, and its viewer ends with
it (SIGTERM, or the replay killed outright) leaving no listener and no temporary files."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import unquote

import pytest

from mip_mj import run

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def mcap_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("web")
    assert run.main(["nominal", "--out", str(out), "--no-rerun", "--set", "sim.duration=1"]) in (0, 1)  # 1 s: unsettled
    return next(out.glob("*.mcap"))


def free_ports(n):
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def listening(port):
    """Local addresses listening on ``port`` (from /proc/net/tcp*, so any bind address counts)."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:  # 0A: LISTEN
                found.append(addr)
    return found


def processes_with(text):
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def start(mcap_file, tmp_path):
    web, grpc = free_ports(2)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "mip_mj.replay", str(mcap_file), "--web", "--port", str(web),
                             "--grpc-port", str(grpc)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    deadline = time.monotonic() + 60
    while not (listening(web) and listening(grpc)):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.2)
    return proc, web, grpc, tmp


def assert_gone(web, grpc, tmp):
    deadline = time.monotonic() + 10
    while (listening(web) or listening(grpc) or processes_with(f"--port {grpc}")) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert listening(web) == [] and listening(grpc) == []
    assert processes_with(f"--port {grpc}") == []
    assert list(tmp.iterdir()) == []  # the rebuilt recording is gone


def test_web_replay_binds_localhost_prints_the_url_and_ends_on_sigterm(mcap_file, tmp_path):
    proc, web, grpc, tmp = start(mcap_file, tmp_path)
    assert set(listening(web)) == {"0100007F"} and set(listening(grpc)) == {"0100007F"}  # 127.0.0.1 only
    assert list(tmp.glob("mip-replay-*/*.rrd"))  # the recording rebuilt from the MCAP, in TMPDIR
    proc.send_signal(signal.SIGTERM)
    out, _err = proc.communicate(timeout=30)
    assert proc.returncode == 0
    url = f"http://127.0.0.1:{web}/?url="
    line = next(ln.strip() for ln in out.splitlines() if ln.strip().startswith(url))
    assert unquote(line[len(url):]) == f"rerun+http://127.0.0.1:{grpc}/proxy"
    assert_gone(web, grpc, tmp)


def test_web_viewer_ends_when_the_replay_is_killed(mcap_file, tmp_path):
    proc, web, grpc, _tmp = start(mcap_file, tmp_path)
    proc.kill()  # SIGKILL: no handler runs; the viewer's parent-death signal must end it
    proc.wait()
    proc.stdout.close()
    proc.stderr.close()
    deadline = time.monotonic() + 10
    while (listening(web) or listening(grpc)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert listening(web) == [] and listening(grpc) == []
    assert processes_with(f"--port {grpc}") == []


def test_a_stop_signal_while_rebuilding_is_not_reported_as_a_bad_file(tmp_path, monkeypatch):
    """SIGTERM during the (long) rebuild of a big log stops the replay; it is no corrupt input."""
    from mip_mj import replay as replay_cmd
    from mip_mj.errors import StopSignalError

    def stopped(path, log=None):
        raise StopSignalError(15)

    monkeypatch.setattr(replay_cmd.mcap_log, "iter_pieces", stopped)
    with pytest.raises(StopSignalError):
        replay_cmd.rebuild(tmp_path / "x.mcap", tmp_path / "x.rrd")
