"""Sweep tasks, (index, seed, factors), run → their results rows (a worker runs a batch at a time).

A row is a flat dict, as written to ``episodes.jsonl`` and ``results.csv``: ``index``, ``seed``,
the parameter set (SI units, Table 1's names), ``success``, ``status``, ``reason``, ``margin``
(:mod:`mip_mj.verdict.outcome`; an episode that raised: ``ERROR_MARGIN``), the response metrics
(``mip_mj.verdict.metrics``) and ``wall_s`` (the episode's wall-clock cost, s: its set-up and its
run). A task is a pure function of the scenario and its (index, seed, factors), so any
executor, and any batch it runs in, gives the same rows.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from mip_mj.analysis.stability import law_of
from mip_mj.controllers import Controller, effective_params
from mip_mj.robot.motor import MOTOR_PARAMS
from mip_mj.robot.params import TABLE1, MipParams
from mip_mj.scenario import Scenario, Sweep
from mip_mj.scenario.board import episode_motor
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import run
from mip_mj.sim.samples import Keep
from mip_mj.sim.setup import DataCache, make_controller
from mip_mj.sim.trajectory import Status
from mip_mj.sweep.designs import Factors, episode_scenario
from mip_mj.verdict.outcome import ERROR_MARGIN, evaluate

#: (episode index, episode seed, design factors or None).
Task = tuple[int, int, Factors]


#: Controllers designed in this process, by what their design depends on (see :func:`designed`).
_DESIGNED: dict[tuple[str, float, MipParams], Controller] = {}


#: Episodes a worker sets up together before running them (:func:`run_episodes`).
BATCH = 8

#: The MjData this process's episodes take in turn (one per episode of a batch).
_DATA = DataCache(keep=BATCH)


def designed(ep: Scenario) -> Controller:
    """The scenario's controller (:func:`mip_mj.sim.episode.make_controller`), designed once per
    process for all the episodes of a sweep: its design depends only on the controller spec,
    the control period and the nominal (design) parameters, never on an episode's draw. Only
    a built-in compiled law is kept: its whole episode state is what ``reset()`` clears
    (``simulate`` resets it before each episode); any other is designed afresh each time."""
    key = (ep.controller.model_dump_json(), ep.sim.control_period, ep.design_params())
    ctrl = _DESIGNED.get(key)
    if ctrl is None:
        ctrl = make_controller(ep)
        if type(ctrl).__module__.startswith("mip_mj.controllers.") and ctrl.kernel() is not None:
            if len(_DESIGNED) >= 8:  # one sweep needs one; bound what a long-lived worker keeps
                _DESIGNED.clear()
            _DESIGNED[key] = ctrl
    return ctrl


def forget_designs() -> None:
    """Drop the controllers :func:`designed` keeps (as a freshly started worker has none)."""
    _DESIGNED.clear()


@dataclass
class _Prepared:
    """One episode of a batch, set up and waiting for its turn (or the error its set-up raised)."""

    row: dict[str, Any]
    scenario: Scenario
    episode: Episode | None
    controller: Controller | None
    error: Exception | None
    setup_s: float


def _prepare(sc: Scenario, index: int, seed: int, factors: Factors) -> _Prepared:
    """Draw, design and build one episode (model compiled, arrays allocated), not run yet."""
    t0 = time.perf_counter()
    ep, params = episode_scenario(sc, sc.sweep or Sweep(), seed, factors)
    row: dict[str, Any] = {"index": index, "seed": seed, **{k: getattr(params, k) for k in TABLE1},
                           **motor_columns(ep, seed), "controller_params": _controller_params(ep)}
    try:
        ctrl = designed(ep)
        episode = Episode(ep, params, seed, keep=Keep.VERDICT, data_cache=_DATA)  # its row reads t, state, u
    except Exception as e:  # reported as the episode's row when its turn comes
        return _Prepared(row, ep, None, None, e, time.perf_counter() - t0)
    return _Prepared(row, ep, episode, ctrl, None, time.perf_counter() - t0)


def motor_columns(sc: Scenario, seed: int) -> dict[str, float]:
    """The episode's drawn DC motor constants as ``motor_<name>`` cells (none for ideal motors)."""
    motor = episode_motor(sc, seed)
    return {} if motor is None else {f"motor_{k}": getattr(motor, k) for k in MOTOR_PARAMS}


