"""Executors: run sweep tasks and yield their results rows as they finish (in any order).

``run_local``: in this process (one worker) or a pool of local worker processes;
``run_ray``: on a Ray cluster (or a local Ray runtime).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from mip_mj.scenario import Scenario, ScenarioError
from mip_mj.sweep.task import Task, run_episode


def run_local(sc: Scenario, tasks: list[Task], workers: int) -> Iterator[dict[str, Any]]:
    """The tasks' rows, from ``workers`` local processes (1: in this process, in order)."""
    if workers <= 1:
        for task in tasks:
            yield run_episode(sc, *task)
        return
    # Workers ignore Ctrl-C: the parent catches it, keeps what finished and stops the rest.
    pool = ProcessPoolExecutor(max_workers=workers, initializer=signal.signal,
                               initargs=(signal.SIGINT, signal.SIG_IGN))
    pending: set[Future] = {pool.submit(run_episode, sc, *t) for t in tasks}
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=not pending, cancel_futures=True)


def run_ray(sc: Scenario, tasks: list[Task], address: str | None) -> Iterator[dict[str, Any]]:
    """The tasks' rows, from Ray (``address``: an existing cluster; None: a local runtime)."""
    try:
        import ray
    except ImportError:
        raise ScenarioError("--executor ray needs Ray: pip install -e '.[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_episode)
    sc_ref = ray.put(sc)
    pending = [remote.remote(sc_ref, *t) for t in tasks]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        for ref in pending:
            ray.cancel(ref)
