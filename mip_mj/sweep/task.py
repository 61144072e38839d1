"""One sweep task, (index, seed, factors), run → its results row.

A row is a flat dict, as written to ``episodes.jsonl`` and ``results.csv``: ``index``, ``seed``,
the parameter set (SI units, Table 1's names), ``success``, ``status``, ``reason``, ``margin``
(:mod:`mip_mj.outcome`; an episode that raised: ``ERROR_MARGIN``), the response metrics
(``mip_mj.metrics``) and ``wall_s`` (the episode's wall-clock cost, s). A task is a pure function
of the scenario and its (index, seed, factors), so any executor gives the same rows.
"""

from __future__ import annotations

import time
from typing import Any

from mip_mj.controllers import Controller
from mip_mj.episode import DataCache, make_controller, simulate
from mip_mj.outcome import ERROR_MARGIN, evaluate
from mip_mj.params import TABLE1, MipParams
from mip_mj.scenario import Scenario, Sweep
from mip_mj.sweep.designs import Factors, episode_scenario

#: (episode index, episode seed, design factors or None).
Task = tuple[int, int, Factors]


#: Controllers designed in this process, by what their design depends on (see :func:`designed`).
_DESIGNED: dict[tuple[str, float, MipParams], Controller] = {}


#: The MjData this process's episodes take in turn (a worker runs one episode at a time).
_DATA = DataCache()


def designed(ep: Scenario) -> Controller:
    """The scenario's controller (:func:`mip_mj.episode.make_controller`), designed once per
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


def run_episode(sc: Scenario, index: int, seed: int, factors: Factors) -> dict[str, Any]:
    """One sweep episode → its results row. Never raises: an exception is a failure row."""
    t0 = time.perf_counter()
    sweep = sc.sweep or Sweep()
    row: dict[str, Any] = {"index": index, "seed": seed}
    ep, params = episode_scenario(sc, sweep, seed, factors)
    row.update({k: getattr(params, k) for k in TABLE1})
    try:
        # No log sink: the whole episode in one chunk (one compiled call; workers ignore Ctrl-C).
        traj = simulate(ep, params, seed=seed, controller=designed(ep),
                        chunk_seconds=ep.sim.duration + ep.sim.control_period, data_cache=_DATA)
        out = evaluate(ep, traj)
        row.update(success=out.success, status=traj.status, reason="; ".join(out.failures), margin=out.margin)
        row.update(out.metrics)
    except Exception as e:  # a crashing episode is a recorded failure, and the sweep goes on
        row.update(success=False, status="error", reason=f"{type(e).__name__}: {e}", margin=ERROR_MARGIN)
    row["wall_s"] = time.perf_counter() - t0
    return row


#: Statuses of rows whose episode did not finish in its worker (no metrics; not re-run for worst/).
UNFINISHED = ("error", "timeout", "crashed")


def failure_row(sc: Scenario, task: Task, status: str, reason: str, wall_s: float) -> dict[str, Any]:
    """The row of an episode that produced none (``timeout``: killed past --episode-timeout;
    ``crashed``: its worker process died); its margin is that of an episode that raised."""
    index, seed, factors = task
    _, params = episode_scenario(sc, sc.sweep or Sweep(), seed, factors)
    return {"index": index, "seed": seed, **{k: getattr(params, k) for k in TABLE1},
            "success": False, "status": status, "reason": reason, "margin": ERROR_MARGIN, "wall_s": wall_s}
