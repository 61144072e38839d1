"""A run's logs written by a second process, the log writer, so that none of the logging
work — the MCAP chunks' lay-out, compression, CRCs and writes, the Rerun series' change
points and sends, Rerun's own encoder threads — shares the core the episode's loop runs on
(README, "Performance").

:class:`LogProcess` is a chunk sink in the run's process. :meth:`~LogProcess.open` forks the
writer — before the run's process has imported rerun, whose runtime threads a fork would not
carry over — which makes the log sinks (importing rerun itself), opens them on the model and
trajectory it inherited, and says it is ready (≈0.3 s; the run waits for it, as it waited
for its own import of rerun before). Each chunk is then packed into one float64 block (the
fields the sinks read) and written to a pipe; the writer unpacks it and feeds its sinks, so
the files hold what sinks in the run's process write (tested). :meth:`~LogProcess.close`
sends the result and waits for the writer to close its sinks.

Faults: Ctrl-C reaches the run only (the writer ignores SIGINT; the run ends its episode and
closes the logs as usual). :meth:`~LogProcess.abort` (the run failing) stops the writer with
SIGTERM: its sinks drop their unfinished files. A writer that fails (a full disk) is the
run's failure: its error is raised in the run's process at the next chunk or at ``close``.
When the run's process dies (SIGKILL), the writer sees the pipe close without a result: it
writes every chunk it was handed, leaves the MCAP unfinished (``.part``, recoverable, as a
killed run always left it) and finishes the Rerun recording.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj.trajectory import Trajectory

#: What a chunk carries to the writer, in this order (the Trajectory arrays its sinks read).
FIELDS = ("t", "state", "reference", "u_cmd", "u", "disturbance", "signals", "qpos")
STOP = (signal.SIGINT, signal.SIGTERM)
READY_TIMEOUT_S = 60.0
PIPE_BYTES = 1 << 20  # ~3 one-second chunks in flight: the run never waits on a writer that keeps up
CLOSE = b"close"  # the message that ends the logs (then the result, as JSON)


def available() -> bool:
    """Whether a log writer process can run here: it needs ``fork`` (Linux; macOS's
    frameworks are not fork-safe) from a process with one thread (a fork copies only the
    calling thread, and another's locks with it: a sweep's progress-bar monitor, Ray's
    threads) that has not imported rerun, and not ``MIP_MJ_LOGS_IN_PROCESS=1`` (the sinks in
    the run's process, as before)."""
    if sys.platform != "linux" or "rerun" in sys.modules or os.environ.get("MIP_MJ_LOGS_IN_PROCESS") == "1":
        return False
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


class StoppedError(Exception):
    """The writer was told to stop (SIGTERM from :meth:`LogProcess.abort`)."""


def _stop(signum: int, _frame: object) -> None:
    raise StoppedError(signal.Signals(signum).name)


def columns_of(traj: Trajectory) -> dict[str, slice]:
    """Each field's columns in a packed chunk."""
    widths = [1 if f == "t" else getattr(traj, f).shape[1] for f in FIELDS]
    at = np.cumsum([0, *widths]).tolist()
    return {f: slice(a, b) for f, a, b in zip(FIELDS, at[:-1], at[1:], strict=True)}


def pack(chunk: Trajectory, columns: dict[str, slice]) -> tuple[bytes, np.ndarray]:
    """A chunk as the writer receives it: (its start and n, int64; its :data:`FIELDS` side
    by side, float64 (n, columns))."""
    n = chunk.n
    block = np.empty((n, columns["qpos"].stop))
    for f, c in columns.items():
        block[:, c] = getattr(chunk, f)[:n] if f != "t" else chunk.t[:n, None]
    return np.array([chunk.start, n], np.int64).tobytes(), block


def unpack(head: bytes, body: bytes, template: Trajectory, columns: dict[str, slice]) -> Trajectory:
    """The chunk :func:`pack` packed, as a piece of ``template`` (the episode's trajectory: its
    records and its other arrays), its arrays views of ``body``."""
    start, n = (int(v) for v in np.frombuffer(head, np.int64))
    block = np.frombuffer(body, np.float64).reshape(n, -1)
    arrays = {f: block[:, c] if f != "t" else block[:, c.start] for f, c in columns.items()}
    return dataclasses.replace(template, **arrays, n=n, start=start)


def _write(make_sinks: Callable[[], Any], model: mujoco.MjModel, traj: Trajectory, chunks: Connection,
           run_end: Connection, status: Connection) -> None:
    """The writer process: the sinks ``make_sinks()`` fed with every chunk that arrives."""
    run_end.close()  # only the run may hold its end open: its closing without a result is its death
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle
    signal.signal(signal.SIGTERM, _stop)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP)
    try:
        sinks = make_sinks()
        try:
            sinks.open(model, traj)
            status.send(("ready",))
            columns = columns_of(traj)
            while True:
                try:
                    head = chunks.recv_bytes()
                    if head.startswith(CLOSE):
                        sinks.close(json.loads(head[len(CLOSE):]))
                        break
                    body = chunks.recv_bytes()
                except (EOFError, OSError):  # the run died (mid-chunk, perhaps): keep what it handed on
                    sinks.orphaned()
                    break
                sinks(unpack(head, body, traj, columns))
        except BaseException:
            sinks.abort()
            raise
    except BaseException as e:
        status.send((type(e).__name__, getattr(e, "errno", None), getattr(e, "strerror", None), str(e)))
        os._exit(1)  # no clean-up of what the run's process owns (its files, its buffers)
    os._exit(0)


