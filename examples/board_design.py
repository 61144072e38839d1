"""Screen, and search, a design for the robot as built on the linear model of its board loop.

    python examples/board_design.py realistic                 # screen the scenario's own design
    python examples/board_design.py realistic --search 300    # random search from it (seeded)
    python examples/board_design.py realistic --search 25 --on-corners 37,124,153  # on MuJoCo

Screening: on every corner of the scenario's ±fraction box, each with its motors' torque
constant at both ends of ±25 % (g = 0.75, 1.25: what the firmware's current command becomes),
the board loop of :class:`mip_mj.analysis.board_loop.BoardLoop` (plant, sensors, estimator with
its disturbance observer, law, delay) is checked for

- stability (spectral radius ρ < 1);
- the scenario's first disturbance as a matched wheel-torque pulse (its magnitude, split evenly,
  for its duration): the peak tilt, the peak torque command, the peak wheel speed (the gear
  motor's torque falls to zero at its no-load speed, 21 rad/s: the corners with small wheels fell
  where the response needed more) and the position left 6 s after it;
- the position offset the sensors' residual biases hold (gyro ±0.2 °/s, accelerometer ±50 mg x,
  ±80 mg z: the MPU-6050's, :mod:`mip_mj.robot.measurement`), from the loop's DC gain.

All linear: the wheel slip the 1 N·m pulse causes on this light robot (the floor's friction
holds about 0.2 N·m per wheel) and the motors' voltage limit are MuJoCo's to show
(``python -m mip_mj.sweep realistic --set sweep.method=corners -n 256``).

The search is a (1+1) evolution strategy in log space over the LQR weights (Q, R, and Q_i for
``lqr_integral``), the Kalman filter's noise model (torque_std, state_std, disturbance_std,
acc_std_scale) and the model the firmware is designed on (``controller.design.scale`` of h, R,
M_b, M_w, I_x within the box). Its cost counts the loops that are unstable or slow (ρ > 0.998),
tilt more than 16° under the pulse, or end more than 2 cm off; it prints every improvement as
``--set`` options. With ``--on-corners`` the search is on MuJoCo instead: a candidate the screen
passes (every loop at ρ < 0.999, and within 2 cm 6 s after the pulse) is scored by the verdict's
margins (each counted up to +0.1) on the listed corners of the 256-corner sweep (each corner run
as ``python -m mip_mj.run`` runs the sweep's episode) and on the scenario files
``--on-scenarios`` lists (``falsify``'s ``worst.yaml``: robots inside the box), two at a time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mip_mj import scenario as scenario_mod
from mip_mj.analysis import sampled_loop
from mip_mj.analysis.board_loop import BoardLoop, board_of
from mip_mj.cli.preflight import design
from mip_mj.robot.motor import hinge_rates_matrix
from mip_mj.scenario.board import board_motor

GAINS = (0.75, 1.25)
#: Residual biases in y's order (encoders, gyro pitch and yaw rad/s, accelerometer x and z m/s²).
BIAS = np.array([0.0, 0.0, 3.5e-3, 3.5e-3, 0.49, 0.785])
SETTLE = 6.0  # s after the pulse at which the position is read
#: Wheel speed (rad/s) the search keeps the pulse's response under where it can: the gear motor's
#: no-load speed on its 12 V supply (the first 7.5 ms of the pulse, before any answer, reach it on
#: the corners with small wheels).
MAX_SPEED = 20.0


@dataclass(frozen=True)
class Screening:
    """Per loop (nominal, then each corner at each g): ρ, peak |φ| (rad), peak |u| (N·m), peak
    wheel hinge rate (rad/s), |x| left after the pulse plus the bias offset (m)."""

    rho: np.ndarray
    tilt: np.ndarray
    torque: np.ndarray
    speed: np.ndarray
    offset: np.ndarray

    def line(self) -> str:
        ok = self.rho < 1

        def worst(a: np.ndarray) -> float:
            return float(a[ok].max()) if ok.any() else float("nan")

        return (f"unstable {int((~ok).sum())}/{len(ok)} loops; max rho {self.rho.max():.4f}; pulse tilt nominal "
                f"{np.degrees(self.tilt[0]):.1f} deg, worst {np.degrees(worst(self.tilt)):.1f} deg; peak torque "
                f"{worst(self.torque):.2f} N m; wheel speed {worst(self.speed):.1f} rad/s; position left "
                f"{worst(self.offset):.3f} m")

    def cost(self, tilt_target: float = 16.0) -> float:
        """The search's cost: a soft count of the loops that fail a target (ρ ≤ 0.998 weighs 3, the
        pulse's tilt ``tilt_target`` degrees, the position left 2 cm, the wheel speed MAX_SPEED)."""
        deg = np.degrees(np.minimum(self.tilt, 1.0))
        bad = (3 / (1 + np.exp(-(self.rho - 0.998) / 0.0005)) + 1 / (1 + np.exp(-(deg - tilt_target) / 1.5))
               + 1 / (1 + np.exp(-(self.offset - 0.02) / 0.004)) + 1 / (1 + np.exp(-(self.speed - MAX_SPEED) / 1.0)))
        return float(np.minimum(bad, 1.0).sum() + np.maximum(self.torque - 2.2, 0).sum())


