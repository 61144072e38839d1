"""Command-line options every command that runs episodes shares: ``--plugin`` (the modules a
``module:Class`` controller name may import) and the size limits (``--max-memory``,
``--max-log-size``)."""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mip_mj.errors import UsageError, one_line

if TYPE_CHECKING:
    from mip_mj.scenario import Scenario

#: Default limits (MiB), raised with ``--max-memory`` / ``--max-log-size``.
DEFAULT_MAX_MEMORY_MB = 4096
DEFAULT_MAX_LOG_MB = 4096


@dataclass(frozen=True)
class Limits:
    """The most memory (MiB) one episode may take, and the most log bytes (MiB) it may write."""

    max_memory_mb: float = DEFAULT_MAX_MEMORY_MB
    max_log_mb: float = DEFAULT_MAX_LOG_MB


def add_to(p: argparse.ArgumentParser) -> None:
    """Add ``--plugin``, ``--max-memory`` and ``--max-log-size`` to a command's parser."""
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                   help="import MODULE so that controller.name may be MODULE:Class (repeatable); "
                        "a scenario imports no other code")
    p.add_argument("--max-memory", type=float, default=DEFAULT_MAX_MEMORY_MB, metavar="MIB",
                   help=f"refuse an episode estimated to need more memory (default {DEFAULT_MAX_MEMORY_MB} MiB)")
    p.add_argument("--max-log-size", type=float, default=DEFAULT_MAX_LOG_MB, metavar="MIB",
                   help=f"refuse an episode estimated to write more logs (default {DEFAULT_MAX_LOG_MB} MiB)")


def apply(args: argparse.Namespace) -> Limits:
    """Import and allow the ``--plugin`` modules (UsageError when one cannot be imported);
    returns the size limits."""
    from mip_mj import controllers  # here, after the arguments: ``--help`` loads no controller
    for module in args.plugin:
        try:
            importlib.import_module(module)
        except Exception as e:
            raise UsageError(f"--plugin {module}: cannot import: {one_line(e)}") from None
    controllers.allow_plugins(args.plugin)
    if not (args.max_memory > 0 and args.max_log_size > 0):
        raise UsageError("--max-memory and --max-log-size must be > 0 (MiB)")
    return Limits(args.max_memory, args.max_log_size)


def add_episode_timeout(p: argparse.ArgumentParser) -> None:
    """``--episode-timeout SECONDS`` for the commands that run episodes in worker processes."""
    p.add_argument("--episode-timeout", type=float, metavar="SECONDS",
                   help="wall-clock limit of one episode: past it, a timeout row (default: 300 s + 20 s per "
                        "simulated second)")


def episode_timeout(args: argparse.Namespace, sc: Scenario) -> float:
    """One episode's wall-clock limit in s (UsageError unless > 0)."""
    timeout = 300 + 20 * sc.sim.duration if args.episode_timeout is None else args.episode_timeout
    if not timeout > 0:
        raise UsageError("--episode-timeout must be > 0 s")
    return timeout
