"""``env.step`` of ``MipMj-v0`` at 1 kHz against a bare ``mj_step`` loop of the env's own
compiled model, timed alternately (:func:`mip_mj.bench.timing.paired`): the Gymnasium figure of
``python -m mip_mj.bench``.

The episode is ``disturbance.yaml`` (1 kHz: one ``mj_step`` per ``env.step``) started upright
(``initial.phi=0``) and given zero torque, so it stands until the pulse at 4.5 s; each timed run
is ``steps`` (≤ 4000) steps from a fresh ``reset(seed=0)``, its first two steps (the Python
stepper's first period, the compiled step's first table) untimed. Three ways: through
``gym.make`` (its ``OrderEnforcing`` and ``PassiveEnvChecker`` wrappers: what a user calls),
the env itself (``env.unwrapped``), and ``gym.make``'s env on the Python stepper
(``MIP_MJ_PYTHON_LOOP=1``: ``Episode.act`` then ``observe``, as every step ran before the
compiled step).
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from mip_mj.bench.timing import BareStep, figure, paired
from mip_mj.gym import ENV_ID
from mip_mj.sim.compiled_loop import PYTHON_LOOP_ENV

SCENARIO, OVERRIDES = "disturbance", ("initial.phi=0",)  # 1 kHz; upright, zero torque: no fall before 4.5 s
UNTIMED = 2  # the first period runs on the Python stepper; the second builds the disturbance table


def _run_s(env: gym.Env, steps: int) -> float:
    """Seconds of ``steps`` ``env.step``s of zero torque after a reset and :data:`UNTIMED` steps."""
    env.reset(seed=0)
    zero = np.zeros(2)
    step = env.step
    for _ in range(UNTIMED):
        step(zero)
    t = time.perf_counter()
    for _ in range(steps):
        step(zero)
    return time.perf_counter() - t


def env_step_1khz(steps: int = 4000, repeat: int = 5) -> dict[str, Any]:
    """µs per ``env.step`` and its ratio to the bare ``mj_step`` of the same model, each way
    (``make``, ``unwrapped``, ``python_stepper``: :func:`mip_mj.bench.timing.figure`'s keys)."""
    if steps > 4000:
        raise ValueError("steps: at most 4000 (the pulse at 4.5 s would knock the robot over)")
    with warnings.catch_warnings():  # v0's "out of date, consider v1" notice
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(ENV_ID, scenario=SCENARIO, overrides=list(OVERRIDES))
    env.reset(seed=0)
    bare = BareStep(steps, env.unwrapped._episode.model)
    res = {"make": figure(*paired(lambda: _run_s(env, steps), bare, repeat, own_time=True), steps),
           "unwrapped": figure(*paired(lambda: _run_s(env.unwrapped, steps), bare, repeat, own_time=True), steps)}
    old = os.environ.get(PYTHON_LOOP_ENV)
    os.environ[PYTHON_LOOP_ENV] = "1"
    try:
        res["python_stepper"] = figure(*paired(lambda: _run_s(env, steps), bare, repeat, own_time=True), steps)
    finally:
        if old is None:
            os.environ.pop(PYTHON_LOOP_ENV)
        else:
            os.environ[PYTHON_LOOP_ENV] = old
    return res


def env_step_line(r: dict[str, Any]) -> str:
    """The bench's line for :func:`env_step_1khz`'s figures."""
    make, raw, py = r["make"], r["unwrapped"], r["python_stepper"]
    return (f"env.step at 1 kHz (MipMj-v0 through gym.make, disturbance.yaml): {make['us_per_step']:.2f} µs, "
            f"{make['ratio_to_bare']:.2f}× a bare mj_step of the same model, measured beside it "
            f"({make['bare_us']:.2f} µs); unwrapped {raw['us_per_step']:.2f} µs ({raw['ratio_to_bare']:.2f}×); "
            f"on the Python stepper {py['us_per_step']:.2f} µs ({py['ratio_to_bare']:.2f}×)")
