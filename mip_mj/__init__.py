"""mip-mj: a MuJoCo testbed for robust balance control of a mobile inverted pendulum."""

import os
import sys
from pathlib import Path

__version__ = "0.1.0"

# Rerun's Rust logger prints its own lines when its file sink cannot write (a full disk); the
# commands report that failure as one line (mip_mj.logs.rrd_flush), so that crate stays quiet
# unless RUST_LOG says otherwise. Set before anything imports rerun.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off")

# OpenBLAS's threads spin on the other core for a while after each BLAS call, even on this
# project's 6×6 matrices: in a 60 s logged run that was ~0.1 s of the core Rerun's encoder
# threads (or a sweep's other worker) need. One BLAS thread, unless OPENBLAS_NUM_THREADS says
# otherwise; it takes effect only when numpy is imported after mip_mj (as by every command).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _interrupted_while_starting(kind, value, tb) -> None:
    """Ctrl-C while a command is still importing (before its exit-code wrapper runs): the
    command's one line and exit 130, as later, instead of a KeyboardInterrupt traceback."""
    if issubclass(kind, KeyboardInterrupt):
        sys.stderr.write("interrupted\n")
        sys.stderr.flush()
        os._exit(130)
    sys.__excepthook__(kind, value, tb)


# A command: ``python -m mip_mj.X`` imports this package while ``sys.argv[0]`` is still "-m",
# the ``mip-mj`` script runs as itself. A program that imports the package keeps its own hook.
AS_COMMAND = bool(sys.argv) and (sys.argv[0] == "-m" or os.path.basename(sys.argv[0]) == "mip-mj")
if AS_COMMAND:
    sys.excepthook = _interrupted_while_starting
    # No command renders with MuJoCo (Rerun and Foxglove draw the robot from its poses), and
    # MuJoCo's default GL backend costs a third of its import (glfw: 0.2 s of 0.5 s here).
    os.environ.setdefault("MUJOCO_GL", "disable")


def cache_home() -> Path:
    """Where mip-mj keeps what it can compute again (compiled code, solver results):
    ``$XDG_CACHE_HOME/mip_mj``, else ``~/.cache/mip_mj``."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "mip_mj")


def lazy_exports(package: str, exports: dict[str, tuple[str, ...]]):
    """A package face that imports a submodule only when one of its names is first used:
    ``exports`` maps a submodule (relative to ``package``) to the names it provides. Returns
    the module's ``__getattr__`` and ``__dir__`` (PEP 562), so that importing one light part
    of a package (``mip_mj.sweep.designs``) does not load its pool, executors and loop."""
    import importlib

    where = {name: module for module, names in exports.items() for name in names}

    def attribute(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{where[name]}"), name)

    def names() -> list[str]:
        return sorted(where)

    return attribute, names
