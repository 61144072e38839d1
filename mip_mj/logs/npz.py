"""The trajectory as a NumPy ``.npz`` archive: the simplest form to load in matplotlib.

Arrays (named as :class:`mip_mj.sim.trajectory.Trajectory`'s fields): ``t`` (N,) s;
``state``, ``measured``, ``reference`` (N, 6) in the paper's order x, ẋ, ψ, ψ̇, φ, φ̇;
``u_cmd``, ``u`` (N, 2) N·m; ``disturbance`` (N, 8); ``signals`` (N, k) with names in
``signal_names``; ``qpos`` (N, nq). ``meta`` is a JSON string (scenario, params, run: seed and versions, status).
Load with ``np.load(path)``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mip_mj.robot.params import MipParams
from mip_mj.robot.state import DISTURBANCE_NAMES
from mip_mj.sim.trajectory import ARRAY_FIELDS, Status, Trajectory


def write(path: Path, traj: Trajectory, meta: dict) -> None:
    """Write the whole ``traj`` (the archive holds every array: not a streamed episode's result,
    which holds t, state and u)."""
    if not traj.whole:
        raise ValueError("npz.write: the trajectory holds only its kept fields (a streamed episode)")
    arrays = {k: getattr(traj, k) for k in ARRAY_FIELDS}
    with open(path, "wb") as f:
        np.savez(
            f, **arrays, signal_names=np.array(traj.signal_names, dtype=str),
            disturbance_names=np.array(DISTURBANCE_NAMES, dtype=str), meta=np.array(json.dumps(meta)),
        )


def read(path: Path) -> tuple[Trajectory, dict]:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        arrays = {k: z[k] for k in ARRAY_FIELDS}
        names = tuple(str(s) for s in z["signal_names"])
    traj = Trajectory(**arrays, signal_names=names, status=Status(meta.get("status", Status.OK)),
                      reason=meta.get("reason", ""), n=len(arrays["t"]), seed=meta["run"]["seed"],
                      params=MipParams(**meta["params"]), controller=meta["scenario"]["controller"]["name"])
    return traj, meta
