"""Sweep statistics: percentiles, settling time, the verdict against the thresholds, and
which episodes were worst (smallest robustness margin, :mod:`mip_mj.verdict.outcome`). Angles in
degrees, times in seconds, chattering in N·m/s; an episode that never settles has a settling
time of None, counted as +inf.

Thresholds (``Sweep``): ``min_success_rate`` (per-episode success, which includes the
limit-cycle requirement ``success.max_oscillation``), ``max_p95_abs_phi_deg``,
``max_p95_settling_time``, ``max_p95_chattering`` and ``min_margin`` (the smallest margin). The
summary also counts the episodes that fail each requirement (``failed_requirements``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from mip_mj.robot.params import TABLE1
from mip_mj.scenario import Sweep
from mip_mj.sim.trajectory import Status
from mip_mj.verdict.outcome import REQUIREMENTS

#: The keys of each worst episode in summary.json.
WORST_KEYS = ("index", "seed", *TABLE1, "success", "margin", "reason", "max_abs_phi_deg", "chattering")


def percentile(values: list[float | None], q: float) -> float | None:
    """q-th percentile, an unsettled (None) value counting as +inf; None if empty."""
    if not values:
        return None
    v = np.array([math.inf if x is None else x for x in values], dtype=float)
    p = float(np.percentile(v, q, method="higher"))
    return p if math.isfinite(p) else math.inf


def settle(row: dict[str, Any]) -> float | None:
    """An episode's settling time: the later of position and pendulum (None: never)."""
    a, b = row.get("position_settling_time"), row.get("phi_settling_time")
    if a is None or b is None:
        return None
    return max(a, b)


@dataclass(frozen=True)
class Threshold:
    """One of the sweep's thresholds: the measured value, its limit, whether it holds."""

    value: float | None
    limit: float
    passed: bool

    def to_json(self) -> dict[str, Any]:
        return {"value": self.value, "limit": self.limit, "pass": self.passed}


