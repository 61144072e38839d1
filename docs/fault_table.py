"""Tries every fault of issue 13 as a user would and prints the table: fault, command, exit
code, the last line on stderr, and what is on disk afterwards.

    python docs/fault_table.py > docs/faults.md     (≈ 3 minutes on 2 cores)

Each case runs in its own empty folder under a temporary directory; "on disk" lists what the
command left there (hidden files too), and for logs what a reader finds in them.
"""

from __future__ import annotations

import json
import os
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

PY = sys.executable
RUN, SWEEP, REPLAY = [PY, "-m", "mip_mj.run"], [PY, "-m", "mip_mj.sweep"], [PY, "-m", "mip_mj.replay"]
TINY = """name: tiny
sim: {duration: 0.5}
controller: {name: h2smc}
disturbances: [{target: wheel_torque, shape: pulse, magnitude: 0.5, start: 0.1, duration: 0.1}]
sweep: {episodes: 4, keep_worst: 1}
"""
PLUGIN = (Path(__file__).resolve().parent.parent / "tests" / "faultplug.py").read_text()  # faulty controllers


@dataclass
class Case:
    fault: str
    cmd: list[str]
    before: Callable[[Path], None] = lambda d: None
    signal_after: tuple[float, int] | None = None  # (seconds, signal)
    preexec: Callable[[], None] | None = None
    look: Callable[[Path], str] = field(default=lambda d: "")


def listing(d: Path) -> str:
    """What the command left in its folder (setup files excluded)."""
    skip = {"tiny.yaml", "faultplug.py", "imported", "hang", "die", "garbage.rrd", "cut.mcap", "flipped.mcap",
            "empty.mcap", "empty.yaml", "adir",
            "__pycache__", "good"}
    names = []
    for p in sorted(d.rglob("*")):
        rel = p.relative_to(d)
        if rel.parts[0] in skip or p.is_dir():
            continue
        names.append(str(rel))
    if not names:
        return "nothing"
    return ", ".join(names) if len(names) <= 6 else f"{len(names)} files: " + ", ".join(names[:5]) + ", …"


def mcap_look(d: Path) -> str:
    from mcap.reader import make_reader

    from mip_mj.logs import mcap as mcap_log
    logs = sorted(d.rglob("*.mcap"))
    if not logs:
        return listing(d)
    with open(logs[0], "rb") as f:
        summary = make_reader(f).get_summary()
    state = mcap_log.read(logs[0]).topics.get("/mip/state")
    status = [json.loads(p.read_text()).get("status") for p in d.rglob("*.json")]
    held = f"/mip/state t = 0 … {state['t'][-1]:.3f} s ({len(state['t'])} samples)" if state else "no samples"
    return f"{listing(d)}; MCAP finalized (summary: {summary is not None}), {held}; status {status}"


def csv_look(d: Path) -> str:
    rows = (d / "s" / "results.csv").read_text().splitlines()[1:] if (d / "s" / "results.csv").exists() else []
    from mip_mj.sweep.results import COLUMNS
    status = sorted(r.split(",")[COLUMNS.index("status")] for r in rows)
    return f"results.csv with {len(rows)} rows {status}; summary.json: {(d / 's' / 'summary.json').exists()}"


def small_files() -> None:  # every write past 1 MiB fails (EFBIG), as on a full disk
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))


def write_tiny(d: Path) -> None:
    (d / "tiny.yaml").write_text(TINY)
    (d / "faultplug.py").write_text(PLUGIN)


