"""``python -m mip_mj.bench [--json] [--quick] [--sweep-1000]``: what the hot path costs, on this machine, in one run.

All figures come from the same compiled Table 1 model: a bare ``mj_step`` loop, with
MuJoCo's profiling timers off as every loop of mip-mj steps (:func:`mip_mj.sim.native.timers_off`;
a plain loop with the bindings' timers on is shown beside it), (and the
physics of a closed-loop episode alone: its torques replayed open loop, compiled); the closed loop of each
controller with logging off, on the compiled loop and on the Python loop; whole
``mip_mj.run``s of the disturbance scenario with MCAP + Rerun on (start-up excluded by
subtracting a 5 s run from a 60 s run); a sweep worker's episodes per simulated step, with
the parts of an episode (:mod:`mip_mj.bench.sweep`; ``--sweep-1000``: also a whole
1,000-episode sweep on two workers); the
whole-process wall time of ``python -m mip_mj.run disturbance`` with a warm and with an
empty numba cache; ``env.step`` of MipMj-v0 at 1 kHz against a bare ``mj_step`` of its own model
(:mod:`mip_mj.bench.gym_step`); the linear model's 10 s episode. Each figure and its bare loop are
the medians of runs timed alternately (:mod:`mip_mj.bench.timing`), so both met the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj import controllers
from mip_mj.bench.gym_step import env_step_1khz, env_step_line
from mip_mj.bench.replay import replay as replay_physics
from mip_mj.bench.search import search_line, search_vs_sweep
from mip_mj.bench.startup import startup, startup_lines
from mip_mj.bench.sweep import sweep_1000, sweep_costs, sweep_lines
from mip_mj.bench.timing import BareStep, best_of, cpu_name, figure, first_run_s, paired
from mip_mj.cli.exit_codes import Exit, command
from mip_mj.logs import log_process
from mip_mj.logs.recording import Outputs, run_logged
from mip_mj.robot.linear import simulate_linear, state_space
from mip_mj.robot.plant import MODEL_PATH
from mip_mj.scenario import Scenario, load
from mip_mj.scenario.draws import episode_params
from mip_mj.sim import compiled_loop
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import Status

DISTURBANCE, NOMINAL = "disturbance", "nominal"  # shipped scenarios


def closed_loop(name: str, duration: float, bare: BareStep, python: bool = False) -> dict[str, float]:
    """Per physics step of ``nominal.yaml`` (balance from 5°) under controller ``name``, on
    the compiled loop, or on the Python loop when ``python``; the controller is designed
    once, outside the timing (its cost is the sweep's "controller design")."""
    sc = load(NOMINAL, [f"sim.duration={duration}", f"controller.name={name}", "controller.params={}"])
    old = os.environ.pop(compiled_loop.PYTHON_LOOP_ENV, None)
    if python:
        os.environ[compiled_loop.PYTHON_LOOP_ENV] = "1"
    try:
        ctrl = make_controller(sc)
        tr = simulate(sc, controller=ctrl)
        if tr.status != Status.OK:
            raise RuntimeError(f"bench episode of {name} ended early: {tr.reason}")
        return figure(*paired(lambda: simulate(sc, controller=ctrl), bare), round(duration / sc.sim.timestep))
    finally:
        os.environ.pop(compiled_loop.PYTHON_LOOP_ENV, None)
        if old is not None:
            os.environ[compiled_loop.PYTHON_LOOP_ENV] = old


def replay(duration: float, bare: BareStep) -> dict[str, float]:
    """Per ``mj_step`` along the h2smc ``nominal.yaml`` episode, its torques replayed open
    loop in compiled code (:mod:`mip_mj.bench.replay`): the physics the closed loop pays for,
    with no controller and no bookkeeping."""
    sc = load(NOMINAL, [f"sim.duration={duration}"])
    params = episode_params(sc, sc.seed)
    traj = simulate(sc, params)
    return figure(*paired(lambda: replay_physics(sc, params, sc.seed, traj)[0], bare, own_time=True),
                  traj.n - 1)


def _logged_s(sc: Scenario, folder: Path, logs: bool) -> float:
    """Wall time of ``run_logged`` (s) with the run waiting for its log writer to start, less
    that wait (importing rerun and opening the files, 0.3–0.5 s: a fixed cost whose spread,
    ±0.1 s, would otherwise swamp the difference of a long and a short run)."""
    log_process.wait_for_writer, log_process.last_start_s = True, 0.0
    try:
        t = time.perf_counter()
        run_logged(sc, Outputs(folder, mcap=logs, rerun=logs))
        return time.perf_counter() - t - log_process.last_start_s
    finally:
        log_process.wait_for_writer = False


def whole_run(long: float, short: float, logs: bool, bare: BareStep) -> dict[str, float]:
    """Per step of ``run_logged`` on the disturbance scenario: a ``long`` run less a ``short`` one
    (each less its wait for the log writer's start: :func:`_logged_s`)."""
    folder = Path(tempfile.mkdtemp(prefix="mip-bench-"))
    sc_long, sc_short = (load(DISTURBANCE, [f"sim.duration={dur}"]) for dur in (long, short))
    try:
        t_long, b1 = paired(lambda: _logged_s(sc_long, folder, logs), bare, repeat=3, own_time=True)
        t_short, b2 = paired(lambda: _logged_s(sc_short, folder, logs), bare, repeat=3, own_time=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {"seconds": t_long - t_short, "long_s": long, "short_s": short,
            **figure(t_long - t_short, (b1 + b2) / 2, round((long - short) / 0.001))}


def paired_bare_timers(bare: BareStep) -> dict[str, float]:
    """The bare loop with MuJoCo's timers as the bindings leave them (on: what a plain
    ``mj_step`` loop pays) and off (as every loop here steps), medians of alternate runs, µs."""
    on_us, off_us = paired(lambda: bare.loop_us(timers=True), bare, own_time=True)
    return {"on_us": on_us, "off_us": off_us}


def linear_episode_s() -> float:
    A, B = state_space()
    ctrl = controllers.make("h2smc", A, B, 0.001)
    x0 = np.array([0, 0, 0, 0, np.radians(5), 0])
    return best_of(lambda: simulate_linear(A, B, ctrl, x0, 10.0, 0.001))


def measure(quick: bool = False, sweep_1000_episodes: bool = False) -> dict[str, Any]:
    bare = BareStep(5000 if quick else 20000)
    dur = 5.0 if quick else 20.0
    loop_us = min(bare.loop_us() for _ in range(3))
    res: dict[str, Any] = {"machine": {"cpu": cpu_name(),
                                       "cores": os.cpu_count(), "python": platform.python_version(),
                                       "mujoco": mujoco.__version__, "model": str(MODEL_PATH.name)},
                           "bare": {"python_loop_us": loop_us, "nstep_us": min(bare.nstep_us() for _ in range(3)),
                                    "timers_on": paired_bare_timers(bare)}}
    res["replay"] = replay(dur, bare)
    names = [n for n in controllers.available()
             if not n.startswith("test") and n != "policy"]  # policy: needs a saved file
    res["closed_loop"] = {n: closed_loop(n, dur, bare) for n in names}
    res["closed_loop_python"] = {n: closed_loop(n, dur, bare, python=True) for n in names}
    long, short = (20.0, 5.0) if quick else (60.0, 5.0)  # the disturbance starts at 4.5 s
    res["run_without_logs"] = whole_run(long, short, False, bare)
    res["run_with_logs"] = whole_run(long, short, True, bare)
    res["sweep"] = sweep_costs(2 if quick else 16, bare)
    if sweep_1000_episodes:
        res["sweep"]["sweep_1000"] = sweep_1000()
    res["startup"] = startup(repeat=3 if quick else 7)  # the main command warm among them
    res["search_vs_sweep"] = search_vs_sweep(48 if quick else 192, repeat=1 if quick else 3)
    from mip_mj.gym.throughput import throughput  # robot-steps/s: the batched env, Sync/Async, bare physics

    res["gym_vector_steps_per_s"] = throughput(16, 100 if quick else 300,
                                               modes=("batched", "sync", "bare") if quick else
                                               ("batched", "sync", "async", "bare"))
    res["gym_env_step_1khz"] = env_step_1khz(1000 if quick else 4000, 3 if quick else 5)
    res["command_first_run_s"] = first_run_s([DISTURBANCE])
    res["linear_10s_episode_s"] = linear_episode_s()
    h = sorted(bare.history)
    res["bare_over_the_run_us"] = {"min": h[0], "median": h[len(h) // 2], "max": h[-1], "loops": len(h)}
    return res


def figure_line(label: str, v: dict[str, float], bare_median_us: float) -> str:
    """One row of the table: µs per step, steps per second, the ratio to its own bare loop (and
    that loop), [the ratio to the run's median bare loop]. A difference of two whole runs that
    came out ≤ 0 is below the noise of those runs, and is said so, not printed as a cost."""
    us = v["us_per_step"]
    if not us > 0:
        return f"{label:58s} {'—':>9s}  below the noise of the two runs it is the difference of (run without --quick)"
    return (f"{label:58s} {us:9.2f} {1e6 / us:10.0f} {v['ratio_to_bare']:7.2f}"
            f"  ({v['bare_us']:.2f})  [{us / bare_median_us:.2f}]")


def table(r: dict[str, Any]) -> str:
    b = r["bare"]["python_loop_us"]
    on = r["bare"]["timers_on"]
    h = r["bare_over_the_run_us"]
    lines = [f"machine: {r['machine']['cpu']}, {r['machine']['cores']} cores, Python {r['machine']['python']}, "
             f"MuJoCo {r['machine']['mujoco']}",
             f"{'what':58s} {'µs/step':>9s} {'steps/s':>10s} {'× bare':>7s}  (bare alongside, µs)  "
             "[× the run's median bare]",
             f"{'bare mj_step, Python loop (MuJoCo timers off, as here)':58s} {b:9.2f} {1e6 / b:10.0f} {1.0:7.2f}",
             f"{'bare mj_step, Python loop, the bindings timers on':58s} {on['on_us']:9.2f} {1e6 / on['on_us']:10.0f} "
             f"{on['on_us'] / on['off_us']:7.2f}  (off alongside: {on['off_us']:.2f})",
             f"{'bare mj_step(m, d, n)':58s} {r['bare']['nstep_us']:9.2f} {1e6 / r['bare']['nstep_us']:10.0f} "
             f"{r['bare']['nstep_us'] / b:7.2f}"]
    rows = [("h2smc episode's physics alone (replayed open loop, compiled)", r["replay"])]
    for n, v in r["closed_loop"].items():
        rows += [(f"closed loop, {n} (nominal.yaml), logs off, compiled", v),
                 (f"closed loop, {n} (nominal.yaml), logs off, Python", r["closed_loop_python"][n])]
    runs = f"mip_mj.run disturbance {r['run_with_logs']['long_s']:g} s − {r['run_with_logs']['short_s']:g} s"
    rows += [(f"{runs}, logs off", r["run_without_logs"]),
             (f"{runs}, MCAP + Rerun", r["run_with_logs"]),
             ("sweep episode (robustness.yaml), one worker", r["sweep"])]
    # The second ratio: against the median of every bare loop of the run, for a figure whose own
    # bare loops a burst of load hit (then its first ratio is too low, and the two disagree).
    lines += [figure_line(label, v, h["median"]) for label, v in rows]
    lines += sweep_lines(r["sweep"])
    plain = on["on_us"] * h["median"] / on["off_us"]  # a plain loop (timers on), at the run's median load
    def times(v: dict[str, float]) -> str:
        return f"{v['us_per_step'] / plain:.2f}×" if v["us_per_step"] > 0 else "— (below the noise)"

    lines.append(f"against a plain mj_step loop with the bindings' timers on ({plain:.2f} µs/step at the run's "
                 f"median load): the logged run {times(r['run_with_logs'])}, the run without logs "
                 f"{times(r['run_without_logs'])}, the sweep episode {times(r['sweep'])}")
    lines += [f"python -m mip_mj.run disturbance with empty caches (numba's, the solvers'; the first run after "
              f"install), whole process: {r['command_first_run_s']:.2f} s (warm: the start-up line below)",
              f"linear model, H2-SMC, 10 s at 1 kHz: {r['linear_10s_episode_s']:.3f} s"]
    lines += startup_lines(r["startup"])
    lines.append(search_line(r["search_vs_sweep"]))
    g = r["gym_vector_steps_per_s"]
    lines.append(env_step_line(r["gym_env_step_1khz"]))
    lines.append("Gymnasium, 16 robots at 100 Hz, robot-steps/s: " + ", ".join(f"{k} {v:,.0f}" for k, v in g.items())
                 + " (bare: one robot's mj_step for the same physics)")
    lines.append(f"the bare loop over this run ({h['loops']} loops): {h['min']:.2f}–{h['max']:.2f} µs/step, median "
                 f"{h['median']:.2f}" + ("; the load moved by more than 15 %: these ratios do not compare with a "
                                         "quiet machine's" if h["median"] > 1.15 * h["min"] else ""))
    return "\n".join(lines)


@command
def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.bench") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quick", action="store_true", help="shorter runs (a smoke test, noisier figures)")
    p.add_argument("--sweep-1000", action="store_true",
                   help="also time a whole 1,000-episode robustness sweep on two workers (~1–2 min)")
    args = p.parse_args(argv)
    r = measure(args.quick, args.sweep_1000)
    print(json.dumps(r, indent=2) if args.json else table(r))
    return Exit.OK


if __name__ == "__main__":
    sys.exit(main())