def screen(sc: scenario_mod.Scenario) -> Screening:
    """The screening of ``sc``'s design (module docstring)."""
    law = design(sc).small_signal()
    bx, base, dt, delay = sampled_loop.box(sc), sc.base_params(), sc.sim.control_period, sc.sim.control_delay
    pulse = sc.disturbances[0]
    boards = {g: board_of(sc, board_motor(sc).scaled({"torque_constant": g})) for g in (1.0, *GAINS)}
    Ms, Ws, Cu, Es, Ss = [], [], [], [], []
    for c in (bx.nominal, *bx.corners):
        p = base.scaled(c.factors)
        S = hinge_rates_matrix(p)
        for g in (1.0,) if c.index < 0 else GAINS:
            board = boards[g]
            loop = BoardLoop.of(law, p, dt, delay, board)
            Ms.append(loop.M), Ws.append(loop.W @ np.full(2, pulse.magnitude / 2)), Ss.append(S)
            Cu.append(loop.C_u), Es.append(loop.E)
    M, W, Cu, E, S = map(np.array, (Ms, Ws, Cu, Es, Ss))
    rho = np.abs(np.linalg.eigvals(M)).max(axis=1)
    s = np.zeros(W.shape)
    tilt, torque, speed = np.zeros(len(M)), np.zeros(len(M)), np.zeros(len(M))
    with np.errstate(all="ignore"):
        for k in range(int((pulse.duration + SETTLE) / dt)):
            torque = np.maximum(torque, np.abs(np.einsum("bij,bj->bi", Cu, s)).max(axis=1))
            s = np.einsum("bij,bj->bi", M, s) + (W if k * dt < pulse.duration else 0.0)
            tilt = np.maximum(tilt, np.abs(s[:, 4]))
            speed = np.maximum(speed, np.abs(np.einsum("bij,bj->bi", S, s[:, :6])).max(axis=1))
        try:
            bias = np.abs(np.linalg.solve(np.eye(M.shape[1])[None] - M, E)[:, 0, :] * BIAS).sum(axis=1)
        except np.linalg.LinAlgError:
            bias = np.full(len(M), np.inf)
    tilt, torque, speed, left = (np.where(np.isfinite(a), a, 1e9) for a in (tilt, torque, speed, np.abs(s[:, 0])))
    return Screening(rho, tilt, torque, speed, left + bias)


NAMES = ("Q", "R", "Q_i", "torque_std", "state_std", "disturbance_std", "acc_std_scale", "design")
DESIGNED = ("h", "R", "M_b", "M_w", "I_x")
#: The filter's values the search varies (the others, the slip gate's, are kept as they are).
SEARCHED_FILTER = ("torque_std", "state_std", "disturbance_std", "acc_std_scale")


def vector(sc: scenario_mod.Scenario) -> np.ndarray:
    """The searched values of ``sc``'s design, log10."""
    c, e = sc.controller.params, sc.sensors.estimator_params
    scale = sc.controller.design.scale if sc.controller.design else {}
    Q = np.asarray(c["Q"], float)
    v = [*(np.diag(Q) if Q.ndim == 2 else np.broadcast_to(Q, 6)), c["R"], *np.broadcast_to(c.get("Q_i", (1.0, 0.1)), 2),
         e["torque_std"], e["state_std"], e["disturbance_std"], e["acc_std_scale"],
         *(scale.get(n, 1.0) for n in DESIGNED)]
    return np.log10(np.asarray(v, float))


def overrides(sc: scenario_mod.Scenario, th: np.ndarray) -> list[str]:
    """``--set`` strings of a searched vector (the design scale kept within the box)."""
    v = 10 ** np.asarray(th)
    f = sc.sweep.fraction if sc.sweep else 0.25
    d = np.clip(v[13:], 1 - f, 1 + f)
    q = ", ".join(f"{x:.4g}" for x in v[:6])
    params = f"Q: [{q}], R: {v[6]:.4g}"
    if sc.controller.name == "lqr_integral":
        params += f", Q_i: [{v[7]:.4g}, {v[8]:.4g}]"
    kept = "".join(f", {k}: {x}" for k, x in sc.sensors.estimator_params.items() if k not in SEARCHED_FILTER)
    est = (f"torque_std: {v[9]:.4g}, state_std: {v[10]:.4g}, disturbance_std: {v[11]:.4g}, "
           f"acc_std_scale: {v[12]:.4g}{kept}")
    scale = ", ".join(f"{n}: {x:.4g}" for n, x in zip(DESIGNED, d, strict=True))
    return [f"controller.params={{{params}}}", f"sensors.estimator_params={{{est}}}",
            f"controller.design={{scale: {{{scale}}}}}"]


