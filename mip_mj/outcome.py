"""An episode's outcome: its metrics and the verdict against the scenario's success
criteria. (The paper's Table 2 values shown beside them are in :mod:`mip_mj.paper`.)"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mip_mj.metrics import response_metrics
from mip_mj.scenario import Scenario
from mip_mj.trajectory import Trajectory


@dataclass
class Outcome:
    metrics: dict[str, float | None]
    failures: list[str] = field(default_factory=list)
    event_time: float = 0.0

    @property
    def success(self) -> bool:
        return not self.failures


def event_time(scenario: Scenario) -> float:
    """When the response being measured starts: the position step if there is one, else the
    first disturbance, else t = 0 (balancing from the initial state)."""
    if scenario.reference.x.value != 0.0:
        return scenario.reference.x.start
    if scenario.disturbances:
        return min(d.start for d in scenario.disturbances)
    return 0.0


def evaluate(scenario: Scenario, traj: Trajectory) -> Outcome:
    """Metrics of ``traj`` and the success criteria of ``scenario``."""
    t0 = event_time(scenario)
    t = traj.t[: traj.n]
    m = response_metrics(t, traj.column("x"), traj.column("phi"), traj.u[: traj.n],
                         scenario.reference.x.value, min(t0, float(t[-1])),
                         x_from=0.0 if scenario.reference.x.value != 0.0 else None)
    out = Outcome(metrics=m, event_time=t0)
    s = scenario.success
    if traj.status != "ok":
        out.failures.append(f"{traj.status}: {traj.reason}")
    if m["max_abs_phi_deg"] > math.degrees(s.max_abs_phi):
        out.failures.append(f"max |phi| {m['max_abs_phi_deg']:.2f} deg > {math.degrees(s.max_abs_phi):.2f} deg")
    if s.max_final_position_error is not None and m["final_position_error"] > s.max_final_position_error:
        out.failures.append(f"final position error {m['final_position_error']:.3f} m > {s.max_final_position_error} m")
    if s.max_settling_time is not None:
        for key in ("position_settling_time", "phi_settling_time"):
            v = m[key]
            if v is None or v > s.max_settling_time:
                shown = "never" if v is None else f"{v:.2f} s"
                out.failures.append(f"{key} {shown} > {s.max_settling_time} s")
    return out
