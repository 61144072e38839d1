"""Human-readable and JSON summaries of episodes."""

from __future__ import annotations

from typing import Any

from mip_mj.analysis.stability import law_of
from mip_mj.controllers import effective_params
from mip_mj.errors import ScenarioError
from mip_mj.robot.paper import PAPER_TABLE2
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import ControllerSpec, Scenario
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import Trajectory
from mip_mj.verdict.outcome import Outcome, evaluate

ROWS = (  # metric key, label, unit
    ("position_settling_time", "position settling time t_s", "s"),
    ("position_rise_time", "position rise time t_r", "s"),
    ("position_overshoot_pct", "position overshoot M_p", "%"),
    ("phi_settling_time", "pendulum settling time t_s", "s"),
    ("phi_rise_time", "pendulum rise time t_r", "s"),
    ("phi_min_deg", "pendulum deviation min", "deg"),
    ("phi_max_deg", "pendulum deviation max", "deg"),
    ("max_abs_phi_deg", "max |φ| (whole episode)", "deg"),
    ("final_position_error", "final position error", "m"),
    ("effort", "control effort", "N²m²s"),
    ("peak_torque", "peak torque", "N·m"),
    ("chattering", "torque activity (TV of u)", "N·m/s"),
    ("oscillation_amplitude", "oscillation amplitude (tail)", "N·m"),
    ("heading_error", "heading error (tail)", "rad"),
    ("sampled_rho_fast", "fast-mode radius ρ_fast", "1"),
)


def fmt(v: float | None) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and (abs(v) >= 1e4 or 1e-9 < abs(v) < 0.01):
        return f"{v:.3g}"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def as_json(scenario: Scenario, traj: Trajectory, outcome: Outcome, files: list[str]) -> dict[str, Any]:
    """One JSON-able record of an episode: what ran, the verdict and the metrics."""
    paper = PAPER_TABLE2.get(scenario.controller.name) if scenario.paper == "table2" else None
    return {
        "scenario": scenario.name,
        "source": scenario.source,
        "controller": scenario.controller.name,
        "controller_params": effective_params(scenario.controller.name, scenario.controller.params),
        "seed": traj.seed,
        "params": traj.params.as_dict(),
        "randomized": scenario.robot.randomize is not None,
        "status": traj.status,
        "reason": traj.reason,
        "success": outcome.success,
        "failures": outcome.failures,
        "margin": outcome.margin,
        "nearest_criterion": outcome.nearest,
        "margins": outcome.margins,
        "requirements": {k: {"value": r.value, "limit": r.limit, "unit": r.unit, "robustness": r.robustness,
                             "holds": r.holds} for k, r in outcome.requirements.items()},
        "event_time": outcome.event_time,
        "duration": traj.duration,
        "metrics": outcome.metrics,
        "paper_table2": paper,
        "files": files,
    }


def text(record: dict[str, Any]) -> str:
    """The terminal summary of one :func:`as_json` record."""
    lines = [
        f"scenario   {record['scenario']}  ({record['source']})",
        f"controller {record['controller']}   seed {record['seed']}   simulated {record['duration']:.3f} s",
    ]
    if record["randomized"]:
        p = record["params"]
        lines.append("parameters " + "  ".join(f"{k}={p[k]:.4g}" for k in TABLE1))
    verdict = "PASS" if record["success"] else "FAIL"
    lines.append(f"verdict    {verdict}" + ("" if record["success"] else ": " + "; ".join(record["failures"])))
    lines.append(f"margin     {record['margin']:+.3f}  (nearest requirement: {record['nearest_criterion']}; "
                 "1 − value/limit, < 0 fails, ≤ −1 a fall)")
    lines.append("robustness " + "  ".join(f"{k} {r['robustness']:+.3f}" for k, r in record["requirements"].items()))
    lines.append(f"metrics (from t = {record['event_time']:g} s)")
    paper = record["paper_table2"]
    header = f"  {'':34s} {'this run':>10s}" + (f" {'paper':>10s}" if paper else "")
    lines.append(header)
    for key, label, unit in ROWS:
        row = f"  {label + ' [' + unit + ']':34s} {fmt(record['metrics'].get(key)):>10s}"
        if paper:
            row += f" {fmt(paper.get(key)):>10s}"
        lines.append(row)
    if paper:
        lines.append("  (paper: Table 2 / Section IV of the H2-SMC paper, for comparison)")
    for f in record["files"]:
        lines.append(f"wrote      {f}")
    return "\n".join(lines)


def side_by_side(records: list[dict[str, Any]]) -> str:
    """Several controllers on one scenario, one column each."""
    names = [r["controller"] for r in records]
    lines = [f"  {'':34s} " + " ".join(f"{n:>10s}" for n in names)]
    lines.append(f"  {'verdict':34s} " + " ".join(f"{'PASS' if r['success'] else 'FAIL':>10s}" for r in records))
    lines.append(f"  {'episode':34s} " + " ".join(f"{r['status']:>10s}" for r in records))
    lines.append(f"  {'margin':34s} " + " ".join(f"{r['margin']:>+10.3f}" for r in records))
    for key, label, unit in ROWS:
        vals = " ".join(f"{fmt(r['metrics'].get(key)):>10s}" for r in records)
        lines.append(f"  {label + ' [' + unit + ']':34s} {vals}")
    for r in records:
        if r["failures"]:
            lines.append(f"  {r['controller']}: " + "; ".join(r["failures"]))
    return "\n".join(lines)


def compare(sc: Scenario, names: list[str]) -> list[dict[str, Any]]:
    """``sc`` run once with each controller of ``names`` (designed as the scenario designs its
    own), each episode's :func:`as_json` record, in order: what ``run --compare`` shows side by
    side. ScenarioError naming ``--compare`` when a controller cannot be made."""
    records = []
    for name in names:
        variant = sc.model_copy(update={"controller": ControllerSpec(name=name)})
        try:
            ctrl = make_controller(variant)
        except ValueError as e:
            raise ScenarioError(f"--compare: {e}") from None
        traj = simulate(variant, controller=ctrl)
        records.append(as_json(variant, traj, evaluate(variant, traj, law_of(ctrl)), []))
    return records
