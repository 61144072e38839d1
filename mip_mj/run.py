"""``python -m mip_mj.run SCENARIO.yaml``: run one episode, print its verdict and metrics,
write its logs. Exit code 0 when the success criteria hold, 1 when not, 2 for bad input
(nothing written), 3 when the run failed (a controller error, a full disk: the logs up to
there are kept), 130 when interrupted (Ctrl-C, SIGTERM: the logs of what ran are kept)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING

from mip_mj.cli import options
from mip_mj.cli.exit_codes import Exit, command
from mip_mj.errors import RunFailedError, UsageError, one_line
from mip_mj.scenario.shipped import ListShipped

# The physics, the controllers and the logs are imported where they are used, once the
# arguments are parsed: ``--help`` and ``--list`` load none of them (docs/performance.md).
if TYPE_CHECKING:
    from mip_mj.controllers import Controller
    from mip_mj.logs import log_process
    from mip_mj.logs.recording import Outputs
    from mip_mj.scenario import Scenario


def parse_args(argv: list[str] | None, prog: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    p.add_argument("scenario", help="scenario YAML file, or a shipped scenario's name (--list)")
    p.add_argument("--list", action=ListShipped)
    p.add_argument("--out", help="output folder (default: the scenario's logging.out, 'logs')")
    p.add_argument("--seed", type=int, help="episode seed (randomization, noise); overrides the scenario's")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set sim.duration=60 (repeatable)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-mcap", action="store_true", help="do not write the MCAP log")
    p.add_argument("--no-rerun", action="store_true", help="do not write the Rerun .rrd log")
    p.add_argument("--npz", action="store_true", help="also write the trajectory as a NumPy .npz")
    p.add_argument("--compare", metavar="NAMES",
                   help="comma-separated controllers to run on this scenario and show side by side (no logs)")
    options.add_to(p)
    return p.parse_args(argv)


def prepare(args: argparse.Namespace) -> tuple[Scenario, Controller, Outputs, str | None]:
    """Load, override and check the scenario and the seed, compile its model, check its sizes
    and design its controller, before any run (what cannot be made is bad input); with the
    logs it will write (none for ``--compare``) and, unless comparing, the analysis line it
    printed (:func:`mip_mj.cli.preflight.announce`)."""
    from mip_mj import scenario as scenario_mod
    from mip_mj.cli import preflight
    from mip_mj.logs.recording import Outputs

    limits = options.apply(args)
    overrides = list(args.set) + (["logging.npz=true"] if args.npz else [])
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    sc = scenario_mod.load(args.scenario, overrides)
    logged = not args.compare
    outputs = Outputs.of(sc, args.out, no_mcap=args.no_mcap or not logged, no_rerun=args.no_rerun or not logged)
    preflight.check(sc, limits, mcap=outputs.mcap, rerun=outputs.rerun, streamed=logged)
    ctrl = preflight.design(sc)
    return sc, ctrl, outputs, preflight.announce(sc, ctrl, quiet=args.json) if logged else None


def compared(records: list[dict], as_json_out: bool) -> int:
    """Print ``run --compare``'s records (side by side, or as JSON); its exit code."""
    from mip_mj.sim.trajectory import Status
    from mip_mj.verdict.summary import side_by_side

    if as_json_out:
        print(json.dumps(records, indent=2))
    else:
        first = records[0]
        print(f"scenario {first['scenario']} ({first['source']}), seed {first['seed']}")
        print(side_by_side(records))
    if any(r["status"] == Status.ERROR for r in records):
        return Exit.RUN_FAILED
    return Exit.OK if all(r["success"] for r in records) else Exit.CRITERIA_FAILED


@command(leave=True)  # every file written, the log writer joined: no interpreter shutdown to wait for
def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.run") -> int:
    args = parse_args(argv, prog)
    from mip_mj import solvers
    from mip_mj.logs import log_process

    solvers.remember(solvers.default_folder())  # the designs and the analysis of an earlier run, read back

    # the log writer forked now, to import rerun and the MCAP writer while this process imports
    # the physics and the controllers (docs/performance.md); it ends if nothing is logged
    writer = log_process.fork_writer() if not args.compare and not (args.no_mcap and args.no_rerun) else None
    try:
        return _run(args, writer)
    finally:
        if writer is not None:
            writer.cancel()


def _run(args: argparse.Namespace, writer: log_process.Writer | None) -> int:
    from mip_mj.logs.recording import run_logged
    from mip_mj.sim.trajectory import Status
    from mip_mj.verdict.summary import compare, text

    sc, ctrl, outputs, analysis = prepare(args)
    if args.compare:
        names = [n.strip() for n in args.compare.split(",") if n.strip()]
        if not names:
            raise UsageError(f"--compare {args.compare!r}: no controller named (e.g. --compare h2,h2smc)")
        return compared(compare(sc, names), args.json)
    try:
        traj, outcome, record = run_logged(sc, outputs, controller=ctrl, writer=writer)
    except Exception as e:  # the episode itself ends with a status; this is the disk or the writers
        raise RunFailedError(f"cannot write logs in {outputs.folder}: {one_line(e)} (no unfinished file left)") from e
    record["analysis"] = analysis
    print(json.dumps(record, indent=2) if args.json else text(record))
    if traj.status == Status.INTERRUPTED:
        print(f"interrupted: {traj.reason}; the logs hold the run up to there", file=sys.stderr)
        return Exit.INTERRUPTED
    if traj.status != Status.OK:
        print(f"episode {traj.status}: {traj.reason} (the logs hold the run up to there)", file=sys.stderr)
    if traj.status == Status.ERROR:
        return Exit.RUN_FAILED
    return Exit.OK if outcome.success else Exit.CRITERIA_FAILED


if __name__ == "__main__":
    sys.exit(main())
