"""Every exception the package raises on purpose, and how one is printed.

What a command does with each (:mod:`mip_mj.cli.exit_codes`): :class:`BadInputError` and its
kinds → exit 2, nothing ran and nothing was written; :class:`RunFailedError` → exit 3;
:class:`Interrupted` (SIGTERM, raised like Ctrl-C) → exit 130, what ran is kept.
"""

from __future__ import annotations


class BadInputError(ValueError):
    """Input that cannot be run (exit 2); ``str()`` is the one-line, user-facing message,
    naming the file or flag and the field."""


class ScenarioError(BadInputError):
    """A scenario (its YAML file, a ``--set`` override, its model or its controller) that cannot be run."""


class UsageError(BadInputError):
    """A command-line flag, or a file or folder it names, that cannot be used."""


class RunFailedError(Exception):
    """The run itself failed (exit 3); ``str()`` is the one-line message."""


class WriterStalledError(RunFailedError):
    """A log writer stopped (a full disk) and its threads would block the interpreter's exit:
    the command prints its line and ends the process at once (``os._exit``)."""


class Interrupted(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the same code keeps what ran."""


class StopSignalError(Exception):
    """SIGTERM or SIGHUP arrived while the Rerun viewer ran (:func:`mip_mj.logs.viewer.stop_on_signals`)."""


class StoppedError(Exception):
    """A log writer process was told to stop (SIGTERM from :meth:`mip_mj.logs.log_process.LogProcess.abort`)."""


class BudgetSpentError(Exception):
    """The worst-case search spent its episode budget, or found a failure under ``stop_at_failure``."""


def one_line(e: BaseException) -> str:
    """An exception as one line: its message, or its type when it has none."""
    text = " ".join(str(e).split())
    return text or type(e).__name__


def described(e: BaseException) -> tuple[str, int | None, str | None, str | None, str]:
    """An exception as a second process sends it back (picklable): its type's name, errno,
    strerror, filename and text."""
    return (type(e).__name__, getattr(e, "errno", None), getattr(e, "strerror", None), getattr(e, "filename", None),
            str(e))


def rebuilt(description: tuple[str, int | None, str | None, str | None, str], what: str) -> Exception:
    """The exception :func:`described` describes, to raise where it was sent: an OSError keeps
    its errno (a full disk is one); another is a RuntimeError naming ``what`` raised it."""
    name, errno, strerror, filename, text = description
    if errno is not None:
        return OSError(errno, strerror, filename)
    return RuntimeError(f"{what}: {name}: {text}")

