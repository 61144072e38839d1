"""What the worst-case search varies and what it drives below zero: the space (the parameter
box and the scenario's ``falsify.ranges``) and the objectives (each requirement's robustness
value, the sweep's thresholds read as bounds on one episode, the margin), with the test of a
counterexample that the search and the benchmarks share. See :mod:`mip_mj.falsify.search`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mip_mj.errors import ScenarioError
from mip_mj.scenario import Scenario, with_values
from mip_mj.sweep.statistics import margin, settle
from mip_mj.verdict.outcome import REQUIREMENTS, bound_margin


@dataclass(frozen=True)
class Space:
    """The searched space: the parameter box (``names`` within ±``fraction``) and the scenario
    values of ``ranges`` ((key, lo, hi), SI)."""

    names: tuple[str, ...]
    fraction: float
    ranges: tuple[tuple[str, float, float], ...] = ()

    @property
    def dim(self) -> int:
        return len(self.names) + len(self.ranges)

    def factors(self, v: np.ndarray) -> dict[str, float]:
        """A point v (clipped to [−1, 1]) as a task's factors: parameter multipliers, then the
        scenario values by key."""
        c = np.clip(np.asarray(v, float), -1.0, 1.0)
        out = {n: 1.0 + self.fraction * float(x) for n, x in zip(self.names, c, strict=False)}
        for (key, lo, hi), x in zip(self.ranges, c[len(self.names):], strict=True):
            out[key] = lo + 0.5 * (float(x) + 1.0) * (hi - lo)
        return out


def space_of(sc: Scenario) -> Space:
    """The scenario's space: its ``sweep`` section's fraction and names, else ``robot.randomize``'s,
    and its ``falsify.ranges`` (each checked: the scenario must accept both ends)."""
    spec = sc.sweep or sc.robot.randomize
    if spec is None:
        raise ScenarioError(f"{sc.source}: no box to search: the scenario has neither a sweep section "
                            "nor robot.randomize")
    if spec.fraction == 0 or not spec.names:
        raise ScenarioError(f"{sc.source}: {'sweep' if sc.sweep else 'robot.randomize'}: the box is empty "
                            "(fraction 0 or no names)")
    ranges = tuple((k, float(lo), float(hi)) for k, (lo, hi) in (sc.falsify.ranges if sc.falsify else {}).items())
    for key, lo, hi in ranges:
        for end in (lo, hi):
            try:
                with_values(sc, {key: end})
            except ScenarioError as e:
                raise ScenarioError(f"{sc.source}: falsify.ranges.{key}: {str(e).split(': ', 1)[-1]}") from None
    return Space(tuple(spec.names), spec.fraction, ranges)


def objectives(sc: Scenario) -> tuple[str, ...]:
    """The objectives searched: every requirement, the sweep's bounds the scenario sets, the margin."""
    sw = sc.sweep
    bounds = () if sw is None else tuple(name for name, limit in (
        ("sweep_tilt", sw.max_p95_abs_phi_deg), ("sweep_settling", sw.max_p95_settling_time),
        ("sweep_margin", sw.min_margin)) if limit is not None)
    return (*REQUIREMENTS, *bounds, "margin")


def objective(sc: Scenario, row: dict[str, Any], name: str) -> float:
    """A row's value under objective ``name`` (< 0: beyond it; 1 where it was not evaluated); an
    episode that fell or raised scores its margin (≤ −1) under every objective."""
    if row["status"] != "ok":
        return margin(row)
    sw = sc.sweep
    if name == "margin":
        return margin(row)
    if name == "sweep_tilt":
        return bound_margin(row.get("max_abs_phi_deg"), sw.max_p95_abs_phi_deg)
    if name == "sweep_settling":
        return bound_margin(settle(row), sw.max_p95_settling_time)
    if name == "sweep_margin":
        return margin(row) - sw.min_margin
    v = row.get(f"robustness_{name}")
    return 1.0 if v in (None, "") else float(v)


def failed(sc: Scenario, row: dict[str, Any]) -> bool:
    """Whether an episode is a counterexample: its verdict failed, or it is beyond a sweep bound."""
    return not row["success"] or any(objective(sc, row, o) < 0 for o in objectives(sc) if o.startswith("sweep_"))