class LogProcess:
    """A chunk sink that has the writer process write the logs (see the module docstring):
    ``make_sinks()``, run in the writer, gives its sinks (an object with ``open``, a call per
    chunk, ``close(result)``, ``abort`` and ``orphaned``); ``files``: the final paths they
    write, whose ``.part`` files :meth:`abort` removes if the writer could not."""

    def __init__(self, make_sinks: Callable[[], Any], files: list[Path]) -> None:
        self.make_sinks, self.files = make_sinks, files
        self.proc: multiprocessing.process.BaseProcess | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Fork the writer (it inherits the model and the trajectory's layout) and wait until it is ready."""
        ctx = multiprocessing.get_context("fork")
        chunks, self.chunks = ctx.Pipe(duplex=False)
        self.status, status = ctx.Pipe(duplex=False)
        try:
            fcntl.fcntl(self.chunks.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except OSError:  # above this system's pipe-max-size: the default size only makes the run wait more
            pass
        self.columns = columns_of(traj)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP)  # no Ctrl-C before the writer ignores it
        try:
            self.proc = ctx.Process(target=_write, args=(self.make_sinks, model, traj, chunks, self.chunks, status),
                                    daemon=True)
            self.proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        chunks.close()
        status.close()
        if not self.status.poll(READY_TIMEOUT_S):
            self.abort()
            raise RuntimeError("the log writer process did not start")
        if self.status.recv() != ("ready",):
            self.proc.join()
            self._raise()

    def __call__(self, chunk: Trajectory) -> None:
        """Hand the chunk to the writer (a writer that has failed fails the run here)."""
        if self.proc is None or self.proc.exitcode is not None:
            self._raise()
        head, block = pack(chunk, self.columns)
        try:
            self.chunks.send_bytes(head)
            self.chunks.send_bytes(block)
        except BrokenPipeError:  # the writer has just ended: its error, not the pipe's, is the run's
            self.proc.join()
            self._raise()

    def close(self, result: dict[str, Any]) -> None:
        """End the logs with ``result`` (the MCAP's last metadata) and wait until the writer
        has closed them (every file linked into place)."""
        assert self.proc is not None
        try:
            self.chunks.send_bytes(CLOSE + json.dumps(result).encode())
        except BrokenPipeError:  # it has ended already: its exit code and error say why
            pass
        self.chunks.close()
        self.proc.join()
        if self.proc.exitcode != 0:
            self._raise()

    def abort(self) -> None:
        """Stop the writer; its sinks drop their unfinished files (removed here if it could not)."""
        if self.proc is None:
            return
        if self.proc.exitcode is None:
            self.proc.terminate()
        self.chunks.close()
        self.proc.join()
        for f in self.files:
            for pid in (os.getpid(), self.proc.pid):
                f.with_name(f".{f.name}.part-{pid}").unlink(missing_ok=True)

    def _raise(self) -> None:
        if self.status.poll():
            name, errno, strerror, text = self.status.recv()
        else:
            name, errno, strerror, text = "", None, None, "the log writer process ended without a word"
        if errno is not None:
            raise OSError(errno, strerror)
        raise RuntimeError(f"log writer: {name}: {text}" if name else text)
