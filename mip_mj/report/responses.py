"""The response sections, on the MuJoCo robot: Figs. 4–7 (a position step), Fig. 8
(±25 % parameter variation), Fig. 9 (a 1 N·m disturbance) and Table 2. Positions in m,
angles in degrees, times in s."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mip_mj.report.figures import control_figure, overlay_figure, states_figure
from mip_mj.report.markdown import Section, md_table
from mip_mj.report.model import nominal_h2
from mip_mj.report.runs import controller_overrides, duration_overrides, linear_run
from mip_mj.robot.linear import coefficients, state_space
from mip_mj.robot.paper import PAPER_TABLE2
from mip_mj.robot.params import NOMINAL, TABLE1
from mip_mj.scenario import load
from mip_mj.scenario.windows import disturbance_windows
from mip_mj.sim.loop import simulate
from mip_mj.sim.trajectory import Status, Trajectory
from mip_mj.verdict.outcome import evaluate
from mip_mj.verdict.summary import fmt

#: Table 2's rows (controller registry name, label) and columns (metric key, header).
TABLE2_ROWS = (("ibsmc", "Integral SMC, pole-placed surface (paper: IBSMC)"), ("optimal_smc", "Optimal SMC"),
               ("h2smc", "H₂ SMC, sampling-aware δ (default)"))
#: Rows beside the paper's: its H₂-SMC with its own δ = 1e-3, H₂ alone, SMC alone (text only).
EXTRA_ROWS = (("h2smc_paper", "H₂ SMC, paper's δ = 1e-3"), ("h2", "H₂ alone"), ("smc", "SMC alone"))
PAPER_DELTA = ["controller.name=h2smc", "controller.params={boundary_layer: 0.001}"]
TABLE2_KEYS = (("position_settling_time", "x t_s [s]"), ("position_rise_time", "x t_r [s]"),
               ("position_overshoot_pct", "x M_p [%]"), ("phi_settling_time", "φ t_s [s]"),
               ("phi_rise_time", "φ t_r [s]"))


def tracking_responses(out: Path, quick: bool) -> tuple[Section, dict[str, Trajectory]]:
    """Figs. 4–7: SMC alone and H₂-SMC after a position step (tracking scenario), on the
    robot and on eq. 19. Also returns the two runs by controller name (``smc``, ``h2smc``)."""
    lines = ["## Figs. 4–7: responses to a desired position", "",
             "The paper gives neither the initial condition nor the step size. The report uses "
             "`scenarios/tracking.yaml`: upright at rest, a 0.5 m position step at t = 1 s, torque limit ±2.5 N·m, "
             "control at 1 kHz. Dashed: the same controller on the linear model (eq. 19).", ""]
    runs: dict[str, Trajectory] = {}
    for name, fig_states, fig_u, label, fig in (
            ("smc", "fig4_smc_states.png", "fig5_smc_control.png", "SMC alone", 4),
            ("h2smc", "fig6_h2smc_states.png", "fig7_h2smc_control.png", "H₂-SMC", 6)):
        full_s = 20 if name == "smc" else None
        sc = load("tracking", controller_overrides(name) + duration_overrides(quick, 6, full_s))
        tr = simulate(sc)
        runs[name] = tr
        lin = linear_run(sc)
        win = disturbance_windows(sc.disturbances, sc.sim.duration)
        states_figure(out / fig_states, f"{label}: states (paper Fig. {fig})", tr, lin, win)
        control_figure(out / fig_u, f"{label}: control signals (paper Fig. {fig + 1})", tr, lin, win)
        lines += [f"### {label}", "", f"![]({fig_states})", "", f"![]({fig_u})", ""]
    return Section(lines), runs


def _fall_explanation(label: str, tr: Trajectory, quick: bool) -> list[str]:
    """Why a Fig. 8 run fell: its b5 and fastest nominal-gain mode, and the same robot under
    H₂ alone and under H₂-SMC at 2 kHz."""
    sets = duration_overrides(quick, 6)
    h2, c = nominal_h2(), coefficients(NOMINAL)
    pv = tr.params
    pc = coefficients(pv)
    Av, Bv = state_space(pv)
    fast = np.sort(np.linalg.eigvals(Av - Bv @ h2.K).real)[0]
    retry = simulate(load("tracking", [*sets, "sim.timestep=0.0005", "sim.control_period=0.0005"]), pv)
    h2_alone = simulate(load("tracking", [*sets, *controller_overrides("h2")]), pv)
    return [f"- **{label} fell** ({tr.reason}). There b5 = {pc.b5:.0f} rad·s⁻²/N·m (nominal {c.b5:.0f}), so the "
            f"nominal gain's fastest closed-loop mode moves to {fast:.0f} s⁻¹ (nominal "
            f"{h2.closed_loop_poles().real.min():.0f}). On this robot H₂ alone at 1 kHz: {h2_alone.status}; "
            f"H₂-SMC with control and physics at 2 kHz: {retry.status}. So it is the switching term, sampled at "
            "1 kHz against that fast mode, that loses the robot.", ""]


def parameter_variation(out: Path, quick: bool) -> Section:
    """Fig. 8: H₂-SMC designed on the nominal model, run on the nominal robot, on ±25 %
    draws (3 quick, 10 otherwise) and on the ×0.75 and ×1.25 corners. Numbers: ``"fig8"``."""
    n_draws = 3 if quick else 10
    sets = duration_overrides(quick, 6)
    var = [("nominal", simulate(load("tracking", sets)))]
    for seed in range(n_draws):
        scv = load("tracking", [*sets, "robot.randomize.fraction=0.25"])
        var.append((f"±25 % draw, seed {seed}", simulate(scv, seed=seed)))
    for corner in (0.75, 1.25):
        scc = load("tracking", sets)
        var.append((f"all × {corner}", simulate(scc, scc.base_params().scaled(dict.fromkeys(TABLE1, corner)))))
    overlay_figure(out / "fig8_uncertainty.png", "H₂-SMC, ±25 % parameter variation (paper Fig. 8)", var)
    dev = [np.degrees(np.abs(tr.state[:, 4]).max()) for _, tr in var if tr.status == Status.OK]
    err = [abs(tr.state[-1, 0] - 0.5) for _, tr in var if tr.status == Status.OK]
    fell = [(label, tr) for label, tr in var if tr.status != Status.OK]
    numbers = {"runs": {label: tr.status for label, tr in var}, "max_abs_phi_deg_ok": dev, "final_error_m_ok": err}
    lines = ["## Fig. 8: ±25 % parameter variation", "",
             f"H₂-SMC designed on the nominal model, run on the nominal robot, {n_draws} independent uniform ±25 % "
             "draws of every Table 1 parameter (seeds 0…), and the two corners with every parameter at ×0.75 and "
             f"×1.25. {len(var) - len(fell)} of {len(var)} runs stayed up, with max |φ| {min(dev):.2f}–{max(dev):.2f}° "
             f"and final position error ≤ {max(err):.4f} m. "
             "(For the statistics, see `python -m mip_mj.sweep scenarios/robustness.yaml`.)", ""]
    for label, tr in fell:
        lines += _fall_explanation(label, tr, quick)
    lines += ["![](fig8_uncertainty.png)", ""]
    return Section(lines, {"fig8": numbers})


def recovery(settling_time: float | None, window_s: float) -> str:
    """How soon the position settles after the disturbance, or that it had not within the run."""
    if settling_time is None:
        return f"has not settled within the {window_s:g} s the run lasts after it"
    return f"recovers within {fmt(settling_time)} s of the disturbance"


def _excursion(tr: Trajectory, after: float) -> float:
    """Largest |x| [m] from time ``after`` on."""
    return float(np.abs(tr.state[tr.t >= after, 0]).max())


def disturbance_rejection(out: Path, quick: bool) -> Section:
    """Fig. 9: H₂-SMC and H₂ alone under the disturbance scenario (1 N·m matched, 4.5–5.5 s),
    with H₂-SMC on eq. 19. Numbers: ``"fig9"`` (the H₂-SMC run's metrics)."""
    sets = duration_overrides(quick, 7)
    scd = load("disturbance", sets)
    trd = simulate(scd)
    h2_alone = simulate(load("disturbance", [*sets, *controller_overrides("h2")]))
    overlay_figure(out / "fig9_disturbance.png", "1 N·m matched disturbance at 4.5 s for 1 s (paper Fig. 9)",
                   [("H₂-SMC", trd), ("H₂ alone", h2_alone)], linear_run(scd),
                   disturbance_windows(scd.disturbances, scd.sim.duration))
    od = evaluate(scd, trd)
    lines = ["## Fig. 9: 1 N·m disturbance at 4.5 s", "",
             "Where and how long the paper's disturbance acts is not stated. `scenarios/disturbance.yaml`: a matched "
             "torque of 1 N·m on the wheel inputs (0.5 N·m per wheel) from 4.5 s for 1 s, after balancing from a 5° "
             "tilt. Black: H₂-SMC on the robot; thin: H₂ alone; red dashed: H₂-SMC on the linear model.", "",
             f"H₂-SMC: position excursion {fmt(_excursion(trd, 4.5))} m, "
             f"{recovery(od.metrics['position_settling_time'], scd.sim.duration - od.event_time)}; "
             f"H₂ alone: {fmt(_excursion(h2_alone, 4.5))} m.", "",
             "![](fig9_disturbance.png)", ""]
    return Section(lines, {"fig9": od.metrics})


def _ranking(values: dict[str, float | None]) -> list[str]:
    """Names, best (smallest) first; an unset value (never settled) last."""
    return sorted(values, key=lambda n: (values[n] is None, values[n] if values[n] is not None else 0.0))


def ordering(table: dict[str, dict], labels: dict[str, str], h2smc: str) -> tuple[list[str], int]:
    """Per timing column of Table 2: the paper's ranking of its three rows against this
    project's ranking of the same three, with ``h2smc`` (a key of ``table``) as the H₂-SMC
    row, and with H₂ alone beside them. Returns the lines and how many columns keep the
    paper's ranking."""
    lines, kept = [], 0
    paper_rows = [name for name, _ in TABLE2_ROWS]
    ours = [h2smc if n == "h2smc" else n for n in paper_rows]
    for key, header in TABLE2_KEYS:
        if key == "position_overshoot_pct":
            continue
        paper = [ours[paper_rows.index(n)] for n in _ranking({n: PAPER_TABLE2[n].get(key) for n in paper_rows})]
        here = _ranking({n: table[n][key] for n in ours})
        with_h2 = _ranking({n: table[n][key] for n in (*ours, "h2")})
        kept += paper == here
        lines.append(f"- {header}: paper {' < '.join(labels[n] for n in paper)}; here "
                     f"{' < '.join(labels[n] for n in here)} ({'same' if paper == here else 'different'}); "
                     f"with H₂ alone: {' < '.join(labels[n] for n in with_h2)}")
    return lines, kept


def table2(quick: bool) -> Section:
    """Table 2: the tracking scenario's metrics for integral SMC (the paper's IBSMC row),
    optimal SMC and H₂-SMC, each beside the paper's value, H₂ alone (no paper row), and SMC
    alone beside the Section IV text, all on the same run length (8 s quick, 30 s otherwise),
    and the ranking of each timing column against the paper's. Numbers: ``"table2"``."""
    seconds = 8 if quick else 30
    duration = duration_overrides(quick, 8, 30)
    rows, table = [], {}
    for name, label in (*TABLE2_ROWS, *EXTRA_ROWS):
        sets = PAPER_DELTA if name == "h2smc_paper" else controller_overrides(name)
        sc = load("tracking", sets + duration)
        m = evaluate(sc, simulate(sc)).metrics
        table[name] = m
        if name == "smc":
            continue
        paper = PAPER_TABLE2.get("h2smc" if name == "h2smc_paper" else name, {})
        cells = [label] + [f"{fmt(m[key])} ({fmt(paper.get(key))})" for key, _ in TABLE2_KEYS]
        cells.append(f"{m['phi_min_deg']:.2f} to {m['phi_max_deg']:.2f} "
                     f"({paper.get('phi_min_deg', '—')} to {paper.get('phi_max_deg', '—')})")
        rows.append(cells)
    sm = table["smc"]
    paper_smc = PAPER_TABLE2["smc"]
    labels = {"ibsmc": "integral SMC", "optimal_smc": "Optimal SMC", "h2smc": "H₂-SMC (default δ)",
              "h2smc_paper": "H₂-SMC (δ = 1e-3)", "h2": "H₂ alone"}
    order, kept = ordering(table, labels, "h2smc_paper")
    order_default, kept_default = ordering(table, labels, "h2smc")
    lines = ["## Table 2", "", "Each cell: computed here (the paper's value). Tracking scenario as for Figs. 4–7, run "
             f"{seconds} s for every row; metrics as defined in `mip_mj/verdict/metrics.py` (2 % settling band, "
             "10–90 % rise time; the pendulum's rise time is to its first peak). The paper's IBSMC row is compared "
             "with an integral SMC on a pole-placed surface (`ibsmc`; not a backstepping design).", "",
             md_table(["controller", *[k for _, k in TABLE2_KEYS], "φ deviation [deg]"], rows), "",
             f"SMC alone (Section IV text; the paper gives settling times only), {seconds} s run: position t_s "
             f"{fmt(sm['position_settling_time'])} s (paper {paper_smc['position_settling_time']:g} s), "
             f"pendulum t_s {fmt(sm['phi_settling_time'])} s (paper {paper_smc['phi_settling_time']:g} s).", "",
             "Ranking, fastest first (computed from the table). With the paper's design (δ = 1e-3) as the H₂-SMC "
             f"row, the paper's ordering of its three rows holds on {kept} of {len(order)} timing columns here:", "",
             *order, "", f"With the default sampling-aware δ as the H₂-SMC row, on {kept_default} of "
             f"{len(order_default)}:", "", *order_default, "",
             "Why the numbers differ from the paper's: its IBSMC and optimal-SMC rows come from other papers' designs "
             "and robots ([8] is a cart–pendulum), its step size and initial condition are not given, and its own "
             "model numbers differ from its Table 1.", ""]
    return Section(lines, {"table2": table, "table2_ordering_kept": {"paper_delta": kept, "default": kept_default}})
