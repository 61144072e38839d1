"""The worst-case search: differential evolution over the scenario's ±fraction box for the
robot with the smallest robustness margin (:mod:`mip_mj.outcome`).

A candidate is v ∈ [−EDGE, EDGE]^k, clipped to [−1, 1]^k: the robot ``factors = 1 + fraction·v``
times the scenario's own parameters (exactly a sweep design's factors), run as a sweep task
(:func:`mip_mj.sweep.run_episode`) with the scenario's seed; its objective is the margin.
Each generation is one batch of episodes handed to an executor (local processes, Ray); its rows
are put back in candidate order, so the search depends on its seed only, not on the workers.

Why scipy's ``differential_evolution``: it is a population method (a generation is a batch of
independent episodes, which the sweep's executors run in parallel through its ``workers``
map hook), it searches a bounded box natively (the ±X % box, no penalty or transform), it
needs no gradient and tolerates the margin's jumps (a fall is −1…−2, a limit cycle just below
0), it is seeded (same seed → same candidates) and it is already a dependency. ``dual_annealing``
is sequential (one episode at a time); ``cma`` would add a dependency and handles box bounds by
repair; Ψ-TaLiRo (``psy-taliro``) optimizes temporal-logic robustness with these same optimizers
underneath, which the margin already replaces.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from mip_mj.scenario import Scenario, ScenarioError
from mip_mj.sweep import Task
from mip_mj.sweep.statistics import margin

#: Runs sweep tasks and yields their rows (in any order): a sweep executor bound to its scenario.
RunTasks = Callable[[list[Task]], Iterable[dict[str, Any]]]

#: The population is POPSIZE × (number of varied parameters) robots per generation.
POPSIZE = 2

#: The optimizer searches [−EDGE, EDGE]^k and each coordinate is clipped to the box [−1, 1]:
#: the box's faces and corners, where a parametric box's worst case often lies, get positive
#: probability (a third of the initial coordinates sit on a face) instead of none.
EDGE = 1.5


@dataclass(frozen=True)
class Box:
    """The searched box: each named parameter within ±fraction of the scenario's value."""

    names: tuple[str, ...]
    fraction: float

    def factors(self, v: np.ndarray) -> dict[str, float]:
        """A point v as factors (×the scenario's parameters), v clipped to [−1, 1]^k."""
        return {n: 1.0 + self.fraction * float(min(max(x, -1.0), 1.0)) for n, x in zip(self.names, v, strict=True)}


def box_of(sc: Scenario) -> Box:
    """The scenario's box: its ``sweep`` section's fraction and names, else ``robot.randomize``'s."""
    spec = sc.sweep or sc.robot.randomize
    if spec is None:
        raise ScenarioError(f"{sc.source}: no box to search: the scenario has neither a sweep section "
                            "nor robot.randomize")
    if spec.fraction == 0 or not spec.names:
        raise ScenarioError(f"{sc.source}: {'sweep' if sc.sweep else 'robot.randomize'}: the box is empty "
                            "(fraction 0 or no names)")
    return Box(tuple(spec.names), spec.fraction)


class BudgetSpentError(Exception):
    """Raised inside the optimizer once the episode budget is spent (it stops the search)."""


@dataclass
class Search:
    """The evaluated episodes (sweep rows, in evaluation order), how many generations ran and why
    the search stopped: ``budget``, ``converged`` (the population's margins all equal) or
    ``interrupted`` (Ctrl-C; the episodes that finished are kept)."""

    box: Box
    budget: int
    seed: int
    rows: list[dict[str, Any]] = field(default_factory=list)
    factors: dict[int, dict[str, float]] = field(default_factory=dict)  # episode index → its factors
    generations: int = 0
    stopped: str = "budget"

    @property
    def worst(self) -> dict[str, Any] | None:
        """The row with the smallest margin (the first one on a tie)."""
        return min(self.rows, key=lambda r: (margin(r), r["index"])) if self.rows else None

    @property
    def first_failure(self) -> dict[str, Any] | None:
        """The first evaluated episode that failed its criteria."""
        return next((r for r in sorted(self.rows, key=lambda r: r["index"]) if not r["success"]), None)

    @property
    def found_failure(self) -> bool:
        return self.first_failure is not None


def search(sc: Scenario, box: Box, budget: int, seed: int, run_tasks: RunTasks,
           on_row: Callable[[dict[str, Any]], None] | None = None) -> Search:
    """Minimize the margin over ``box`` with at most ``budget`` episodes; ``on_row`` sees each
    row as it finishes. Never raises KeyboardInterrupt: it returns what was evaluated."""
    result = Search(box, budget, seed)
    k = len(box.names)

    def batch(_func: Any, candidates: Iterable[np.ndarray]) -> list[float]:
        xs = list(candidates)
        todo = xs[: budget - len(result.rows)]
        if not todo:
            raise BudgetSpentError
        start = len(result.rows)
        tasks = [(start + i, sc.seed, box.factors(x)) for i, x in enumerate(todo)]
        result.factors.update({i: f for i, _, f in tasks})
        finished: list[dict[str, Any]] = []
        try:
            for row in run_tasks(tasks):
                finished.append(row)
                if on_row is not None:
                    on_row(row)
        finally:  # an interrupted generation keeps its finished episodes
            result.rows.extend(sorted(finished, key=lambda r: r["index"]))
        result.generations += 1
        if len(todo) < len(xs):
            raise BudgetSpentError
        return [margin(r) for r in sorted(finished, key=lambda r: r["index"])]

    try:
        differential_evolution(lambda v: 0.0, [(-EDGE, EDGE)] * k, workers=batch, updating="deferred",
                               popsize=POPSIZE, maxiter=budget, tol=0.0, polish=False, seed=seed,
                               init="latinhypercube")
        result.stopped = "converged"
    except BudgetSpentError:
        result.stopped = "budget"
    except KeyboardInterrupt:
        result.stopped = "interrupted"
    return result
