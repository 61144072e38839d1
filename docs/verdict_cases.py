"""The verdict on cases nobody tuned it for, against the former criterion and against what the
torque signal shows; and the detector's thresholds measured across many robots.

    python docs/verdict_cases.py [--calibration] > docs/verdicts.md

The case table runs one episode per case class (about 10 s). ``--calibration`` also runs the
sweeps the thresholds were set from (uniform draws of the shipped design at four noise levels,
the 256 corners of three designs: ~1,100 episodes, about 4 minutes on 2 cores).

*Former verdict*: the criteria before this release (a fall, max |φ|, the final position error,
and the torque-activity criterion: Σ|ΔT| per second from the event ≤ 10 N·m/s), recomputed from
the same episode. *Truth in the torque signal*: what the applied torque T1 does on the tail (the
last half of the response window, after the last disturbance edge): its RMS about its trend
and the share of that power in its spectrum's strongest line (Welch, 512 samples, ±2 bins), and
ρ, the spectral radius of the robot's own sampled loop (the analysis).
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.signal import welch

from mip_mj.analysis.stability import law_of
from mip_mj.scenario import load
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.verdict.oscillation import detrended, tail_start
from mip_mj.verdict.outcome import evaluate, event_time
from mip_mj.verdict.requirements import quiet_from

PAPER = ["controller.params.boundary_layer=0.001"]
SMALL = ["controller.params={epsilon: 0.075, k: 0.005, boundary_layer: 0.0001}"]  # the paper's γ/δ, a tenth of γ


def tiny(fraction: float) -> list[str]:
    """The paper's γ/δ with γ = 0.8 N·m × ``fraction``: a limit cycle of about ±γ/4."""
    eps, k, delta = 0.75 * fraction, 0.05 * fraction, 1e-3 * fraction
    return [f"controller.params={{epsilon: {eps:g}, k: {k:g}, boundary_layer: {delta:g}}}"]
NOISE = {
    "a MEMS gyro, 0.005 rad/s on φ̇": "sensor_noise.std={phi_dot: 0.005}",
    "low: 0.002 rad/s, 0.5 mrad, 0.5 mm": "sensor_noise.std={phi_dot: 0.002, phi: 0.0005, x: 0.0005, x_dot: 0.002,"
                                          " psi_dot: 0.002}",
    "mid: 0.01 rad/s, 2 mrad, 2 mm": "sensor_noise.std={phi_dot: 0.01, phi: 0.002, x: 0.002, x_dot: 0.01,"
                                     " psi_dot: 0.01}",
    "high: 0.05 rad/s, 10 mrad, 5 mm": "sensor_noise.std={phi_dot: 0.05, phi: 0.01, x: 0.005, x_dot: 0.05,"
                                       " psi_dot: 0.05}",
}


def corner(index: int) -> list[str]:
    """Corner ``index`` of the ±25 % box (the corner sweep's order) with the controller on the nominal."""
    names = ("M_b", "M_w", "h", "R", "l", "I_x", "I_z", "I_a")
    bits = format(index, "08b")
    scale = ", ".join(f"{n}: {1.25 if b == '1' else 0.75}" for n, b in zip(names, bits, strict=True))
    return ["robot.randomize=null", "controller.design={}", f"robot.scale={{{scale}}}"]


#: class → (scenario, overrides, what is true by construction)
CASES = {
    "noise-free holding robot": ("disturbance", [], "holds"),
    **{f"holding robot, noise {k}": ("disturbance", [v], "holds (noise)") for k, v in NOISE.items()},
    "limit cycle of ±1 mN·m (γ/200, the paper's γ/δ), corner #207": (
        "robustness", [*tiny(0.005), *corner(207)], "limit cycle"),
    "limit cycle of ±2 mN·m (γ/100), corner #207": ("robustness", [*tiny(0.01), *corner(207)], "limit cycle"),
    "limit cycle of ±20 mN·m (γ/10), corner #207": ("robustness", [*SMALL, *corner(207)], "limit cycle"),
    "large-amplitude limit cycle (paper's δ), corner #207": ("robustness", [*PAPER, *corner(207)], "limit cycle"),
    "limit cycle under mid noise (paper's δ), corner #207": (
        "robustness", [*PAPER, *corner(207), NOISE["mid: 0.01 rad/s, 2 mrad, 2 mm"]], "limit cycle"),
    "chaotic bursts (paper's δ), corner #11": ("robustness", [*PAPER, *corner(11)], "limit cycle (bursts)"),
    "a 1.5 N·m pulse, one period of delay, corner #255 (fast modes |z| 0.54)": (
        "robustness", ["sim.control_delay=1", "disturbances.0.magnitude=1.5", *corner(255)], "holds"),
    "a burst after the edge: the run ends 0.2 s into a 2 N·m pulse": (
        "disturbance", ["sim.duration=4.7", "disturbances.0.magnitude=2.0", "success.max_final_position_error=null"],
        "holds (transient)"),
    "a pulse whose end is 0.5 s before the run's": (
        "disturbance", ["sim.duration=2.5", "disturbances.0.start=1.0", "success.max_final_position_error=1"],
        "holds (transient)"),
    "fall: a 5 N·m pulse": ("disturbance", ["disturbances.0.magnitude=5"], "fall"),
    "spinning heading: PID with zero heading gains, ψ̇(0) = 0.5 rad/s": (
        "disturbance", ["controller.name=pid", "controller.params={k_ppsi: 0, k_dpsi: 0}", "initial.psi_dot=0.5"],
        "spins"),
    "unexcited unstable loop (paper's δ, no pulse), corner #0": (
        "robustness", [*PAPER, *corner(0), "disturbances=[]"], "unstable, not excited"),
}


