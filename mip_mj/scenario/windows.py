"""When each disturbance acts, as the figures and the Rerun recording mark it: ``(start,
end)`` in s of simulation time with a short label, from the scenario's ``disturbances``
(a step lasts to the end, an impulse is an instant; noise, which acts throughout, is left
out)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Window:
    start: float  # s
    end: float  # s (= start for an impulse)
    label: str  # e.g. "wheel_torque pulse 1 N·m"


UNITS = {"wheel_torque": "N·m", "body_torque": "N·m", "body_force": "N"}


def disturbance_windows(disturbances: Iterable[Any], duration: float) -> list[Window]:
    """The windows of a scenario's disturbances (pydantic records or their JSON dicts)."""
    out = []
    for d in disturbances:
        d = d if isinstance(d, dict) else d.model_dump(mode="json")
        if d["shape"] == "noise":
            continue
        unit = UNITS[d["target"]] + ("·s" if d["shape"] == "impulse" else "")
        end = {"pulse": d["start"] + (d.get("duration") or 0.0), "impulse": d["start"]}.get(d["shape"], duration)
        out.append(Window(float(d["start"]), float(min(end, duration)),
                          f"{d['target']} {d['shape']} {d['magnitude']:g} {unit}"))
    return out
