"""``python -m mip_mj.sweep SCENARIO.yaml``: a robustness sweep over parameter draws.

Every episode is the same pure function as ``mip_mj.run`` (scenario, parameter set, seed);
episode i's seed is spawned from the master seed (``SeedSequence(master).spawn(n)[i]``), so
results do not depend on the number of workers or the order they finish in. With the
``uniform`` method an episode is exactly ``python -m mip_mj.run SCENARIO --seed <its seed>``
with the sweep's ±fraction randomization.

Writes in ``--out``: ``results.csv`` (one row per episode), ``summary.json``, PNG figures,
``worst/`` (MCAP + .rrd of the worst episodes (smallest margin), and each as a standalone
scenario ``.yaml``), and ``episodes.jsonl`` (progress, for ``--resume``).
``--write-scenario INDEX`` runs nothing: it prints episode INDEX of this sweep (same -n,
--seed, --set) as a standalone scenario, for ``python -m mip_mj.run``. Exit code 0 when the
thresholds hold, 1 when not, 2 for bad input (checked before any worker starts: nothing
written), 130 when interrupted (finished episodes are kept). An episode past
``--episode-timeout`` is a ``timeout`` row, one whose worker died a ``crashed`` row; the sweep
goes on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mip_mj import scenario as scenario_mod
from mip_mj.cli import options, preflight
from mip_mj.cli.exit_codes import Exit, command
from mip_mj.errors import UsageError
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import Scenario, Sweep
from mip_mj.sweep import worst_logs
from mip_mj.sweep.designs import design, episode_seeds
from mip_mj.sweep.executors import run_local, run_ray
from mip_mj.sweep.figures import write_figures
from mip_mj.sweep.progress import Progress
from mip_mj.sweep.results import journaled, prepare_out, write_csv, write_summary
from mip_mj.sweep.standalone import scenario_yaml, standalone_scenario
from mip_mj.sweep.statistics import SweepSummary, summarize
from mip_mj.sweep.task import Task

#: The most episodes one sweep may plan (its design, journal and results.csv stay in the MB range).
MAX_EPISODES = 1_000_000


def parse_args(argv: list[str] | None, prog: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario YAML file, or a shipped scenario's name (--list)")
    p.add_argument("--list", action=scenario_mod.ListShipped)
    p.add_argument("-n", type=int, help="episodes (default: the scenario's sweep.episodes)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local worker processes")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", help="an existing Ray cluster (default: a local Ray runtime)")
    p.add_argument("--seed", type=int, help="master seed (default: the scenario's seed)")
    p.add_argument("--out", help="output folder (default: sweeps/<scenario>_<master seed>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.add_argument("--resume", action="store_true", help="continue a sweep in --out")
    p.add_argument("--write-scenario", type=int, metavar="INDEX",
                   help="print episode INDEX as a standalone scenario (YAML) and exit; runs nothing")
    options.add_episode_timeout(p)
    options.add_to(p)
    return p.parse_args(argv)


@dataclass
class Plan:
    """What one sweep command runs: the scenario and its sweep settings, the master seed, the
    number of episodes, the output folder and the episodes already finished there."""

    sc: Scenario
    sweep: Sweep
    master: int
    n: int
    out: Path
    done: dict[int, dict[str, Any]]
    lock: IO[str]  # the output folder's lock, held while the sweep runs
    timeout: float  # s, one episode's wall-clock limit

    def tasks(self) -> list[Task]:
        """The episodes still to run, as (index, seed, factors)."""
        seeds, factors = episode_seeds(self.master, self.n), design(self.sweep, self.master, self.n)
        return [(i, seeds[i], factors[i]) for i in range(self.n) if i not in self.done]


def settings(args: argparse.Namespace) -> tuple[Scenario, Sweep, int, int]:
    """The scenario, its sweep settings, the master seed and the number of episodes."""
    sc = scenario_mod.load(args.scenario, args.set)
    sweep = sc.sweep or Sweep()
    master = sc.seed if args.seed is None else args.seed
    n = sweep.episodes if args.n is None else args.n
    if not (1 <= n <= MAX_EPISODES) or master < 0 or args.workers < 1:
        raise UsageError(f"-n must be 1 to {MAX_EPISODES:,}, --workers >= 1 and --seed >= 0")
    return sc, sweep, master, n


def plan(args: argparse.Namespace) -> Plan:
    """Load the scenario, check it (controller, model, sizes) and prepare the output folder,
    before any worker starts (BadInputError: bad input, nothing written)."""
    limits = options.apply(args)
    sc, sweep, master, n = settings(args)
    timeout = options.episode_timeout(args, sc)
    preflight.check(sc, limits)  # every episode runs this scenario's model
    ctrl = preflight.design(sc)  # and its controller design
    out = Path(args.out or Path("sweeps") / f"{sc.name}_{master}")
    config = {"scenario": sc.model_dump(mode="json"), "master_seed": master, "episodes": n}
    done, held = prepare_out(out, config, args.resume)
    preflight.announce(sc, ctrl, quiet=args.json)  # the input is good: what the analysis expects of it
    return Plan(sc, sweep, master, n, out, done, held, timeout)


def execute(p: Plan, tasks: list[Task], args: argparse.Namespace) -> tuple[list[dict[str, Any]], bool]:
    """Run the tasks on the chosen executor, journaling each row as it finishes. Returns all
    rows (those finished before included) and whether Ctrl-C stopped it early."""
    rows = list(p.done.values())
    progress = Progress(p.n, len(p.done))
    try:
        source = (run_ray(p.sc, tasks, args.ray_address, p.timeout) if args.executor == "ray"
                  else run_local(p.sc, tasks, args.workers, p.timeout))
        for row in journaled(p.out, source):
            rows.append(row)
            progress.update()
    except KeyboardInterrupt:
        return rows, True
    finally:
        progress.close()
    return rows, False


def write_results(p: Plan, args: argparse.Namespace, rows: list[dict[str, Any]], interrupted: bool,
                  elapsed: float) -> SweepSummary:
    """results.csv, the figures and worst/ (unless interrupted), summary.json; returns the summary."""
    rows.sort(key=lambda r: r["index"])
    write_csv(p.out / "results.csv", rows)
    summary = summarize(rows, p.sweep, p.n)
    summary = dataclasses.replace(
        summary, master_seed=p.master, method=p.sweep.method, fraction=p.sweep.fraction, names=list(p.sweep.names),
        executor=args.executor, workers=args.workers, wall_s=elapsed, simulated_s_per_episode=p.sc.sim.duration,
        interrupted=interrupted)
    try:
        if not interrupted and rows:
            worst_args = (p.sc, rows, p.sweep, p.master, p.n, p.out / "worst")
            background = worst_logs.start(*worst_args)  # worst/ by a second process while the figures are drawn
            try:
                summary.figures = [str(f) for f in write_figures(rows, p.sweep, p.out)]
                summary.worst_logs = background.result() if background else worst_logs.log_worst(*worst_args)
            finally:
                if background is not None:
                    background.close()  # after a Ctrl-C: once it has finished the files it was writing
    except KeyboardInterrupt:  # Ctrl-C during the figures or worst/: the summary is still written
        summary.interrupted = True
    write_summary(p.out / "summary.json", summary.to_json())
    return summary


def episode_yaml(args: argparse.Namespace, index: int) -> str:
    """``--write-scenario INDEX``: that episode of the sweep as a standalone scenario."""
    sc, sweep, master, n = settings(args)
    if not 0 <= index < n:
        raise UsageError(f"--write-scenario {index}: no such episode (0 to {n - 1})")
    seed, factors = episode_seeds(master, n)[index], design(sweep, master, n)[index]
    doc = standalone_scenario(sc, sweep, seed, factors, f"{sc.name}_episode{index}")
    return scenario_yaml(doc, f"episode {index} of: mip-mj sweep {sc.source} -n {n} --seed {master}"
                              f"{''.join(' --set ' + a for a in args.set)}")


@command
def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.sweep") -> int:
    args = parse_args(argv, prog)
    if args.write_scenario is not None:
        print(episode_yaml(args, args.write_scenario), end="")
        return Exit.OK
    p = plan(args)
    with p.lock:
        tasks = p.tasks()
        started = time.perf_counter()
        rows, interrupted = execute(p, tasks, args)
        summary = write_results(p, args, rows, interrupted, time.perf_counter() - started)
    print(json.dumps(summary.to_json(), indent=2) if args.json else summary_text(summary, p.out))
    if summary.interrupted:
        print(f"interrupted: {len(rows)}/{p.n} episodes kept in {p.out}; continue with --resume", file=sys.stderr)
        return Exit.INTERRUPTED
    return Exit.OK if summary.passed else Exit.CRITERIA_FAILED


def summary_text(s: SweepSummary, out: Path) -> str:
    def f(v: Any) -> str:
        return "—" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))

    lines = [f"sweep      {s.episodes}/{s.planned} episodes, {s.method} ±{100 * (s.fraction or 0):.0f} % "
             f"on {', '.join(s.names or ())}; master seed {s.master_seed}",
             f"verdict    {'PASS' if s.passed else 'FAIL'}",
             f"  {'':28s} {'value':>10s} {'limit':>10s}"]
    for k, t in s.thresholds.items():
        lines.append(f"  {k:28s} {f(t.value):>10s} {f(t.limit):>10s}  {'ok' if t.passed else 'FAIL'}")
    lines += [f"  max |φ| p50 / p95 / max     {f(s.p50_abs_phi_deg)} / {f(s.p95_abs_phi_deg)} / "
              f"{f(s.max_abs_phi_deg)} deg",
              f"  settling time p50 / p95     {f(s.p50_settling_time)} / {f(s.p95_settling_time)} s",
              f"  chattering p95              {f(s.p95_chattering)} N·m/s; falls {s.falls}, "
              f"limit cycles (stayed up) {s.limit_cycles}",
              "  requirements failed         " + (", ".join(f"{k} {v}" for k, v in s.failed_requirements.items())
                                                  or "none"),
              f"  smallest margin             {f(s.min_margin)}",
              f"  cost                        {f(s.mean_episode_wall_s)} s per episode for "
              f"{s.simulated_s_per_episode or 0:.1f} s simulated; {s.wall_s or 0:.1f} s wall with "
              f"{s.workers if s.executor == 'local' else 'ray'} worker(s)",
              "worst episodes:"]
    for w in s.worst:
        p = "  ".join(f"{k}={w[k]:.4g}" for k in TABLE1 if w.get(k) is not None)
        lines.append(f"  #{w['index']} seed {w['seed']} {'ok' if w['success'] else 'FAIL'} margin {w['margin']:+.3f} "
                     f"max|φ|={f(w['max_abs_phi_deg'])}°  {p}  {w['reason']}")
    extra = ", figures, worst/" if s.figures else ""
    lines.append(f"wrote      {out}/results.csv, summary.json{extra}")
    return "\n".join(lines)
