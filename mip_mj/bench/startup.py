"""What a user waits for before and around the physics (issue 27), as ratios to the import
floor measured in the same run: the floor is ``python -c "import mujoco, numpy, scipy.linalg,
numba"`` (what any MuJoCo + numba program pays), against ``python -m mip_mj.run --help`` and
the main command, ``python -m mip_mj.run disturbance`` (12 s simulated, MCAP + Rerun written),
and the same without its logs (``--no-mcap --no-rerun``: the difference is what waiting for the
log writer costs, whose own start is importing rerun and the MCAP writer, ≈0.4 s, after its fork). The commands are
timed in turn, ``repeat`` rounds, and the median of each taken, so that every figure met the
same load."""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

FLOOR = [sys.executable, "-c", "import mujoco, numpy, scipy.linalg, numba"]


def wall_s(cmd: list[str], env: dict[str, str] | None = None, ok: tuple[int, ...] = (0,)) -> float:
    """Whole-process wall time of ``cmd``, s (an exit code outside ``ok`` raises)."""
    t = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode not in ok:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-500:]}")
    return time.perf_counter() - t


def startup(repeat: int = 5) -> dict[str, float]:
    """Median whole-process wall times (s) of the floor, ``run --help`` and the main command
    (with and without its logs), and each command's ratio to the floor."""
    folder = tempfile.mkdtemp(prefix="mip-bench-startup-")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = os.path.join(folder, "bytecode")
    run = [sys.executable, "-m", "mip_mj.run"]
    main = [*run, "disturbance", "--out", folder]
    cases = {"import_floor_s": FLOOR, "run_help_s": [*run, "--help"], "main_command_s": main,
             "main_command_without_logs_s": [*main, "--no-mcap", "--no-rerun"]}
    times: dict[str, list[float]] = {k: [] for k in cases}
    try:
        for cmd in cases.values():  # the numba cache, the bytecode and the OS's file cache warm, once
            wall_s(cmd, env)
        for _ in range(repeat):
            for k, cmd in cases.items():
                times[k].append(wall_s(cmd, env))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    out = {k: statistics.median(v) for k, v in times.items()}
    floor = out["import_floor_s"]
    out.update({k.removesuffix("_s") + "_over_floor": out[k] / floor for k in list(cases)[1:]})
    return out


def startup_lines(s: dict[str, float]) -> list[str]:
    return [f"start-up (median of rounds in turn): import floor {s['import_floor_s']:.2f} s; run --help "
            f"{s['run_help_s']:.2f} s ({s['run_help_over_floor']:.2f}× the floor); python -m mip_mj.run disturbance "
            f"{s['main_command_s']:.2f} s ({s['main_command_over_floor']:.2f}×), without its logs "
            f"{s['main_command_without_logs_s']:.2f} s ({s['main_command_without_logs_over_floor']:.2f}×)"]
