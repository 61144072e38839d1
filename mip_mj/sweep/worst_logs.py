"""The worst episodes of a sweep re-run with their logs (MCAP and Rerun) into ``worst/``, each
written out beside them as a standalone scenario (:func:`log_worst`); where a process can be
forked, by a second process while the sweep draws its figures (:func:`start`), which writes
their logs itself (Rerun imported once, ≈ 0.6 s, for all of them, where a log writer per episode
imported it each time) and hands back the files it wrote, or its error."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path
from typing import Any

from mip_mj.errors import described, rebuilt
from mip_mj.logs import log_process
from mip_mj.logs.recording import Outputs, run_logged
from mip_mj.scenario import Scenario, Sweep
from mip_mj.sim.trajectory import Status
from mip_mj.sweep.designs import design, episode_scenario
from mip_mj.sweep.standalone import standalone_scenario, write_scenario
from mip_mj.sweep.statistics import worst
from mip_mj.sweep.task import UNFINISHED

#: How long closing waits for a background writer after a Ctrl-C (it finishes its files first), s.
CLOSE_TIMEOUT_S = 60.0


def log_worst(sc: Scenario, rows: list[dict[str, Any]], sweep: Sweep, master: int, n: int,
              folder: Path) -> list[str]:
    """Re-run the worst episodes with MCAP and Rerun logging (deterministic: same rows), and
    write each as a standalone scenario beside its logs."""
    files: list[str] = []
    factors = design(sweep, master, n)
    for r in worst(rows, sweep.keep_worst):
        if r["status"] in UNFINISHED:  # no log to rebuild: it raised, hung or crashed
            continue
        i = r["index"]
        ep, params = episode_scenario(sc, sweep, r["seed"], factors[i])
        ep = ep.model_copy(update={"name": f"{sc.name}_episode{i}"})
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{ep.name}.yaml"
        if not path.exists():
            doc = standalone_scenario(sc, sweep, r["seed"], factors[i], ep.name)
            files.append(str(write_scenario(path, doc, f"episode {i} of the sweep in {folder.parent}")))
        logged = sorted(str(f) for f in folder.glob(f"{ep.name}_*_seed{ep.seed}.*") if f.suffix in (".mcap", ".rrd"))
        if len(logged) >= 2:  # a resumed sweep logged it already
            files += logged[:2]
            continue
        traj, _, record = run_logged(ep, Outputs(folder), params=params)
        files += [f for f in record["files"] if f.endswith((".mcap", ".rrd"))]
        if traj.status == Status.INTERRUPTED:
            raise KeyboardInterrupt
    return files


class Background:
    """:func:`log_worst` running in a forked process; :meth:`result` waits for its files."""

    def __init__(self, args: tuple) -> None:
        ctx = multiprocessing.get_context("fork")
        self.conn, child = ctx.Pipe(duplex=False)
        self.proc = ctx.Process(target=_log_worst_here, args=(child, args), daemon=True)
        self.proc.start()
        child.close()

    def result(self) -> list[str]:
        """The files it wrote; its error raised here (an OSError keeps its errno: a full disk is
        one), KeyboardInterrupt when a Ctrl-C stopped it."""
        try:
            kind, payload = self.conn.recv()
        except EOFError:
            self.proc.join()
            raise RuntimeError(f"the worst-episode logs' process ended without a word "
                               f"(exit code {self.proc.exitcode})") from None
        if kind == "files":
            return payload
        if kind == "interrupted":
            raise KeyboardInterrupt
        raise rebuilt(payload, "worst-episode logs")

    def close(self) -> None:
        """Wait for it to end (a Ctrl-C reaches it too, and it ends its episode's logs), then stop it."""
        self.proc.join(CLOSE_TIMEOUT_S)
        if self.proc.exitcode is None:
            self.proc.terminate()
            self.proc.join()
        self.conn.close()


def _log_worst_here(conn: Any, args: tuple) -> None:
    os.environ["MIP_MJ_LOGS_IN_PROCESS"] = "1"  # the sinks in this process: one rerun import for all
    try:
        conn.send(("files", log_worst(*args)))
    except KeyboardInterrupt:
        conn.send(("interrupted", None))
    except BaseException as e:
        conn.send(("error", described(e)))
    os._exit(0)


def start(sc: Scenario, rows: list[dict[str, Any]], sweep: Sweep, master: int, n: int,
          folder: Path) -> Background | None:
    """:func:`log_worst` of these arguments started in a second process, where one can be forked
    (:func:`mip_mj.logs.log_process.available`); None elsewhere (the caller runs it itself)."""
    if not log_process.available():
        return None
    return Background((sc, rows, sweep, master, n, folder))
