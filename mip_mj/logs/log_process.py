"""A run's logs written by a second process, the log writer, so that none of the logging
work — the MCAP chunks' lay-out, compression, CRCs and writes, the Rerun series' change
points and sends, Rerun's own encoder threads — shares the core the episode's loop runs on
(README, "Performance").

The writer is forked ahead of its logs (:func:`fork_writer`): a command that will log a run
forks it as soon as it has parsed its arguments, and the writer imports what its sinks need
(rerun and the MCAP writer, ≈0.4 s) while the run imports and sets up its own.
:class:`LogProcess`, a chunk sink in the run's process, hands it its job when the logs open
(:meth:`~LogProcess.open`; it forks one then when it was given none): the sinks to make (a
picklable callable), the model, the trajectory's layout and a ring of chunk-sized slots in
shared memory (:class:`Ring`, a memfd the writer maps). Each chunk is packed into one float64
block (the fields the sinks read, field by field) in the next free slot, and where it is sent
through a pipe; the writer unpacks it and feeds its sinks, so the files hold what sinks in the
run's process write (tested). :meth:`~LogProcess.close` sends the result and waits for the
writer to close its sinks. The run's process never imports rerun (a fork would not carry its
runtime threads over).

Faults: Ctrl-C reaches the run only (the writer ignores SIGINT from its fork on; the run ends
its episode and closes the logs as usual). :meth:`~LogProcess.abort` (the run failing) stops the
writer with SIGTERM: its sinks drop their unfinished files. A writer that fails (a full disk) is
the run's failure: its error is raised in the run's process at the next chunk or at ``close``.
When the run's process dies (SIGKILL), the writer sees the pipe close without a result: it
writes every chunk it was handed, leaves the MCAP unfinished (``.part``, recoverable, as a
killed run always left it) and finishes the Rerun recording. A writer whose run ends without
logs (bad input, nothing to log) sees its job's pipe close, and ends.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from multiprocessing import reduction
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj.errors import StoppedError
from mip_mj.logs.chunk_ring import ESTIMATE_FIELDS, FIELDS, Ring, columns_of, pack, unpack, width
from mip_mj.sim.trajectory import Trajectory

STOP = (signal.SIGINT, signal.SIGTERM)
READY_TIMEOUT_S = 60.0
CLOSE = b"close"  # the message that ends the logs (then the result, as JSON)
#: What a writer imports as soon as it is forked, before its job comes: its sinks' modules.
WARM = ("mip_mj.logs.mcap.writer", "mip_mj.logs.rerun")
#: Whether the run waits, when its logs open, until the writer is ready (has imported rerun and
#: opened the files, 0.3–0.5 s) before it goes on: off, the run simulates on while the writer
#: starts (the ring holds 16 s); the bench turns it on, so that the writer's start is a fixed
#: cost, the same in a long run and a short one, and times it (``last_start_s``, s).
wait_for_writer = False
last_start_s = 0.0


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


def _stop(signum: int, _frame: object) -> None:
    raise StoppedError(signal.Signals(signum).name)


def _serve(warm: tuple[str, ...], job: Connection, chunks: Connection, run_ends: tuple[Connection, ...],
           freed: Connection, status: Connection) -> None:
    """The writer process: import ``warm``, wait for the job (:meth:`Writer.hand`), write its logs."""
    for end in run_ends:  # only the run may hold its ends open: their closing is its end (or death)
        end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle
    signal.signal(signal.SIGTERM, _stop)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP)
    try:
        for module in warm:  # one that fails fails again when the sinks are made, and is reported then
            with contextlib.suppress(ImportError):
                importlib.import_module(module)
        try:
            make_sinks, model, traj, columns, rows = job.recv()
            ring = Ring(width(columns), rows, fd=reduction.recv_handle(job))
            os.close(ring.fd)  # mapped: the memory stays
        except EOFError:  # the run ended without logs
            os._exit(0)
        _write(make_sinks, model, traj, columns, ring, chunks, freed, status)
    except BaseException as e:
        status.send((type(e).__name__, getattr(e, "errno", None), getattr(e, "strerror", None), str(e)))
        os._exit(1)  # no clean-up of what the run's process owns (its files, its buffers)
    os._exit(0)


def _write(make_sinks: Callable[[], Any], model: mujoco.MjModel, traj: Trajectory, columns: dict[str, slice],
           ring: Ring, chunks: Connection, freed: Connection, status: Connection) -> None:
    """The sinks ``make_sinks()`` fed with every chunk that arrives (packed as ``columns``)."""
    sinks = make_sinks()
    try:
        sinks.open(model, traj)
        status.send(("ready",))
        while True:
            try:
                head = chunks.recv_bytes()
                if head.startswith(CLOSE):
                    sinks.close(json.loads(head[len(CLOSE):]))
                    break
                start, n, slot = (int(v) for v in np.frombuffer(head, np.int64))
                block = ring.view(slot, n) if slot >= 0 else np.frombuffer(chunks.recv_bytes(), np.float64)
            except (EOFError, OSError):  # the run died (mid-chunk, perhaps): keep what it handed on
                sinks.orphaned()
                break
            sinks(unpack(start, n, block, traj, columns))
            if slot >= 0:
                freed.send_bytes(b"")  # the slot is the run's again
    except BaseException:
        sinks.abort()
        raise


class Writer:
    """A log writer process forked now (:func:`fork_writer`), importing :data:`WARM` while it
    waits for its job: the run's ends of its pipes."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("fork")
        self.job, job = ctx.Pipe(duplex=True)  # a socket: the ring's file descriptor crosses it
        chunks, self.chunks = ctx.Pipe(duplex=False)
        self.freed, freed = ctx.Pipe(duplex=False)
        self.status, status = ctx.Pipe(duplex=False)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP)  # no Ctrl-C before the writer ignores it
        try:
            self.proc = ctx.Process(target=_serve, args=(WARM, job, chunks, (self.job, self.chunks), freed, status),
                                    daemon=True)
            self.proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        for end in (job, chunks, freed, status):
            end.close()
        self.handed = False

    def hand(self, make_sinks: Callable[[], Any], model: mujoco.MjModel, traj: Trajectory, columns: dict[str, slice],
             ring: Ring) -> None:
        """Give the writer its job: the sinks to make, what they open on, and the ring."""
        self.job.send((make_sinks, model, traj, columns, ring.rows))
        reduction.send_handle(self.job, ring.fd, self.proc.pid)
        self.handed = True

    def cancel(self) -> None:
        """The run ends without logs: a writer not handed a job ends (its pipe closes)."""
        if not self.handed:
            self.job.close()
            self.proc.terminate()  # it may still be importing
            self.proc.join()


