"""The log writer started with the command, before the run has imported its physics.

Importing what the writer needs (rerun, pyarrow, the MCAP writer, numba for the MCAP layout)
takes 0.5–0.6 s; a writer forked with the run's first chunk (:mod:`mip_mj.logs.log_process`)
spends it while the run has nothing left to do but wait. :func:`prestart` forks the writer at
the command's start instead, from a process that has imported nothing heavy (one thread, no
rerun), so that its imports run on the second core while the run imports and designs its own;
the writer then waits for its job. :meth:`Prestarted.hand_over` sends it the job once the
episode exists: how to make the sinks, the model, the trajectory's layout (pickled) and the
memory of the chunk ring (a ``memfd`` passed over a Unix socket); from there it is the same
writer (:func:`mip_mj.logs.writer_process.write`). A writer that gets no job (bad input, no
logs, the run's process gone) writes nothing and ends: :func:`discard`, or the socket's end.
Linux only, as the writer process itself."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import socket
import struct
import sys
from dataclasses import dataclass
from typing import Any

STOP = (signal.SIGINT, signal.SIGTERM)  # as mip_mj.logs.writer_process.STOP (that module is heavy)
_prestarted: Prestarted | None = None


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


@dataclass
class Prestarted:
    """A writer process waiting for its job, and the run's ends of its pipes."""

    proc: multiprocessing.process.BaseProcess
    jobs: socket.socket  # the job (length-prefixed pickle) and the ring's memfd
    chunks: Any  # multiprocessing Connection: chunk heads (run → writer)
    freed: Any  # slots given back (writer → run)
    status: Any  # "ready" or the writer's error (writer → run)

    def hand_over(self, job: tuple, ring_fd: int) -> None:
        """Send the writer its job: ``(make_sinks, model, traj, columns, width, rows, slots)``."""
        blob = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)
        socket.send_fds(self.jobs, [struct.pack("<Q", len(blob))], [ring_fd])
        self.jobs.sendall(blob)
        self.jobs.close()


def prestart() -> None:
    """Fork a writer that imports its modules and waits for a job (nothing when no writer can
    run here, one is already waiting, or ``MIP_MJ_EARLY_WRITER=0``: then the writer is forked
    with the first chunk)."""
    global _prestarted
    if _prestarted is not None or os.environ.get("MIP_MJ_EARLY_WRITER") == "0" or not available():
        return
    ctx = multiprocessing.get_context("fork")
    chunks, run_chunks = ctx.Pipe(duplex=False)
    run_freed, freed = ctx.Pipe(duplex=False)
    run_status, status = ctx.Pipe(duplex=False)
    run_jobs, jobs = socket.socketpair()
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP)  # no Ctrl-C before the writer ignores it
    try:
        proc = ctx.Process(target=_wait_for_job, args=(jobs, run_jobs, chunks, run_chunks, freed, status),
                           daemon=True)
        proc.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    for end in (chunks, freed, status, jobs):
        end.close()
    _prestarted = Prestarted(proc, run_jobs, run_chunks, run_freed, run_status)


def take() -> Prestarted | None:
    """The writer waiting for a job, if it is still alive (then it is the caller's)."""
    global _prestarted
    early, _prestarted = _prestarted, None
    if early is not None and early.proc.exitcode is not None:
        close(early)
        return None
    return early


def discard() -> None:
    """End a writer that got no job (it writes nothing)."""
    early = take()
    if early is not None:
        close(early)
        early.proc.join(5.0)
        if early.proc.exitcode is None:
            early.proc.terminate()
            early.proc.join()


def close(early: Prestarted) -> None:
    """Close the run's ends of its pipes (a writer still waiting for its job then ends)."""
    for end in (early.jobs, early.chunks, early.freed, early.status):
        end.close()


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    parts, left = [], n
    while left:
        part = sock.recv(min(left, 1 << 20))
        if not part:
            raise EOFError("the run ended before it sent the whole job")
        parts.append(part)
        left -= len(part)
    return b"".join(parts)


def _wait_for_job(jobs: socket.socket, run_jobs: socket.socket, chunks: Any, run_chunks: Any, freed: Any,
                  status: Any) -> None:
    """The prestarted writer: its imports, then the job, then the writer proper."""
    run_jobs.close()  # only the run holds its end: its closing without a job is "no logs"
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP)
    from mip_mj.logs import rerun, writer_process  # noqa: F401  (rerun: what the sinks will import)
    from mip_mj.logs.mcap import layout

    layout.warm_up()  # numba's machinery, loaded here rather than after the job
    try:
        head, fds, _, _ = socket.recv_fds(jobs, 8, 1)
        if len(head) < 8 or not fds:
            os._exit(0)  # no job: nothing to write
        blob = _recv_exact(jobs, struct.unpack("<Q", head)[0])
    except (EOFError, OSError):
        os._exit(0)
    make_sinks, model, traj, columns, width, rows, slots = pickle.loads(blob)
    ring = writer_process.Ring(width, rows, slots, fd=fds[0])
    writer_process.write(make_sinks, model, traj, columns, ring, chunks, run_chunks, freed, status)
