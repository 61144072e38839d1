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

from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import rerun as rerun_log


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
            traj = mcap_log.trajectory(log)
        except (OSError, ValueError, KeyError) as e:
            print(f"error: {src}: cannot read as an episode log: {e}", file=sys.stderr)
            return 2
        if not log.complete:
            print(f"note: {src} is truncated; recovered {traj.n} samples up to t = {traj.t[-1]:.3f} s",
                  file=sys.stderr)
        rrd = save or Path(tempfile.mkdtemp(prefix="mip-replay-")) / (src.name.split(".mcap")[0].lstrip(".") + ".rrd")
        rerun_log.write(rrd, traj, traj.model, recording_id=src.stem, pose_every=mcap_log.pose_every(log, traj))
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
