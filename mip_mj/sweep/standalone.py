"""One sweep episode written out as a standalone scenario that reproduces it exactly.

The written scenario states the robot it runs on (``robot.params`` = every parameter the
episode drew or was cornered to, ``robot.scale: {}``, ``robot.randomize: null``) apart from
the model its controller is designed on (``controller.design.params`` = the sweep scenario's
design parameters), fixes the episode's seed (sensor and disturbance noise) and drops the
``sweep`` section. ``python -m mip_mj.run FILE`` then runs the same episode, bit for bit:
YAML floats are written with ``repr`` and read back exactly.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from mip_mj.logs.files import write_atomic
from mip_mj.robot.params import MipParams
from mip_mj.scenario import Scenario, Sweep
from mip_mj.sweep.designs import Factors, episode_scenario


def stated(params: MipParams) -> dict[str, float]:
    """Every parameter that is set (``I_y`` only when it is not the thin-plate default)."""
    return {k: v for k, v in dataclasses.asdict(params).items() if v is not None}


def standalone_scenario(sc: Scenario, sweep: Sweep, seed: int, factors: Factors, name: str,
                        params: MipParams | None = None) -> dict[str, Any]:
    """The scenario mapping of one episode of ``sc``'s sweep (``seed``, ``factors`` as in
    :func:`mip_mj.sweep.designs.episode_scenario`); ``params``: the robot, when it is not
    the design's (a worst-case search gives its own)."""
    ep, drawn = episode_scenario(sc, sweep, seed, factors)
    robot = params if params is not None else drawn
    doc = ep.model_dump(mode="json")
    model = ep.model_path()
    doc.update(name=name, seed=seed, sweep=None,
               description=f"{sc.name}: one episode written out (robot as drawn, controller designed "
                           "on controller.design)")
    doc["robot"].update(model=None if model is None else str(model.resolve()), params=stated(robot), scale={},
                        randomize=None)
    doc["controller"]["design"] = {"params": stated(ep.design_params()), "scale": {}}
    return doc


def scenario_yaml(doc: dict[str, Any], comment: str) -> str:
    """The YAML text of a scenario mapping, after ``comment`` lines (``# ...``)."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=100)


def write_scenario(path: Path, doc: dict[str, Any], comment: str) -> Path:
    """Write the scenario file (never over an existing one)."""
    text = scenario_yaml(doc, comment)
    return write_atomic(path, lambda p: p.write_text(text))