def former(rec_metrics: dict, status: str, sc) -> str:
    """The verdict before this release, from the same episode."""
    fails = []
    if status != "ok":
        fails.append(status)
    if rec_metrics["max_abs_phi_deg"] > np.degrees(sc.success.max_abs_phi):
        fails.append("tilt")
    if sc.success.max_final_position_error is not None and status == "ok" \
            and rec_metrics["final_position_error"] > sc.success.max_final_position_error:
        fails.append("final position")
    if rec_metrics["chattering"] > 10.0:
        fails.append(f"limit cycle {rec_metrics['chattering']:.3g} N·m/s")
    return "PASS" if not fails else "FAIL: " + ", ".join(fails)


def truth(sc, traj, law) -> str:
    """What the torque shows on the tail, and the robot's own sampled loop."""
    n = traj.n
    t, u = traj.t[:n], traj.u[:n, 0]
    t_from = tail_start(event_time(sc), float(t[-1]), quiet_from(sc))
    y = u[t >= t_from]
    if traj.status != "ok" or len(y) < 64:
        signal = f"{traj.status} at {traj.duration:.2f} s" if traj.status != "ok" else "no tail (ends in the transient)"
    else:
        e = detrended(y)
        rms = float(np.sqrt(np.mean(e ** 2)))
        if rms < 1e-4:
            signal = f"quiet: {rms:.1g} N·m RMS about its trend"
        else:
            f, p = welch(e, fs=1.0 / sc.sim.control_period, nperseg=min(512, len(e)))
            i = int(np.argmax(p))
            share = p[max(i - 2, 0):i + 3].sum() / p.sum()
            signal = f"{rms:.2g} N·m RMS about its trend, {100 * share:.0f} % of it within 2 bins of {f[i]:.0f} Hz"
    m = evaluate(sc, traj, law).metrics
    rho = m["sampled_rho"]
    return signal + ("" if rho is None else f"; ρ {rho:.4f}")


def cases() -> None:
    print("| case | true by construction | former verdict | new verdict (margin, nearest) | "
          "the torque's tail; the robot's ρ |")
    print("|---|---|---|---|---|")
    for name, (scenario, sets, expected) in CASES.items():
        sc = load(scenario, sets)
        ctrl = make_controller(sc)
        traj = simulate(sc, controller=ctrl)
        law = law_of(ctrl)
        out = evaluate(sc, traj, law)
        new = "PASS" if out.success else "FAIL: " + "; ".join(f.split(" (")[0] for f in out.failures)
        print(f"| {name} | {expected} | {former(out.metrics, traj.status, sc)} | {new} "
              f"({out.margin:+.3f}, {out.nearest}) | {truth(sc, traj, law)} |", flush=True)


SWEEPS = {  # label → --set arguments on robustness.yaml
    "uniform ±25 %, no noise (64)": ["-n", "64"],
    **{f"uniform ±25 %, noise {k.split(':')[0]} (64)": ["-n", "64", "--set", v] for k, v in NOISE.items()
       if not k.startswith("a MEMS")},
    "256 corners, paper's δ": ["-n", "256", "--set", "sweep.method=corners", "--set", PAPER[0]],
    "256 corners, γ/10 and the paper's γ/δ": ["-n", "256", "--set", "sweep.method=corners", "--set", SMALL[0]],
    "256 corners, paper's δ, mid noise": ["-n", "256", "--set", "sweep.method=corners", "--set", PAPER[0],
                                         "--set", NOISE["mid: 0.01 rad/s, 2 mrad, 2 mm"]],
}


def calibration() -> None:
    print("\n| sweep | episodes up, loop stable: oscillation amplitude max [N·m], coherence max | "
          "up, loop unstable: n, limit cycles found, amplitude min–max [N·m] | falls |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, args) in enumerate(SWEEPS.items()):
            out = Path(tmp) / str(i)
            subprocess.run([sys.executable, "-m", "mip_mj.sweep", "robustness", "--workers", "2", "--out", str(out),
                            *args], capture_output=True, check=False)
            rows = list(csv.DictReader(open(out / "results.csv")))
            up = [r for r in rows if r["status"] == "ok"]
            stable = [r for r in up if float(r["sampled_rho"]) < 1]
            unstable = [r for r in up if float(r["sampled_rho"]) >= 1]

            def col(rs, k):
                return [float(r[k]) for r in rs if r[k] != ""]

            s = (f"{max(col(stable, 'oscillation_amplitude'), default=0):.2g}, "
                 f"{max(col(stable, 'oscillation_coherence'), default=0):.2f}" if stable else "—")
            amps = [a for a in col(unstable, "oscillation_amplitude") if a > 1e-3]
            u = (f"{len(unstable)}, {len(amps)}, " + (f"{min(amps):.2g}–{max(amps):.2g}" if amps else "—")
                 if unstable else "0")
            print(f"| {label} | {s} | {u} | {len(rows) - len(up)} |", flush=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--calibration", action="store_true")
    args = p.parse_args()
    print("# Verdicts on cases nobody tuned them for\n")
    print("Generated by `python docs/verdict_cases.py" + (" --calibration" if args.calibration else "")
          + "`. " + __doc__.split("\n\n")[3].replace("\n", " ") + "\n")
    cases()
    if args.calibration:
        calibration()
    return 0


if __name__ == "__main__":
    sys.exit(main())
