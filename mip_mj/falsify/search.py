"""The worst-case search: robots (and scenario values) that fail, found requirement by
requirement so that one requirement cannot mask another.

**Space.** A candidate is v ∈ [−EDGE, EDGE]^k clipped to [−1, 1]^k: the parameter box (each
named parameter × (1 + fraction·v_i), exactly a sweep design's factors) and the scenario's
``falsify.ranges`` (each key at lo + (v + 1)/2·(hi − lo)). Clipping gives the box's faces and
corners, where a parametric box's worst case often lies, positive probability.

**Objectives.** Every episode yields one robustness value per requirement
(:mod:`mip_mj.verdict.outcome`: ``robustness_<name>`` in its row) and the sweep's thresholds read as
bounds on one episode (``sweep_tilt``: max |φ| against ``max_p95_abs_phi_deg``,
``sweep_settling``, ``sweep_margin``): a robot beyond a p95 bound is a counterexample to it
once 5 % of the box is like it, so a sweep that fails a threshold and this search state the
same verdict. A fall counts as the worst value of every objective. An episode **fails** when
its verdict fails or it is beyond a sweep bound.

**Search.** (1) The analysis' worst points first: the corners of the box ranked by the
sampled loop's stability robustness (:mod:`mip_mj.analysis.sampled_loop`, cheap: no episode), and the
global interior search's least stable robot (:mod:`mip_mj.analysis.robust_margin`). (2) Random
corners of the whole space: every coordinate, the ``falsify.ranges`` too, at one end of its range,
each end with probability ½. The analysis ranks only the parameter box's corners, with the
ranges at their middle, and only by the small-signal loop; large-signal failures (torque and
voltage limits, wheel slip) sit at the extremes too. On realistic.yaml's design, 7 of 64 random
corners failed (4 falls) where 128 Latin hypercube points found none. (3) A Latin
hypercube. (4) Generations of differential evolution (rand-to-best/1/bin) in which each
generation works on one objective: its population is the archive's best points *under that
objective* (every episode ever run serves every objective): three generations in four work
on the objective closest to failing, the fourth on the next of the others in turn. The minimum over requirements
(the margin) is one of them; searched alone it climbs whichever requirement is nearest everywhere (the tilt) and
never sees a small region where another fails (masking: Zhang, Hasuo & Arcaini, CAV 2019).

Deterministic given its seed: candidates depend only on the rows, which are put back in
candidate order whatever the executor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mip_mj.analysis import sampled_loop as sampled
from mip_mj.analysis.robust_margin import Scaled
from mip_mj.analysis.stability import law_of
from mip_mj.cli.preflight import design
from mip_mj.errors import BudgetSpentError
from mip_mj.falsify.objectives import Space, failed, objective, objectives, space_of
from mip_mj.scenario import Scenario
from mip_mj.sweep.designs import latin_hypercube
from mip_mj.sweep.statistics import margin
from mip_mj.sweep.task import Task

__all__ = ["Search", "Space", "failed", "objective", "objectives", "search", "space_of"]

#: Runs sweep tasks and yields their rows (in any order): a sweep executor bound to its scenario.
RunTasks = Callable[[list[Task]], Iterable[dict[str, Any]]]

#: The optimizer searches [−EDGE, EDGE]^k and each coordinate is clipped to the box [−1, 1].
EDGE = 1.5
#: Episodes per generation: max(MIN_BATCH, the dimension + 4).
MIN_BATCH = 8
#: Of every FOCUS generations, FOCUS − 1 work on the objective closest to failing, one on the next
#: of the others in turn.
FOCUS = 4
#: The analysis' worst points evaluated first (at most a quarter of the budget).
ANALYSIS_SEEDS = 8
#: Differential evolution's weight and crossover rate.
WEIGHT, CROSSOVER = 0.7, 0.9


@dataclass
class Search:
    """The evaluated episodes (sweep rows, in evaluation order), their points and factors, how
    many generations ran, and why the search stopped: ``budget``, ``failure`` (stopped at the
    first failure, when asked) or ``interrupted`` (Ctrl-C; finished episodes are kept)."""

    space: Space
    budget: int
    seed: int
    scenario: Scenario
    rows: list[dict[str, Any]] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)
    factors: dict[int, dict[str, float]] = field(default_factory=dict)  # episode index → its factors
    # episode index → its phase: "analysis", "corners", "design" or the objective it searched
    phases: dict[int, str] = field(default_factory=dict)
    generations: int = 0
    stopped: str = "budget"

    @property
    def worst(self) -> dict[str, Any] | None:
        """The row with the smallest margin (the first one on a tie)."""
        return min(self.rows, key=lambda r: (margin(r), r["index"])) if self.rows else None

    @property
    def first_failure(self) -> dict[str, Any] | None:
        """The first evaluated episode that is a counterexample (:func:`failed`)."""
        return next((r for r in sorted(self.rows, key=lambda r: r["index"]) if failed(self.scenario, r)), None)

    @property
    def found_failure(self) -> bool:
        return self.first_failure is not None

    def worst_by_objective(self) -> dict[str, tuple[int, float]]:
        """Per objective: the index and value of the row that comes closest to failing it."""
        out = {}
        for o in objectives(self.scenario):
            best = min(self.rows, key=lambda r: (objective(self.scenario, r, o), r["index"]), default=None)
            if best is not None:
                out[o] = (best["index"], objective(self.scenario, best, o))
        return out


def analysis_points(sc: Scenario, space: Space, k: int, seed: int) -> list[np.ndarray]:
    """Up to ``k`` points the sampled-data analysis ranks least stable: the box's corners by
    their loop's stability robustness, and the interior search's worst robot where it is worse
    than the k-th corner (the scenario ranges at their middle). None for a controller without a
    small-signal law."""
    law = law_of(design(sc))
    if law is None or k <= 0:
        return []
    an = sampled.analyse(sc, law)
    order = sorted(range(len(an.modes)), key=lambda i: (an.modes[i].robustness, i))[:k]
    mid = np.zeros(len(space.ranges))

    def point(c: dict[str, float]) -> np.ndarray:
        return np.concatenate([[(c[n] - 1.0) / space.fraction for n in space.names], mid])

    pts = [point(an.box.corners[i].factors) for i in order]
    inside = Scaled(law, sc.base_params(), space.names, space.fraction, sc.sim.control_period,
                    sc.sim.control_delay, sampled.modes_of(sc, law)).worst_inside(1.0, seed)
    if not order or inside.robustness < an.modes[order[-1]].robustness:
        pts.insert(min(1, len(pts)), np.concatenate([[inside.v[n] for n in space.names], mid]))
    return pts[:k]


def search(sc: Scenario, space: Space, budget: int, seed: int, run_tasks: RunTasks,
           on_row: Callable[[dict[str, Any]], None] | None = None, stop_at_failure: bool = False,
           use_analysis: bool = True) -> Search:
    """Search ``space`` with at most ``budget`` episodes (see the module docstring); ``on_row``
    sees each row as it finishes. Never raises KeyboardInterrupt: it returns what was evaluated."""
    result = Search(space, budget, seed, sc)
    rng = np.random.default_rng(seed)
    batch_size = max(MIN_BATCH, space.dim + 4)
    goals = objectives(sc)

    def evaluate(points: list[np.ndarray], phase: str) -> None:
        todo = points[: budget - len(result.rows)]
        start = len(result.rows)
        tasks = [(start + i, sc.seed, space.factors(x)) for i, x in enumerate(todo)]
        result.factors.update({i: f for i, _, f in tasks})
        result.phases.update({i: phase for i, _, _ in tasks})
        finished: list[dict[str, Any]] = []
        try:
            for row in run_tasks(tasks):
                finished.append(row)
                if on_row is not None:
                    on_row(row)
        finally:  # an interrupted generation keeps its finished episodes
            finished.sort(key=lambda r: r["index"])
            result.rows.extend(finished)
            result.points.extend(np.asarray(todo[r["index"] - start], float) for r in finished)
        result.generations += 1
        if len(result.rows) >= budget or len(todo) < len(points):
            raise BudgetSpentError("budget")
        if stop_at_failure and result.found_failure:
            raise BudgetSpentError("failure")

    try:
        k = min(ANALYSIS_SEEDS, budget // 4) if use_analysis else 0
        first = analysis_points(sc, space, k, seed) if k else []
        if first:
            evaluate(first, "analysis")
        evaluate(list(np.where(rng.random((batch_size, space.dim)) < 0.5, -1.0, 1.0)), "corners")
        hypercube = latin_hypercube(batch_size, space.dim, seed)
        evaluate(list(EDGE * (2 * hypercube - 1)), "design")
        turn = 0
        while True:
            goal = _next_goal(sc, result, goals, turn)
            turn += 1
            evaluate(_generation(sc, result, goal, batch_size, rng), goal)
    except BudgetSpentError as e:
        result.stopped = str(e)
    except KeyboardInterrupt:
        result.stopped = "interrupted"
    return result


def _next_goal(sc: Scenario, result: Search, goals: tuple[str, ...], turn: int) -> str:
    """The objective of the next generation, among those whose values vary over the archive (a
    flat one gives the search nothing to follow): FOCUS − 1 generations in FOCUS the one closest
    to failing (the smallest value yet), the others in turn in between, so that none is starved."""
    values = {g: min(objective(sc, r, g) for r in result.rows) for g in goals
              if len({objective(sc, r, g) for r in result.rows}) > 1}
    live = sorted(values, key=lambda g: (values[g], goals.index(g))) or ["margin"]
    if turn % FOCUS or len(live) == 1:
        return live[0]
    return live[1 + (turn // FOCUS) % (len(live) - 1)]


def _generation(sc: Scenario, result: Search, goal: str, size: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``size`` trial points of rand-to-best/1/bin on the archive's best points under ``goal``."""
    order = sorted(range(len(result.rows)), key=lambda i: (objective(sc, result.rows[i], goal), i))
    elite = [result.points[i] for i in order[:max(size, 4)]]
    best, dim = elite[0], len(elite[0])
    trials = []
    for i in range(size):
        target = elite[i % len(elite)]
        a, b = rng.choice(len(elite), size=2, replace=False)
        mutant = target + WEIGHT * (best - target) + WEIGHT * (elite[a] - elite[b])
        cross = rng.random(dim) < CROSSOVER
        cross[rng.integers(dim)] = True
        trials.append(np.clip(np.where(cross, mutant, target), -EDGE, EDGE))
    return trials
