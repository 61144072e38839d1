"""A worst-case search's files: ``evaluations.csv`` (one row per episode, the columns of a
sweep's results.csv), ``convergence.png``, ``worst.yaml`` (a standalone scenario of the worst
episode, for ``python -m mip_mj.run``) and ``search.json`` (settings and result)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.falsify.search import Search, failed
from mip_mj.figure_process import FigureProcess
from mip_mj.plotting import pyplot, save
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import Scenario, Sweep
from mip_mj.sweep.results import write_csv, write_summary
from mip_mj.sweep.standalone import standalone_scenario, write_scenario
from mip_mj.sweep.statistics import margin


def convergence_figure(result: Search, path: Path, title: str) -> Path:
    """Each episode's margin and the smallest so far, over the episodes evaluated."""
    plt = pyplot()
    rows = sorted(result.rows, key=lambda r: r["index"])
    n = np.arange(1, len(rows) + 1)
    m = np.array([margin(r) for r in rows])
    ok = np.array([not failed(result.scenario, r) for r in rows])
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.scatter(n[ok], m[ok], s=10, c="tab:green", label="episode holds")
    ax.scatter(n[~ok], m[~ok], s=14, c="tab:red", marker="x", label="episode fails")
    ax.step(n, np.minimum.accumulate(m), where="post", c="k", label="smallest margin so far")
    ax.axhline(0.0, c="0.5", lw=0.8, ls="--")
    ax.set(xlabel="episodes evaluated [count]", ylabel="robustness margin [1] (< 0 fails, ≤ −1 falls)",
           title=title)
    # the legend below the axes: inside, it covered points wherever the search put them
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, frameon=False)
    save(fig, path)
    return path


def worst_scenario(sc: Scenario, result: Search, out: Path) -> Path | None:
    """``worst.yaml``: the worst episode as a scenario that reproduces it."""
    w = result.worst
    if w is None or w["status"] == "error":
        return None
    doc = standalone_scenario(sc, sc.sweep or Sweep(), w["seed"], result.factors[w["index"]], f"{sc.name}_worst")
    return write_scenario(out / "worst.yaml", doc,
                          f"the worst robot of a worst-case search of {sc.source} (index {w['index']} of "
                          f"evaluations.csv, margin {w['margin']:+.4f}); reproduce it: python -m mip_mj.run worst.yaml")


def record(sc: Scenario, result: Search, wall_s: float, workers: str) -> dict[str, Any]:
    """``search.json``: what was searched, how, and what was found."""
    w, first = result.worst, result.first_failure
    return {
        "scenario": sc.name, "source": sc.source,
        "optimizer": "analysis' worst points, Latin hypercube, then differential evolution one objective a generation",
        "names": list(result.space.names), "fraction": result.space.fraction,
        "ranges": {k: [lo, hi] for k, lo, hi in result.space.ranges}, "budget": result.budget,
        "seed": result.seed, "episode_seed": sc.seed, "evaluated": len(result.rows),
        "generations": result.generations, "stopped": result.stopped, "found_failure": result.found_failure,
        "episodes_to_first_failure": None if first is None else first["index"] + 1,
        "first_failure_phase": None if first is None else result.phases[first["index"]],
        "closest_by_objective": {k: {"index": i, "value": v} for k, (i, v) in result.worst_by_objective().items()},
        "worst": None if w is None else {
            "index": w["index"], "margin": w["margin"], "success": w["success"], "reason": w["reason"],
            "factors": result.factors[w["index"]], "params": {k: w[k] for k in TABLE1}},
        "wall_s": wall_s, "workers": workers,
    }


def write_outputs(sc: Scenario, result: Search, out: Path, wall_s: float, workers: str,
                  figures: FigureProcess | None = None) -> list[Path]:
    """Every file of the search into ``out`` (the figure by ``figures`` when given); returns their paths."""
    files = [out / "evaluations.csv"]
    write_csv(files[0], sorted(result.rows, key=lambda r: r["index"]))
    if result.rows:
        title = f"{sc.name}: worst-case search, ±{100 * result.space.fraction:g} %"
        args = (result, out / "convergence.png", title)
        files.append(figures.draw(convergence_figure, *args) if figures else convergence_figure(*args))
    path = worst_scenario(sc, result, out)
    if path is not None:
        files.append(path)
    files.append(out / "search.json")
    write_summary(files[-1], record(sc, result, wall_s, workers))
    return files
