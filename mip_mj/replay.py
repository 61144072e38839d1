"""``python -m mip_mj.replay LOG.mcap|LOG.rrd [--save OUT.rrd] [--web [--bind ADDR] [--port N] [--grpc-port N]]``

Shows a logged episode in the Rerun viewer. From an MCAP log (also a truncated one left by
a killed run) it rebuilds the same Rerun recording as the run wrote: the robot in 3D from
the MJCF attached to the log, and the plots. ``--save`` writes that recording; ``--web``
serves the web viewer (headless machines) on 127.0.0.1 unless ``--bind`` says otherwise, and
prints the URL that opens the recording; otherwise the desktop viewer opens where there
is a display. The viewer ends with this command (Ctrl-C, SIGTERM, or this process dying),
and a recording rebuilt for viewing is deleted when it ends. A file that is not an episode
log (empty, corrupt, truncated past recovery, a directory, another format) is exit 2 with
one line; what ``--save`` writes is verified as a Rerun recording (``rerun rrd verify``)
before it is reported saved.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from mip_mj.cli.exit_codes import Exit, command
from mip_mj.errors import RunFailedError, StopSignalError, UsageError, one_line
from mip_mj.logs import mcap as mcap_log
from mip_mj.logs import rerun as rerun_log
from mip_mj.logs.viewer import WebServe, run_viewer, stop_on_signals, viewer_binary
from mip_mj.scenario.windows import disturbance_windows

T = TypeVar("T")


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform == "darwin"


def verify_rrd(path: Path) -> str | None:
    """None when ``path`` is a valid Rerun recording, else what ``rerun rrd verify`` says."""
    try:
        r = subprocess.run([viewer_binary(), "rrd", "verify", str(path)], capture_output=True, text=True,
                           timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"cannot run rerun rrd verify: {one_line(e)}"
    lines = [line for line in (r.stderr + r.stdout).splitlines() if line.strip()]
    return None if r.returncode == 0 else (lines[-1] if lines else f"rerun rrd verify exit code {r.returncode}")


def check_source(src: Path) -> None:
    """UsageError (exit 2) unless ``src`` is a non-empty file."""
    if src.is_dir():
        raise UsageError(f"{src}: is a directory, not an episode log (.mcap or .rrd)")
    if not src.is_file():
        raise UsageError(f"{src}: no such file")
    if src.stat().st_size == 0:
        raise UsageError(f"{src}: empty file, not an episode log")


def rebuild(src: Path, rrd: Path) -> None:
    """Write the Rerun recording of the MCAP log ``src`` at ``rrd``, chunk by chunk (memory
    stays bounded however long the episode); UsageError if the log is unreadable (and no
    .rrd is left)."""
    log = mcap_log.McapLog()
    pieces = mcap_log.iter_pieces(src, log)
    sink: rerun_log.RerunSink | None = None
    n, t_end = 0, 0.0
    try:
        while (piece := _unreadable_is_bad_input(src, lambda: next(pieces, None))) is not None:
            if sink is None:  # the log's records and the poses' spacing are known with the first piece
                sc = log.scenario
                windows = disturbance_windows(sc.get("disturbances", []), sc.get("sim", {}).get("duration", 0.0))
                sink = rerun_log.RerunSink(rrd, mcap_log.pose_every(log, piece), windows, recording_id=src.stem)
                sink.open(piece.model, piece)
            sink(piece)
            n, t_end = n + piece.n, float(piece.t[-1])
        if sink is None:
            raise UsageError(f"{src}: cannot read as an episode log: no /mip/state samples")
        sink.close()
    except BaseException:
        if sink is not None:
            sink.abort()
        raise
    if not log.complete:
        print(f"note: {src} is truncated; recovered {n} samples up to t = {t_end:.3f} s", file=sys.stderr)
    print(f"rebuilt {n} samples ({t_end:.3f} s) → {rrd}")


def _unreadable_is_bad_input(src: Path, read: Callable[[], T]) -> T:
    """``read()``, with what a corrupt or foreign file raises as UsageError (exit 2)."""
    try:
        return read()
    except StopSignalError:  # SIGTERM while reading: stopping, not a bad file
        raise
    except Exception as e:  # corrupt chunks, foreign files: mcap, zstd, struct and json all raise
        raise UsageError(f"{src}: cannot read as an episode log: {type(e).__name__}: {one_line(e)}") from None


@command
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
    check_source(src)
    if not (args.save or args.web or has_display()):
        raise UsageError("no display here. Use --save OUT.rrd to write the recording, or --web to serve "
                            f"the web viewer (then open {serve.url()}).")
    save = Path(args.save) if args.save else None
    if save is not None and save.exists():
        raise UsageError(f"{save} exists; not overwriting")
    tmp_dir: Path | None = None
    try:
        with stop_on_signals():  # SIGTERM / SIGHUP while rebuilding: still clean up
            if src.suffix == ".rrd":
                problem = verify_rrd(src)
                if problem is not None:
                    raise UsageError(f"{src}: not a valid Rerun recording: {problem}")
                rrd = src
                if save is not None:
                    shutil.copyfile(src, save)
                    rrd = save
            else:
                if save is None:
                    tmp_dir = Path(tempfile.mkdtemp(prefix="mip-replay-"))
                rrd = save or tmp_dir / (src.name.split(".mcap")[0].lstrip(".") + ".rrd")
                rebuild(src, rrd)
            if save is not None:
                problem = verify_rrd(save)
                if problem is not None:
                    save.unlink(missing_ok=True)
                    raise RunFailedError(f"{save}: what was written is not a valid recording ({problem}); removed")
                if not args.web:
                    print(f"saved {save}")
                    return Exit.OK
            if args.web:
                print(f"serving the Rerun web viewer on {args.bind} (HTTP port {args.port}, gRPC port "
                      f"{args.grpc_port}); open\n  {serve.url()}\n(Ctrl-C to stop)", flush=True)
            return run_viewer([*(serve.args() if args.web else []), str(rrd)])
    except (KeyboardInterrupt, StopSignalError):
        return Exit.OK  # closing the viewer is how a replay ends
    finally:
        if tmp_dir is not None:
            shutil.rmtree(tmp_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
