"""Executors: run sweep tasks and yield their results rows as they finish (in any order).

``run_local``: a pool of local worker processes (:mod:`mip_mj.sweep.pool`);
``run_ray``: on a Ray cluster (or a local Ray runtime).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from mip_mj.scenario import Scenario, ScenarioError
from mip_mj.sweep.pool import run_pool
from mip_mj.sweep.task import Task, run_episode


def run_local(sc: Scenario, tasks: list[Task], workers: int, timeout: float) -> Iterator[dict[str, Any]]:
    """The tasks' rows, from ``workers`` local worker processes (also for one: a hanging or
    crashing episode is then a ``timeout`` or ``crashed`` row, not the end of the sweep)."""
    return run_pool(sc, tasks, workers, timeout)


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
