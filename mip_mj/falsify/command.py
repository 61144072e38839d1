"""``python -m mip_mj.falsify SCENARIO`` (or ``mip-mj falsify``): search the scenario's ±X % box,
and the scenario values its ``falsify.ranges`` state, for a robot that fails a requirement
or a sweep threshold (:mod:`.search`: the analysis' worst points first, then differential
evolution one requirement at a time).

The box is the scenario's ``sweep`` section's fraction and names, else ``robot.randomize``'s;
every episode uses the scenario's seed (``--set seed=N`` to change it), ``--seed`` seeds the
optimizer. Writes in ``--out``: ``evaluations.csv``, ``convergence.png``, ``worst.yaml`` (run
it with ``python -m mip_mj.run worst.yaml``) and ``search.json``. Exit code 1 when a failing
robot was found, 0 when none within the budget, 2 for bad input, 130 when interrupted (the
evaluated episodes are kept and written).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from mip_mj import scenario as scenario_mod
from mip_mj.cli import options, preflight
from mip_mj.cli.exit_codes import Exit, command
from mip_mj.errors import UsageError
from mip_mj.falsify.objectives import Space
from mip_mj.falsify.outputs import write_outputs
from mip_mj.falsify.search import Search, search, space_of
from mip_mj.figure_process import FigureProcess
from mip_mj.robot.params import TABLE1
from mip_mj.sweep.executors import run_ray
from mip_mj.sweep.pool import LocalPool
from mip_mj.sweep.progress import Progress
from mip_mj.sweep.task import preload


def parse_args(argv: list[str] | None, prog: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario YAML file, or a shipped scenario's name (--list)")
    p.add_argument("--list", action=scenario_mod.ListShipped)
    p.add_argument("--budget", type=int, default=120, help="episodes to evaluate at most (default 120)")
    p.add_argument("--seed", type=int, help="optimizer seed (default: the scenario's seed)")
    p.add_argument("--stop-at-failure", action="store_true", help="stop at the first generation with a failure")
    p.add_argument("--no-analysis", action="store_true",
                   help="do not start from the sampled-data analysis' worst points (a blind search)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local worker processes")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", help="an existing Ray cluster (default: a local Ray runtime)")
    p.add_argument("--out", help="output folder (default: falsify/<scenario>_<seed>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    options.add_episode_timeout(p)
    options.add_to(p)
    return p.parse_args(argv)


def summary_text(result: Search, files: list[Path], wall_s: float) -> str:
    """The terminal summary: what was searched, the first failure, the worst robot."""
    space = result.space
    ranges = "".join(f", {k} in [{lo:g}, {hi:g}]" for k, lo, hi in space.ranges)
    lines = [f"search     ±{100 * space.fraction:g} % of {', '.join(space.names)}{ranges}; "
             f"budget {result.budget}, seed {result.seed}",
             f"evaluated  {len(result.rows)} episodes in {result.generations} generation(s), {wall_s:.1f} s "
             f"(stopped: {result.stopped})"]
    first, w = result.first_failure, result.worst
    if first is not None:
        why = first["reason"] or "beyond a sweep threshold"
        lines.append(f"first failure after {first['index'] + 1} episode(s) (index {first['index']}, "
                     f"{result.phases[first['index']]}): margin {first['margin']:+.3f}  {why}")
    closest = result.worst_by_objective()
    if closest:
        lines.append("closest    " + "  ".join(f"{k} {v:+.3f}" for k, (_, v) in closest.items()))
    if w is not None:
        f = result.factors[w["index"]]
        lines.append(f"worst      index {w['index']}, margin {w['margin']:+.4f}  {w['reason'] or 'holds'}")
        lines.append("  robot    " + "  ".join(f"{k}={w[k]:.4g} (×{f[k]:.3f})" if k in f else f"{k}={w[k]:.4g}"
                                             for k in TABLE1))
        if space.ranges:
            lines.append("  values   " + "  ".join(f"{k}={f[k]:.4g}" for k, _, _ in space.ranges))
    smallest = f" (smallest margin {w['margin']:+.4f})" if w else ""
    verdict = ("FAIL: a failing robot found" if result.found_failure
               else "PASS: no failing robot within the budget" + smallest)
    lines.append(f"verdict    {verdict}")
    lines += [f"wrote      {p}" for p in files]
    return "\n".join(lines)


@command
def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.falsify") -> int:
    args = parse_args(argv, prog)
    limits = options.apply(args)
    sc = scenario_mod.load(args.scenario, args.set)
    space = space_of(sc)
    seed = sc.seed if args.seed is None else args.seed
    if args.budget < 1 or args.workers < 1 or seed < 0:
        raise UsageError("--budget and --workers must be >= 1 and --seed >= 0")
    timeout = options.episode_timeout(args, sc)
    preflight.check(sc, limits)  # every episode runs this scenario's model
    ctrl = preflight.design(sc)  # and its controller design
    if args.executor == "ray":
        list(run_ray(sc, [], args.ray_address))  # raises UsageError when Ray is missing; starts it
    out = Path(args.out or Path("falsify") / f"{sc.name}_{seed}")
    if (out / "evaluations.csv").exists() or (out / "worst.yaml").exists():
        raise UsageError(f"{out} already holds a search; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    preflight.announce(sc, ctrl)  # the input is good: what the analysis expects of it
    figures = FigureProcess()  # imports matplotlib while the search runs
    try:
        return _search(args, sc, space, seed, timeout, out, figures)
    finally:
        figures.close()


def _search(args: argparse.Namespace, sc: scenario_mod.Scenario, space: Space, seed: int, timeout: float,
            out: Path, figures: FigureProcess) -> int:
    """The search of ``main``, its files and its summary; its exit code."""
    if args.executor == "local":
        preload(sc)  # the workers fork from here: the compiled loop loaded once, not per worker
    progress = Progress(args.budget, 0)
    started = time.perf_counter()
    # one set of local workers for every generation (each generation's tasks wait for the last's rows)
    with LocalPool(sc, args.workers) as pool:
        def run_tasks(tasks):
            if args.executor == "ray":
                return run_ray(sc, tasks, args.ray_address, timeout)
            return pool.run(tasks, timeout)

        try:
            result = search(sc, space, args.budget, seed, run_tasks, on_row=lambda _: progress.update(),
                            stop_at_failure=args.stop_at_failure, use_analysis=not args.no_analysis)
        finally:
            progress.close()
    wall = time.perf_counter() - started
    workers = "ray" if args.executor == "ray" else str(args.workers)
    files = write_outputs(sc, result, out, wall, workers, figures)
    print(summary_text(result, files, wall))
    if result.stopped == "interrupted":
        print(f"interrupted: {len(result.rows)}/{args.budget} episodes kept in {out}", file=sys.stderr)
        return Exit.INTERRUPTED
    return Exit.CRITERIA_FAILED if result.found_failure else Exit.OK
