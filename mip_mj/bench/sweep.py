"""The sweep figures of ``python -m mip_mj.bench``: what one sweep worker pays per simulated
step of ``robustness.yaml`` (issue 14's figure), the parts of that cost, and, opt-in, the wall
time of a whole 1,000-episode sweep on two workers.

The per-step figure is the wall time of a worker's whole round of episodes
(:func:`mip_mj.sweep.task.run_episodes`, in the batches a worker gets: the draw, the controller
design, which a worker makes once for all its episodes, the model compile, the set-up, the
loop, the metrics and the row) divided by the physics steps simulated, against a bare
``mj_step`` loop timed alternately with it.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from mip_mj.analysis.stability import law_of
from mip_mj.bench import replay
from mip_mj.bench.timing import BareStep, best_of
from mip_mj.robot.plant import model_spec
from mip_mj.scenario import Scenario, Sweep, load
from mip_mj.sim import compiled_loop
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import simulate
from mip_mj.sim.samples import Keep
from mip_mj.sim.setup import DataCache, make_controller
from mip_mj.sweep import task
from mip_mj.sweep.designs import episode_scenario, episode_seeds
from mip_mj.sweep.task import run_episode
from mip_mj.verdict.outcome import evaluate

ROBUSTNESS = "robustness"

#: The parts of one sweep episode, in the order they run (:func:`episode_parts`).
PARTS = ("draw", "model_compile", "episode_setup", "disturbance_table", "loop", "result", "metrics")


def _noop(x: int) -> int:
    return x


def _batches(seeds: list[int]) -> list[list[int]]:
    """``seeds`` in the batches a worker gets them in (:data:`mip_mj.sweep.task.BATCH`)."""
    return [seeds[i:i + task.BATCH] for i in range(0, len(seeds), task.BATCH)]


def episode_parts(sc: Scenario, seeds: list[int], bare: BareStep, repeat: int = 3) -> dict[str, float]:
    """Fastest wall time (s) of each part of a sweep episode over ``seeds`` × ``repeat``, set
    up as a worker sets up a batch (all its episodes, then the loops, then the verdicts): the
    parameter draw, the model compile (``model_spec(...).compile()``, timed on its own), the
    episode's set-up (``Episode``: that compile again, an MjData reused as a worker reuses
    it, trajectory, disturbances, noise, initial state), the compiled loop's disturbance
    table (``compiled_loop.plan``), the loop itself, the valid trajectory (``Episode.result``)
    and the outcome (``evaluate``: metrics and verdict); ``bare_us``: the fastest bare
    µs/step, timed before each batch."""
    best = dict.fromkeys((*PARTS, "bare_us"), float("inf"))
    ctrl = make_controller(episode_scenario(sc, sc.sweep or Sweep(), seeds[0], None)[0])
    cache = DataCache(keep=task.BATCH)
    clock = [0.0]

    def lap(name: str) -> None:
        now = time.perf_counter()
        best[name] = min(best[name], now - clock[0])
        clock[0] = now

    for _ in range(repeat):
        for batch in _batches(seeds):
            best["bare_us"] = min(best["bare_us"], bare.loop_us())
            episodes = []
            for seed in batch:
                clock[0] = time.perf_counter()
                ep_sc, params = episode_scenario(sc, sc.sweep or Sweep(), seed, None)
                lap("draw")
                model_spec(params).compile()
                lap("model_compile")
                episodes.append((ep_sc, Episode(ep_sc, params, seed, keep=Keep.VERDICT, data_cache=cache)))
                lap("episode_setup")
            for ep_sc, ep in episodes:
                clock[0] = time.perf_counter()
                ctrl.reset()
                ep.record_signals(ctrl.signal_names)
                pl = compiled_loop.plan(ep, ctrl)
                if pl is None:
                    raise RuntimeError("the sweep episode does not run on the compiled loop")
                lap("disturbance_table")
                compiled_loop.stepper(ep, pl)(ep.n_ctrl + 1)
                lap("loop")
                traj = ep.result(share=True)  # as simulate() hands it over
                lap("result")
                evaluate(ep_sc, traj, law_of(ctrl))
                lap("metrics")
                cache.give(ep.data)
    return best


def worker_rounds(sc: Scenario, seeds: list[int], bare: BareStep, repeat: int = 4
                  ) -> tuple[list[tuple[float, float]], list[dict[str, Any]]]:
    """``repeat`` rounds of the episodes ``seeds``, each as a fresh sweep worker runs them, in
    batches (:func:`mip_mj.sweep.task.run_episodes`; no controller designed yet: the round
    pays one design, in its first batch), with a bare loop timed before and after every
    batch: (per batch and round: (its wall time per episode, s; the mean bare µs/step
    before and after it)), the last round's rows). Paired per batch, as every figure of the
    bench is paired with its bare loops, so that a burst of load spoils one sample, and a
    sustained load slows both sides of each."""
    batches = _batches(seeds)
    samples, rows = [], []
    for _ in range(repeat):
        task.forget_designs()
        rows = []
        for batch in batches:
            before = bare.loop_us()
            t = time.perf_counter()
            rows += list(task.run_episodes(sc, [(seeds.index(seed), seed, None) for seed in batch]))
            wall = (time.perf_counter() - t) / len(batch)
            samples.append((wall, (before + bare.loop_us()) / 2))
    return samples, rows


def episode_and_physics_s(sc: Scenario, seeds: list[int], repeat: int = 3) -> list[float]:
    """Per batch of ``seeds`` and round (``repeat`` rounds), the batch as a worker runs it
    (:func:`run_episodes`) over its episodes' physics alone (their torques and disturbance
    tables replayed open loop, compiled: :mod:`mip_mj.bench.replay`), timed one after the
    other (so that both meet the same load): the ratios."""
    ratios = []
    for batch in _batches(seeds):
        runs = []
        for seed in batch:
            ep_sc, params = episode_scenario(sc, sc.sweep or Sweep(), seed, None)
            runs.append((ep_sc, params, seed, simulate(ep_sc, params, seed=seed, controller=task.designed(ep_sc))))
        tasks = [(seeds.index(seed), seed, None) for seed in batch]
        for _ in range(repeat):
            t = time.perf_counter()
            list(task.run_episodes(sc, tasks))
            episodes = time.perf_counter() - t
            ratios.append(episodes / sum(replay.replay(*run)[0] for run in runs))
    return ratios


def sweep_costs(n: int, bare: BareStep) -> dict[str, Any]:
    """Issue 14's figure: one worker's round of ``n`` robustness.yaml episodes, per simulated
    step and against bare (medians of the batches paired with their bare loops), with its
    parts (s per episode; ``controller_design_s`` is per round)."""
    sc = load(ROBUSTNESS)
    seeds = episode_seeds(sc.seed, n)
    run_episode(sc, 0, seeds[0], None)  # imports, numba cache
    samples, rows = worker_rounds(sc, seeds, bare)
    steps = round(sc.sim.duration / sc.sim.timestep)
    per_episode = statistics.median(wall for wall, _ in samples)
    design_s = best_of(lambda: make_controller(sc), repeat=5)
    parts = episode_parts(sc, seeds[: min(n, task.BATCH)], bare)
    parts["row"] = best_of(lambda: [json.dumps(r) for r in rows], repeat=3) / n  # what a worker sends back
    t = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_noop, range(2)))
    worker_start_s = time.perf_counter() - t
    to_physics = episode_and_physics_s(sc, seeds)
    bare_us = statistics.median(b for _, b in samples)
    return {"episodes_per_s": 1.0 / per_episode, "episode_s": per_episode, "episodes": n,
            "simulated_s": sc.sim.duration, "controller_design_s": design_s, "worker_start_s": worker_start_s,
            "parts_s": parts, "us_per_step": per_episode / steps * 1e6, "bare_us": bare_us,
            "ratio_to_bare": statistics.median(wall / steps * 1e6 / b for wall, b in samples),
            "fastest_ratio_to_bare": min(w for w, _ in samples) / steps * 1e6 / min(b for _, b in samples),
            "loop_ratio_to_bare": parts["loop"] / steps * 1e6 / parts["bare_us"],
            "ratio_to_physics": statistics.median(to_physics)}


def rollout_us(steps: int = 12_000) -> float:
    """µs per step of ``mujoco.rollout`` (MuJoCo's own C loop, one thread) over ``steps`` steps of
    the Table 1 model from its upright keyframe, zero controls: the physics floor of a sweep."""
    import mujoco
    from mujoco import rollout

    from mip_mj.robot.plant import compile_model

    m = compile_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state, kind)
    controls = np.zeros((1, steps, m.nu))
    t = time.perf_counter()
    rollout.rollout(m, d, state[None], controls)
    return (time.perf_counter() - t) / steps * 1e6


def sweep_1000(workers: int = 2, n: int = 1000) -> dict[str, float]:
    """Whole-process wall time of ``python -m mip_mj.sweep robustness -n 1000 --workers 2``
    (CSV, summary, figures and worst-episode logs included), s, and its ratio to the all-core
    physics limit: n × 12,000 steps × the rollout's µs/step / workers (the median of rollouts
    timed before and after it)."""
    before = [rollout_us() for _ in range(3)]
    with tempfile.TemporaryDirectory(prefix="mip-bench-sweep-") as folder:
        cmd = [sys.executable, "-m", "mip_mj.sweep", ROBUSTNESS, "-n", str(n), "--workers", str(workers),
               "--out", f"{folder}/out"]
        t = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t
    if proc.returncode not in (0, 1):  # 1: the thresholds failed, the sweep still ran
        raise RuntimeError(f"sweep exited {proc.returncode}: {proc.stderr[-500:]}")
    us = statistics.median(before + [rollout_us() for _ in range(3)])
    limit = n * 12_000 * us * 1e-6 / workers
    return {"episodes": n, "workers": workers, "wall_s": wall, "episodes_per_s": n / wall,
            "rollout_us": us, "physics_limit_s": limit, "over_limit": wall / limit}


def sweep_lines(s: dict[str, Any]) -> list[str]:
    """The sweep's lines of the bench table: rate, per-episode parts, worker start."""
    p = s["parts_s"]
    ms = {k: 1e3 * v for k, v in p.items() if k != "bare_us"}
    lines = [f"sweep: {s['episodes_per_s']:.2f} episodes/s on one worker ({s['episode_s']:.4f} s for "
             f"{s['simulated_s']:.0f} s simulated, {s['episodes']} episodes in batches of {task.BATCH}; the "
             f"fastest batch over the fastest bare loop {s['fastest_ratio_to_bare']:.3f}×; the loop alone "
             f"{s['loop_ratio_to_bare']:.3f}× bare)",
             f"  against its own physics (the same episodes' torques and disturbances replayed open loop, "
             f"compiled, timed alternately with them): {s['ratio_to_physics']:.3f}×",
             f"  per episode, ms: draw {ms['draw']:.2f}, set-up {ms['episode_setup']:.2f} (of which model "
             f"compile {ms['model_compile']:.2f}), disturbance table {ms['disturbance_table']:.2f}, "
             f"loop {ms['loop']:.1f}, result {ms['result']:.2f}, metrics {ms['metrics']:.2f}, "
             f"row {ms['row']:.3f}",
             f"  per worker: controller design {1e3 * s['controller_design_s']:.1f} ms (once), "
             f"start {1e3 * s['worker_start_s']:.0f} ms per pool of 2"]
    if "sweep_1000" in s:
        k = s["sweep_1000"]
        lines.append(f"  python -m mip_mj.sweep robustness -n {k['episodes']} --workers {k['workers']}: "
                     f"{k['wall_s']:.1f} s ({k['episodes_per_s']:.1f} episodes/s, the whole command), "
                     f"{k['over_limit']:.2f}× the all-core physics limit {k['physics_limit_s']:.1f} s "
                     f"(mujoco.rollout {k['rollout_us']:.2f} µs/step)")
    return lines
