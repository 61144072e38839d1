"""Executors: run sweep tasks and yield their results rows as they finish (in any order).

``run_local``: a pool of local worker processes (:mod:`mip_mj.sweep.pool`);
``run_ray``: on a Ray cluster (or a local Ray runtime).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

from mip_mj import controllers
from mip_mj.errors import UsageError
from mip_mj.scenario import Scenario
from mip_mj.sim.trajectory import Status
from mip_mj.sweep.pool import run_pool
from mip_mj.sweep.task import Task, failure_row, run_episode


def run_local(sc: Scenario, tasks: list[Task], workers: int, timeout: float) -> Iterator[dict[str, Any]]:
    """The tasks' rows, from ``workers`` local worker processes (also for one: a hanging or
    crashing episode is then a ``timeout`` or ``crashed`` row, not the end of the sweep)."""
    return run_pool(sc, tasks, workers, timeout)


class _StartBoard:
    """A Ray actor noting when each task starts running (its own clock: one clock for the
    whole cluster), so the driver times episodes, not queueing or worker start-up."""

    def __init__(self) -> None:
        self.started: dict[int, float] = {}

    def start(self, index: int) -> None:
        self.started[index] = time.time()

    def since(self) -> tuple[float, dict[int, float]]:
        """(now, {task index: its start}) on the board's clock."""
        return time.time(), self.started


def _ray_episode(board: Any, sc: Scenario, plugins: tuple[str, ...], index: int, seed: int,
                 factors: Any) -> dict[str, Any]:
    """One task on a Ray worker, with the ``--plugin`` modules the command line allowed."""
    board.start.remote(index)
    controllers.allow_plugins(plugins)
    return run_episode(sc, index, seed, factors)


def run_ray(sc: Scenario, tasks: list[Task], address: str | None,
            timeout: float = math.inf) -> Iterator[dict[str, Any]]:
    """The tasks' rows, from Ray (``address``: an existing cluster; None: a local runtime).

    As with the local pool, every task gives one row: one running past ``timeout`` seconds
    (timed from when it starts, checked every second) is cancelled, its worker killed, and
    is a ``timeout`` row; one whose worker dies (Ray does not retry it: ``max_retries=0``) is
    a ``crashed`` row."""
    try:
        import ray
        from ray.exceptions import RayError
    except ImportError:
        raise UsageError("--executor ray needs Ray: pip install -e '.[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    if not tasks:
        return
    board = ray.remote(num_cpus=0)(_StartBoard).remote()
    remote = ray.remote(max_retries=0)(_ray_episode)
    sc_ref = ray.put(sc)
    running = {remote.remote(board, sc_ref, controllers.plugins(), *t): t for t in tasks}
    try:
        while running:
            done, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
            now, started = ray.get(board.since.remote())
            for ref in done:
                task = running.pop(ref)
                try:
                    yield ray.get(ref)
                except RayError as e:
                    yield failure_row(sc, task, Status.CRASHED, f"Ray worker failed ({type(e).__name__})",
                                      now - started.get(task[0], now))
            for ref, task in list(running.items()):
                if task[0] in started and now - started[task[0]] >= timeout:
                    ray.cancel(ref, force=True)
                    del running[ref]
                    yield failure_row(sc, task, Status.TIMEOUT, f"cancelled after --episode-timeout {timeout:g} s",
                                      now - started[task[0]])
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
