"""``python -m mip_mj.bench [--json]``: what the hot path costs, on this machine, in one run.

All figures come from the same compiled Table 1 model: a bare ``mj_step`` loop (and the
same physics along a closed-loop episode, replayed open loop); the closed loop of each
controller with logging off, on the compiled loop and on the Python loop; whole
``mip_mj.run``s of the disturbance scenario with MCAP + Rerun on (start-up excluded by
subtracting a 5 s run from a 60 s run); sweep episodes and their per-episode overhead; the
whole-process wall time of ``python -m mip_mj.run disturbance`` with a warm and with an
empty numba cache; the linear model's 10 s episode. Ratios are to the bare loop of the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj import compiled_loop, controllers
from mip_mj.episode import make_controller, simulate
from mip_mj.linear import simulate_linear, state_space
from mip_mj.logged_episode import run_logged
from mip_mj.plant import MODEL_PATH, StateMap, compile_model, model_spec
from mip_mj.scenario import load
from mip_mj.sweep import episode_seeds, run_episode

DISTURBANCE, NOMINAL, ROBUSTNESS = "disturbance", "nominal", "robustness"  # shipped scenarios


def best_of(fn, repeat: int = 3) -> float:
    """Fastest wall time of ``repeat`` calls, s (the least disturbed by the other core)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bare_step_us(steps: int) -> dict[str, float]:
    m = compile_model()
    d = mujoco.MjData(m)

    def loop() -> None:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for _ in range(steps):
            mujoco.mj_step(m, d)

    def batched() -> None:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_step(m, d, steps)

    return {"python_loop_us": best_of(loop) / steps * 1e6, "nstep_us": best_of(batched) / steps * 1e6}


def closed_loop_us(name: str, duration: float, python: bool = False) -> float:
    """µs per physics step of ``nominal.yaml`` (balance from 5°) under controller ``name``,
    on the compiled loop, or on the Python loop when ``python``; the controller is designed
    once, outside the timing (its cost is the sweep's "controller design")."""
    sc = load(NOMINAL, [f"sim.duration={duration}", f"controller.name={name}", "controller.params={}"])
    old = os.environ.pop(compiled_loop.PYTHON_LOOP_ENV, None)
    if python:
        os.environ[compiled_loop.PYTHON_LOOP_ENV] = "1"
    try:
        ctrl = make_controller(sc)
        tr = simulate(sc, controller=ctrl)
        if tr.status != "ok":
            raise RuntimeError(f"bench episode of {name} ended early: {tr.reason}")
        steps = round(duration / sc.sim.timestep)
        return best_of(lambda: simulate(sc, controller=ctrl)) / steps * 1e6
    finally:
        os.environ.pop(compiled_loop.PYTHON_LOOP_ENV, None)
        if old is not None:
            os.environ[compiled_loop.PYTHON_LOOP_ENV] = old


def replay_us(duration: float) -> float:
    """µs per ``mj_step`` along the h2smc ``nominal.yaml`` episode, its torques replayed open
    loop from Python: the physics the closed loop pays for, with no controller."""
    sc = load(NOMINAL, [f"sim.duration={duration}"])
    u = simulate(sc).u
    m = compile_model()
    d = mujoco.MjData(m)

    def loop() -> None:
        StateMap(m).write(d, np.array([0, 0, 0, 0, sc.initial.phi, 0]))
        for k in range(len(u) - 1):
            d.ctrl[:] = u[k]
            mujoco.mj_step(m, d)

    return best_of(loop) / (len(u) - 1) * 1e6


