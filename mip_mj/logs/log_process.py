"""A run's logs written by a second process, the log writer, so that none of the logging
work — the MCAP chunks' lay-out, compression, CRCs and writes, the Rerun series' change
points and sends, Rerun's own encoder threads — shares the core the episode's loop runs on
(README, "Performance").

:class:`LogProcess` is a chunk sink in the run's process. With the first chunk it forks the
writer — after the run has loaded its compiled loop (numba's machinery is inherited, not set
up again), before the run's process has imported rerun (whose runtime threads a fork would
not carry over) — which makes the log sinks (importing rerun itself) and opens them on the
model and trajectory it inherited (0.3–0.5 s, while the run goes on). Each chunk is packed
into one float64 block (the fields the sinks read, field by field) in memory shared with the writer
(:class:`Ring`), and where it is sent through a pipe; the writer unpacks it and feeds its
sinks, so the files hold what sinks in the run's process write (tested).
:meth:`~LogProcess.close` sends the result and waits for the writer to close its sinks.

Faults: Ctrl-C reaches the run only (the writer ignores SIGINT; the run ends its episode and
closes the logs as usual). :meth:`~LogProcess.abort` (the run failing) stops the writer with
SIGTERM: its sinks drop their unfinished files. A writer that fails (a full disk) is the
run's failure: its error is raised in the run's process at the next chunk or at ``close``.
When the run's process dies (SIGKILL), the writer sees the pipe close without a result: it
writes every chunk it was handed, leaves the MCAP unfinished (``.part``, recoverable, as a
killed run always left it) and finishes the Rerun recording.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj.logs import early_writer, writer_process
from mip_mj.logs.early_writer import available  # noqa: F401  (where a writer process can run)
from mip_mj.logs.writer_process import (  # noqa: F401  (the chunks' packing, used by the tests too)
    CLOSE,
    ESTIMATE_FIELDS,
    FIELDS,
    SLOTS,
    STOP,
    Ring,
    columns_of,
    pack,
    unpack,
    width,
)
from mip_mj.sim.trajectory import Trajectory

READY_TIMEOUT_S = 60.0
#: Whether the run waits, at its first chunk, until the writer is ready (has imported rerun and
#: opened the files, 0.3–0.5 s) before it goes on: off, the run simulates on while the writer
#: starts (the ring holds 16 s); the bench turns it on, so that the writer's start is a fixed
#: cost, the same in a long run and a short one, and times it (``last_start_s``, s).
wait_for_writer = False
last_start_s = 0.0


class LogProcess:
    """A chunk sink that has the writer process write the logs (see the module docstring):
    ``make_sinks()``, run in the writer, gives its sinks (an object with ``open``, a call per
    chunk, ``close(result)``, ``abort`` and ``orphaned``); ``files``: the final paths they
    write, whose ``.part`` files :meth:`abort` removes if the writer could not; ``estimate``:
    the chunks carry ``measured`` too (:data:`ESTIMATE_FIELDS`), for logs that record it."""

    def __init__(self, make_sinks: Callable[[], Any], files: list[Path], estimate: bool = False) -> None:
        self.make_sinks, self.files = make_sinks, files
        self.fields = ESTIMATE_FIELDS if estimate else FIELDS
        self.proc: multiprocessing.process.BaseProcess | None = None
        self.model: mujoco.MjModel | None = None
        self.traj: Trajectory | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Take the model and the trajectory's layout; the writer is forked with the first
        chunk (:meth:`_start`), once the run has loaded its compiled loop: the writer inherits
        numba's machinery then, where forked before it would set it up again itself (≈0.3 s)."""
        self.model, self.traj = model, traj

    def _start(self, rows: int) -> None:
        """Start the writer: hand the prestarted one its job, or fork one (it inherits the model
        and the trajectory's layout); wait until it is ready only with :data:`wait_for_writer`."""
        self.columns = columns_of(self.traj, self.fields)
        self.sent = self.in_flight = 0
        if not self._hand_over(early_writer.take(), rows):
            self._fork(rows)
        if not wait_for_writer:  # the run goes on while the writer starts; the ring holds its first seconds
            return
        waited = time.perf_counter()
        if not self.status.poll(READY_TIMEOUT_S):
            self.abort()
            raise RuntimeError("the log writer process did not start")
        if self.status.recv() != ("ready",):
            self.proc.join()
            self._raise()
        global last_start_s
        last_start_s = time.perf_counter() - waited

    def _hand_over(self, early: early_writer.Prestarted | None, rows: int) -> bool:
        """Give the writer forked at the command's start (:mod:`mip_mj.logs.early_writer`) its
        job, with a ring in a memfd it maps; False when there is none, or it has died."""
        if early is None:
            return False
        fd = os.memfd_create("mip-mj-chunks")
        try:
            os.ftruncate(fd, SLOTS * rows * width(self.columns) * 8)
            self.ring = Ring(width(self.columns), rows, fd=fd)
            early.hand_over((self.make_sinks, self.model, self.traj, self.columns, width(self.columns), rows, SLOTS),
                            fd)
        except OSError:  # it ended before its job (killed): fork one as without it
            early_writer.close(early)
            return False
        finally:
            os.close(fd)
        self.proc, self.chunks, self.freed, self.status = early.proc, early.chunks, early.freed, early.status
        return True

    def _fork(self, rows: int) -> None:
        """Fork the writer now (it inherits the model and the trajectory's layout)."""
        ctx = multiprocessing.get_context("fork")
        chunks, self.chunks = ctx.Pipe(duplex=False)
        self.freed, freed = ctx.Pipe(duplex=False)
        self.status, status = ctx.Pipe(duplex=False)
        self.ring = Ring(width(self.columns), rows)  # slots the size of the first chunk, as every full one is
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP)  # no Ctrl-C before the writer ignores it
        try:
            args = (self.make_sinks, self.model, self.traj, self.columns, self.ring, chunks, self.chunks, freed, status)
            self.proc = ctx.Process(target=writer_process.write, args=args, daemon=True)
            self.proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        for end in (chunks, freed, status):
            end.close()

    def __call__(self, chunk: Trajectory) -> None:
        """Hand the chunk to the writer (a writer that has failed fails the run here)."""
        if self.proc is None:
            self._start(chunk.n)
        if self.proc.exitcode is not None:
            self._raise()
        ring, n = self.ring, chunk.n
        try:
            if n <= ring.rows:
                while self.in_flight and (self.in_flight == ring.slots or self.freed.poll()):
                    self.freed.recv_bytes()  # a slot given back (waiting for one only when none is free)
                    self.in_flight -= 1
                slot = self.sent % ring.slots
                pack(chunk, self.columns, ring.view(slot, n))
                self.chunks.send_bytes(np.array([chunk.start, n, slot], np.int64).tobytes())
                self.sent, self.in_flight = self.sent + 1, self.in_flight + 1
            else:  # longer than a slot (not from simulate(), whose chunks all fit): through the pipe
                self.chunks.send_bytes(np.array([chunk.start, n, -1], np.int64).tobytes())
                self.chunks.send_bytes(pack(chunk, self.columns))
        except (BrokenPipeError, EOFError):  # the writer has just ended: its error, not the pipe's, is the run's
            self.proc.join()
            self._raise()

    def close(self, result: dict[str, Any]) -> None:
        """End the logs with ``result`` (the MCAP's last metadata) and wait until the writer
        has closed them (every file linked into place)."""
        if self.proc is None:  # no chunk (a sink always gets one; this is the empty case)
            self._start(1)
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
        message: tuple = ("ready",)
        while message == ("ready",) and self.status.poll():
            message = self.status.recv()
        if message == ("ready",):
            message = ("", None, None, "the log writer process ended without a word")
        name, errno, strerror, text = message
        if errno is not None:
            raise OSError(errno, strerror)
        raise RuntimeError(f"log writer: {name}: {text}" if name else text)
