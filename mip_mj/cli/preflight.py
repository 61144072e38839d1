"""Checks made once before any episode runs, so that bad input is exit 2 with nothing
written: the episode's memory and log size against their limits and the MuJoCo model compiled
with the scenario's parameters and timestep (:func:`check`); the controller's design
(:func:`design`, which returns it); and what the sampled-data analysis predicts (:func:`announce`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from mip_mj.analysis import sampled_loop as sampled
from mip_mj.analysis.stability import law_of
from mip_mj.cli.options import Limits
from mip_mj.controllers import Controller
from mip_mj.errors import ScenarioError, one_line
from mip_mj.robot.plant import MODEL_PATH, model_spec
from mip_mj.scenario import Scenario
from mip_mj.sim.setup import make_controller

MB = 1 << 20
#: The interpreter with numpy, MuJoCo, Rerun and foxglove loaded, and what a run holds besides
#: its samples (peak RSS of `mip-mj run disturbance --set sim.duration=1 --set disturbances=[]`:
#: 364 MiB, /usr/bin/time -v; 2026-12-13).
BASE_MEMORY_B = 370 * MB
#: Peak bytes per control sample of a streamed episode (a run with its logs, no .npz): t, the state
#: and u kept (72 B) and the metrics' temporaries at the end; the rest is one chunk. Peak RSS of
#: `mip-mj run disturbance`: 411 MiB at 300 s, 850 MiB at 3600 s (141–164 B per sample), rounded up.
STREAMED_PER_SAMPLE_B = 170
#: Peak bytes per control sample of an episode held whole (a sweep's, `--compare`, `--npz`): the
#: Trajectory (~376 B), its truncated copy and the .npz writing (300 s with --npz: 593 MiB, 800 B).
WHOLE_PER_SAMPLE_B = 820
#: Log bytes per control sample at 1 kHz (3600 s of disturbance.yaml: 836.4 MB of MCAP in its bulk
#: protobuf form, 232 B per sample; 748.9 MB of .rrd, 208 B, streamed with stepwise series).
MCAP_PER_SAMPLE_B = 235
RRD_PER_SAMPLE_B = 210


@dataclass(frozen=True)
class Estimate:
    """An episode's expected peak memory and log size, bytes."""

    samples: int
    memory_b: float
    log_b: float


def estimate(sc: Scenario, mcap: bool = True, rerun: bool = True, streamed: bool = False) -> Estimate:
    """The peak memory and the log size of ``sc``'s episode, from its number of control samples;
    ``streamed``: run with its logs (:func:`mip_mj.logs.recording.run_logged`), which streams it
    unless ``logging.npz`` asks for the whole trajectory."""
    n = sc.sim.duration / sc.sim.control_period + 1
    log = n * ((MCAP_PER_SAMPLE_B if mcap else 0) + (RRD_PER_SAMPLE_B if rerun else 0))
    per_sample = STREAMED_PER_SAMPLE_B if streamed and not sc.logging.npz else WHOLE_PER_SAMPLE_B
    return Estimate(int(min(n, 2**62)), BASE_MEMORY_B + n * per_sample, log)


def check_size(sc: Scenario, limits: Limits, mcap: bool = True, rerun: bool = True,
               streamed: bool = False) -> Estimate:
    """The estimate, or ScenarioError naming it and the option that raises the limit."""
    est = estimate(sc, mcap, rerun, streamed)
    what = f"{sc.source}: sim.duration {sc.sim.duration:g} s at control_period {sc.sim.control_period:g} s"
    if est.memory_b > limits.max_memory_mb * MB:
        raise ScenarioError(f"{what} needs about {est.memory_b / MB:,.4g} MiB of memory, more than the "
                            f"limit {limits.max_memory_mb:g} MiB (raise it with --max-memory MIB)")
    if est.log_b > limits.max_log_mb * MB:
        raise ScenarioError(f"{what} would write about {est.log_b / MB:,.4g} MiB of logs, more than the "
                            f"limit {limits.max_log_mb:g} MiB (raise it with --max-log-size MIB, or --no-mcap/"
                            "--no-rerun)")
    return est


