"""When each disturbance acts, as the figures and the Rerun recording mark it: ``(start,
end)`` in s of simulation time with a short label, from the scenario's ``disturbances``
(a step lasts to the end, an impulse is an instant; noise, which acts throughout, is left
out)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the schema is imported where windows are made: a log writer reads Window only
    from mip_mj.scenario.schema import Disturbance


@dataclass(frozen=True)
class Window:
    start: float  # s
    end: float  # s (= start for an impulse)
    label: str  # e.g. "wheel_torque pulse 1 N·m"


UNITS = {"wheel_torque": "N·m", "body_torque": "N·m", "body_force": "N"}


def disturbance_windows(disturbances: Iterable[Disturbance | dict[str, Any]], duration: float) -> list[Window]:
    """The windows of a scenario's disturbances (records, or their JSON dicts from a log's
    metadata), each ended as :meth:`Disturbance.lasts` says, within the episode's ``duration`` (s)."""
    from mip_mj.scenario.schema import Disturbance

    out = []
    for d in disturbances:
        d = Disturbance.model_validate(d) if isinstance(d, dict) else d
        if d.shape == "noise":
            continue
        unit = UNITS[d.target] + ("·s" if d.shape == "impulse" else "")
        lasts = d.lasts()
        end = duration if lasts is None else d.start + lasts
        out.append(Window(float(d.start), float(min(end, duration)), f"{d.target} {d.shape} {d.magnitude:g} {unit}"))
    return out