def bad_logs(d: Path) -> None:
    good = d / "good"
    subprocess.run([*RUN, "disturbance", "--set", "sim.duration=5", "--no-rerun", "--out", str(good)],
                   capture_output=True, check=True)
    data = next(good.glob("*.mcap")).read_bytes()
    (d / "cut.mcap").write_bytes(data[:4])
    flipped = bytearray(data)
    for i in range(len(data) // 3, len(data) // 3 + 64):
        flipped[i] ^= 0xFF
    (d / "flipped.mcap").write_bytes(bytes(flipped))
    (d / "empty.mcap").write_bytes(b"")
    (d / "adir").mkdir()
    (d / "garbage.rrd").write_bytes(os.urandom(4096))


def faulty_sweep(controller: str, n: int, workers: int) -> list[str]:
    """A sweep of tiny.yaml under one of faultplug's controllers."""
    return [*SWEEP, "tiny.yaml", "-n", str(n), "--workers", str(workers), "--plugin", "faultplug", "--set",
            f"controller.name=faultplug:{controller}", "--set", "sweep.keep_worst=0", "--episode-timeout", "5",
            "--out", "s"]


def cases() -> list[Case]:
    plug = ["--plugin", "faultplug"]
    sweep_faulty = faulty_sweep("Faulty", 3, 2)
    return [
        Case("Ctrl-C 5 s into a 1200 s run", [*RUN, "disturbance", "--set", "sim.duration=1200", "--out", "o"],
             signal_after=(5.0, signal.SIGINT), look=mcap_look),
        Case("SIGTERM 5 s into a 1200 s run", [*RUN, "disturbance", "--set", "sim.duration=1200", "--out", "o"],
             signal_after=(5.0, signal.SIGTERM), look=mcap_look),
        Case("a controller raises at 0.2 s", [*RUN, "tiny.yaml", *plug, "--set", "controller.name=faultplug:Raises",
                                              "--out", "o"], before=write_tiny, look=mcap_look),
        Case("a controller returns shape (3,)", [*RUN, "tiny.yaml", *plug, "--set",
                                                 "controller.name=faultplug:WrongShape", "--out", "o"],
             before=write_tiny, look=mcap_look),
        Case("a string for epsilon", [*RUN, "disturbance", "--set", "controller.params.epsilon=abc", "--out", "o"]),
        Case("NaN for epsilon", [*RUN, "disturbance", "--set", "controller.params.epsilon=nan", "--out", "o"]),
        Case("NaN for boundary_layer", [*RUN, "disturbance", "--set", "controller.params.boundary_layer=nan",
                                        "--out", "o"]),
        Case("boundary_layer=1e-3 through --set", [*RUN, "disturbance", "--set",
                                                   "controller.params.boundary_layer=1e-3", "--no-rerun",
                                                   "--out", "o"]),
        Case("controller.name=h2 with h2smc's params", [*RUN, "disturbance", "--set", "controller.name=h2",
                                                        "--out", "o"]),
        Case("an empty scenario file", [*RUN, "empty.yaml", "--out", "o"],
             before=lambda d: (d / "empty.yaml").write_text("  \n")),
        Case("robot.model=/etc/passwd", [*RUN, "disturbance", "--set", "robot.model=/etc/passwd", "--out", "o"]),
        Case("sim.duration=1e7", [*RUN, "disturbance", "--set", "sim.duration=1e7", "--out", "o"]),
        Case("sim.duration=1e5 (before: 27 GB of logs, without a word)",
             [*RUN, "disturbance", "--set", "sim.duration=1e5",
                                                         "--out", "o"]),
        Case("timestep = control_period = 1e-300", [*RUN, "disturbance", "--set", "sim.timestep=1e-300", "--set",
                                                    "sim.control_period=1e-300", "--out", "o"]),
        Case("robot.params.I_x=1e-300", [*RUN, "disturbance", "--set", "robot.params.I_x=1e-300", "--out", "o"]),
        Case("an out-of-range index in a --set path", [*RUN, "disturbance", "--set", "disturbances.3.magnitude=1",
                                                       "--out", "o"]),
        Case("a 300-character alias bomb in --set", [*RUN, "disturbance", "--set",
             "robot.params=[&a [1,1,1,1,1,1,1,1,1,1], &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a], &c [*b,*b,*b,*b,*b,*b,*b,"
             "*b,*b,*b], &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c], [*d,*d,*d,*d,*d]]", "--out", "o"]),
        Case("controller.name: anymodule:X (no --plugin)", [*RUN, "tiny.yaml", "--set",
                                                            "controller.name=faultplug:Raises", "--out", "o"],
             before=write_tiny),
        Case("a full disk (1 MiB file-size limit)", [*RUN, "disturbance", "--set", "sim.duration=6", "--out", "o"],
             preexec=small_files),
        Case("sweep: one episode hangs, one worker dies", sweep_faulty, before=write_tiny, look=csv_look),
        Case("sweep: one episode hangs, one worker dies (Ray)", [*sweep_faulty, "--executor", "ray"],
             before=write_tiny, look=csv_look),
        Case("sweep: one worker's batch of 5, one episode hangs, one dies", faulty_sweep("Faulty", 5, 1),
             before=write_tiny, look=csv_look),
        Case("sweep: a worker dies setting up its batch", faulty_sweep("DiesInDesign", 3, 1), before=write_tiny,
             look=csv_look),
        Case("sweep: controller.name=nosuch", [*SWEEP, "robustness", "-n", "4", "--set", "controller.name=nosuch",
                                               "--out", "s"]),
        Case("sweep -n 10^9", [*SWEEP, "robustness", "-n", "1000000000", "--out", "s"]),
        Case("replay: a log cut to 4 bytes", [*REPLAY, "cut.mcap", "--save", "x.rrd"], before=bad_logs),
        Case("replay: 64 flipped bytes in a chunk", [*REPLAY, "flipped.mcap", "--save", "x.rrd"], before=bad_logs),
        Case("replay: an empty file", [*REPLAY, "empty.mcap", "--save", "x.rrd"], before=bad_logs),
        Case("replay: a directory", [*REPLAY, "adir", "--save", "x.rrd"], before=bad_logs),
        Case("replay: a garbage .rrd with --save", [*REPLAY, "garbage.rrd", "--save", "x.rrd"], before=bad_logs),
    ]


def run_case(c: Case, root: Path) -> str:
    d = Path(tempfile.mkdtemp(dir=root))
    c.before(d)
    proc = subprocess.Popen(c.cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=c.preexec, env={**os.environ, "PYTHONPATH": str(d)})
    if c.signal_after:
        time.sleep(c.signal_after[0])
        proc.send_signal(c.signal_after[1])
    _, err = proc.communicate(timeout=900)
    lines = [line for line in err.splitlines() if line.strip()]
    last = ("TRACEBACK " if "Traceback" in err else "") + (lines[-1] if lines else "")
    shown = " ".join(shlex.quote(a) for a in c.cmd[1:]).replace("-m mip_mj.", "")
    last = last.replace("|", "\\|")[:160]
    return f"| {c.fault} | `{shown[:90]}` | {proc.returncode} | {last} | {c.look(d) or listing(d)} |"


def main() -> None:
    root = Path(tempfile.mkdtemp(prefix="mip-faults-"))
    print("| fault | command | exit | last stderr line | on disk afterwards |\n|---|---|---|---|---|")
    for c in cases():
        print(run_case(c, root), flush=True)


if __name__ == "__main__":
    main()