def _controller_params(sc: Scenario) -> str:
    """The controller's parameters, defaults included, as one JSON string (a results.csv cell)."""
    try:
        return json.dumps(effective_params(sc.controller.name, sc.controller.params), sort_keys=True)
    except ValueError as e:  # a bad declaration is the episode's error, reported when it runs
        return json.dumps({"error": str(e)})


def _finish(p: _Prepared) -> dict[str, Any]:
    """Run a prepared episode → its results row. Never raises: an exception is a failure row."""
    t0 = time.perf_counter()
    row = p.row
    try:
        if p.error is not None:
            raise p.error
        assert p.episode is not None
        # No log sink: the whole episode in one chunk (one compiled call; workers ignore Ctrl-C).
        traj = run(p.episode, p.controller, data_cache=_DATA)
        out = evaluate(p.scenario, traj, law_of(p.controller))
        row.update(success=out.success, status=traj.status, reason="; ".join(out.failures), margin=out.margin)
        row.update(out.metrics)
        row.update({f"robustness_{k}": v for k, v in out.margins.items()})
    except Exception as e:  # a crashing episode is a recorded failure, and the sweep goes on
        row.update(success=False, status=Status.ERROR, reason=f"{type(e).__name__}: {e}", margin=ERROR_MARGIN)
    row["wall_s"] = p.setup_s + time.perf_counter() - t0
    return row


def run_episodes(sc: Scenario, tasks: list[Task], on_start: Callable[[int], None] | None = None
                 ) -> Iterator[dict[str, Any]]:
    """The rows of ``tasks``, in order. Every episode is set up (draw, design, compile,
    arrays) before the first one runs: set up one at a time, each after a 70 ms loop has
    evicted the set-up code from the caches, it cost 2–3 % more of a worker's time (README,
    "Performance"). ``on_start(index)`` is called as each episode starts running (the pool
    times each episode, and tells a crash in the set-up from one in an episode, by it)."""
    prepared = [_prepare(sc, *task) for task in tasks]
    for p in prepared:
        if on_start is not None:
            on_start(p.row["index"])
        yield _finish(p)


def run_episode(sc: Scenario, index: int, seed: int, factors: Factors) -> dict[str, Any]:
    """One sweep episode → its results row. Never raises: an exception is a failure row."""
    return next(run_episodes(sc, [(index, seed, factors)]))


def preload(sc: Scenario) -> None:
    """Run one episode of ``sc`` here and drop its row, so that worker processes forked from this
    one afterwards inherit the compiled loop loaded (``falsify``, whose own process runs no
    episode: its workers' loads were 0.4–0.5 s each before a cached load skipped numba's
    registries, :func:`mip_mj.numba_cache.load_overload`, and are ≈0.05 s now)."""
    run_episode(sc, 0, sc.seed, None)


#: Statuses of rows whose episode did not finish in its worker (no metrics; not re-run for worst/).
UNFINISHED = (Status.ERROR, Status.TIMEOUT, Status.CRASHED)


def failure_row(sc: Scenario, task: Task, status: Status, reason: str, wall_s: float) -> dict[str, Any]:
    """The row of an episode that produced none (``timeout``: killed past --episode-timeout;
    ``crashed``: its worker process died); its margin is that of an episode that raised."""
    index, seed, factors = task
    _, params = episode_scenario(sc, sc.sweep or Sweep(), seed, factors)
    return {"index": index, "seed": seed, **{k: getattr(params, k) for k in TABLE1},
            "success": False, "status": status, "reason": reason, "margin": ERROR_MARGIN, "wall_s": wall_s}
