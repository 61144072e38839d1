"""Reading an episode's MCAP log back: arrays per topic, and the Trajectory it recorded,
whole (:func:`read`, :func:`trajectory`) or one chunk at a time (:func:`iter_pieces`, bounded
memory). A truncated log left by a killed writer yields every finished chunk."""


from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mip_mj.logs.mcap.decode import Decoded, concatenate, decode, protobuf_class
from mip_mj.logs.mcap.scan import Scan, scan
from mip_mj.logs.mcap.schema import decode_metadata, number
from mip_mj.robot.params import NOMINAL, MipParams
from mip_mj.robot.state import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, WHEELS
from mip_mj.sim.trajectory import Status, Trajectory

__all__ = ["McapLog", "iter_pieces", "pose_every", "protobuf_class", "read", "trajectory"]


@dataclass
class McapLog:
    """What an MCAP episode log holds, as arrays (numeric topics) and records."""

    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    tf: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # child → t, translation, quat xyzw
    metadata: dict[str, Any] = field(default_factory=dict)  # record name → its string → string map
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = True
    scene: list[tuple[float, Any]] = field(default_factory=list)  # (t [s], decoded foxglove.SceneUpdate)
    origin_ns: int = 0  # log time of t = 0, ns (the log_time record; else from the first JSON message)

    @property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario the run used (from the ``scenario`` record's JSON)."""
        sc = self.metadata.get("scenario", {})
        return json.loads(sc["json"]) if "json" in sc else sc

    @property
    def params(self) -> dict[str, float]:
        """The Table 1 parameter values the robot ran on."""
        return {k: float(v) for k, v in self.metadata.get("params", {}).items()}

    @property
    def seed(self) -> int:
        return int(number(str(self.metadata.get("run", {}).get("seed", 0))))

    def _take(self, walked: Scan, messages: Decoded) -> None:
        """Records met so far and the series of ``messages`` (stamps to simulation time)."""
        self.metadata = {name: decode_metadata(m) for name, m in walked.metadata.items()}
        self.attachments, self.complete = walked.attachments, walked.complete
        first = messages.first_json
        origin = self.metadata.get("log_time", {}).get("origin_ns")
        self.origin_ns = int(origin) if origin is not None else (first[0] - round(first[1] * 1e9) if first else 0)
        self.topics = messages.topics
        self.tf = {child: {"t": (f["stamp_ns"] - self.origin_ns) * 1e-9, "translation": f["translation"],
                           "quaternion": f["quaternion"]} for child, f in messages.tf.items()}
        self.scene = [((ns - self.origin_ns) * 1e-9, m) for ns, m in messages.scene]


def read(path: str | Path) -> McapLog:
    """Read a whole episode log.

    Parameters
    ----------
    path : str or pathlib.Path
        An ``.mcap`` written by ``mip_mj.run`` (or a sweep's ``worst/``).

    Returns
    -------
    McapLog
        ``topics`` maps each channel (``"/mip/state"``, ``"/mip/control"``, ...) to its fields
        as numpy columns, ``t`` the simulation time in s; ``metadata`` the run's records;
        ``complete`` False for a truncated file (a killed writer), which yields every chunk
        it finished.

    Raises
    ------
    mcap.exceptions.McapError
        A corrupt file.
    """
    walked, parts = Scan(), []
    with open(path, "rb") as f:
        for view in scan(f, walked):
            parts.append(decode(view, walked.schemas, walked.channels))
    log = McapLog()
    log._take(walked, concatenate(parts))
    return log


def iter_pieces(path: str | Path, log: McapLog | None = None) -> Iterator[Trajectory]:
    """The log's Trajectory as consecutive pieces, one per chunk (one simulated second as
    written here): each piece has ``n`` samples and ``start`` (its episode index), the model,
    seed, parameters and controller; only one chunk's messages are held at a time.

    ``log``, when given, is filled as the walk goes: its metadata and attachments (all
    written before the first chunk, so complete when the first piece comes; ``result`` and
    ``complete`` once the iteration ends), and ``topics``/``tf``/``scene`` of the chunk of
    the piece just yielded (so ``pose_every(log, first_piece)`` works). Poses are held from
    the last pose of the previous chunk where a chunk starts between two poses.
    """
    log = McapLog() if log is None else log
    walked = Scan()
    model, last_pose, start = None, {}, 0
    with open(path, "rb") as f:
        for view in scan(f, walked):
            log._take(walked, decode(view, walked.schemas, walked.channels))
            if "/mip/state" not in log.topics:
                continue
            model = model or _model(log)
            tf = {c: _hold(last_pose.get(c), log.tf.get(c)) for c in {**last_pose, **log.tf}}
            piece = _assemble(log, model, tf)
            piece.start, start = start, start + piece.n
            last_pose = {c: {k: v[-1:] for k, v in f.items()} for c, f in tf.items() if len(f["t"])}
            yield piece
    log.complete = walked.complete
    log.metadata = {name: decode_metadata(m) for name, m in walked.metadata.items()}


def _hold(previous: dict[str, np.ndarray] | None, tf: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """One frame's poses of this chunk after the last one before it (either may be missing)."""
    if previous is None or tf is None:
        return tf if previous is None else previous
    return {k: np.concatenate([previous[k], tf[k]]) for k in tf}


def _model(log: McapLog) -> mujoco.MjModel:
    """The logged robot, compiled. Its XML writes numbers to MuJoCo's text precision, so a wheel's
    thin-disc inertia (I_a/2, I_a, I_a/2: on the triangle inequality's edge) can read back a
    rounding outside it: MuJoCo's ``balanceinertia`` then moves it back onto the edge (the log's
    poses are recorded, so the replay's geometry is all the model gives)."""
    if "model.xml" not in log.attachments or "/mip/state" not in log.topics:
        raise ValueError("not a mip-mj episode log (no model.xml attachment or /mip/state topic)")
    spec = mujoco.MjSpec.from_string(log.attachments["model.xml"].decode())
    spec.compiler.balanceinertia = True
    return spec.compile()


def trajectory(log: McapLog) -> Trajectory:
    """Rebuild the episode's Trajectory (with its compiled model) from a whole MCAP log."""
    traj = _assemble(log, _model(log), log.tf)
    result = log.metadata.get("result", {})
    traj.status = Status(result.get("status", Status.OK if log.complete else Status.TRUNCATED))
    traj.reason = result.get("reason", "" if log.complete else "log truncated (writer killed)")
    return traj


def _assemble(log: McapLog, model: mujoco.MjModel, tf: dict[str, dict[str, np.ndarray]]) -> Trajectory:
    """The Trajectory of ``log.topics``, poses sample-and-hold from ``tf``; ``measured`` is
    /mip/estimate where the log has it, else the state."""
    st, ctl = log.topics["/mip/state"], log.topics.get("/mip/control", {})
    n = min(len(st["t"]), len(ctl.get("t", st["t"])))
    names = tuple(k for k in ctl if k not in ("t", *TORQUE_NAMES, *COMMAND_NAMES))
    traj = Trajectory.allocate(n, model.nq, names, model=model, seed=log.seed,
                               params=MipParams(**log.params) if "params" in log.metadata else NOMINAL,
                               controller=log.scenario.get("controller", {}).get("name", ""))
    traj.n = n
    traj.t[:] = st["t"][:n]
    traj.state[:] = np.column_stack([st[k][:n] for k in STATE_NAMES])
    traj.measured[:] = traj.state  # the controller saw the true state, unless the log has its estimate
    if ctl:
        traj.u[:] = np.column_stack([ctl[k][:n] for k in TORQUE_NAMES])
        traj.u_cmd[:] = np.column_stack([ctl[k][:n] for k in COMMAND_NAMES])
        for j, k in enumerate(names):
            traj.signals[:, j] = ctl[k][:n]
    for topic, column, cols in (("/mip/reference", "reference", STATE_NAMES),
                                ("/mip/disturbance", "disturbance", DISTURBANCE_NAMES),
                                ("/mip/estimate", "measured", STATE_NAMES)):
        if topic in log.topics:
            getattr(traj, column)[:] = np.column_stack([log.topics[topic][k][:n] for k in cols])
    # Poses are logged every few samples: hold each until the next (sample-and-hold).
    ch = tf["chassis"]
    hold = np.clip(np.searchsorted(ch["t"], traj.t + 1e-9, side="right") - 1, 0, None)
    traj.qpos[:, 0:3] = ch["translation"][hold]
    traj.qpos[:, 3:7] = ch["quaternion"][hold][:, [3, 0, 1, 2]]
    for w in WHEELS:
        q = tf[w]["quaternion"][hold]
        traj.qpos[:, int(model.jnt_qposadr[model.joint(w).id])] = 2 * np.arctan2(q[:, 1], q[:, 3])
    return traj


def pose_every(log: McapLog, traj: Trajectory) -> int:
    """How many samples apart the log's poses are."""
    tf_t = log.tf["chassis"]["t"]
    if len(tf_t) < 2 or traj.n < 2:
        return 1
    return max(1, round((tf_t[1] - tf_t[0]) / (traj.t[1] - traj.t[0])))
