"""``mip-mj COMMAND ...`` (or ``python -m mip_mj COMMAND ...``): one entry point for the
testbed's commands; ``mip-mj run ...`` is the same as ``python -m mip_mj.run ...``."""

from __future__ import annotations

import importlib
import sys

#: Sub-command → (module whose ``main(argv)`` runs it, one-line summary).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("mip_mj.run", "run one scenario, print its verdict, write its logs"),
    "sweep": ("mip_mj.sweep", "robustness sweep over parameter draws (local processes or Ray)"),
    "falsify": ("mip_mj.falsify", "worst-case search of the parameter box for the smallest robustness margin"),
    "replay": ("mip_mj.replay", "open a logged episode (.mcap or .rrd) in the Rerun viewer"),
    "analyze": ("mip_mj.analyze", "sampled-data analysis: spectral radius on the ±X % box's corners"),
    "report": ("mip_mj.report", "recompute the paper's figures and tables"),
    "bench": ("mip_mj.bench", "time the simulation loop against bare mj_step"),
}


def usage() -> str:
    lines = ["usage: mip-mj COMMAND [ARGS ...]   (mip-mj COMMAND --help for each)", "", "commands:"]
    lines += [f"  {name:8s} {summary}" for name, (_, summary) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        from mip_mj import __version__

        print(f"mip-mj {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"error: unknown command {argv[0]!r}\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[argv[0]][0])
    return int(module.main(argv[1:], prog=f"mip-mj {argv[0]}") or 0)


if __name__ == "__main__":
    sys.exit(main())
