"""An episode's outcome: its metrics, the verdict against the scenario's success criteria
and its robustness margin. (The paper's Table 2 values shown beside them are in
:mod:`mip_mj.paper`.)

The **margin** is one signed number: how far the episode is from its nearest failing
criterion. Each bounded criterion (value v, limit L) contributes ``1 − v/L`` while it holds
(1 = nothing used, 0 = on the limit) and ``L/v − 1`` when it fails (in (−1, 0): a badly
failing bound cannot outweigh a fall); the margin is the minimum over the criteria. An
episode that falls or diverges has margin ``−1 − (the fraction of the episode it lost)``
(in [−1, −2]: the earlier, the more negative); one that never settles scores −1 on that
criterion. So margin ≥ 0 ⇔ PASS, up to the criteria being met exactly on their limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mip_mj.metrics import response_metrics
from mip_mj.scenario import Scenario
from mip_mj.trajectory import Trajectory

#: Margin of an episode that raised instead of finishing (the most negative possible).
ERROR_MARGIN = -2.0


@dataclass
class Outcome:
    """Metrics (keys of :func:`mip_mj.metrics.response_metrics`), failures (one line each),
    the event time (s) the metrics are measured from, and the margin per criterion."""

    metrics: dict[str, float | None]
    failures: list[str] = field(default_factory=list)
    event_time: float = 0.0
    margins: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return not self.failures

    @property
    def margin(self) -> float:
        """The smallest criterion margin (see the module docstring); 1.0 with no criteria."""
        return min(self.margins.values(), default=1.0)

    @property
    def nearest(self) -> str | None:
        """The criterion the margin comes from."""
        return min(self.margins, key=self.margins.__getitem__) if self.margins else None


def bound_margin(value: float | None, limit: float) -> float:
    """Normalized distance of ``value`` below ``limit``: 1 − v/L when it holds, L/v − 1 when
    it does not (None, e.g. never settled, or inf: −1)."""
    if value is None or not math.isfinite(value):
        return -1.0
    if value <= limit:
        return 1.0 - value / limit
    return limit / value - 1.0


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
        lost = 1.0 - float(t[-1]) / scenario.sim.duration
        out.margins[traj.status] = -1.0 - min(max(lost, 0.0), 1.0)

    def check(key: str, value: float | None, limit: float, failure: str) -> None:
        out.margins[key] = bound_margin(value, limit)
        if value is None or value > limit:
            out.failures.append(failure)

    phi_limit = math.degrees(s.max_abs_phi)
    check("max_abs_phi", m["max_abs_phi_deg"], phi_limit,
          f"max |phi| {m['max_abs_phi_deg']:.2f} deg > {phi_limit:.2f} deg")
    if s.max_final_position_error is not None:
        check("max_final_position_error", m["final_position_error"], s.max_final_position_error,
              f"final position error {m['final_position_error']:.3f} m > {s.max_final_position_error} m")
    if s.max_settling_time is not None:
        for key in ("position_settling_time", "phi_settling_time"):
            v = m[key]
            shown = "never" if v is None else f"{v:.2f} s"
            check(key, v, s.max_settling_time, f"{key} {shown} > {s.max_settling_time} s")
    if s.max_chattering is not None:
        check("max_chattering", m["chattering"], s.max_chattering,
              f"limit cycle: chattering {m['chattering']:.3g} N·m/s > {s.max_chattering:g} N·m/s")
    return out