def margin(name: str, sets: list[str], case: int | str, folder: Path) -> float:
    """The verdict's margin of ``case`` on MuJoCo (≥ 0: it holds the pulse; −inf when the run
    fails): a corner of the 256-corner sweep (its index), or a scenario file (a ``falsify`` run's
    ``worst.yaml``) run with the candidate's ``sets``."""
    opts = [a for s in sets for a in ("--set", s)]
    if isinstance(case, int):
        sweep = [sys.executable, "-m", "mip_mj.sweep", name, "--set", "sweep.method=corners", "-n", "256", *opts]
        episode = folder / f"corner{case}.yaml"
        episode.write_text(subprocess.run([*sweep, "--write-scenario", str(case)], capture_output=True,
                                          text=True, check=True).stdout)
        opts = []  # written into the episode's scenario
    else:
        episode = Path(case)
    run = subprocess.run([sys.executable, "-m", "mip_mj.run", str(episode), "--no-mcap", "--no-rerun", "--json",
                          *opts], capture_output=True, text=True)
    if run.returncode not in (0, 1):
        return -np.inf
    return float(json.loads(run.stdout)["margin"])


#: A case's margin counts up to this much (a case that holds counts as held, not as how far).
MARGIN_CAP = 0.1


def cost_of(name: str, sets: list[str], tilt_target: float, corners: list[int | str]) -> float:
    """The screen's cost, or (``corners``) minus the sum of the cases' margins on MuJoCo (each at
    most :data:`MARGIN_CAP`) once the screen finds every loop stable and back within 2 cm of
    the start 6 s after the pulse (inf when it does not)."""
    found = screen(scenario_mod.load(name, sets))
    if not corners:
        return found.cost(tilt_target)
    if (found.rho >= 0.999).any() or (found.offset > 0.02).any():
        return np.inf
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(2) as pool:
        margins = list(pool.map(lambda c: margin(name, sets, c, Path(tmp)), corners))
    print(f"  held {sum(m >= 0 for m in margins)}/{len(margins)}: " + " ".join(f"{m:+.2f}" for m in margins),
          flush=True)
    return -float(np.minimum(margins, MARGIN_CAP).sum())


def search(name: str, sets: list[str], iterations: int, seed: int, tilt_target: float,
           corners: list[int | str], sigma: float | None = None) -> None:
    sc = scenario_mod.load(name, sets)
    best = vector(sc)
    cost = cost_of(name, sets, tilt_target, corners)
    rng = np.random.default_rng(seed)
    if sigma is None:
        sigma = 0.1 if corners else 0.3
    for it in range(iterations):
        cand = best + sigma * rng.standard_normal(best.size)
        try:
            c = cost_of(name, [*sets, *overrides(sc, cand)], tilt_target, corners)
        except (ValueError, subprocess.CalledProcessError):  # a design the weights make infeasible
            c = np.inf
        if c < cost:
            best, cost, sigma = cand, c, min(sigma * 1.2, 0.6)
            print(f"{it}: cost {cost:.2f}", json.dumps(overrides(sc, best)), flush=True)
        else:
            sigma = max(sigma * 0.98, min(sigma, 0.05))
    print(screen(scenario_mod.load(name, [*sets, *overrides(sc, best)])).line())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--search", type=int, default=0, metavar="N", help="iterations of the random search")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tilt-target", type=float, default=16.0, metavar="DEG",
                   help="the pulse's predicted tilt the search counts as a failure above (default 16)")
    p.add_argument("--on-corners", default="", metavar="I,J,...",
                   help="search on MuJoCo: the corners (of the 256-corner sweep) to hold")
    p.add_argument("--sigma", type=float, default=None,
                   help="the search's first step, in log space (default 0.1 on MuJoCo, 0.3 on the screen)")
    p.add_argument("--on-scenarios", default="", metavar="A.yaml,...",
                   help="search on MuJoCo: scenario files to hold too (falsify's worst.yaml)")
    a = p.parse_args()
    if a.search:
        corners: list[int | str] = [int(c) for c in a.on_corners.split(",") if c]
        corners += [f for f in a.on_scenarios.split(",") if f]
        search(a.scenario, a.set, a.search, a.seed, a.tilt_target, corners, a.sigma)
    else:
        print(screen(scenario_mod.load(a.scenario, a.set)).line())


if __name__ == "__main__":
    main()
