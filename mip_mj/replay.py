"""``python -m mip_mj.replay LOG.mcap|LOG.rrd [--save OUT.rrd] [--web [--port N]]``

Shows a logged episode in the Rerun viewer. From an MCAP log (also a truncated one left by
a killed run) it rebuilds the same Rerun recording as the run wrote: the robot in 3D from
the MJCF attached to the log, and the plots. ``--save`` writes that recording; ``--web``
serves the web viewer (headless machines); otherwise the desktop viewer opens where there
is a display.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import rerun as rerun_log
from mip_mj.plant import STATE_NAMES
from mip_mj.trajectory import DISTURBANCE_NAMES, Trajectory


def trajectory_from_mcap(log: mcap_log.McapLog) -> tuple[Trajectory, mujoco.MjModel]:
    """Rebuild the episode's Trajectory and model from an MCAP log."""
    if "model.xml" not in log.attachments or "/mip/state" not in log.topics:
        raise ValueError("not a mip-mj episode log (no model.xml attachment or /mip/state topic)")
    model = mujoco.MjModel.from_xml_string(log.attachments["model.xml"].decode())
    st, ctl = log.topics["/mip/state"], log.topics.get("/mip/control", {})
    n = min(len(st["t"]), len(ctl.get("t", st["t"])))
    names = tuple(k for k in ctl if k not in ("t", "T1", "T2", "T1_cmd", "T2_cmd"))
    traj = Trajectory.allocate(n, model.nq, names)
    traj.n = n
    traj.t[:] = st["t"][:n]
    traj.state[:] = np.column_stack([st[k][:n] for k in STATE_NAMES])
    traj.measured[:] = traj.state
    if ctl:
        traj.u[:] = np.column_stack([ctl["T1"][:n], ctl["T2"][:n]])
        traj.u_cmd[:] = np.column_stack([ctl["T1_cmd"][:n], ctl["T2_cmd"][:n]])
        for j, k in enumerate(names):
            traj.signals[:, j] = ctl[k][:n]
    if "/mip/reference" in log.topics:
        ref = log.topics["/mip/reference"]
        traj.reference[:] = np.column_stack([ref[k][:n] for k in STATE_NAMES])
    if "/mip/disturbance" in log.topics:
        d = log.topics["/mip/disturbance"]
        traj.disturbance[:] = np.column_stack([d[k][:n] for k in DISTURBANCE_NAMES])
    # Poses are logged every few samples: hold each until the next (sample-and-hold).
    ch = log.tf["chassis"]
    hold = np.clip(np.searchsorted(ch["t"], traj.t + 1e-9, side="right") - 1, 0, None)
    traj.qpos[:, 0:3] = ch["translation"][hold]
    traj.qpos[:, 3:7] = ch["quaternion"][hold][:, [3, 0, 1, 2]]
    for w in rerun_log.WHEELS:
        q = log.tf[w]["quaternion"][hold]
        traj.qpos[:, int(model.jnt_qposadr[model.joint(w).id])] = 2 * np.arctan2(q[:, 1], q[:, 3])
    result = log.metadata.get("result", {})
    traj.status = result.get("status", "ok" if log.complete else "truncated")
    traj.reason = result.get("reason", "" if log.complete else "log truncated (writer killed)")
    return traj, model


def pose_every(log: mcap_log.McapLog, traj: Trajectory) -> int:
    """How many samples apart the log's poses are."""
    tf_t = log.tf["chassis"]["t"]
    if len(tf_t) < 2 or traj.n < 2:
        return 1
    return max(1, round((tf_t[1] - tf_t[0]) / (traj.t[1] - traj.t[0])))


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform == "darwin"


def rerun_cli() -> str:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    return exe


def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.replay") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", help="an episode log: .mcap (also a truncated .part file) or .rrd")
    p.add_argument("--save", metavar="OUT.rrd", help="write the Rerun recording here and exit")
    p.add_argument("--web", action="store_true", help="serve the Rerun web viewer (headless machines)")
    p.add_argument("--port", type=int, default=9090, help="web viewer port (default 9090)")
    args = p.parse_args(argv)
    src = Path(args.log)
    if not src.is_file():
        print(f"error: {src}: no such file", file=sys.stderr)
        return 2
    if not (args.save or args.web or has_display()):
        print("error: no display here. Use --save OUT.rrd to write the recording, or --web to serve "
              f"the web viewer (then open http://localhost:{args.port}).", file=sys.stderr)
        return 2
    save = Path(args.save) if args.save else None
    if save is not None and save.exists():
        print(f"error: {save} exists; not overwriting", file=sys.stderr)
        return 2
    is_rrd = src.suffix == ".rrd"
    if is_rrd:
        rrd = src
        if save is not None:
            shutil.copyfile(src, save)
            rrd = save
    else:
        try:
            log = mcap_log.read(src)
            traj, model = trajectory_from_mcap(log)
        except (OSError, ValueError, KeyError) as e:
            print(f"error: {src}: cannot read as an episode log: {e}", file=sys.stderr)
            return 2
        if not log.complete:
            print(f"note: {src} is truncated; recovered {traj.n} samples up to t = {traj.t[-1]:.3f} s",
                  file=sys.stderr)
        rrd = save or Path(tempfile.mkdtemp(prefix="mip-replay-")) / (src.name.split(".mcap")[0].lstrip(".") + ".rrd")
        rerun_log.write(rrd, traj, model, recording_id=src.stem, pose_every=pose_every(log, traj))
        print(f"rebuilt {traj.n} samples ({traj.t[-1]:.3f} s) → {rrd}" if traj.n else f"→ {rrd}")
    if save is not None and not args.web:
        print(f"saved {save}")
        return 0
    cmd = [rerun_cli(), str(rrd)]
    if args.web:
        cmd[1:1] = ["--serve-web", "--web-viewer-port", str(args.port)]
        print(f"serving the Rerun web viewer on http://localhost:{args.port} (Ctrl-C to stop)")
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())
