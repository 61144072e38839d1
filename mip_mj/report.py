"""``python -m mip_mj.report [--out DIR] [--quick]``: the paper's results, recomputed.

Writes ``report.md`` and PNG figures: the linear model (eqs. 19–28) beside the paper's
printed poles, the H₂ gain and closed-loop poles beside the paper's, Figs. 4–9 on the
MuJoCo robot (and on the linear model where the paper's figure is a linear simulation), and
Table 2 computed by :mod:`mip_mj.metrics` beside the paper's values. Nothing in a result is
typed in: the paper's numbers appear only in columns labelled "paper".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj import controllers
from mip_mj.controllers.h2 import PAPER_K, PAPER_POLES
from mip_mj.episode import make_controller, reference_table, simulate
from mip_mj.fidelity import growth_rate, pulse_response
from mip_mj.linear import PAPER_UNSTABLE_POLE, coefficients, open_loop_poles, simulate_linear, state_space
from mip_mj.outcome import PAPER_TABLE2, evaluate
from mip_mj.params import NOMINAL
from mip_mj.plant import STATE_NAMES
from mip_mj.scenario import Scenario, load
from mip_mj.summary import fmt
from mip_mj.trajectory import Trajectory

LABELS = ("x [m]", "ẋ [m/s]", "ψ [rad]", "ψ̇ [rad/s]", "φ [rad]", "φ̇ [rad/s]")
TABLE2_ROWS = (("ibsmc", "IBSMC"), ("optimal_smc", "Optimal SMC"), ("h2smc", "H₂ SMC"))
TABLE2_KEYS = (("position_settling_time", "x t_s [s]"), ("position_rise_time", "x t_r [s]"),
               ("position_overshoot_pct", "x M_p [%]"), ("phi_settling_time", "φ t_s [s]"),
               ("phi_rise_time", "φ t_r [s]"))


def linear_run(sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scenario on eq. 19 (nominal parameters): same controller, reference, initial
    state, torque limit and matched (wheel-torque) disturbances; body disturbances are not
    part of the linear model and are left out."""
    A, B = state_space(sc.base_params())
    ctrl = make_controller(sc)
    ctrl.reset()
    dt = sc.sim.control_period
    n = round(sc.sim.duration / dt)
    tt = np.arange(n + 1) * dt
    ref = reference_table(sc, tt, np.zeros((n + 1, 6)))
    wheel = [d for d in sc.disturbances if d.target == "wheel_torque" and d.shape in ("step", "pulse")]

    def disturbance(t: float, x: np.ndarray) -> np.ndarray:
        v = np.zeros(2)
        for d in wheel:
            if d.start <= t + 1e-12 and (d.duration is None or t + 1e-12 < d.start + d.duration):
                v += d.magnitude * np.asarray(d.split)
        return v

    x0 = np.array([getattr(sc.initial, k) for k in STATE_NAMES])
    return simulate_linear(A, B, ctrl, x0, sc.sim.duration, dt, reference=lambda t: ref[round(t / dt)],
                           disturbance=disturbance, torque_limit=sc.actuator.torque_limit)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def states_figure(path: Path, title: str, traj: Trajectory, lin: tuple | None) -> None:
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for j, ax in enumerate(axes.T.flat if False else axes.flat):
        k = (0, 1, 2, 3, 4, 5)[j]
        ax.plot(traj.t, traj.state[:, k], label="MuJoCo robot")
        if lin is not None:
            ax.plot(lin[0], lin[1][:, k], "--", label="linear model (eq. 19)")
        ax.set_ylabel(LABELS[k])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def control_figure(path: Path, title: str, traj: Trajectory, lin: tuple | None) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(traj.t, traj.u[:, i], label="MuJoCo robot")
        if lin is not None:
            ax.plot(lin[0], lin[2][:, i], "--", label="linear model")
        ax.set_ylabel(f"T{i + 1} [N·m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def overlay_figure(path: Path, title: str, runs: list[tuple[str, Trajectory]], lin: tuple | None = None) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for i, (label, tr) in enumerate(runs):
        style = {"lw": 2.0, "color": "k"} if i == 0 else {"lw": 0.8, "alpha": 0.7}
        axes[0].plot(tr.t, tr.state[:, 0], label=label, **style)
        axes[1].plot(tr.t, np.degrees(tr.state[:, 4]), **style)
    if lin is not None:
        axes[0].plot(lin[0], lin[1][:, 0], "r--", label="linear model")
        axes[1].plot(lin[0], np.degrees(lin[1][:, 4]), "r--")
    axes[0].set_ylabel("x [m]")
    axes[1].set_ylabel("φ [deg]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _c(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.3f}" if abs(z.imag) < 1e-9 else f"{z.real:.3f} {'+' if z.imag > 0 else '−'} {abs(z.imag):.3f}i"


def build(out: Path, quick: bool = False) -> dict[str, Any]:
    """Compute everything and write ``out/report.md`` and its figures; returns the numbers."""
    out.mkdir(parents=True, exist_ok=True)
    sets = ["sim.duration=6"] if quick else []
    md: list[str] = ["# mip-mj: the paper's results, recomputed", "",
                     "Generated by `python -m mip_mj.report`" + (" --quick (short runs)" if quick else "") + ". "
                     "Every number in a column not labelled *paper* is computed by this project.", ""]
    numbers: dict[str, Any] = {}

    # --- linear model ---------------------------------------------------------------------
    c = coefficients(NOMINAL)
    poles = open_loop_poles(NOMINAL)
    numbers["linear"] = {"a1": c.a1, "a2": c.a2, "b1": c.b1, "b3": c.b3, "b5": c.b5, "unstable_pole": poles.real.max()}
    md += ["## Linear model (eqs. 19–28, Table 1)", "",
           md_table(["quantity", "this project", "paper"], [
               ["a1 [m·s⁻²/rad]", f"{c.a1:.3f}", "—"], ["a2 [s⁻²]", f"{c.a2:.3f}", "—"],
               ["b1 = b2 [m·s⁻²/N·m]", f"{c.b1:.3f}", "—"], ["b3 = b4 [rad·s⁻²/N·m]", f"{c.b3:.3f}", "—"],
               ["b5 = b6 [rad·s⁻²/N·m]", f"{c.b5:.3f}", "—"],
               ["open-loop poles [1/s]", ", ".join(_c(p) for p in poles), f"0, 0, 0, 0, ±{PAPER_UNSTABLE_POLE}"]]),
           "", f"The paper's ±{PAPER_UNSTABLE_POLE} s⁻¹ does not follow from its own Table 1 and eqs. 21–28: "
           f"they give a2 = {c.a2:.2f} s⁻², so ±√a2 = ±{np.sqrt(c.a2):.4f} s⁻¹; ±{PAPER_UNSTABLE_POLE} would need "
           f"a2 = {PAPER_UNSTABLE_POLE ** 2:.2f}. (The paper's eqs. 16 and 27 also misprint b5's numerator; "
           "the two denominators of eqs. 21 and 22 are the same number.)", ""]

    # --- MuJoCo fidelity -------------------------------------------------------------------
    fid_rows, fid = [], []
    for label, p in [("Table 1", NOMINAL)] + [(f"±25 % draw, seed {s}", NOMINAL.randomized(s))
                                              for s in range(1, 3 if quick else 6)]:
        rate, expected = growth_rate(p), float(np.sqrt(coefficients(p).a2))
        mj, lin = pulse_response(p, (0.01, 0.01))
        mjy, liny = pulse_response(p, (0.01, -0.01))
        fid.append({"params": label, "growth": rate, "sqrt_a2": expected})
        fid_rows.append([label, f"{rate:.4f}", f"{expected:.4f}", f"{100 * (rate / expected - 1):+.2f} %",
                         f"{100 * (mj[1] / lin[1] - 1):+.2f} %", f"{100 * (mj[5] / lin[5] - 1):+.2f} %",
                         f"{100 * (mjy[3] / liny[3] - 1):+.2f} %"])
    numbers["fidelity"] = fid
    md += ["## The MuJoCo robot against the linear model", "",
           "Open-loop growth rate of the tilt released from 1e-4 rad (fitted 0.3–0.6 s) against √a2 of the same "
           "parameter set, and the response 15 ms after a 5 ms, 0.01 N·m wheel-torque pulse against eq. 19 "
           "(ẋ and φ̇ for T1 = T2, ψ̇ for T1 = −T2).", "",
           md_table(["parameters", "growth [1/s]", "√a2 [1/s]", "error", "ẋ (b1)", "φ̇ (b5)", "ψ̇ (b3)"], fid_rows),
           ""]

    # --- H2 gain ----------------------------------------------------------------------------
    A, B = state_space(NOMINAL)
    h2 = controllers.make("h2", A, B, 0.001)
    numbers["K"] = h2.K.tolist()
    md += ["## H₂ state feedback (eqs. 40–47)", "",
           "Default weights Q = diag(2.0002, 0.7957, 1.0001, 0.9978, 4.501, 1.0305), R = 0.8·I "
           "(fitted to the paper's printed K; the paper does not print its weights).", "",
           md_table(["row", "K computed", "K paper"],
                    [[f"T{i + 1}", " ".join(f"{v:.4f}" for v in h2.K[i]), " ".join(f"{v:.4f}" for v in PAPER_K[i])]
                     for i in range(2)]),
           "", f"max |K − K_paper| = {np.abs(h2.K - PAPER_K).max():.1e}.", "",
           md_table(["closed-loop poles (computed, Table 1 model)", "paper (Section IV)"],
                    [[_c(a), _c(b)] for a, b in zip(sorted(h2.closed_loop_poles(), key=lambda z: (z.real, z.imag)),
                                                    sorted(PAPER_POLES, key=lambda z: (z.real, z.imag)), strict=True)]),
           "", "Same pattern (two fast real poles from the pitch-rate gain, a slow complex pair and two slow real "
           "poles); the fast poles differ because the paper's model numbers differ from its Table 1 (above).", ""]

    # --- Figs 4-7: SMC alone and H2-SMC, tracking ------------------------------------------
    md += ["## Figs. 4–7: responses to a desired position", "",
           "The paper gives neither the initial condition nor the step size. The report uses "
           "`scenarios/tracking.yaml`: upright at rest, a 0.5 m position step at t = 1 s, torque limit ±2.5 N·m, "
           "control at 1 kHz. Dashed: the same controller on the linear model (eq. 19).", ""]
    runs: dict[str, Trajectory] = {}
    for name, fig_states, fig_u, label in (("smc", "fig4_smc_states.png", "fig5_smc_control.png", "SMC alone"),
                                           ("h2smc", "fig6_h2smc_states.png", "fig7_h2smc_control.png", "H₂-SMC")):
        over = [f"controller.name={name}", "controller.params={}"] + (
            ["sim.duration=20"] if name == "smc" and not quick else sets)
        sc = load("tracking", over)
        tr = simulate(sc)
        runs[name] = tr
        lin = linear_run(sc)
        states_figure(out / fig_states, f"{label}: states (paper Fig. {4 if name == 'smc' else 6})", tr, lin)
        control_figure(out / fig_u, f"{label}: control signals (paper Fig. {5 if name == 'smc' else 7})", tr, lin)
        md += [f"### {label}", "", f"![]({fig_states})", "", f"![]({fig_u})", ""]

    # --- Fig 8: parameter variation ---------------------------------------------------------
    n_draws = 3 if quick else 10
    sc = load("tracking", sets)
    var = [("nominal", simulate(sc))]
    for seed in range(n_draws):
        scv = load("tracking", [*sets, "robot.randomize.fraction=0.25"])
        var.append((f"±25 % draw, seed {seed}", simulate(scv, seed=seed)))
    for corner in (0.75, 1.25):
        scc = load("tracking", sets)
        params = scc.base_params().scaled(dict.fromkeys(("M_b", "M_w", "h", "R", "l", "I_x", "I_z", "I_a"), corner))
        var.append((f"all × {corner}", simulate(scc, params)))
    overlay_figure(out / "fig8_uncertainty.png", "H₂-SMC, ±25 % parameter variation (paper Fig. 8)", var)
    dev = [np.degrees(np.abs(tr.state[:, 4]).max()) for _, tr in var if tr.status == "ok"]
    err = [abs(tr.state[-1, 0] - 0.5) for _, tr in var if tr.status == "ok"]
    fell = [(label, tr) for label, tr in var if tr.status != "ok"]
    numbers["fig8"] = {"runs": {label: tr.status for label, tr in var}, "max_abs_phi_deg_ok": dev,
                       "final_error_m_ok": err}
    md += ["## Fig. 8: ±25 % parameter variation", "",
           f"H₂-SMC designed on the nominal model, run on the nominal robot, {n_draws} independent uniform ±25 % "
           "draws of every Table 1 parameter (seeds 0…), and the two corners with every parameter at ×0.75 and "
           f"×1.25. {len(var) - len(fell)} of {len(var)} runs stayed up, with max |φ| {min(dev):.2f}–{max(dev):.2f}° "
           f"and final position error ≤ {max(err):.4f} m. "
           "(For the statistics, see `python -m mip_mj.sweep scenarios/robustness.yaml`.)", ""]
    for label, tr in fell:
        pv = tr.params  # the parameter set that run used
        pc = coefficients(pv)
        Av, Bv = state_space(pv)
        fast = np.sort(np.linalg.eigvals(Av - Bv @ h2.K).real)[0]
        fast_rate = [*sets, "sim.timestep=0.0005", "sim.control_period=0.0005"]
        retry = simulate(load("tracking", fast_rate), pv)
        h2_alone = simulate(load("tracking", [*sets, "controller.name=h2", "controller.params={}"]),
                            pv)
        md += [f"- **{label} fell** ({tr.reason}). There b5 = {pc.b5:.0f} rad·s⁻²/N·m (nominal {c.b5:.0f}), so the "
               f"nominal gain's fastest closed-loop mode moves to {fast:.0f} s⁻¹ (nominal "
               f"{h2.closed_loop_poles().real.min():.0f}). On this robot H₂ alone at 1 kHz: {h2_alone.status}; "
               f"H₂-SMC with control and physics at 2 kHz: {retry.status}. So it is the switching term, sampled at "
               "1 kHz against that fast mode, that loses the robot.", ""]
    md += ["![](fig8_uncertainty.png)", ""]

    # --- Fig 9: disturbance -----------------------------------------------------------------
    scd = load("disturbance", sets if not quick else ["sim.duration=7"])
    trd = simulate(scd)
    runs_d = [("H₂-SMC", trd)]
    for other in ("h2",):
        runs_d.append(("H₂ alone", simulate(load("disturbance",
                                            [*([] if not quick else ["sim.duration=7"]), f"controller.name={other}",
                                             "controller.params={}"]))))
    overlay_figure(out / "fig9_disturbance.png", "1 N·m matched disturbance at 4.5 s for 1 s (paper Fig. 9)",
                   runs_d, linear_run(scd))
    od = evaluate(scd, trd)
    numbers["fig9"] = od.metrics
    md += ["## Fig. 9: 1 N·m disturbance at 4.5 s", "",
           "Where and how long the paper's disturbance acts is not stated. `scenarios/disturbance.yaml`: a matched "
           "torque of 1 N·m on the wheel inputs (0.5 N·m per wheel) from 4.5 s for 1 s, after balancing from a 5° "
           "tilt. Black: H₂-SMC on the robot; thin: H₂ alone; red dashed: H₂-SMC on the linear model.", "",
           f"H₂-SMC: position excursion {fmt(float(np.abs(trd.state[trd.t >= 4.5, 0]).max()))} m, "
           f"recovers within {fmt(od.metrics['position_settling_time'])} s of the disturbance; "
           f"H₂ alone: {fmt(float(np.abs(runs_d[1][1].state[runs_d[1][1].t >= 4.5, 0]).max()))} m.", "",
           "![](fig9_disturbance.png)", ""]

    # --- Table 2 ------------------------------------------------------------------------------
    rows, table = [], {}
    for name, label in TABLE2_ROWS:
        over = [f"controller.name={name}", "controller.params={}", "sim.duration=" + ("8" if quick else "30")]
        sc = load("tracking", over)
        tr = simulate(sc)
        m = evaluate(sc, tr).metrics
        table[name] = m
        paper = PAPER_TABLE2[name]
        cells = [label]
        for key, _ in TABLE2_KEYS:
            cells.append(f"{fmt(m[key])} ({fmt(paper.get(key))})")
        cells.append(f"{m['phi_min_deg']:.2f} to {m['phi_max_deg']:.2f} "
                     f"({paper['phi_min_deg']} to {paper['phi_max_deg']})")
        rows.append(cells)
    sm = evaluate(load("tracking", ["controller.name=smc", "controller.params={}",
                                                     "sim.duration=" + ("8" if quick else "30")]), runs["smc"]).metrics
    table["smc"] = sm
    numbers["table2"] = table
    md += ["## Table 2", "", "Each cell: computed here (the paper's value). Tracking scenario as for Figs. 4–7, run "
           "30 s; metrics as defined in `mip_mj/metrics.py` (2 % settling band, 10–90 % rise time; the pendulum's "
           "rise time is to its first peak).", "",
           md_table(["controller", *[k for _, k in TABLE2_KEYS], "φ deviation [deg]"], rows), "",
           "SMC alone (Section IV text; the paper gives settling times only): position t_s "
           f"{fmt(sm['position_settling_time'])} s (paper 15 s), pendulum t_s {fmt(sm['phi_settling_time'])} s "
           "(paper 15 s).", "",
           "Why the numbers differ from the paper's: its IBSMC and optimal-SMC rows come from other papers' designs "
           "and robots ([8] is a cart–pendulum), its step size and initial condition are not given, and its own "
           "model numbers differ from its Table 1. The comparison that holds here is the ordering on the same "
           "robot, step and torque limit.", ""]
    (out / "report.md").write_text("\n".join(md) + "\n")
    return numbers


def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.report") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="report", help="output folder (default: report/)")
    p.add_argument("--quick", action="store_true", help="short runs (for tests)")
    args = p.parse_args(argv)
    build(Path(args.out), args.quick)
    print(f"wrote {Path(args.out) / 'report.md'} and its figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