def fork_writer() -> Writer | None:
    """A log writer forked now, to import its sinks' modules while the run sets up; None where
    none can run (:func:`available`). Hand it to :class:`LogProcess`, or :meth:`~Writer.cancel` it."""
    return Writer() if available() else None


class LogProcess:
    """A chunk sink that has the writer process write the logs (see the module docstring):
    ``make_sinks()``, picklable and run in the writer, gives its sinks (an object with ``open``, a
    call per chunk, ``close(result)``, ``abort`` and ``orphaned``); ``files``: the final paths they
    write, whose ``.part`` files :meth:`abort` removes if the writer could not; ``estimate``: the
    chunks carry ``measured`` too (:data:`ESTIMATE_FIELDS`), for logs that record it; ``rows``: the
    samples of a full chunk (a slot's size); ``writer``: one forked ahead (:func:`fork_writer`),
    else one is forked when the logs open."""

    def __init__(self, make_sinks: Callable[[], Any], files: list[Path], estimate: bool = False, rows: int = 1,
                 writer: Writer | None = None) -> None:
        self.make_sinks, self.files, self.rows, self.writer = make_sinks, files, rows, writer
        self.fields = ESTIMATE_FIELDS if estimate else FIELDS
        self.proc: multiprocessing.process.BaseProcess | None = None

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        """Hand the writer (forked now when none was given) its job; wait until it is ready only
        with :data:`wait_for_writer`."""
        waited = time.perf_counter()
        writer = self.writer or Writer()
        self.proc, self.chunks, self.freed, self.status = writer.proc, writer.chunks, writer.freed, writer.status
        self.columns = columns_of(traj, self.fields)
        self.ring = Ring(width(self.columns), self.rows)
        self.sent = self.in_flight = 0
        try:  # the trajectory's layout, no rows (an unstreamed episode's are allocated whole)
            writer.hand(self.make_sinks, model, traj.piece(0, 0), self.columns, self.ring)
        except (BrokenPipeError, EOFError):  # the writer has ended (stopped while it imported)
            self.proc.join()
            self._raise()
        finally:
            os.close(self.ring.fd)
        if not wait_for_writer:  # the run goes on while the writer starts; the ring holds its first seconds
            return
        if not self.status.poll(READY_TIMEOUT_S):
            self.abort()
            raise RuntimeError("the log writer process did not start")
        if self.status.recv() != ("ready",):
            self.proc.join()
            self._raise()
        global last_start_s
        last_start_s = time.perf_counter() - waited

    def __call__(self, chunk: Trajectory) -> None:
        """Hand the chunk to the writer (a writer that has failed fails the run here)."""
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
        if self.proc is None:
            raise RuntimeError("the logs were closed before they opened")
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
        if self.proc is None:  # the logs never opened (a writer forked ahead is its forker's to cancel)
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
