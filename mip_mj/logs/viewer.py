"""The Rerun viewer as a child process that ends with this one.

The ``rerun`` on PATH is a Python wrapper that starts the real binary as *its* child, so
killing the wrapper orphaned the viewer (it kept listening under PID 1). Here the binary is
started directly, in its own process group, with ``PR_SET_PDEATHSIG`` (Linux): it gets
SIGTERM when this process dies, even by SIGKILL. SIGINT, SIGTERM and SIGHUP here stop it
(TERM, then KILL after a grace period) before returning.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from mip_mj.errors import StopSignalError

PR_SET_PDEATHSIG = 1
GRACE_S = 3.0  # s between SIGTERM and SIGKILL of the viewer


@dataclass(frozen=True)
class WebServe:
    """Where the web viewer listens: ``bind`` address, HTTP port, gRPC (proxy) port."""

    bind: str = "127.0.0.1"
    web_port: int = 9090
    grpc_port: int = 9876

    @property
    def host(self) -> str:
        """The host name a browser uses: the bind address, or this machine's name for 0.0.0.0 / ::."""
        return os.uname().nodename if self.bind in ("0.0.0.0", "::") else self.bind

    def url(self) -> str:
        """The URL that opens the served recording (viewer page + the gRPC proxy it reads)."""
        proxy = f"rerun+http://{self.host}:{self.grpc_port}/proxy"
        return f"http://{self.host}:{self.web_port}/?url={quote(proxy, safe='')}"

    def args(self) -> list[str]:
        return ["--serve-web", "--bind", self.bind, "--port", str(self.grpc_port),
                "--web-viewer-port", str(self.web_port)]


def viewer_binary() -> str:
    """The real ``rerun`` binary (rerun-sdk's ``rerun_cli`` package), else ``rerun`` on PATH."""
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun")
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux; elsewhere a no-op)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`StopSignalError` (SIGINT raises KeyboardInterrupt) while inside."""
    def handler(signum, frame):
        raise StopSignalError(signum)
    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def stop(proc: subprocess.Popen) -> None:
    """End the viewer's process group: SIGTERM, then SIGKILL after :data:`GRACE_S`."""
    for sig, wait in ((signal.SIGTERM, GRACE_S), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue


def run_viewer(args: list[str]) -> int:
    """Run ``rerun ARGS`` until it exits or this process is told to stop; returns its exit code
    (0 when stopped by SIGINT, SIGTERM or SIGHUP here). The viewer never outlives this call."""
    with stop_on_signals():
        proc = None
        try:
            proc = subprocess.Popen([viewer_binary(), *args], preexec_fn=_die_with_parent, start_new_session=True)
            return proc.wait()
        except (KeyboardInterrupt, StopSignalError):
            return 0
        finally:
            if proc is not None and proc.poll() is None:
                stop(proc)