def command_wall_s(numba_cache: str | None = None, repeat: int = 3) -> float:
    """Whole-process wall time of ``python -m mip_mj.run disturbance`` (logs written to a
    temporary folder), s; ``numba_cache``: a NUMBA_CACHE_DIR (an empty one: a fresh install)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": numba_cache} if numba_cache else {}))
    folder = tempfile.mkdtemp(prefix="mip-bench-")
    cmd = [sys.executable, "-m", "mip_mj.run", DISTURBANCE, "--out", folder]
    try:
        return best_of(lambda: subprocess.run(cmd, env=env, check=True, capture_output=True), repeat=repeat)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def whole_run_s(duration: float, logs: bool) -> float:
    sc = load(DISTURBANCE, [f"sim.duration={duration}"])
    folder = Path(tempfile.mkdtemp(prefix="mip-bench-"))
    try:
        return best_of(lambda: run_logged(sc, folder, mcap=logs, rerun=logs), repeat=2)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _noop(x: int) -> int:
    return x


def sweep_costs(n: int) -> dict[str, float]:
    sc = load(ROBUSTNESS)
    seeds = episode_seeds(sc.seed, n)
    t = time.perf_counter()
    rows = [run_episode(sc, i, seeds[i], None) for i in range(n)]
    per_episode = (time.perf_counter() - t) / n
    compile_s = best_of(lambda: model_spec().compile(), repeat=5)
    design_s = best_of(lambda: make_controller(sc), repeat=5)
    t = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_noop, range(2)))
    worker_start_s = time.perf_counter() - t
    write_s = best_of(lambda: [json.dumps(r) for r in rows], repeat=3) / n
    overhead = compile_s + design_s + write_s
    sim_only = per_episode - overhead
    return {
        "episodes_per_s": 1.0 / per_episode, "episode_s": per_episode, "simulated_s": sc.sim.duration,
        "model_compile_s": compile_s, "controller_design_s": design_s,
        "result_writing_s": write_s, "worker_start_s": worker_start_s,
        "overhead_fraction": (overhead + worker_start_s / max(n, 1)) / sim_only,
    }


def linear_episode_s() -> float:
    A, B = state_space()
    ctrl = controllers.make("h2smc", A, B, 0.001)
    x0 = np.array([0, 0, 0, 0, np.radians(5), 0])
    return best_of(lambda: simulate_linear(A, B, ctrl, x0, 10.0, 0.001))


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def measure(quick: bool = False) -> dict[str, Any]:
    steps = 5000 if quick else 20000
    dur = 5.0 if quick else 20.0
    bare = bare_step_us(steps)
    res: dict[str, Any] = {"machine": {"cpu": cpu_name(),
                                       "cores": os.cpu_count(), "python": platform.python_version(),
                                       "mujoco": mujoco.__version__, "model": str(MODEL_PATH.name)},
                           "bare": bare}
    res["replay_us"] = replay_us(dur)
    names = [n for n in controllers.available() if not n.startswith("test")]
    res["closed_loop_us"] = {n: closed_loop_us(n, dur) for n in names}
    res["closed_loop_python_us"] = {n: closed_loop_us(n, dur, python=True) for n in names}
    res["closed_loop_ratio"] = {n: v / bare["python_loop_us"] for n, v in res["closed_loop_us"].items()}
    long, short = (10.0, 5.0) if quick else (60.0, 5.0)  # the disturbance starts at 4.5 s
    for logs in (False, True):
        cost = whole_run_s(long, logs) - whole_run_s(short, logs)
        steps_run = round((long - short) / 0.001)
        key = "run_with_logs" if logs else "run_without_logs"
        res[key] = {"seconds": cost, "us_per_step": cost / steps_run * 1e6,
                    "ratio_to_bare": cost / (steps_run * bare["python_loop_us"] * 1e-6)}
    res["sweep"] = sweep = sweep_costs(2 if quick else 8)
    sweep["us_per_step"] = sweep["episode_s"] / round(sweep["simulated_s"] / 0.001) * 1e6
    sweep["ratio_to_bare"] = sweep["us_per_step"] / bare["python_loop_us"]
    res["command_wall_s"] = command_wall_s(repeat=2 if quick else 3)
    cache = tempfile.mkdtemp(prefix="mip-bench-numba-")
    try:
        res["command_first_run_s"] = command_wall_s(cache, repeat=1)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    res["linear_10s_episode_s"] = linear_episode_s()
    return res


def table(r: dict[str, Any]) -> str:
    b = r["bare"]["python_loop_us"]
    lines = [f"machine: {r['machine']['cpu']}, {r['machine']['cores']} cores, Python {r['machine']['python']}, "
             f"MuJoCo {r['machine']['mujoco']}",
             f"{'what':58s} {'µs/step':>9s} {'steps/s':>10s} {'× bare':>7s}",
             f"{'bare mj_step, Python loop':58s} {b:9.2f} {1e6 / b:10.0f} {1.0:7.2f}",
             f"{'bare mj_step(m, d, n)':58s} {r['bare']['nstep_us']:9.2f} {1e6 / r['bare']['nstep_us']:10.0f} "
             f"{r['bare']['nstep_us'] / b:7.2f}"]
    rows = [("mj_step along the h2smc episode, replayed open loop", r["replay_us"])]
    for n, us in r["closed_loop_us"].items():
        rows += [(f"closed loop, {n} (nominal.yaml), logs off, compiled", us),
                 (f"closed loop, {n} (nominal.yaml), logs off, Python", r["closed_loop_python_us"][n])]
    lines += [f"{label:58s} {us:9.2f} {1e6 / us:10.0f} {us / b:7.2f}" for label, us in rows]
    for key, label in (("run_without_logs", "mip_mj.run disturbance 60 s − 5 s, logs off"),
                       ("run_with_logs", "mip_mj.run disturbance 60 s − 5 s, MCAP + Rerun")):
        v = r[key]
        lines.append(f"{label:58s} {v['us_per_step']:9.2f} {1e6 / v['us_per_step']:10.0f} {v['ratio_to_bare']:7.2f}")
    s = r["sweep"]
    lines += [f"{'sweep episode (robustness.yaml), one worker':58s} {s['us_per_step']:9.2f} "
              f"{1e6 / s['us_per_step']:10.0f} {s['ratio_to_bare']:7.2f}",
              f"sweep: {s['episodes_per_s']:.2f} episodes/s on one core ({s['episode_s']:.3f} s for "
              f"{s['simulated_s']:.0f} s simulated); per-episode overhead {100 * s['overhead_fraction']:.1f} % "
              f"(compile {1e3 * s['model_compile_s']:.1f} ms, "
              f"controller design {1e3 * s['controller_design_s']:.1f} ms, "
              f"result {1e3 * s['result_writing_s']:.2f} ms, "
              f"worker start {1e3 * s['worker_start_s']:.0f} ms per pool)",
              f"python -m mip_mj.run disturbance, whole process: {r['command_wall_s']:.2f} s (warm numba cache), "
              f"{r['command_first_run_s']:.2f} s (empty cache: first run after install)",
              f"linear model, H2-SMC, 10 s at 1 kHz: {r['linear_10s_episode_s']:.3f} s"]
    return "\n".join(lines)


def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.bench") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quick", action="store_true", help="shorter runs (a smoke test, noisier figures)")
    args = p.parse_args(argv)
    r = measure(args.quick)
    print(json.dumps(r, indent=2) if args.json else table(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
