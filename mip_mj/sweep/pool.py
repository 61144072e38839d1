"""Local worker processes for a sweep, each running a batch of episodes at a time (set up
together, run one after another), watched by the parent: an episode past its timeout is
killed (a ``timeout`` row), a worker that dies (segfault, OOM kill, ``os._exit``) is a
``crashed`` row for the episode it was running; either way a new worker takes its place, the
batch's episodes not run yet go back to the queue, and the sweep goes on. Workers ignore Ctrl-C (the parent keeps what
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
from mip_mj.sim.trajectory import Status
from mip_mj.sweep.task import BATCH, Task, failure_row, run_episodes

PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); elsewhere a no-op."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request was made
        os._exit(1)


def _serve(conn: Connection, sc: Scenario, plugins: tuple[str, ...], parent: int) -> None:
    """A worker: receive batches of tasks; for each episode send ``("start", index)`` as it
    starts running, then ``("row", row)``; until None (or the pipe closes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent)
    controllers.allow_plugins(plugins)
    while True:
        try:
            tasks = conn.recv()
        except EOFError:
            return
        if tasks is None:
            return
        for row in run_episodes(sc, tasks, on_start=lambda index: conn.send(("start", index))):
            conn.send(("row", row))


@dataclass
class _Worker:
    proc: mp.process.BaseProcess
    conn: Connection
    tasks: list[Task] = field(default_factory=list)  # its batch: sent, no row back yet, in its order
    running: bool = False  # whether tasks[0] has started running (the batch's set-up is done)
    started: float = field(default=0.0)  # when tasks[0] started running (before: when the batch was sent)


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


class _Queue:
    """The tasks not yet sent, in order; those of a batch that failed while it was being set
    up go back to run one per batch (so that a crash or hang is pinned on its own episode)."""

    def __init__(self, tasks: list[Task]) -> None:
        self.waiting, self.alone = list(reversed(tasks)), set[int]()

    def __bool__(self) -> bool:
        return bool(self.waiting)

    def batch(self, workers: int) -> list[Task]:
        """The next batch: up to :data:`BATCH` tasks, fewer near the end so that every worker gets some."""
        size = max(1, min(BATCH, len(self.waiting) // workers))
        out = [self.waiting.pop()]
        while len(out) < size and self.waiting and not {out[0][0], self.waiting[-1][0]} & self.alone:
            out.append(self.waiting.pop())
        return out

    def put_back(self, tasks: list[Task], alone: bool) -> None:
        """Tasks sent but not run go back to the front."""
        if alone:
            self.alone.update(t[0] for t in tasks)
        self.waiting.extend(reversed(tasks))


class LocalPool:
    """Local worker processes kept from one batch of tasks to the next (:meth:`run`): a search
    whose next tasks depend on the last ones' rows (``falsify``) forks them once, not once per
    generation. Closed (every worker killed) at the end of a ``with`` block."""

    def __init__(self, sc: Scenario, workers: int) -> None:
        self.sc, self.size, self.pool = sc, max(1, workers), None

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Kill the workers (the next :meth:`run` forks new ones)."""
        if self.pool is not None:
            self.pool.close()
            self.pool = None

    def run(self, tasks: list[Task], timeout: float) -> Iterator[dict[str, Any]]:
        """The tasks' rows, as :func:`run_pool` gives them. Left before its last row (Ctrl-C),
        the workers are killed: the next call forks new ones."""
        if self.pool is None:
            self.pool = _Pool(self.sc, self.size)
        try:
            yield from _run(self.sc, tasks, self.pool, timeout)
        except BaseException:  # left before its last row (Ctrl-C, the generator closed)
            self.close()
            raise


def run_pool(sc: Scenario, tasks: list[Task], workers: int, timeout: float) -> Iterator[dict[str, Any]]:
    """The tasks' rows from ``workers`` processes, as they finish; every task gives one row.
    Each worker gets a batch of episodes at a time (:func:`mip_mj.sweep.task.run_episodes`);
    the timeout runs per episode, from when it starts running."""
    pool = _Pool(sc, max(1, min(workers, len(tasks))))
    try:
        yield from _run(sc, tasks, pool, timeout)
    finally:
        pool.close()


def _run(sc: Scenario, tasks: list[Task], pool: _Pool, timeout: float) -> Iterator[dict[str, Any]]:
    """:func:`run_pool`'s rows, from ``pool``'s workers."""
    queue = _Queue(tasks)
    while queue or any(w.tasks for w in pool.workers):
        for i, w in enumerate(pool.workers):
            if not w.tasks and queue:
                if not w.proc.is_alive():  # it died after its last row
                    pool.replace(w)
                    w = pool.workers[i]
                w.tasks, w.running, w.started = queue.batch(len(pool.workers)), False, time.monotonic()
                w.conn.send(w.tasks)
        busy = [w for w in pool.workers if w.tasks]
        now = time.monotonic()
        left = min(w.started + timeout - now for w in busy)
        ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=max(0.0, left)))
        for w in busy:
            yield from _rows(sc, w, ready, timeout, queue, pool)


def _rows(sc: Scenario, w: _Worker, ready: set, timeout: float, queue: _Queue,
          pool: _Pool) -> Iterator[dict[str, Any]]:
    """The rows worker ``w`` has sent; then, if it died or its episode ran past ``timeout``, the
    failure row of that episode (its batch's other episodes go back to the queue) and a new worker."""
    died = False
    if w.conn in ready:
        try:
            while w.tasks and w.conn.poll():
                kind, value = w.conn.recv()
                if kind == "start":
                    w.running, w.started = True, time.monotonic()
                else:
                    w.tasks.pop(0)
                    w.running, w.started = False, time.monotonic()
                    yield value
        except (EOFError, OSError):
            died = True  # it died while sending
    now = time.monotonic()
    if not w.tasks or not (died or w.proc.sentinel in ready or now - w.started >= timeout):
        return
    wall = now - w.started
    if not w.running and len(w.tasks) > 1:  # it failed setting up the batch: which episode is unknown
        queue.put_back(w.tasks, alone=True)
    else:
        task, rest = w.tasks[0], w.tasks[1:]
        queue.put_back(rest, alone=False)
        if w.proc.is_alive() and wall >= timeout:
            yield failure_row(sc, task, Status.TIMEOUT, f"killed after --episode-timeout {timeout:g} s", wall)
        else:
            w.proc.join(1.0)
            code = w.proc.exitcode
            how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
            yield failure_row(sc, task, Status.CRASHED, f"worker process died ({how})", wall)
    w.tasks = []
    pool.replace(w)
