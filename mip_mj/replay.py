"""``python -m mip_mj.replay LOG.mcap|LOG.rrd [--save OUT.rrd] [--web [--bind ADDR] [--port N] [--grpc-port N]]``

Shows a logged episode in the Rerun viewer. From an MCAP log (also a truncated one left by
a killed run) it rebuilds the same Rerun recording as the run wrote: the robot in 3D from
the MJCF attached to the log, and the plots. ``--save`` writes that recording; ``--web``
serves the web viewer (headless machines) on 127.0.0.1 unless ``--bind`` says otherwise, and
prints the URL that opens the recording; otherwise the desktop viewer opens where there
is a display. The viewer ends with this command (Ctrl-C, SIGTERM, or this process dying),
and a recording rebuilt for viewing is deleted when it ends.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import rerun as rerun_log
from mip_mj.viewer import StopSignalError, WebServe, run_viewer, stop_on_signals
from mip_mj.windows import disturbance_windows


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform == "darwin"


def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.replay") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", help="an episode log: .mcap (also a truncated .part file) or .rrd")
    p.add_argument("--save", metavar="OUT.rrd", help="write the Rerun recording here and exit")
    p.add_argument("--web", action="store_true", help="serve the Rerun web viewer (headless machines)")
    p.add_argument("--port", type=int, default=9090, help="web viewer (HTTP) port (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="port of the gRPC proxy the web viewer reads from "
                   "(default 9876)")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="address the web viewer listens on (default 127.0.0.1; 0.0.0.0 opens it to the network)")
    args = p.parse_args(argv)
    serve = WebServe(args.bind, args.port, args.grpc_port)
    src = Path(args.log)
    if not src.is_file():
        print(f"error: {src}: no such file", file=sys.stderr)
        return 2
    if not (args.save or args.web or has_display()):
        print("error: no display here. Use --save OUT.rrd to write the recording, or --web to serve "
              f"the web viewer (then open {serve.url()}).", file=sys.stderr)
        return 2
    save = Path(args.save) if args.save else None
    if save is not None and save.exists():
        print(f"error: {save} exists; not overwriting", file=sys.stderr)
        return 2
    tmp_dir: Path | None = None
    try:
        with stop_on_signals():  # SIGTERM / SIGHUP while rebuilding: still clean up
            if src.suffix == ".rrd":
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
                if save is None:
                    tmp_dir = Path(tempfile.mkdtemp(prefix="mip-replay-"))
                rrd = save or tmp_dir / (src.name.split(".mcap")[0].lstrip(".") + ".rrd")
                sc = log.scenario
                windows = disturbance_windows(sc.get("disturbances", []), sc.get("sim", {}).get("duration", 0.0))
                rerun_log.write(rrd, traj, traj.model, recording_id=src.stem,
                                pose_every=mcap_log.pose_every(log, traj), windows=windows)
                print(f"rebuilt {traj.n} samples ({traj.t[-1]:.3f} s) → {rrd}" if traj.n else f"→ {rrd}")
            if save is not None and not args.web:
                print(f"saved {save}")
                return 0
            if args.web:
                print(f"serving the Rerun web viewer on {args.bind} (HTTP port {args.port}, gRPC port "
                      f"{args.grpc_port}); open\n  {serve.url()}\n(Ctrl-C to stop)", flush=True)
            return run_viewer([*(serve.args() if args.web else []), str(rrd)])
    except (KeyboardInterrupt, StopSignalError):
        return 0
    finally:
        if tmp_dir is not None:
            shutil.rmtree(tmp_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
