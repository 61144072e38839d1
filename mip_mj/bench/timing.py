"""How ``python -m mip_mj.bench`` times things on a shared machine: each figure alternated
with a bare ``mj_step`` loop, several times, and the median of each taken, so that their
ratio compares timings taken under the same load (the other core's work slows both alike)
and a burst of load on one run moves neither figure. (The fastest of each was used before:
a burst that spoilt every bare loop of one figure, and none of its runs, gave ratios from
0.85× to 1.56× for the same compiled loop within one bench run.)"""

from __future__ import annotations

import contextlib
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import mujoco

from mip_mj.robot.plant import compile_model
from mip_mj.sim import native


def best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    """Fastest wall time of ``repeat`` calls, s (the least disturbed by the other core)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


class BareStep:
    """The bare physics: ``steps`` × ``mj_step`` of the Table 1 model (or ``model``) from its upright
    keyframe, from a Python loop (:meth:`loop_us`) or one ``mj_step(m, d, n)`` (:meth:`nstep_us`),
    with MuJoCo's profiling timers off as mip-mj's loops step (:func:`mip_mj.sim.native.timers_off`;
    ``timers=True``: as the bindings leave them, what a plain loop pays)."""

    def __init__(self, steps: int, model: mujoco.MjModel | None = None) -> None:
        self.model = compile_model() if model is None else model  # another model: one with the keyframe
        self.data = mujoco.MjData(self.model)
        self.steps = steps
        self.history: list[float] = []  # every loop_us() of the run (timers off): how the machine's load moved

    def loop_us(self, timers: bool = False) -> float:
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, 0)
        with contextlib.nullcontext() if timers else native.timers_off():
            t = time.perf_counter()
            for _ in range(self.steps):
                mujoco.mj_step(m, d)
            us = (time.perf_counter() - t) / self.steps * 1e6
        if not timers:
            self.history.append(us)
        return us

    def nstep_us(self) -> float:
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, 0)
        with native.timers_off():
            t = time.perf_counter()
            mujoco.mj_step(m, d, self.steps)
            return (time.perf_counter() - t) / self.steps * 1e6


def figure(seconds: float, bare_us: float, steps: int) -> dict[str, float]:
    """``seconds`` for ``steps`` physics steps, per step and as a ratio to ``bare_us``."""
    us = seconds / steps * 1e6
    return {"us_per_step": us, "bare_us": bare_us, "ratio_to_bare": us / bare_us}


def paired(fn: Callable[[], object], bare: BareStep, repeat: int = 5,
           own_time: bool = False) -> tuple[float, float]:
    """(median wall time of ``fn``, s; median bare µs/step), ``repeat`` of each timed
    alternately (a bare loop before each call and after the last). ``own_time``: ``fn``
    returns the seconds to count (the part of its work being measured)."""
    times, bares = [], []
    for _ in range(repeat):
        bares.append(bare.loop_us())
        t = time.perf_counter()
        r = fn()
        times.append(float(r) if own_time else time.perf_counter() - t)  # type: ignore[arg-type]
    bares.append(bare.loop_us())
    return statistics.median(times), statistics.median(bares)


def command_wall_s(args: list[str], cache: str | None = None, repeat: int = 3) -> float:
    """Whole-process wall time of ``python -m mip_mj.run ARGS --out TMP``, s; ``cache``: a
    folder for numba's cache and the remembered solver results (an empty one: the first run
    after a fresh install)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": cache, "MIP_MJ_SOLVER_CACHE": os.path.join(cache, "solvers")}
                              if cache else {}))
    folder = tempfile.mkdtemp(prefix="mip-bench-")
    cmd = [sys.executable, "-m", "mip_mj.run", *args, "--out", folder]
    try:
        return best_of(lambda: subprocess.run(cmd, env=env, check=True, capture_output=True), repeat=repeat)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def first_run_s(args: list[str]) -> float:
    """:func:`command_wall_s` once with empty caches (everything compiled and solved)."""
    cache = tempfile.mkdtemp(prefix="mip-bench-cache-")
    try:
        return command_wall_s(args, cache, repeat=1)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
