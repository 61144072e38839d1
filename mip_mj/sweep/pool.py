"""Local worker processes for a sweep, each running one episode at a time, watched by the
parent: an episode past its timeout is killed (a ``timeout`` row), a worker that dies
(segfault, OOM kill, ``os._exit``) is a ``crashed`` row for its episode; either way a new
worker takes its place and the sweep goes on. Workers ignore Ctrl-C (the parent keeps what
finished and kills them) and die with their parent (Linux ``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from mip_mj import controllers
from mip_mj.scenario import Scenario
from mip_mj.sweep.task import Task, failure_row, run_episode

PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); elsewhere a no-op."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request was made
        os._exit(1)


def _serve(conn: Connection, sc: Scenario, plugins: tuple[str, ...], parent: int) -> None:
    """A worker: receive tasks, send back rows, until None (or the pipe closes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent)
    controllers.allow_plugins(plugins)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(run_episode(sc, *task))


@dataclass
class _Worker:
    proc: mp.process.BaseProcess
    conn: Connection
    task: Task | None = None
    started: float = field(default=0.0)


class _Pool:
    def __init__(self, sc: Scenario, workers: int) -> None:
        self.sc, self.ctx = sc, mp.get_context("fork")
        self.workers = [self._start() for _ in range(workers)]

    def _start(self) -> _Worker:
        mine, theirs = self.ctx.Pipe()
        proc = self.ctx.Process(target=_serve, args=(theirs, self.sc, controllers.plugins(), os.getpid()),
                                daemon=True)
        proc.start()
        theirs.close()
        return _Worker(proc, mine)

    def replace(self, w: _Worker) -> None:
        self.kill(w)
        self.workers[self.workers.index(w)] = self._start()

    @staticmethod
    def kill(w: _Worker) -> None:
        if w.proc.is_alive():
            w.proc.kill()
        w.proc.join()
        w.conn.close()

    def close(self) -> None:
        for w in self.workers:
            self.kill(w)


def run_pool(sc: Scenario, tasks: list[Task], workers: int, timeout: float) -> Iterator[dict[str, Any]]:
    """The tasks' rows from ``workers`` processes, as they finish; every task gives one row."""
    queue = list(reversed(tasks))
    pool = _Pool(sc, max(1, min(workers, len(tasks))))
    try:
        while queue or any(w.task is not None for w in pool.workers):
            for w in pool.workers:
                if w.task is None and queue:
                    w.task, w.started = queue.pop(), time.monotonic()
                    w.conn.send(w.task)
            busy = [w for w in pool.workers if w.task is not None]
            now = time.monotonic()
            left = min(w.started + timeout - now for w in busy)
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=max(0.0, left)))
            now = time.monotonic()
            for w in busy:
                row = _outcome(sc, w, ready, now, timeout)
                if row is None:
                    continue
                w.task = None
                if row["status"] in ("timeout", "crashed"):
                    pool.replace(w)
                yield row
    finally:
        pool.close()


def _outcome(sc: Scenario, w: _Worker, ready: set, now: float, timeout: float) -> dict[str, Any] | None:
    """The row worker ``w`` has for its task now, or None while it is still running."""
    assert w.task is not None
    if w.conn in ready:
        try:
            return w.conn.recv()
        except (EOFError, OSError):
            pass  # it died while sending: crashed
    elif w.proc.sentinel not in ready and now - w.started < timeout:
        return None
    wall = now - w.started
    if w.proc.is_alive() and wall >= timeout:
        return failure_row(sc, w.task, "timeout", f"killed after --episode-timeout {timeout:g} s", wall)
    w.proc.join(1.0)
    code = w.proc.exitcode
    how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
    return failure_row(sc, w.task, "crashed", f"worker process died ({how})", wall)