def compile_model(sc: Scenario) -> None:
    """Compile the scenario's robot (nominal parameters, its timestep) as the episode will;
    ScenarioError naming the model when MuJoCo refuses it."""
    path = sc.model_path() or MODEL_PATH
    try:
        spec = model_spec(sc.base_params(), path)
        spec.option.timestep = sc.sim.timestep
        spec.compile()
    except Exception as e:  # MuJoCo raises ValueError; a file that is not MJCF may raise others
        raise ScenarioError(f"{sc.source}: robot: MuJoCo cannot compile {path}: {one_line(e)}") from None


def check_motor_step(sc: Scenario) -> None:
    """ScenarioError when ``sim.timestep`` is too long for the DC motors' Euler step
    (:func:`mip_mj.robot.motor.euler_timestep_limit`) on the worst robot the scenario draws: the
    lightest wheel of its box and the most damping motor of its ``randomize``, after ``mismatch``."""
    from mip_mj.robot.motor import euler_timestep_limit
    from mip_mj.scenario.board import board_motor

    motor = board_motor(sc)
    if motor is None:
        return
    motor = motor.scaled(dict(sc.actuator.motor.mismatch))
    rnd = sc.actuator.motor.randomize
    if rnd is not None:
        worst = {"resistance": 1 - rnd.fraction, "torque_constant": 1 + rnd.fraction, "back_emf": 1 + rnd.fraction}
        motor = motor.scaled({n: f for n, f in worst.items() if n in rnd.names})
    boxes = [b for b in (sc.sweep, sc.robot.randomize) if b is not None and "I_a" in b.names]
    inertia = sc.base_params().I_a * (1 - max((b.fraction for b in boxes), default=0.0))
    limit = euler_timestep_limit(inertia, motor)
    if sc.sim.timestep > limit:
        raise ScenarioError(f"{sc.source}: sim.timestep {sc.sim.timestep:g} s is too long for the DC motors: a "
                            f"wheel that spins free with its motor at the supply limit needs a step of at most "
                            f"{limit * 1e3:.3g} ms on the lightest wheel and the most damping motor drawn "
                            f"(Euler: 2 I R/(Kt Ke))")


def design(sc: Scenario) -> Controller:
    """The scenario's controller, or ScenarioError when its design fails."""
    try:
        return make_controller(sc)
    except ValueError as e:
        raise ScenarioError(f"{sc.source}: controller: {e}") from None


def announce(sc: Scenario, ctrl: Controller, quiet: bool = False) -> str | None:
    """What the sampled-data analysis predicts for the scenario's loop (nominal and its box's
    corners, :func:`mip_mj.analysis.sampled_loop.preflight`), printed before anything is simulated (on stdout
    unless ``quiet``: a command printing JSON), with a warning on stderr when it predicts
    instability; the line is returned (None: the controller has no small-signal law)."""
    found = sampled.preflight(sc, law_of(ctrl))
    if found is None:
        return None
    line, unstable = found
    if not quiet:
        print(line, flush=True)
    if unstable:
        print(f"warning: {sc.source}: the analysis predicts an unstable sampled loop (limit cycles or falls): "
              f"{line.split(': ', 1)[1]}", file=sys.stderr, flush=True)
    return line


def check(sc: Scenario, limits: Limits, *, mcap: bool = True, rerun: bool = True, streamed: bool = False) -> None:
    """What is checked before the episode, each a ScenarioError: its sizes (``mcap``, ``rerun``:
    the logs it writes; ``streamed``: see :func:`estimate`), its model and, with DC motors, its
    timestep (:func:`check_motor_step`). The controller's
    design is checked where it is made, by :func:`design`."""
    check_size(sc, limits, mcap, rerun, streamed)
    compile_model(sc)
    check_motor_step(sc)
