"""Sweep statistics: percentiles, settling time, the verdict against the thresholds, and
which episodes were worst. Angles in degrees, times in seconds; an episode that never
settles has a settling time of None, counted as +inf."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mip_mj.params import TABLE1
from mip_mj.scenario import Sweep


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


def summarize(rows: list[dict[str, Any]], sweep: Sweep, n: int) -> dict[str, Any]:
    """The sweep's statistics and verdict (``pass``: every threshold holds and all ``n``
    planned episodes ran), with its ``keep_worst`` worst episodes."""
    ok = [r for r in rows if r["success"]]
    rate = len(ok) / len(rows) if rows else 0.0
    phi = [r.get("max_abs_phi_deg") for r in rows]
    ts = [settle(r) for r in rows]
    p95_phi, p95_ts = percentile(phi, 95), percentile(ts, 95)
    checks = {"success_rate": (rate, sweep.min_success_rate, rate >= sweep.min_success_rate)}
    if sweep.max_p95_abs_phi_deg is not None:
        checks["p95_abs_phi_deg"] = (p95_phi, sweep.max_p95_abs_phi_deg,
                                     p95_phi is not None and p95_phi <= sweep.max_p95_abs_phi_deg)
    if sweep.max_p95_settling_time is not None:
        checks["p95_settling_time"] = (p95_ts, sweep.max_p95_settling_time,
                                       p95_ts is not None and p95_ts <= sweep.max_p95_settling_time)
    if sweep.max_chattering is not None:
        tv = max((math.inf if r.get("chattering") is None else r["chattering"] for r in rows), default=math.inf)
        checks["max_chattering"] = (tv, sweep.max_chattering, tv <= sweep.max_chattering)
    wall = [r["wall_s"] for r in rows if "wall_s" in r]
    return {
        "episodes": len(rows), "planned": n, "complete": len(rows) == n,
        "success_rate": rate,
        "thresholds": {k: {"value": v, "limit": lim, "pass": p} for k, (v, lim, p) in checks.items()},
        "pass": all(p for _, _, p in checks.values()) and len(rows) == n,
        "p50_abs_phi_deg": percentile(phi, 50), "p95_abs_phi_deg": p95_phi, "max_abs_phi_deg": percentile(phi, 100),
        "p50_settling_time": percentile(ts, 50), "p95_settling_time": p95_ts,
        "worst": [{k: r.get(k) for k in ("index", "seed", *TABLE1, "success", "reason", "max_abs_phi_deg")}
                  for r in worst(rows, sweep.keep_worst)],
        "mean_episode_wall_s": float(np.mean(wall)) if wall else None,
    }


def worst(rows: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """Failures first, then the largest pendulum deviation, then the longest settling."""
    def key(r: dict[str, Any]) -> tuple:
        ts = settle(r)
        return (r["success"], -(r.get("max_abs_phi_deg") or math.inf), -(math.inf if ts is None else ts))

    return sorted(rows, key=key)[:k]