@dataclass
class SweepSummary:
    """What ``summary.json`` holds: the statistics and verdict of a sweep's episodes
    (:func:`summarize`), then how it ran (set by the command). Angles in degrees, times in s,
    chattering in N·m/s; a percentile over no episode is None, an unsettled episode +inf."""

    episodes: int  # episodes that ran
    planned: int  # the sweep's -n
    complete: bool  # episodes == planned
    success_rate: float  # episodes whose every requirement held, over those that ran
    thresholds: dict[str, Threshold]  # the Sweep's thresholds, by name
    passed: bool  # every threshold holds and the sweep is complete ("pass" in the JSON)
    p50_abs_phi_deg: float | None
    p95_abs_phi_deg: float | None
    max_abs_phi_deg: float | None
    p50_settling_time: float | None
    p95_settling_time: float | None
    p95_chattering: float | None
    limit_cycles: int  # stayed up with a torque limit cycle (a fall is reported as a fall only)
    falls: int  # fallen or diverged
    min_margin: float | None
    failed_requirements: dict[str, int]  # per requirement: the episodes whose robustness value is negative
    worst: list[dict[str, Any]]  # the keep_worst smallest margins, WORST_KEYS each
    mean_episode_wall_s: float | None
    # How it ran (the command's; None until it sets them).
    master_seed: int | None = None
    method: str | None = None
    fraction: float | None = None
    names: list[str] | None = None
    executor: str | None = None
    workers: int | None = None
    wall_s: float | None = None
    simulated_s_per_episode: float | None = None
    interrupted: bool = False
    figures: list[str] | None = None  # written only by a sweep that ran to its end
    worst_logs: list[str] | None = None

    def to_json(self) -> dict[str, Any]:
        """``summary.json``'s object, in field order (``figures`` and ``worst_logs`` only when written)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("figures", "worst_logs") and v is None:
                continue
            if f.name == "thresholds":
                v = {k: th.to_json() for k, th in v.items()}
            out["pass" if f.name == "passed" else f.name] = v
        return out


def summarize(rows: list[dict[str, Any]], sweep: Sweep, n: int) -> SweepSummary:
    """A sweep's statistics and verdict.

    Parameters
    ----------
    rows : list of dict
        The episodes' results rows (as ``results.csv`` holds them).
    sweep : Sweep
        The scenario's sweep section: its thresholds and ``keep_worst``.
    n : int
        The episodes planned.

    Returns
    -------
    SweepSummary
        ``passed`` when every threshold holds and all ``n`` episodes ran, with the
        ``keep_worst`` worst episodes.
    """
    ok = [r for r in rows if r["success"]]
    rate = len(ok) / len(rows) if rows else 0.0
    phi = [r.get("max_abs_phi_deg") for r in rows]
    ts = [settle(r) for r in rows]
    p95_phi, p95_ts = percentile(phi, 95), percentile(ts, 95)
    p95_chat = percentile([r.get("chattering") for r in rows if r["status"] != Status.ERROR], 95)
    min_margin = min((margin(r) for r in rows), default=None)
    checks = {"success_rate": Threshold(rate, sweep.min_success_rate, rate >= sweep.min_success_rate)}
    for name, value, limit, holds in (
            ("p95_abs_phi_deg", p95_phi, sweep.max_p95_abs_phi_deg, lambda v, lim: v <= lim),
            ("p95_settling_time", p95_ts, sweep.max_p95_settling_time, lambda v, lim: v <= lim),
            ("p95_chattering", p95_chat, sweep.max_p95_chattering, lambda v, lim: v <= lim),
            ("min_margin", min_margin, sweep.min_margin, lambda v, lim: v >= lim)):
        if limit is not None:
            checks[name] = Threshold(value, limit, value is not None and holds(value, limit))
    wall = [r["wall_s"] for r in rows if "wall_s" in r]
    return SweepSummary(
        episodes=len(rows), planned=n, complete=len(rows) == n, success_rate=rate, thresholds=checks,
        passed=all(c.passed for c in checks.values()) and len(rows) == n,
        p50_abs_phi_deg=percentile(phi, 50), p95_abs_phi_deg=p95_phi, max_abs_phi_deg=percentile(phi, 100),
        p50_settling_time=percentile(ts, 50), p95_settling_time=p95_ts, p95_chattering=p95_chat,
        limit_cycles=sum(1 for r in rows if r["status"] == Status.OK and "limit cycle" in (r.get("reason") or "")),
        falls=sum(1 for r in rows if r["status"] in (Status.FALLEN, Status.DIVERGED)),
        min_margin=min_margin, failed_requirements=failed_requirements(rows),
        worst=[{k: r.get(k) for k in WORST_KEYS} for r in worst(rows, sweep.keep_worst)],
        mean_episode_wall_s=float(np.mean(wall)) if wall else None,
    )


def failed_requirements(rows: list[dict[str, Any]]) -> dict[str, int]:
    """How many episodes fail each requirement (its ``robustness_<name>`` < 0; a fall fails
    ``fall`` only, as its verdict reports it)."""
    counts = dict.fromkeys(REQUIREMENTS, 0)
    for r in rows:
        for name in REQUIREMENTS:
            v = r.get(f"robustness_{name}")
            if v not in (None, "") and float(v) < 0 and (r["status"] == Status.OK or name in ("fall", "completed")):
                counts[name] += 1
    return {k: v for k, v in counts.items() if v}


def margin(row: dict[str, Any]) -> float:
    """An episode's margin (every row has one; an episode that raised: ``ERROR_MARGIN``)."""
    return float(row["margin"])


def worst(rows: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """The ``k`` smallest margins (ties: the largest pendulum deviation, then the index)."""
    def key(r: dict[str, Any]) -> tuple:
        return (margin(r), -(r.get("max_abs_phi_deg") or math.inf), r["index"])

    return sorted(rows, key=key)[:k]
