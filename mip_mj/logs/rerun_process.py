"""The run's Rerun recording written by a second process, so that none of the Rerun work
(the series' change points, the sends, Rerun's encoder threads) shares the loop's core
(README, "Performance").

:class:`RerunProcess` is a chunk sink in the run's process: :meth:`~RerunProcess.open` forks
the recorder — before the run's process has imported rerun, whose runtime threads a fork
would not carry over — which imports rerun, opens a :class:`mip_mj.logs.rerun.RerunSink` on
the model and trajectory it inherited, and says it is ready (≈0.3 s; the run waits for it, as
it waited for its own import of rerun before). Each chunk is then packed into one float64
block (the fields the Rerun sink reads) and written to a pipe; the recorder feeds it to its
sink, so the recording holds what a sink in the run's process would (the same sends, tested).
The run closing its end of the pipe is the recording's end: the recorder closes the sink
(``close``), or, when the run's process died mid-chunk, finishes with the chunks it has.
Ctrl-C reaches the run only (the recorder ignores SIGINT); :meth:`~RerunProcess.abort` (the
run's logs failing) stops the recorder with SIGTERM, which drops its unfinished file. A
recorder that fails is the run's failure: its error is raised in the run's process at the
next chunk or at ``close``.
"""

from __future__ import annotations

import dataclasses
import fcntl
import multiprocessing
import os
import signal
import sys
from multiprocessing.connection import Connection
from pathlib import Path

import mujoco
import numpy as np

from mip_mj.trajectory import Trajectory
from mip_mj.windows import Window

#: What a chunk carries to the recorder, in this order (the Trajectory arrays its sink reads).
FIELDS = ("t", "state", "reference", "u_cmd", "u", "disturbance", "signals", "qpos")
STOP = (signal.SIGINT, signal.SIGTERM)
READY_TIMEOUT_S = 60.0
PIPE_BYTES = 1 << 20  # ~3 one-second chunks in flight: the run never waits on a recorder that keeps up


def available() -> bool:
    """Whether a recorder process can run here: it needs ``fork`` (Linux; macOS's frameworks
    are not fork-safe), a run's process that has not imported rerun, and not
    ``MIP_MJ_RERUN_IN_PROCESS=1`` (the sink in the run's process, as before)."""
    return (sys.platform == "linux" and "rerun" not in sys.modules
            and os.environ.get("MIP_MJ_RERUN_IN_PROCESS") != "1")


class StoppedError(Exception):
    """The recorder was told to stop (SIGTERM from :meth:`RerunProcess.abort`)."""


def _stop(signum: int, _frame: object) -> None:
    raise StoppedError(signal.Signals(signum).name)


def columns_of(traj: Trajectory) -> dict[str, slice]:
    """Each field's columns in a packed chunk."""
    widths = [1 if f == "t" else getattr(traj, f).shape[1] for f in FIELDS]
    at = np.cumsum([0, *widths]).tolist()
    return {f: slice(a, b) for f, a, b in zip(FIELDS, at[:-1], at[1:], strict=True)}


def pack(chunk: Trajectory, columns: dict[str, slice]) -> tuple[bytes, np.ndarray]:
    """A chunk as the recorder receives it: (its start and n, int64; its :data:`FIELDS` side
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


def _record(rrd: Path, pose_every: int, windows: list[Window], model: mujoco.MjModel, traj: Trajectory,
            chunks: Connection, run_end: Connection, status: Connection) -> None:
    """The recorder process: every chunk that arrives on ``chunks`` into the recording ``rrd``."""
    run_end.close()  # only the run may hold its end open: its closing is the recording's end
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle
    signal.signal(signal.SIGTERM, _stop)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP)
    try:
        from mip_mj.logs.rerun import RerunSink  # rerun, imported in this process only

        sink = RerunSink(rrd, pose_every, windows)
        sink.open(model, traj)
        status.send(("ready",))
        columns = columns_of(traj)
        try:
            while True:
                try:
                    head, body = chunks.recv_bytes(), chunks.recv_bytes()
                except (EOFError, OSError):  # the run's end closed (done, or it died mid-chunk)
                    break
                sink(unpack(head, body, traj, columns))
            sink.close()
        except BaseException:
            sink.abort()
            raise
    except BaseException as e:
        status.send((type(e).__name__, getattr(e, "errno", None), getattr(e, "strerror", None), str(e)))
        os._exit(1)  # no clean-up of what the run's process owns (its files, its buffers)
    os._exit(0)


class RerunProcess:
    """A chunk sink that has the recorder process write the .rrd ``path`` (see the module
    docstring); the arguments are :class:`mip_mj.logs.rerun.RerunSink`'s."""

    def __init__(self, path: Path, pose_every: int = 1, windows: list[Window] = ()) -> None:
        if path.exists():
            raise FileExistsError(f"{path} exists; not overwriting")
        self.path, self.pose_every, self.windows = path, pose_every, list(windows)
        self.proc: multiprocessing.process.BaseProcess | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Fork the recorder (it inherits the model and the trajectory's layout) and wait until it is ready."""
        ctx = multiprocessing.get_context("fork")
        chunks, self.chunks = ctx.Pipe(duplex=False)
        self.status, status = ctx.Pipe(duplex=False)
        try:
            fcntl.fcntl(self.chunks.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except OSError:  # above this system's pipe-max-size: the default size only makes the run wait more
            pass
        self.columns = columns_of(traj)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP)  # no Ctrl-C before the recorder ignores it
        try:
            self.proc = ctx.Process(target=_record, args=(self.path, self.pose_every, self.windows, model, traj,
                                                          chunks, self.chunks, status), daemon=True)
            self.proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        chunks.close()
        status.close()
        if not self.status.poll(READY_TIMEOUT_S):
            self.abort()
            raise RuntimeError("the Rerun recorder process did not start")
        if self.status.recv() != ("ready",):
            self.proc.join()
            self._raise()

    def __call__(self, chunk: Trajectory) -> None:
        """Hand the chunk to the recorder (a recorder that has failed fails the run here)."""
        if self.proc is None or self.proc.exitcode is not None:
            self._raise()
        head, block = pack(chunk, self.columns)
        self.chunks.send_bytes(head)
        self.chunks.send_bytes(block)

    def close(self) -> Path:
        """End the recording (the recorder closes its sink: the last sends, the blueprint, the
        flush, the file linked into place) and return its path."""
        assert self.proc is not None
        self.chunks.close()
        self.proc.join()
        if self.proc.exitcode != 0:
            self._raise()
        return self.path

    def abort(self) -> None:
        """Stop the recorder; it drops its unfinished file."""
        if self.proc is None:
            return
        if self.proc.exitcode is None:
            self.proc.terminate()
        self.chunks.close()
        self.proc.join()
        self.path.with_name(f".{self.path.name}.part-{self.proc.pid}").unlink(missing_ok=True)  # if it was killed

    def _raise(self) -> None:
        if self.status.poll():
            name, errno, strerror, text = self.status.recv()
        else:
            name, errno, strerror, text = "", None, None, "the Rerun recorder process ended without a word"
        if errno is not None:
            raise OSError(errno, strerror)
        raise RuntimeError(f"Rerun recording: {name}: {text}" if name else text)
